"""Engine benchmark (issue: core): observer + open-loop simulation on the paper's full record.

    .venv/bin/python benchmarks/bench_engine.py [--repeat 7]

Measures, on the paper preset at 20 kHz for 130 s (2.6 M steps):
1. first-call compile time (empty numba cache, fresh process);
2. cache-load time (warm on-disk cache, fresh process);
3. median wall time of observer (jump K) + simulation, kernels loaded;
4. per-step cost of the interpreted kernel (NUMBA_DISABLE_JIT=1) on a short record, for scale.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time

PROBE = r"""
import time, numpy as np
t0 = time.perf_counter()
from syncobs import RigidPlant, SyncObserver, paper_2dof
s = paper_2dof(); h = 5e-5
F = np.zeros(10); chi = np.zeros(10)
SyncObserver(s, h).run(F, chi); RigidPlant(s, h).simulate(F)
print(time.perf_counter() - t0)
"""

NOJIT = r"""
import time, numpy as np
from syncobs import RigidPlant, paper_2dof
N = 20000
t = np.arange(N) * 5e-5
F = 4 * np.sin(2 * np.pi * 8 * t)
t0 = time.perf_counter(); RigidPlant(paper_2dof(), 5e-5).simulate(F); print((time.perf_counter() - t0) / N)
"""


def _subprocess_time(code: str, env: dict) -> float:
    out = subprocess.run([sys.executable, "-c", code], env=env, check=True, capture_output=True, text=True)
    return float(out.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=7)
    args = ap.parse_args()

    import numpy as np

    from syncobs import ModulatedExcitation, RigidPlant, SyncObserver, paper_2dof

    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)
        compile_s = _subprocess_time(PROBE, env)
        load_s = statistics.median(_subprocess_time(PROBE, env) for _ in range(3))
    print(f"first call with an empty cache (compile): {compile_s:.2f} s")
    print(f"first call with a warm cache (load):      {load_s:.2f} s  (median of 3, includes imports)")

    system, h, T = paper_2dof(), 5e-5, 130.0
    N = int(round(T / h)) + 1
    F = ModulatedExcitation(T, seed=0).force(np.arange(N) * h)
    plant = RigidPlant(system, h).simulate(F)
    observer, simulation = SyncObserver(system, h), RigidPlant(system, h)
    observer.run(F[:10], plant.chi[:10])
    times = []
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        observer.run(F, plant.chi, q0=[1e-3, 0.0])
        simulation.simulate(F)
        times.append(time.perf_counter() - t0)
    med = statistics.median(times)
    print(f"observer + simulation, {N - 1} steps each: median {med:.3f} s over {args.repeat} runs "
          f"(min {min(times):.3f}, max {max(times):.3f}); {med / (2 * (N - 1)) * 1e9:.0f} ns per step")

    nojit = _subprocess_time(NOJIT, dict(os.environ, NUMBA_DISABLE_JIT="1"))
    print(f"interpreted kernel (NUMBA_DISABLE_JIT=1): {nojit * 1e6:.1f} µs per step "
          f"({nojit / (med / (2 * (N - 1))):.0f}× the compiled one)")


if __name__ == "__main__":
    main()
