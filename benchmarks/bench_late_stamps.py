"""Late time stamps: what the observer's ring costs when no stamp is late, and what a late stamp's rollback costs.

    .venv/bin/python benchmarks/bench_late_stamps.py [--repeat 7]

On the paper preset at 20 kHz (10 s, 200 001 samples), a time-stamped collision every 25 samples (8 000), each
located 0.3 samples before the sample that reports it: the observer fed the stamps on time (each takes its last
sample again) and the same stamps L samples late (each takes L + 1 samples again). CPU time of the calling thread
(the native core runs in it), minimum over the repeats: the machine's other load does not enter.
The cost of a late stamp is (t_late − t_on_time) / stamps: the L extra samples it takes again.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from syncobs import SyncObserver, paper_2dof


def _cpu(fn, repeat: int) -> float:
    best = np.inf
    for _ in range(repeat):
        t0 = time.thread_time()
        fn()
        best = min(best, time.thread_time() - t0)
    return best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--lag", type=int, default=20, help="samples each stamp comes late")
    args = ap.parse_args()
    system, h, T = paper_2dof(), 5e-5, 10.0
    N = int(round(T / h)) + 1
    t = np.arange(N) * h
    F = 20.0 * np.sin(2 * np.pi * 8.0 * t)
    chi = np.zeros((N, 1))
    every = 25
    counts = (np.arange(N) // every).astype(float)[:, None]
    t_c = np.where(counts[:, 0] > 0, (counts[:, 0] * every - 0.3) * h, -1.0)[:, None]
    late = np.vstack([np.full((args.lag, 1), -1.0), t_c[:-args.lag]])
    stamps = int(counts[-1, 0])
    obs = SyncObserver(system, h, stamp_latency=max(args.lag + 1, 20))
    none = _cpu(lambda: obs.run(F, chi, collisions=counts), args.repeat)
    on_time = _cpu(lambda: obs.run(F, chi, collisions=counts, t_collision=t_c), args.repeat)
    delayed = _cpu(lambda: obs.run(F, chi, collisions=counts, t_collision=late), args.repeat)
    print(f"{N} samples, {stamps} collisions: counter alone {1e9 * none / N:.0f} ns/sample; with stamps on time "
          f"{1e9 * on_time / N:.0f} ns/sample; stamps {args.lag} samples late {1e9 * delayed / N:.0f} ns/sample")
    print(f"a stamp {args.lag} samples late: {1e6 * (delayed - on_time) / stamps:.2f} µs more than on time "
          f"({1e6 * delayed / stamps - 1e6 * none / stamps:.2f} µs over the counter alone, per collision)")


if __name__ == "__main__":
    main()
