"""Engine benchmark: observer + open-loop simulation on the paper's full record, and start-up.

    .venv/bin/python benchmarks/bench_engine.py [--repeat 7]

Measures, on the paper preset at 20 kHz for 130 s (2.6 M steps each):
1. the first import of syncobs and its first call in a fresh process (the native core is loaded
   with ctypes; nothing is compiled at run time), and later imports;
2. median wall time of observer (jump K) + simulation, one after the other and side by side on
   two threads (the native core releases the GIL), as TwinExperiment runs them;
3. the time inside the native core alone (``MoreauJean.run``) per step.
"""

from __future__ import annotations

import argparse
import concurrent.futures
import statistics
import subprocess
import sys
import time

PROBE = r"""
import time
t0 = time.perf_counter()
import syncobs
t1 = time.perf_counter()
import numpy as np
from syncobs import RigidPlant, SyncObserver, paper_2dof
s = paper_2dof(); h = 5e-5
F = np.zeros(10); chi = np.zeros(10)
SyncObserver(s, h).run(F, chi); RigidPlant(s, h).simulate(F)
print(t1 - t0, time.perf_counter() - t0)
"""


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=7)
    args = ap.parse_args()

    import numpy as np

    from syncobs import ModulatedExcitation, RigidPlant, SyncObserver, paper_2dof

    probes = [subprocess.run([sys.executable, "-c", PROBE], check=True, capture_output=True, text=True)
              .stdout.split() for _ in range(5)]
    imports = [float(p[0]) for p in probes]
    firsts = [float(p[1]) for p in probes]
    print(f"import syncobs: {statistics.median(imports):.2f} s; import + first observer and simulation call: "
          f"{statistics.median(firsts):.2f} s (fresh processes, median of 5)")

    system, h, T = paper_2dof(), 5e-5, 130.0
    N = int(round(T / h)) + 1
    F = ModulatedExcitation(T, seed=0).force(np.arange(N) * h)
    plant = RigidPlant(system, h).simulate(F)
    observer, simulation = SyncObserver(system, h), RigidPlant(system, h)

    def both_sequential():
        observer.run(F, plant.chi, q0=[1e-3, 0.0])
        simulation.simulate(F)

    def both_threads():
        with concurrent.futures.ThreadPoolExecutor(2) as pool:
            a = pool.submit(observer.run, F, plant.chi, q0=[1e-3, 0.0])
            b = pool.submit(simulation.simulate, F)
            a.result(), b.result()

    for label, fn in (("one after the other", both_sequential), ("side by side (2 threads)", both_threads)):
        fn()
        times = []
        for _ in range(args.repeat):
            t0 = time.perf_counter()
            fn()
            times.append(time.perf_counter() - t0)
        print(f"observer + simulation, {N - 1} steps each, {label}: median {statistics.median(times):.3f} s over "
              f"{args.repeat} runs (min {min(times):.3f}, max {max(times):.3f})")

    integ = observer.integrator
    F2, chi = np.ascontiguousarray(F.reshape(-1, 1)), plant.chi.astype(float)
    from syncobs.mechanics.moreau import _SWITCHED_OUTPUTS
    for label, outputs in (("all outputs", None), ("the outputs SyncObserver.run records", _SWITCHED_OUTPUTS)):
        wall, cpu = [], []
        for _ in range(args.repeat):
            state = integ.new_state([1e-3, 0.0])
            t0, c0 = time.perf_counter(), time.thread_time()
            integ.run(state, F2, chi, outputs=outputs)
            cpu.append(time.thread_time() - c0)
            wall.append(time.perf_counter() - t0)
        print(f"the native core alone (MoreauJean.run, the observer, {label}): {statistics.median(wall) / N * 1e9:.0f} "
              f"ns per step wall, {statistics.median(cpu) / N * 1e9:.0f} ns thread CPU (medians; first-touching the "
              "output arrays included)")
    for label, fn in (("SyncObserver.run", lambda: observer.run(F, plant.chi, q0=[1e-3, 0.0])),
                      ("RigidPlant.simulate", lambda: simulation.simulate(F))):
        cpu = []
        for _ in range(args.repeat):
            c0 = time.thread_time()
            fn()
            cpu.append(time.thread_time() - c0)
        print(f"{label}: {statistics.median(cpu) / N * 1e9:.0f} ns per step thread CPU (median, with its Trajectory)")


if __name__ == "__main__":
    main()
