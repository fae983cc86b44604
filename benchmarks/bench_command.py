"""Where the whole ``syncobs run`` command goes, stage by stage, in wall and process CPU time (issue 23).

    .venv/bin/python benchmarks/bench_command.py [run paper_twin --native --force]

Runs the CLI in this process with timers around its stages: the imports, the twin measurement stage,
finding (or building) and unpacking the FMUs, the scenario's checks (with the measurement's CSV copy for
the replay), instantiating (the replay reads that CSV), the loop, closing the log, reading the log back
and the measures of the comparison table; or, where the master held the table's columns in memory
(:mod:`syncobs.cosim.table_data`), joining them instead of reading the log back. CPU is the process's (every
thread: the log's writer thread's too, while the stage runs) and the main thread's: on a loaded machine they
are the figures to compare. Run it twice: the first run after a change of the
code or the twin's settings makes the measurement again, the second reuses it; the measurement's CSV copy is
found by its stamp from the run after the one that made it (or the one after that, for a measurement file
younger than its timestamps' granularity when the copy was checked).
"""

from __future__ import annotations

import collections
import os
import sys
import time

STARTED, STARTED_CPU, STARTED_THREAD = time.perf_counter(), time.process_time(), time.thread_time()


def main() -> None:
    import syncobs.cli as cli
    import syncobs.mcaplog
    import syncobs.report.table as table
    from syncobs.cosim import master
    from syncobs.mcaplog import writer

    imported = (time.perf_counter() - STARTED, time.process_time() - STARTED_CPU,
                time.thread_time() - STARTED_THREAD)
    spent: dict[str, list[float]] = collections.defaultdict(lambda: [0.0, 0.0, 0.0])

    def timed(owner, name: str, part: str) -> None:
        call = getattr(owner, name)

        def wrapper(*args, **kwargs):
            wall, cpu, own = time.perf_counter(), time.process_time(), time.thread_time()
            try:
                return call(*args, **kwargs)
            finally:
                spent[part][0] += time.perf_counter() - wall
                spent[part][1] += time.process_time() - cpu
                spent[part][2] += time.thread_time() - own

        setattr(owner, name, wrapper)

    timed(master, "prepare_measurement", "twin measurement stage")
    timed(master._Setup, "_find_fmus", "find, build or unpack the FMUs")
    timed(master._Setup, "_check", "checks, with the measurement's CSV copy")
    timed(master, "_instantiate", "instantiate (the replay reads its CSV)")
    timed(master._Plan, "loop", "the loop")
    timed(writer.RunWriter, "close", "closing the log")
    timed(syncobs.mcaplog, "read_run", "reading the log back for the table")
    timed(table, "run_summaries", "the table's measures")
    try:
        from syncobs.cosim import table_data
    except ImportError:  # before the table's columns were held
        table_data = None
    if table_data is not None:
        timed(table_data.TableData, "add", "holding the table's columns (in the loop)")
        timed(table_data.TableData, "finish", "joining the table's columns")
    status = cli.main(sys.argv[1:] or ["run", "paper_twin", "--native", "--force"])
    wall, cpu = time.perf_counter() - STARTED, time.process_time() - STARTED_CPU
    own = time.thread_time() - STARTED_THREAD
    print(f"whole command: {wall:.2f} s wall, {cpu:.2f} s CPU, {own:.2f} s main thread CPU (status {status}; load "
          f"average {os.getloadavg()[0]:.1f})", file=sys.stderr)
    for part, (w, c, t) in [("imports", imported), *spent.items()]:
        print(f"  {part:45s} {w:6.2f} s wall {c:6.2f} s CPU {t:6.2f} s main thread", file=sys.stderr)


if __name__ == "__main__":
    main()
