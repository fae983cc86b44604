"""Co-simulation benchmark (issue: orchestrator): paper_twin through three FMUs and the log.

    .venv/bin/python benchmarks/bench_cosim.py [--stop 130] [--workdir /tmp/syncobs_bench] [--pythonfmu]
    .venv/bin/python benchmarks/bench_cosim.py --scenario adaptive_twin     # with the AdaptiveSyncObserver FMU

Reports, for the scenario ``paper_twin`` at 20 kHz:
- wall time of the run (loop only, and with start-up), the real-time factor;
- µs per step split into FMU calls, data movement and logging: the FMU calls are
  the run's time inside the compiled step loop (``RunResult.step_time``: the FMI
  calls and the scalar moves along the connections, a few ns of it); logging is
  the writer's own clock within the loop (``RunResult.loop_log_time``; closing
  the log, which writes the view topics, comes after); data movement is the
  rest of the loop (blocks handed to the writer, the error signals, progress);
- peak memory (ru_maxrss) of the process;
- the time to read the whole log back into numpy.
"""

from __future__ import annotations

import argparse
import os
import resource
import time
from pathlib import Path


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--stop", type=float, default=130.0)
    ap.add_argument("--workdir", type=Path, default=Path("/tmp/syncobs_bench"))
    ap.add_argument("--pythonfmu", action="store_true", help="the pythonfmu FMUs instead of the native ones")
    ap.add_argument("--scenario", default="paper_twin", help="a shipped scenario (default paper_twin)")
    args = ap.parse_args()
    args.workdir.mkdir(parents=True, exist_ok=True)
    os.chdir(args.workdir)

    from syncobs.cosim import load_scenario, run_scenario
    from syncobs.mcaplog import read_run

    scenario = load_scenario(args.scenario).with_stop(args.stop).with_output(args.workdir / f"{Path(args.scenario).stem}.mcap")
    scenario = scenario.with_native(not args.pythonfmu)
    t0 = time.perf_counter()
    result = run_scenario(scenario, log=print)
    total = time.perf_counter() - t0
    loop_us = result.loop_time / result.steps * 1e6
    log_us = result.loop_log_time / result.steps * 1e6
    peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024

    fmu_us = result.step_time / result.steps * 1e6
    h = scenario.step
    loop_s = result.loop_time

    tr = time.perf_counter()
    run = read_run(scenario.output)
    read_s = time.perf_counter() - tr
    samples = sum(cols["t"].size * (len(cols) - 1) for cols in run.data.values())

    print(f"{args.scenario} ({'pythonfmu' if args.pythonfmu else 'native'} FMUs), {result.steps} steps of {h:g} s "
          f"({args.stop:g} s simulated), {result.ended}")
    print(f"  loop with the log: {loop_s:.2f} s stepping + {result.close_time:.2f} s closing the log = "
          f"{loop_s + result.close_time:.2f} s")
    print(f"  wall: {total:.1f} s with start-up, measurement stage and closing the log; loop {loop_s:.1f} s "
          f"→ real-time factor {args.stop / loop_s:.2f}")
    print(f"  per step: {loop_us:.1f} µs = FMU calls {fmu_us:.1f} + data movement {loop_us - fmu_us - log_us:.1f} "
          f"+ logging {log_us:.1f} (logging {100 * log_us / loop_us:.0f} % of the loop)")
    print(f"  peak memory {peak_mb:.0f} MB; log {scenario.output.stat().st_size / 1e6:.0f} MB, read back "
          f"({samples / 1e6:.1f} M samples) in {read_s:.2f} s")


if __name__ == "__main__":
    main()
