"""The adaptive observer's acceptance figures (issue 14) on twin experiments.

Per draw of the identification uncertainty (the real system): e_q over the second half of the
record for the fixed nominal observer, the oracle observer (the real parameters, per unit mass; and
once more with the measured force's high-pass undone at its true corner) and the adaptive one (told
the corner the DAQ inverted its force high-pass with); θ̂ at 60 s and at the end against the truth,
and whether the 1-σ band covers it; the time the adaptive run takes.

    .venv/bin/python benchmarks/bench_adaptive.py --draws 50 --workers 2
    .venv/bin/python benchmarks/bench_adaptive.py --draws 10 --inverted  # the force chain without its error
    .venv/bin/python benchmarks/bench_adaptive.py --draws 10 --noisy     # χ jitter + delay, 1 % gain error
    .venv/bin/python benchmarks/bench_adaptive.py --load rows.json      # the figures of rows kept with --json
"""

from __future__ import annotations

import argparse
import concurrent.futures
import dataclasses
import json
import math
import time

import numpy as np


def one_draw(draw: int, duration: float, noisy: bool, inverted: bool) -> dict:
    from syncobs import native
    from syncobs.adaptive import AdaptiveSyncObserver
    from syncobs.metrics import paper_errors
    from syncobs.observer import SyncObserver
    from syncobs.twin import TwinExperiment

    exp = TwinExperiment(duration=duration, draw=draw)
    if inverted:  # the DAQ's high-pass inverted with its true corner: no frequency-dependent force error
        exp = dataclasses.replace(exp, sensors=dataclasses.replace(exp.sensors,
                                                                   force_highpass_inverse=exp.sensors.force_highpass))
    if noisy:
        exp = dataclasses.replace(exp, sensors=dataclasses.replace(exp.sensors, chi_delay=5e-5, chi_jitter=1e-4,
                                                                   force_gain_error=0.01))
    _, meas = exp.measure()
    truth = exp.true_parameters()
    oracle = exp.model.scaled(**{k: v for k, v in truth.items() if k != "force_highpass"})
    half = meas.F.shape[0] // 2

    def e_q(traj):
        return paper_errors(traj.q[half:], traj.u[half:], meas.q[half:], meas.u[half:])[0]

    F_true = meas.F
    if exp.force_inversion > 0:  # the measured force with the DAQ's high-pass undone at its true corner
        pole = lambda f: math.exp(-2.0 * math.pi * f * exp.h)  # noqa: E731
        F_true = native.first_order_filter(meas.F, 1.0, -pole(exp.sensors.force_highpass),
                                           -pole(exp.force_inversion))
    t0 = time.perf_counter()
    run = AdaptiveSyncObserver(exp.model, exp.h, force_highpass_inverse=exp.force_inversion).run(meas.F, meas.chi)
    seconds = time.perf_counter() - t0
    names = run.parameters
    true = np.array([truth[n] for n in names])
    th60, sd60 = (a[0] for a in run.held([60.0]))
    return {"draw": draw, "seconds": seconds, "parameters": names,
            "e_q": {"adaptive": e_q(run.trajectory), "oracle": e_q(SyncObserver(oracle, exp.h).run(meas.F, meas.chi)),
                    "oracle_F": e_q(SyncObserver(oracle, exp.h).run(F_true, meas.chi)),
                    "nominal": e_q(SyncObserver(exp.model, exp.h).run(meas.F, meas.chi))},
            "truth": true.tolist(), "theta_60": th60.tolist(), "std_60": sd60.tolist(),
            "theta": run.theta[-1].tolist(), "std": run.theta_std[-1].tolist(),
            "finite": bool(np.all(np.isfinite(run.trajectory.q)) and np.max(np.abs(run.trajectory.q)) < 1.0)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--draws", type=int, default=10)
    ap.add_argument("--first", type=int, default=0)
    ap.add_argument("--duration", type=float, default=130.0)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--noisy", action="store_true", help="χ delay 50 µs + jitter up to 100 µs, force gain error 1 %%")
    ap.add_argument("--inverted", action="store_true",
                    help="the force high-pass inverted with its true corner (the default twin inverts 0.5 Hz with 0.34)")
    ap.add_argument("--json", help="write the per-draw rows here")
    ap.add_argument("--load", help="print the figures of rows written by --json instead of running")
    args = ap.parse_args()
    if args.load:
        with open(args.load, encoding="utf-8") as fh:
            rows = json.load(fh)
    else:
        draws = range(args.first, args.first + args.draws)
        with concurrent.futures.ProcessPoolExecutor(args.workers) as pool:
            rows = list(pool.map(one_draw, draws, [args.duration] * args.draws, [args.noisy] * args.draws,
                                 [args.inverted] * args.draws))
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump(rows, fh, indent=1)
    names = rows[0]["parameters"]
    eq = {k: np.array([r["e_q"][k] for r in rows]) for k in ("adaptive", "oracle", "oracle_F", "nominal")}
    print(f"{len(rows)} draws × {args.duration:g} s{' (noisy χ, 1 % gain)' if args.noisy else ''}"
          f"{' (force high-pass inverted with its true corner)' if args.inverted else ''}")
    print(f"e_q second half, median: adaptive {np.median(eq['adaptive']):.3f} %, oracle {np.median(eq['oracle']):.3f} % "
          f"(with the force high-pass undone at its true corner {np.median(eq['oracle_F']):.3f} %), "
          f"nominal {np.median(eq['nominal']):.3f} %")
    r_f = eq["adaptive"] / eq["oracle_F"]
    print(f"adaptive / oracle with the true force chain: median {np.median(r_f):.2f} (max {r_f.max():.2f}; "
          f"≤ 1.25 in {np.mean(r_f <= 1.25):.0%})")
    r_o, r_n = eq["adaptive"] / eq["oracle"], eq["adaptive"] / eq["nominal"]
    print(f"adaptive / oracle: median {np.median(r_o):.2f} (max {r_o.max():.2f}; ≤ 1.25 in {np.mean(r_o <= 1.25):.0%})")
    print(f"adaptive / nominal: median {np.median(r_n):.2f} (max {r_n.max():.2f}; ≤ 0.60 in {np.mean(r_n <= 0.6):.0%})")
    print(f"diverged (non-finite or |q| ≥ 1 m): {sum(not r['finite'] for r in rows)}")
    print(f"adaptive run time: median {np.median([r['seconds'] for r in rows]):.2f} s")
    print("at the end of the record: z = (θ̂ − θ) / σ; an honest Gaussian σ has median |z| 0.67 and its ±1σ band covers "
          "the truth in 68 %, ±1.645σ in 90 %")
    print(f"{'parameter':<20}{'|err| 60 s (median)':>22}{'within 1 % / 10 µm at 60 s':>28}{'±1σ covers':>12}"
          f"{'±1.645σ covers':>16}{'median |z|':>12}{'σ at 60 s':>12}")
    for j, n in enumerate(names):
        true = np.array([r["truth"][j] for r in rows])
        err60 = np.array([r["theta_60"][j] for r in rows]) - true
        err = np.array([r["theta"][j] for r in rows]) - true
        std = np.array([r["std"][j] for r in rows])
        std60 = np.array([r["std_60"][j] for r in rows])
        if n == "stop_offset":
            ok, shown = np.abs(err60) <= 10e-6, f"{np.median(np.abs(err60)) * 1e6:.1f} µm"
            sigma60 = f"{np.median(std60) * 1e6:.1f} µm"
        else:
            ok, shown = np.abs(err60) <= 0.01 * np.abs(true), f"{100 * np.median(np.abs(err60 / true)):.2f} %"
            sigma60 = f"{100 * np.median(std60 / np.abs(true)):.2f} %"
        z = np.abs(err) / std
        print(f"{n:<20}{shown:>22}{np.mean(ok):>28.0%}{np.mean(z <= 1.0):>12.0%}{np.mean(z <= 1.645):>16.0%}"
              f"{np.median(z):>12.2f}{sigma60:>12}")


if __name__ == "__main__":
    main()
