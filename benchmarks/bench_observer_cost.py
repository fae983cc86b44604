"""The level-only observer's cost per sample (no counter, no time stamps): what the robust collision inputs may add.

    .venv/bin/python benchmarks/bench_observer_cost.py [--seconds 30] [--repeat 9]
    valgrind --tool=callgrind .venv/bin/python benchmarks/bench_observer_cost.py --seconds 2 --repeat 1   (and --repeat 0)

The paper preset at 20 kHz, its rigid plant's chi under the §5 excitation, the observer (jump K) through
``MoreauJean.run`` from a wrong initial state: CPU time of the calling thread (the native core runs in it), minimum
and median over the repeats, per sample. Under callgrind, sum the instructions of libsyncobs' functions (the
exported ones may be listed under libffi's call trampoline, 0x6250 here) with --repeat 1 and with --repeat 0 (the
plant's record alone): their difference over the samples printed is the observer's instructions per sample.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from syncobs import ModulatedExcitation, RigidPlant, SyncObserver, paper_2dof


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=30.0)
    ap.add_argument("--repeat", type=int, default=9)
    args = ap.parse_args()
    system, h = paper_2dof(), 5e-5
    N = int(round(args.seconds / h)) + 1
    F = ModulatedExcitation(args.seconds, seed=0).force(np.arange(N) * h)
    chi = RigidPlant(system, h).simulate(F).chi.astype(float)
    integ = SyncObserver(system, h).integrator
    F2 = np.ascontiguousarray(F.reshape(-1, 1))
    times = []
    for _ in range(args.repeat):
        state = integ.new_state([1e-3, 0.0])
        t0 = time.thread_time_ns()
        integ.run(state, F2, chi)
        times.append((time.thread_time_ns() - t0) / N)
    if not times:
        print(f"{N} samples: the plant's record alone")
        return
    print(f"{N} samples: {min(times):.1f} ns/sample min, {statistics.median(times):.1f} median over {args.repeat} "
          "(thread CPU, through MoreauJean.run with its outputs)")


if __name__ == "__main__":
    main()
