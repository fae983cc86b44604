"""The figures of the comparison report (matplotlib, no screen needed): the paper's
Figs. 4–6 for any run, g_pre against time, and error distributions."""

from __future__ import annotations

from pathlib import Path

from ..outputs import save_figure
from .analysis import Comparison

__all__ = ["make_figures"]

_COLORS = {"measurement": "tab:blue"}
_CYCLE = ["tab:red", "tab:green", "tab:orange", "tab:purple", "tab:brown"]


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def _style(name: str, i: int) -> dict:
    return {"color": _CYCLE[i % len(_CYCLE)], "linestyle": "--", "linewidth": 1.1, "label": name}


def _save(plt, fig, path: Path) -> Path:
    fig.tight_layout()
    save_figure(fig, path)
    plt.close(fig)
    return path


def make_figures(comp: Comparison, out: Path, window: tuple[float, float]) -> dict[str, Path]:
    """Write the PNG figures into ``out``; returns figure name → path."""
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

    # Fig. 6: close-up at one collision in the window (the observer's position jump against the kink)
    obs = [e for e in comp.estimates.values() if e.is_observer and e.t_collisions is not None
           and e.t_collisions.size]
    if obs and comp.chi is not None:
        est = obs[0]
        inside = est.t_collisions[(est.t_collisions >= window[0]) & (est.t_collisions <= window[1])]
        tc = float(inside[0]) if inside.size else float(est.t_collisions[0])
        h = comp.step
        zoom = (t >= tc - 80 * h) & (t <= tc + 80 * h)
        fig, ax = plt.subplots(figsize=(7, 4))
        ax.plot(t[zoom] * 1e3, comp.q[zoom, -1], color=_COLORS["measurement"], marker=".", label="measurement")
        ax.plot(t[zoom] * 1e3, est.q[zoom, -1], color="tab:red", marker=".", linestyle="--", label=est.name)
        ax.axvline(tc * 1e3, color="gray", linewidth=0.8, label="detected collision")
        ax.set_xlabel("t [ms]")
        ax.set_ylabel(f"q{comp.q.shape[1]} [m]")
        ax.legend(fontsize=8)
        ax.set_title(f"Close-up at the collision at t = {tc:.4f} s (cf. Fig. 6)")
        paths["collision"] = _save(plt, fig, out / "collision.png")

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

    # error distributions
    fig, axes = plt.subplots(1, 3, figsize=(11, 3.5))
    for j, est in enumerate(comp.estimates.values()):
        c = _CYCLE[j % len(_CYCLE)]
        for ax, values, label in ((axes[0], est.e_q, "‖q̂ − q‖₂ [m]"), (axes[1], est.e_u, "‖û − u‖₂ [m/s]"),
                                  (axes[2], est.d / comp.scale * 100, "peaking-free [%]")):
            ax.hist(values, bins=80, histtype="step", color=c, label=est.name, density=True)
            ax.set_xlabel(label)
    axes[0].set_ylabel("density")
    axes[0].legend(fontsize=8)
    fig.suptitle("Error distributions over the whole run")
    paths["distributions"] = _save(plt, fig, out / "distributions.png")
    return paths
