"""Sweep benchmark (issue: sweeps): per-sample cost and the scaling from 1 to 2 workers.

    .venv/bin/python benchmarks/bench_sweep.py [--samples 60]

Runs 10 s twin experiments at 20 kHz (offline engine, observer K and none, the
simulation) over a stiffness mismatch, with 1 worker (half the samples) and with
2 workers, and extrapolates to 1000 samples.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from syncobs.sweep import parse_sweep, run_sweep


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=60)
    args = ap.parse_args()
    doc = {"name": "bench", "samples": args.samples, "seed": 1,
           "base": {"duration": 10.0, "rate": 20000.0, "jumps": ["K", "none"]},
           "parameters": {"mismatch.stiffness": {"uniform": [0.85, 1.15]}}}
    with tempfile.TemporaryDirectory() as tmp:
        warm = parse_sweep(dict(doc, samples=2))
        run_sweep(warm, Path(tmp) / "warm.csv", workers=1)  # compile / load the kernels once
        one = parse_sweep(dict(doc, samples=args.samples // 2))
        t0 = time.perf_counter()
        run_sweep(one, Path(tmp) / "one.csv", workers=1)
        t1 = (time.perf_counter() - t0) / one.samples
        two = parse_sweep(doc)
        t0 = time.perf_counter()
        run_sweep(two, Path(tmp) / "two.csv", workers=2)
        t2 = (time.perf_counter() - t0) / two.samples
    print(f"10 s twin at 20 kHz per sample: 1 worker {t1:.3f} s, 2 workers {t2:.3f} s wall per sample "
          f"(speed-up {t1 / t2:.2f}×); 1000 samples ≈ {1000 * t2:.0f} s with 2 workers")


if __name__ == "__main__":
    main()
