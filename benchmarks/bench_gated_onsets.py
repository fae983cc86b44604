"""The onset gate (docs/design.md §3): what false onsets cost with and without it, the synchronization signal, and the
gate's per-sample cost.

    .venv/bin/python benchmarks/bench_gated_onsets.py [--duration 40] [--seeds 4] [--repeat 7]

On the default twin (paper preset, draw 0, 20 kHz): false onsets (χ = 1 for one sample at seeded random samples at
least 40 samples from any closed χ sample), 5 % and 10 % of the true collision count; e_q of the default
observer (gated) and of the same observer without a gate, each over e_q of the clean record. The synchronized
share of the second half of the first 20 s, clean, and of 20 s with the collision events of another 20 s window.
CPU time of the calling thread of the observer on the clean record with and without the gate (minimum over the
repeats: the machine's other load does not enter).
"""

from __future__ import annotations

import argparse
import time
import warnings

import numpy as np

from syncobs import RECOMMENDED_GATE, OnsetGate, RejectedOnsetWarning, SyncObserver, TwinExperiment
from syncobs.metrics import summarize_estimates


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=40.0)
    ap.add_argument("--seeds", type=int, default=4)
    ap.add_argument("--repeat", type=int, default=7)
    args = ap.parse_args()
    exp = TwinExperiment(duration=args.duration)
    real, meas = exp.measure()
    N = len(meas.F)
    chi = np.asarray(meas.chi).reshape(N, -1).astype(float)
    warnings.simplefilter("ignore", RejectedOnsetWarning)

    def run(c, gate=OnsetGate(gate=RECOMMENDED_GATE), F=meas.F):
        return SyncObserver(exp.model, exp.h, onset_gate=gate).run(F, c)

    def e_q(traj):
        return summarize_estimates(exp.model, {"x": (traj.q, traj.u)}, meas.q, meas.u)["x"].e_q

    true_count = int(np.asarray(meas.collisions)[-1].sum())
    busy = np.convolve(chi.any(axis=1).astype(float), np.ones(81), mode="same") > 0
    free = np.flatnonzero(~busy)
    clean = {"gated": e_q(run(chi)), "ungated": e_q(run(chi, None))}
    print(f"{args.duration:g} s twin, {true_count} collisions; clean e_q {clean['gated']:.3f} % (gated), "
          f"{clean['ungated']:.3f} % (ungated)")
    for share in (0.05, 0.10):
        rows = []
        for seed in range(args.seeds):
            c = chi.copy()
            c[np.random.default_rng(seed).choice(free, size=max(1, round(share * true_count)), replace=False), 0] = 1
            gated = run(c)
            rows.append((e_q(gated) / clean["gated"], e_q(run(c, None)) / clean["ungated"], int(gated.rejected.sum())))
        r = np.array(rows)
        print(f"false onsets {100 * share:.0f} % ({max(1, round(share * true_count))}): e_q / clean, gated "
              f"{' '.join(f'{v:.2f}' for v in r[:, 0])} (max {r[:, 0].max():.2f}); ungated "
              f"{' '.join(f'{v:.2f}' for v in r[:, 1])}; rejected {' '.join(str(int(v)) for v in r[:, 2])}")
    M = min(N // 2, 20 * int(exp.rate) + 1)
    own = run(chi[:M], F=meas.F[:M])
    print(f"synchronized, second half of {M - 1} samples: {100 * own.synchronized[M // 2:].mean():.1f} %")
    if N >= 2 * M - 1:
        other = run(chi[M - 1:2 * M - 1], F=meas.F[:M])
        print(f"synchronized, events of samples [{M - 1}, {2 * M - 1}) with F of [0, {M}): "
              f"{100 * other.synchronized.mean():.1f} %")

    def cpu(gate) -> float:
        best = np.inf
        for _ in range(args.repeat):
            t0 = time.thread_time()
            run(chi, gate)
            best = min(best, time.thread_time() - t0)
        return best

    on, off = cpu(OnsetGate(gate=RECOMMENDED_GATE)), cpu(None)
    print(f"observer on the clean record ({N} samples), thread CPU minimum: gated {on * 1e3:.1f} ms "
          f"({on / N * 1e9:.0f} ns/sample), without a gate {off * 1e3:.1f} ms ({off / N * 1e9:.0f} ns/sample)")


if __name__ == "__main__":
    main()
