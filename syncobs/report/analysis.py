"""The figures of a comparison run, as numbers: what ``syncobs report`` tabulates and plots.

From a run log: the measurement and each estimate (docs/design.md §6 measures), the
per-collision pre-jump distances g_pre of the observers (the synchronization
indicator of the paper's conclusion), impact counts, the time to synchronize and
the collision the close-up (the paper's Fig. 6) shows.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field

import numpy as np

from ..mcaplog import Run
from ..metrics import energy_norm, euclidean_errors, peaking_free_error, summarize
from .table import system_of_run

__all__ = ["Comparison", "analyse", "ReportError", "time_to_synchronize", "collision_g_pre", "CollisionChoice",
           "choose_collision"]


class ReportError(ValueError):
    """A run that cannot be reported on (no measurement, no estimate); the message says what is missing."""


@dataclass
class Estimate:
    """One estimate against the measurement."""

    name: str
    q: np.ndarray
    u: np.ndarray
    e_q: np.ndarray
    e_u: np.ndarray
    d: np.ndarray
    summary: dict
    g_pre: np.ndarray | None = None
    t_collisions: np.ndarray | None = None
    is_observer: bool = False


@dataclass
class Comparison:
    """Measurement and estimates of one run, with their error signals and figures."""

    scenario: str
    t: np.ndarray
    F: np.ndarray | None
    q: np.ndarray
    u: np.ndarray
    chi: np.ndarray | None
    measurement: str
    estimates: dict[str, Estimate] = field(default_factory=dict)
    scale: float = 1.0
    step: float = 0.0

    def metrics(self) -> dict:
        """The figures for metrics.json (keys documented in docs/cosim.md)."""
        out = {"scenario": self.scenario, "measurement": self.measurement, "samples": int(self.t.size),
               "duration_s": float(self.t[-1] - self.t[0]), "step_s": self.step,
               "collisions": int(np.sum(np.diff(self.chi[:, 0]) > 0)) if self.chi is not None else None,
               "estimates": {}}
        for name, est in self.estimates.items():
            entry = dict(est.summary)
            if est.g_pre is not None:
                g = np.abs(est.g_pre)
                entry["impacts"] = int(est.g_pre.size)
                entry["g_pre_m"] = {"mean_abs": float(np.mean(g)) if g.size else None,
                                    "median_abs": float(np.median(g)) if g.size else None,
                                    "max_abs": float(np.max(g)) if g.size else None,
                                    "rms": float(np.sqrt(np.mean(g**2))) if g.size else None}
            entry["time_to_synchronize_s"] = time_to_synchronize(self.t, est.d / self.scale)
            out["estimates"][name] = entry
        return out


def time_to_synchronize(t: np.ndarray, d_rel: np.ndarray, window: float = 0.5) -> float | None:
    """When the error first comes down to its final level.

    ``d_rel`` (the relative peaking-free error) is averaged over windows of
    ``window`` seconds; the level is the median of those averages over the second
    half of the record. Returns the start of the first window whose average is
    at most twice the level (0 for a run that starts synchronized), or None when
    the record is shorter than four windows.
    """
    if t.size < 2:
        return None
    h = float(t[1] - t[0])
    w = max(1, int(round(window / h)))
    n = d_rel.size // w
    if n < 4:
        return None
    means = d_rel[:n * w].reshape(n, w).mean(axis=1)
    level = float(np.median(means[n // 2:]))
    first = int(np.argmax(means <= 2.0 * level))
    return float(t[0] + first * w * h)


def collision_g_pre(run: Run, instance: str) -> tuple[np.ndarray, np.ndarray] | None:
    """(times, g_pre) of the collisions an observer detected, from its logged outputs."""
    cols = run[instance]
    if "impacts[1]" not in cols or "g_pre[1]" not in cols:
        return None
    imp, g_pre, t = cols["impacts[1]"], cols["g_pre[1]"], cols["t"]
    k = np.flatnonzero(np.diff(imp) > 0) + 1  # the sample whose doStep recorded the collision
    return t[k - 1], g_pre[k]


@dataclass(frozen=True)
class CollisionChoice:
    """The collision a close-up shows, and why.

    Attributes
    ----------
    estimate : str
        The observer whose detected collision it is.
    index : int
        Its index in that observer's ``t_collisions``.
    t : float
        Its time [s].
    g_pre : float
        The observer's pre-jump contact distance at it [m].
    reason : str
        ``"asked"`` (the nearest to ``asked``), ``"representative"`` (|g_pre| the closest to the median
        after synchronization) or ``"first"`` (no collision after the time to synchronize).
    t_sync : float or None
        The observer's time to synchronize [s] (None: the record is too short to tell).
    asked : float or None
        The time asked for [s].
    candidates : int
        How many collisions the choice was made among.
    """

    estimate: str
    index: int
    t: float
    g_pre: float
    reason: str
    t_sync: float | None = None
    asked: float | None = None
    candidates: int = 0

    def g_pre_text(self) -> str:
        """g_pre with its unit: µm below 1 mm, mm from there."""
        if abs(self.g_pre) < 1e-3:
            return f"{self.g_pre * 1e6:.3g} µm"
        return f"{self.g_pre * 1e3:.3g} mm"

    def reason_text(self, brief: bool = False) -> str:
        """Why this collision is shown, as a phrase (``brief``: short enough for a figure title)."""
        if self.reason == "asked":
            return f"the nearest to the asked t = {self.asked:g} s"
        if self.reason == "representative":
            if brief:
                return f"representative: |g_pre| nearest the median after synchronization (t > {self.t_sync:.2f} s)"
            return (f"representative: its |g_pre| is the closest to the median of the {self.candidates} "
                    f"collisions after synchronization (t > {self.t_sync:.2f} s)")
        if self.t_sync is None:
            return "the first one (the record is too short to time the synchronization)"
        return f"the first one (no collision after synchronization at {self.t_sync:.2f} s)"

    def describe(self) -> str:
        """Which collision, and why, in one sentence (for a caption)."""
        return f"the collision at t = {self.t:.4f} s (g_pre = {self.g_pre_text()}), {self.reason_text()}"


def choose_collision(comp: Comparison, at: float | None = None) -> CollisionChoice | None:
    """The collision of the first observer that the close-up shows.

    Parameters
    ----------
    comp : Comparison
        The analysed run.
    at : float, optional
        A time [s] within the run: the collision nearest to it. By default, a representative collision
        after the observer has synchronized: among the collisions after its time to synchronize, the one
        whose |g_pre| is the closest to their median |g_pre|; the first collision when there is none.

    Returns
    -------
    CollisionChoice or None
        None when no observer detected a collision.

    Raises
    ------
    ValueError
        ``at`` outside the run, or given for a run without detected collisions.
    """
    obs = [e for e in comp.estimates.values() if e.is_observer and e.t_collisions is not None
           and e.t_collisions.size]
    if at is not None:
        at = float(at)
        if not comp.t[0] <= at <= comp.t[-1]:
            raise ValueError(f"--collision {at:g}: outside the run ({comp.t[0]:g} … {comp.t[-1]:g} s)")
        if not obs:
            raise ValueError(f"--collision {at:g}: the run has no detected collisions to show")
    if not obs:
        return None
    est = obs[0]
    tc, g = est.t_collisions, est.g_pre
    t_sync = time_to_synchronize(comp.t, est.d / comp.scale)
    if at is not None:
        k = int(np.argmin(np.abs(tc - at)))
        reason, n = "asked", int(tc.size)
    else:
        after = np.flatnonzero(tc > t_sync) if t_sync is not None else np.empty(0, dtype=int)
        if after.size:
            a = np.abs(g[after])
            k = int(after[np.argmin(np.abs(a - np.median(a)))])
            reason, n = "representative", int(after.size)
        else:
            k, reason, n = 0, "first", int(tc.size)
    return CollisionChoice(est.name, k, float(tc[k]), float(g[k]), reason, t_sync, at, n)


def analyse(run: Run) -> Comparison:
    """The comparison of a run: needs a measurement with q and u and at least one estimate."""
    compare = json.loads(run.metadata.get("compare", "{}") or "{}")
    ref = compare.get("measurement")
    estimates = [e for e in compare.get("estimates", []) if e in run.data]
    if not ref or ref not in run.data:
        raise ReportError(f"{run.path}: the run has no measurement to compare with (scenario [compare] "
                          f"measurement = …; instances: {', '.join(run.data)})")
    try:
        q, u = run.vector(ref, "q"), run.vector(ref, "u")
    except KeyError:
        raise ReportError(f"{run.path}: the measurement {ref!r} has no q and u (it logs "
                          f"{', '.join(v for v in run[ref] if v != 't')})") from None
    if not estimates:
        raise ReportError(f"{run.path}: the run has no estimate to compare (scenario [compare] estimates = […])")
    cols = run[ref]
    comp = Comparison(scenario=run.metadata.get("scenario", "?"), t=cols["t"],
                      F=cols.get("F[1]"), q=q, u=u,
                      chi=np.column_stack([cols[c] for c in cols if c.startswith("chi[")]) if "chi[1]" in cols
                      else None, measurement=ref, step=float(run.metadata.get("step", "nan")))
    system = None
    for name in estimates:
        system = system_of_run(run, name)
        q_hat, u_hat = run.vector(name, "q"), run.vector(name, "u")
        e_q, e_u = euclidean_errors(q_hat, u_hat, q, u)
        d = peaking_free_error(system, q_hat, u_hat, q, u)
        s = summarize(system, q_hat, u_hat, q, u, d=d)
        est = Estimate(name, q_hat, u_hat, e_q, e_u, d,
                       {"e_q_percent": s.e_q, "e_u_percent": s.e_u, "e_E_percent": s.e_E, "e_pf_percent": s.e_pf})
        g = collision_g_pre(run, name)
        if g is not None:
            est.t_collisions, est.g_pre = g
            est.is_observer = True
        comp.estimates[name] = est
    comp.scale = float(np.max(energy_norm(system, q, u)))
    return comp
