"""What the collision inputs cost (issue 13): the observer with the sampled level, the onset counter, and
the time stamps, offline and as an FMU in the C co-simulation loop.

    .venv/bin/python benchmarks/bench_collisions.py [--repeat 5] [--stop 20] [--workdir /tmp/syncobs_bench_coll]

1. offline: SyncObserver.run over the paper's 130 s record at 20 kHz (2.6 M steps), F and χ of a rigid
   plant, its onset counter and impact times; median of --repeat;
2. FMU: a replay → observer co-simulation (native FMUs, --stop s at 20 kHz), the loop's wall time
   (RunResult.loop_time), level only vs counter and time stamps connected; median of --repeat.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
from pathlib import Path


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--stop", type=float, default=20.0)
    ap.add_argument("--workdir", type=Path, default=Path("/tmp/syncobs_bench_coll"))
    args = ap.parse_args()
    args.workdir.mkdir(parents=True, exist_ok=True)
    os.chdir(args.workdir)

    import numpy as np

    from syncobs import Measurement, ModulatedExcitation, RigidPlant, SyncObserver, paper_2dof, write_csv
    from syncobs.cosim import run_scenario
    from syncobs.cosim.scenario import parse_scenario

    system, h, T = paper_2dof(), 5e-5, 130.0
    N = int(round(T / h)) + 1
    F = ModulatedExcitation(T, seed=0).force(np.arange(N) * h)
    plant = RigidPlant(system, h).simulate(F, q0=[0.0, 1.5e-3])
    t_impact = np.nan_to_num(plant.t_impact, nan=-1.0)
    observer = SyncObserver(system, h)
    cases = {"level": {}, "counter": {"collisions": plant.onsets},
             "time": {"collisions": plant.onsets, "t_collision": t_impact}}
    offline = {}
    for name, kw in cases.items():
        times = []
        for _ in range(args.repeat):
            t0 = time.perf_counter()
            observer.run(F, plant.chi, q0=[1e-3, 0.0], **kw)
            times.append(time.perf_counter() - t0)
        offline[name] = statistics.median(times)
    print(f"offline observer, {N - 1} steps (median of {args.repeat}):")
    for name, t in offline.items():
        print(f"  {name:8s} {t:.3f} s  {t / (N - 1) * 1e9:.0f} ns/step  ×{t / offline['level']:.2f}")

    n = int(round(args.stop / h)) + 1
    data = args.workdir / "meas.csv"
    write_csv(Measurement(t=plant.t[:n], F=F[:n, None], chi=plant.chi[:n], collisions=plant.onsets[:n],
                          t_collision=t_impact[:n]), data)
    loops = {}
    for name, extra in (("level", []), ("time", ["replay.collisions -> observer.collisions",
                                                  "replay.t_collision -> observer.t_collision"])):
        doc = {"name": f"bench_{name}", "step": h, "stop": args.stop - h, "native": True, "overwrite": True,
               "output": str(args.workdir / f"{name}.mcap"),
               "instances": {"replay": {"fmu": "MeasurementReplay", "parameters": {"file": str(data)}},
                             "observer": {"fmu": "SyncObserver"}},
               "connections": ["replay.F -> observer.F", "replay.F_rate -> observer.F_rate",
                               "replay.chi -> observer.chi"] + extra}
        times = []
        for _ in range(args.repeat):
            times.append(run_scenario(parse_scenario(doc), force=True).loop_time)
        loops[name] = statistics.median(times)
    print(f"FMU co-simulation replay → observer, {n - 1} steps (loop time, median of {args.repeat}):")
    for name, t in loops.items():
        print(f"  {name:8s} {t:.3f} s  {t / (n - 1) * 1e6:.2f} µs/step  ×{t / loops['level']:.2f}")


if __name__ == "__main__":
    main()
