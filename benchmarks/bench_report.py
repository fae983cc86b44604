"""Report benchmark (issue: report): `syncobs report` on the full paper_twin run.

    .venv/bin/python benchmarks/bench_cosim.py --stop 130      # makes /tmp/syncobs_bench/paper_twin.mcap
    .venv/bin/python benchmarks/bench_report.py [RUN.mcap] [--repeat 3]

Times the whole report (read, measures, five figures, report.md/html, metrics.json)
in a fresh process each time, imports included, and prints the median.
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
import time


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", nargs="?", default="/tmp/syncobs_bench/paper_twin.mcap")
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    times = []
    with tempfile.TemporaryDirectory() as out:
        for _ in range(args.repeat):
            t0 = time.perf_counter()
            subprocess.run([sys.executable, "-m", "syncobs", "report", args.run, "--window", "40:45", "--out", out],
                           check=True, capture_output=True)
            times.append(time.perf_counter() - t0)
    print(f"syncobs report {args.run}: median {statistics.median(times):.1f} s over {args.repeat} runs "
          f"(min {min(times):.1f}, max {max(times):.1f}), fresh process each")


if __name__ == "__main__":
    main()
