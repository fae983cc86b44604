"""paper_twin's loop split by thread CPU time, for a loaded machine where wall time means little (issue 23).

    .venv/bin/python benchmarks/bench_cosim_cpu.py [--stop 10] [--workdir /tmp/syncobs_bench_cpu]
        [--switch-interval SECONDS]

Per communication step: the C step loop (the FMI calls, main thread), the flushes into the log (the
error signals, events and health messages, handing the block buffer over: main thread, serial with the
loop), the log's writer thread (encoding the blocks and their views, mcap's records, zstd: beside the
loop; of it, the master's blocks), and closing the log (main thread). The loop's wall time is at least
the longer of the two threads: the main thread's first two lines, or the writer thread's. The last
lines set the main thread's CPU in the loop beside its wall time (the rest: waiting, mostly for the GIL
when it returns from a C call while the writer thread holds it; ``--switch-interval`` sets
``sys.setswitchinterval``, Python's 5 ms by default, to see how much), and the C step loop's wall time
(``RunResult.step_time``: its calls, with taking the GIL back after each) beside its CPU, and the wall time in the
log's calls (``RunResult.loop_log_time``: handing a block over, and waiting when the writer thread's queue is full).
"""

from __future__ import annotations

import argparse
import collections
import os
import sys
import time
from pathlib import Path


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--stop", type=float, default=10.0)
    ap.add_argument("--workdir", type=Path, default=Path("/tmp/syncobs_bench_cpu"))
    ap.add_argument("--switch-interval", type=float, default=None, help="sys.setswitchinterval, s")
    args = ap.parse_args()
    if args.switch_interval is not None:
        sys.setswitchinterval(args.switch_interval)
    args.workdir.mkdir(parents=True, exist_ok=True)
    os.chdir(args.workdir)

    from syncobs.cosim import load_scenario, loop, master, run_scenario
    from syncobs.mcaplog import writer

    cpu: dict[str, float] = collections.defaultdict(float)
    wall: dict[str, float] = collections.defaultdict(float)

    def timed(owner, name: str, part: str) -> None:
        call = getattr(owner, name)

        def wrapper(*a, **k):
            started, begun = time.thread_time(), time.perf_counter()
            try:
                return call(*a, **k)
            finally:
                cpu[part] += time.thread_time() - started
                wall[part] += time.perf_counter() - begun

        setattr(owner, name, wrapper)

    timed(loop, "run_steps", "C step loop (main thread)")
    timed(master._Plan, "flush", "flushes into the log (main thread)")
    timed(writer.RunWriter, "_drain", "writer thread (all of it)")
    timed(master._Plan, "_log", "writer thread: the master's blocks")
    timed(writer.RunWriter, "close", "closing the log (main thread)")
    timed(master._Plan, "loop", "the loop (main thread)")
    scenario = load_scenario("paper_twin").with_stop(args.stop).with_output(args.workdir / "paper_twin.mcap")
    result = run_scenario(scenario.with_native(True), force=True)
    for part, seconds in cpu.items():
        print(f"{part:40s} {seconds:7.3f} s CPU  {seconds / result.steps * 1e9:7.0f} ns a step")
    per = 1e9 / result.steps
    main_cpu, main_wall = cpu["the loop (main thread)"], wall["the loop (main thread)"]
    print(f"the loop, main thread: {main_cpu * per:.0f} ns CPU, {main_wall * per:.0f} ns wall a step "
          f"({(main_wall - main_cpu) * per:.0f} ns not on a CPU); C step loop {result.step_time * per:.0f} ns wall "
          f"against {cpu['C step loop (main thread)'] * per:.0f} ns CPU; in the log's calls (handing over, waiting "
          f"for the writer thread when it is behind) {result.loop_log_time * per:.0f} ns wall; switch interval "
          f"{sys.getswitchinterval():g} s")


if __name__ == "__main__":
    main()
