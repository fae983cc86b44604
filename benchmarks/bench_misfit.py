"""The model-misfit test of the adaptive observer (issue 19) on twin experiments in and out of the model
class: per draw of the identification uncertainty (with its own excitation seed), the verdict on the
drawn in-class real system, on the same system with a third mass on mass 2 and with a damper between the
masses, and the largest window statistic against the band.

    .venv/bin/python benchmarks/bench_misfit.py --draws 10 --workers 2
    .venv/bin/python benchmarks/bench_misfit.py --draws 10 --third-mass 0.02 --damper 1.0 --duration 60
"""

from __future__ import annotations

import argparse
import concurrent.futures


def one_record(label: str, draw: int, duration: float, third_mass: float, damper: float,
               collision_input: str) -> dict:
    from syncobs.adaptive import AdaptiveSyncObserver
    from syncobs.twin import TwinExperiment, Unmodelled, _collision_kwargs

    unmodelled = {"in class": None, "third mass": Unmodelled(third_mass=third_mass),
                  "damper": Unmodelled(inter_mass_damping=damper)}[label]
    exp = TwinExperiment(duration=duration, draw=draw, seed=draw, unmodelled=unmodelled)
    meas = exp.measure()[1]
    run = AdaptiveSyncObserver(exp.model, exp.h, force_highpass_inverse=exp.force_inversion).run(
        meas.F, meas.chi, **_collision_kwargs(meas, collision_input))
    return {"label": label, "draw": draw, "misfit": run.model_misfit, "collisions": int(run.g_pre.size),
            "largest": float(run.misfit_statistic.max()) if run.misfit_statistic.size else 0.0,
            "band": run.misfit_band, "sigma_g_um": float(run.gap_noise[-1] * 1e6) if run.gap_noise.size else 0.0}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--draws", type=int, default=10)
    ap.add_argument("--first", type=int, default=0)
    ap.add_argument("--duration", type=float, default=130.0)
    ap.add_argument("--third-mass", type=float, default=0.03, help="mass ratio of the third mass on mass 2")
    ap.add_argument("--damper", type=float, default=2.0, help="inter-mass damper, N s/m")
    ap.add_argument("--collision-input", default="level", choices=("level", "counter", "time"))
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()
    labels = ("in class", "third mass", "damper")
    jobs = [(label, d, args.duration, args.third_mass, args.damper, args.collision_input)
            for label in labels for d in range(args.first, args.first + args.draws)]
    with concurrent.futures.ProcessPoolExecutor(args.workers) as pool:
        rows = list(pool.map(one_record, *zip(*jobs)))
    print(f"{args.draws} draws from {args.first}, {args.duration:g} s, {args.collision_input} input; third mass "
          f"{args.third_mass:g} of m2 at 25 Hz, damper {args.damper:g} N s/m")
    print(f"{'real system':<12}{'model misfit: yes':>19}{'largest statistic (median, range)':>36}{'σ_g end µm':>12}")
    for label in labels:
        mine = [r for r in rows if r["label"] == label]
        largest = sorted(r["largest"] for r in mine)
        sg = sorted(r["sigma_g_um"] for r in mine)
        print(f"{label:<12}{sum(r['misfit'] for r in mine):>12} of {len(mine):<4}"
              f"{largest[len(largest) // 2]:>16.2f} ({largest[0]:.2f}–{largest[-1]:.2f})"
              f"{sg[len(sg) // 2]:>14.1f}")
    print(f"band's upper end: {rows[0]['band']:.3f}")


if __name__ == "__main__":
    main()
