"""Sweep benchmark (issue: sweeps): per-sample cost and the scaling from 1 to 2 workers.

    .venv/bin/python benchmarks/bench_sweep.py [--samples 1000] [--one 100] [--stages 10]
        [--parameter mismatch.stiffness --range 0.85 1.15]

Runs 10 s twin experiments at 20 kHz (offline engine, observer K and none, the
simulation) over a stiffness mismatch (or another parameter, uniform over a range): ``--one`` samples with 1 worker, then
``--samples`` with 2 workers (the wall time of the whole sweep, and per sample; and the CPU time per sample
of the 2-worker sweep, which a loaded machine leaves nearly as it is). ``--stages N`` instead runs N samples in
this process as a pool's worker runs them (estimates one after the other) and prints the thread CPU time of
each stage of a sample (median over the samples), its page faults, and the process CPU time of the samples.
"""

from __future__ import annotations

import argparse
import os
import resource
import tempfile
import time
from pathlib import Path

from syncobs.sweep import parse_sweep, run_sweep


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=1000, help="samples of the 2-worker sweep")
    ap.add_argument("--one", type=int, default=100, help="samples of the 1-worker sweep")
    ap.add_argument("--stages", type=int, default=0, help="time the stages of this many samples instead")
    ap.add_argument("--parameter", default="mismatch.stiffness", help="the parameter varied (a sweep's key)")
    ap.add_argument("--range", type=float, nargs=2, default=(0.85, 1.15), metavar=("LOW", "HIGH"),
                    help="its uniform distribution")
    args = ap.parse_args()
    doc = {"name": "bench", "samples": args.samples, "seed": 1,
           "base": {"duration": 10.0, "rate": 20000.0, "jumps": ["K", "none"]},
           "parameters": {args.parameter: {"uniform": list(args.range)}}}
    if args.stages:
        _stages(doc, args.stages)
        return
    with tempfile.TemporaryDirectory() as tmp:
        warm = parse_sweep(dict(doc, samples=2))
        run_sweep(warm, Path(tmp) / "warm.csv", workers=1)  # compile / load the kernels once
        one = parse_sweep(dict(doc, samples=args.one))
        t0 = time.perf_counter()
        run_sweep(one, Path(tmp) / "one.csv", workers=1)
        t1 = (time.perf_counter() - t0) / one.samples
        two = parse_sweep(doc)
        c0 = _cpu()
        t0 = time.perf_counter()
        run_sweep(two, Path(tmp) / "two.csv", workers=2)
        wall = time.perf_counter() - t0
        cpu = (_cpu() - c0) / two.samples
        t2 = wall / two.samples
    print(f"10 s twin at 20 kHz per sample: 1 worker {t1:.3f} s, 2 workers {t2:.3f} s wall per sample "
          f"(speed-up {t1 / t2:.2f}×); {two.samples} samples with 2 workers took {wall:.1f} s; CPU time per sample "
          f"with 2 workers (the workers' and this process's, user + system) {cpu * 1e3:.0f} ms; "
          f"load {os.getloadavg()[0]:.1f}")


def _stages(doc: dict, samples: int) -> None:
    """Thread CPU time per stage of ``samples`` samples run one after the other in this process, under a pool
    worker's environment (this script is started again with it)."""
    import statistics
    import sys

    from syncobs.sweep import WORKER_ENVIRONMENT

    if any(os.environ.get(key) != value for key, value in WORKER_ENVIRONMENT.items()):
        os.execve(sys.executable, [sys.executable, *sys.argv], {**os.environ, **WORKER_ENVIRONMENT})

    import syncobs.sweep as sweep
    import syncobs.twin as twin
    from syncobs.sensors import SensorModel

    spent: dict[str, float] = {}

    def timed(owner, name: str, stage: str) -> None:
        inner = getattr(owner, name)

        def wrapper(*args, **kwargs):
            t0 = time.thread_time()
            try:
                return inner(*args, **kwargs)
            finally:
                spent[stage] = spent.get(stage, 0.0) + time.thread_time() - t0
        setattr(owner, name, wrapper)

    timed(sweep, "_experiment", "experiment (settings, model)")
    timed(twin.TwinExperiment, "real_motion", "real plant (compliant, excitation)")
    timed(SensorModel, "measure", "sensors")
    timed(twin, "_observer_states", "observers (K and none)")
    timed(twin, "_simulation_states", "simulation")
    timed(twin, "summarize_estimates", "error measures (3 estimates)")
    plain = parse_sweep(dict(doc, samples=samples + 1)).as_dict()
    sweep.run_sample(plain, 0, threads=1)  # compile / load the kernels once
    per: dict[str, list[float]] = {}
    faults = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
    c0 = time.process_time()
    for i in range(1, samples + 1):
        spent.clear()
        t0 = time.thread_time()
        sweep.run_sample(plain, i, threads=1)
        total = time.thread_time() - t0
        for stage, t in spent.items():
            per.setdefault(stage, []).append(t)
        per.setdefault("the rest (row, sample values, …)", []).append(total - sum(spent.values()))
        per.setdefault("run_sample", []).append(total)
    cpu = (time.process_time() - c0) / samples
    faults = (resource.getrusage(resource.RUSAGE_SELF).ru_minflt - faults) / samples
    for stage, times in per.items():
        print(f"{stage:40s} {1e3 * statistics.median(times):6.1f} ms")
    print(f"process CPU {cpu * 1e3:.1f} ms a sample, {faults:.0f} page faults a sample; load {os.getloadavg()[0]:.1f}")


def _cpu() -> float:
    """User + system CPU time of this process and its finished children (the pool's workers), s."""
    own, children = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime


if __name__ == "__main__":
    main()
