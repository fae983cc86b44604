"""The figures of the comparison report (matplotlib, no screen needed): the paper's
Figs. 4–6 for any run, g_pre against time, and error distributions."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..outputs import save_figure
from .analysis import CollisionChoice, Comparison, choose_collision

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = ["make_figures", "collision_figure", "distributions_figure"]

_COLORS = {"measurement": "tab:blue"}
_CYCLE = ["tab:red", "tab:green", "tab:orange", "tab:purple", "tab:brown"]
_PREFIXES = ((1.0, ""), (1e3, "m"), (1e6, "µ"), (1e9, "n"))


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def _style(name: str, i: int) -> dict:
    return {"color": _CYCLE[i % len(_CYCLE)], "linestyle": "--", "linewidth": 1.1, "label": name}


def _save(plt, fig, path: Path) -> Path:
    if fig.get_layout_engine() is None:
        fig.tight_layout()
    save_figure(fig, path)
    plt.close(fig)
    return path


def collision_figure(comp: Comparison, choice: CollisionChoice) -> Figure:
    """The close-up at one collision (the paper's Fig. 6): measured and estimated position of the last body
    over ±80 steps around it, against the time from the collision t_c [ms], titled with which collision it
    is and why.

    Parameters
    ----------
    comp : Comparison
        The analysed run.
    choice : CollisionChoice
        The collision to show (:func:`~syncobs.report.analysis.choose_collision`).

    Returns
    -------
    matplotlib.figure.Figure
    """
    plt = _pyplot()
    est = comp.estimates[choice.estimate]
    t, tc, h = comp.t, choice.t, comp.step
    zoom = (t >= tc - 80 * h) & (t <= tc + 80 * h)
    fig, ax = plt.subplots(figsize=(7, 4.2))
    dt_ms = (t[zoom] - tc) * 1e3
    ax.plot(dt_ms, comp.q[zoom, -1], color=_COLORS["measurement"], marker=".", label="measurement")
    ax.plot(dt_ms, est.q[zoom, -1], color="tab:red", marker=".", linestyle="--", label=est.name)
    ax.axvline(0.0, color="gray", linewidth=0.8, label="detected collision")
    ax.set_xlabel("t − t_c [ms]")
    ax.set_ylabel(f"q{comp.q.shape[1]} [m]")
    ax.legend(fontsize=8)
    ax.set_title(f"Close-up at the collision at t_c = {tc:.4f} s, g_pre = {choice.g_pre_text()} (cf. Fig. 6)\n"
                 f"{choice.reason_text(brief=True)}", fontsize=10)
    return fig


def _prefix(vmax: float) -> tuple[float, str]:
    """The SI prefix that puts ``vmax`` (≥ 0) in [1, 1000): (factor, prefix); none for 0 or ≥ 1."""
    if not vmax > 0:
        return 1.0, ""
    for factor, prefix in _PREFIXES:
        if vmax * factor >= 1.0:
            return factor, prefix
    return _PREFIXES[-1]


def distributions_figure(comp: Comparison) -> Figure:
    """Histograms of the Euclidean position and velocity errors and of the peaking-free measure over the
    whole run, one line per estimate.

    The error axes are labelled in the SI prefix of their largest value (µm, mm/s, …) so that the tick
    labels stay short, with at most five ticks each.

    Parameters
    ----------
    comp : Comparison
        The analysed run.

    Returns
    -------
    matplotlib.figure.Figure
    """
    plt = _pyplot()
    from matplotlib.ticker import FuncFormatter, MaxNLocator

    fig, axes = plt.subplots(1, 3, figsize=(11, 3.5), layout="constrained")
    series = [(est.e_q, est.e_u, est.d / comp.scale * 100) for est in comp.estimates.values()]
    for k, (ax, label, unit) in enumerate(zip(axes, ("‖q̂ − q‖₂", "‖û − u‖₂", "peaking-free"), ("m", "m/s", "%"))):
        for j, (est, values) in enumerate(zip(comp.estimates.values(), series)):
            ax.hist(values[k], bins=80, histtype="step", color=_CYCLE[j % len(_CYCLE)], label=est.name,
                    density=True)
        ax.xaxis.set_major_locator(MaxNLocator(nbins=4, steps=[1, 2, 2.5, 5, 10]))
        if unit != "%":
            factor, prefix = _prefix(max(float(np.max(np.abs(v[k]), initial=0.0)) for v in series))
            ax.xaxis.set_major_formatter(FuncFormatter(lambda x, _, f=factor: f"{x * f:g}"))
            unit = prefix + unit
        ax.set_xlabel(f"{label} [{unit}]")
    axes[0].set_ylabel("density")
    axes[0].legend(fontsize=8)
    fig.suptitle("Error distributions over the whole run")
    return fig


def make_figures(comp: Comparison, out: Path, window: tuple[float, float],
                 collision: CollisionChoice | None = None) -> dict[str, Path]:
    """Write the PNG figures into ``out``.

    Parameters
    ----------
    comp : Comparison
        The analysed run.
    out : Path
        The folder.
    window : tuple of float
        (start, stop) of the time-series figures [s].
    collision : CollisionChoice, optional
        The collision of the close-up; by default :func:`~syncobs.report.analysis.choose_collision`'s.

    Returns
    -------
    dict of str to Path
        Figure name → path.
    """
    plt = _pyplot()
    out.mkdir(parents=True, exist_ok=True)
    t = comp.t
    sel = (t >= window[0]) & (t <= window[1])
    if not sel.any():
        raise ValueError(f"window {window[0]:g}:{window[1]:g} s lies outside the run ({t[0]:g} … {t[-1]:g} s)")
    paths = {}

    # Fig. 4: states of measurement, estimates, and F beneath
    n = comp.q.shape[1]
    fig, axes = plt.subplots(2 * n + (comp.F is not None), 1, figsize=(9, 2.0 * (2 * n + 1)), sharex=True)
    for i in range(n):
        for row, (label, meas, attr, unit) in enumerate((("q", comp.q, "q", "m"), ("u", comp.u, "u", "m/s"))):
            ax = axes[row * n + i]
            ax.plot(t[sel], meas[sel, i], color=_COLORS["measurement"], linewidth=1.4, label="measurement")
            for j, est in enumerate(comp.estimates.values()):
                ax.plot(t[sel], getattr(est, attr)[sel, i], **_style(est.name, j))
            ax.set_ylabel(f"{label}{i + 1} [{unit}]")
    if comp.F is not None:
        axes[-1].plot(t[sel], comp.F[sel], color="black", linewidth=0.9)
        axes[-1].set_ylabel("F [N]")
    axes[0].legend(loc="upper right", fontsize=8)
    axes[-1].set_xlabel("t [s]")
    fig.suptitle("States: measurement and estimates (cf. the paper's Fig. 4)")
    paths["states"] = _save(plt, fig, out / "states.png")

    # Fig. 5: Euclidean errors with the peaking-free measure overlaid
    fig, axes = plt.subplots(3, 1, figsize=(9, 7), sharex=True)
    for j, est in enumerate(comp.estimates.values()):
        st = _style(est.name, j)
        st["linestyle"] = "-"
        axes[0].plot(t[sel], est.e_q[sel], **st)
        axes[1].plot(t[sel], est.e_u[sel], **st)
        axes[2].plot(t[sel], est.d[sel] / comp.scale * 100, **st)
    axes[0].set_ylabel("‖q̂ − q‖₂ [m]")
    axes[1].set_ylabel("‖û − u‖₂ [m/s]")
    axes[2].set_ylabel("peaking-free [% of max ‖x‖_E]")
    axes[0].legend(loc="upper right", fontsize=8)
    axes[-1].set_xlabel("t [s]")
    fig.suptitle("Estimation errors (cf. Fig. 5); bottom: the peaking-free measure")
    paths["errors"] = _save(plt, fig, out / "errors.png")

    # Fig. 6: close-up at one collision (the observer's position jump against the kink)
    obs = [e for e in comp.estimates.values() if e.is_observer and e.t_collisions is not None
           and e.t_collisions.size]
    if collision is None:
        collision = choose_collision(comp)
    if collision is not None and comp.chi is not None:
        paths["collision"] = _save(plt, collision_figure(comp, collision), out / "collision.png")

    # g_pre against time
    if obs:
        fig, ax = plt.subplots(figsize=(9, 3.5))
        for j, est in enumerate(obs):
            ax.plot(est.t_collisions, est.g_pre * 1e3, marker="o", markersize=2.5, linestyle="none",
                    color=_CYCLE[j % len(_CYCLE)], label=est.name)
        ax.axhline(0.0, color="gray", linewidth=0.8)
        ax.set_xlabel("t [s]")
        ax.set_ylabel("g_pre [mm]")
        ax.set_title("Pre-jump contact distance at each detected collision (0 when synchronized)")
        ax.legend(fontsize=8)
        paths["g_pre"] = _save(plt, fig, out / "g_pre.png")

    paths["distributions"] = _save(plt, distributions_figure(comp), out / "distributions.png")
    return paths
