"""The adaptive observer's report (docs/design.md §11): θ̂ against time with its band, g_pre shrinking,
and the error with and without adaptation, as figures and a Markdown page."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..metrics import paper_errors
from ..outputs import save_figure, write_text

if TYPE_CHECKING:
    from ..adaptive import AdaptiveRun, Identifiability
    from ..record import Measurement
    from ..trajectory import Trajectory

__all__ = ["theta_figure", "run_theta_figure", "logged_theta_figure", "gap_figure", "error_figure",
           "write_adaptation_report"]


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def _scale(name: str) -> tuple[float, str]:
    """The display scale and unit of a parameter θ (the core's table; a name it does not know: as logged)."""
    from ..adaptive import THETA

    p = THETA.get(name)
    return (p.display_scale, p.display_unit) if p is not None else (1.0, "as logged")


def theta_figure(t: np.ndarray, names, theta: np.ndarray, theta_std: np.ndarray,
                 truth: dict[str, float] | None = None, title: str = "adapted parameters θ̂ with their 1-σ band"):
    """θ̂_j(t) with its 1-σ band, one panel per parameter, held from each time to the next; the truth dashed.

    Parameters
    ----------
    t : ndarray, shape (K,)
        Times, s.
    names : sequence of str, length p
    theta, theta_std : ndarray, shape (K, p)
    truth : dict, optional
    """
    plt = _pyplot()
    p = len(names)
    cols = 2 if p > 1 else 1
    rows = (p + cols - 1) // cols
    fig, axes = plt.subplots(rows, cols, figsize=(10, 2.2 * rows + 0.4), sharex=True, squeeze=False)
    for j, name in enumerate(names):
        ax = axes[j // cols][j % cols]
        s, unit = _scale(name)
        th, sd = theta[:, j] * s, theta_std[:, j] * s
        ax.step(t, th, where="post", color="tab:red", linewidth=1.1, label="θ̂")
        ax.fill_between(t, th - sd, th + sd, step="post", color="tab:red", alpha=0.2, linewidth=0, label="± 1 σ")
        if truth is not None and name in truth:
            ax.axhline(truth[name] * s, color="k", linestyle="--", linewidth=0.9, label="truth")
        ax.set_ylabel(f"{name}\n[{unit}]", fontsize=8)
        ax.grid(alpha=0.3)
    for j in range(p, rows * cols):
        axes[j // cols][j % cols].set_visible(False)
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    axes[0][0].legend(fontsize=7, loc="best")
    fig.suptitle(title)
    return fig


def run_theta_figure(run: AdaptiveRun, truth: dict[str, float] | None = None):
    """:func:`theta_figure` of an adaptive run, from its start to the end of its record."""
    t = np.append(run.t, run.trajectory.t[-1])
    return theta_figure(t, run.parameters, np.vstack([run.theta, run.theta[-1:]]),
                        np.vstack([run.theta_std, run.theta_std[-1:]]), truth)


def logged_theta_figure(log, path: Path) -> str | None:
    """``path``: the θ̂ figure of the first instance of a run log (:class:`~syncobs.mcaplog.Run`) that logged
    ``theta_<name>`` and ``theta_std_<name>`` (an AdaptiveSyncObserver FMU), the parameters it adapted (σ > 0),
    named as the log names them; returns that instance (None: no such instance, nothing written)."""
    for instance in log.instances:
        channels = log[instance]
        names = [key[len("theta_std_"):] for key in channels
                 if key.startswith("theta_std_") and f"theta_{key[len('theta_std_'):]}" in channels]
        if not names:
            continue
        adapted = [name for name in names if np.any(channels[f"theta_std_{name}"] > 0.0)]
        if not adapted:
            return None
        theta = np.column_stack([channels[f"theta_{name}"] for name in adapted])
        std = np.column_stack([channels[f"theta_std_{name}"] for name in adapted])
        fig = theta_figure(channels["t"], adapted, theta, std, title=f"{instance}: θ̂ with its 1-σ band")
        save_figure(fig, path)
        _pyplot().close(fig)
        return instance
    return None


def gap_figure(run: AdaptiveRun, fixed: Trajectory | None = None):
    """|g_pre| at each collision (µm, log scale): the adaptive observer, and a fixed one if given."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(10, 3.2))
    if fixed is not None and fixed.collisions is not None and fixed.collisions.size:
        c = fixed.collisions
        ax.semilogy(c["t"], np.abs(c["g_pre"]) * 1e6 + 1e-3, ".", color="tab:gray", markersize=3,
                    label="fixed nominal observer")
    ax.semilogy(run.t[1:], np.abs(run.g_pre) * 1e6 + 1e-3, ".", color="tab:red", markersize=3,
                label="adaptive observer")
    ax.semilogy(run.t[1:], run.gap_noise * 1e6, "-", color="k", linewidth=0.8, label="σ_g (estimated)")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("|g_pre| [µm]")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    ax.set_title("pre-impact gap at each detected collision")
    return fig


def _windowed(t: np.ndarray, e: np.ndarray, width: float) -> tuple[np.ndarray, np.ndarray]:
    n = max(1, int(round(width / (t[1] - t[0])))) if t.size > 1 else 1
    k = t.size // n
    return t[:k * n].reshape(k, n).mean(axis=1), e[:k * n].reshape(k, n).mean(axis=1)


def error_figure(measurement: Measurement, estimates: dict[str, Trajectory], width: float = 1.0):
    """‖q̂ − q‖ (mean over windows of ``width`` s) of each estimate against the measurement, mm."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(10, 3.2))
    for i, (label, est) in enumerate(estimates.items()):
        e = np.linalg.norm(est.q - measurement.q, axis=1) * 1e3
        tw, ew = _windowed(measurement.t, e, width)
        ax.semilogy(tw, ew, color=["tab:red", "tab:gray", "tab:green", "tab:orange"][i % 4], label=label)
    ax.set_xlabel("t [s]")
    ax.set_ylabel(f"‖q̂ − q‖ [mm], {width:g} s means")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    ax.set_title("position error with and without adaptation")
    return fig


def write_adaptation_report(out: Path, run: AdaptiveRun, measurement: Measurement,
                            fixed: Trajectory | None = None, identifiability: Identifiability | None = None,
                            truth: dict[str, float] | None = None) -> list[Path]:
    """``report.md`` and its figures in ``out``: θ̂ with its band, g_pre, and (if the measurement has
    q and u) the error of the adaptive and the fixed observer, whole record and second half."""
    plt = _pyplot()
    files = []
    for name, fig in (("theta.png", run_theta_figure(run, truth)), ("g_pre.png", gap_figure(run, fixed))):
        files.append(save_figure(fig, out / name))
        plt.close(fig)
    lines = ["# Adaptive observer", "", f"**model misfit: {'yes' if run.model_misfit else 'no'}**", ""]
    if run.model_misfit:
        lines += ["The pre-impact gaps are larger than any parameter of the model class explains (the normalized "
                  "innovations squared, averaged over a window of collisions, left their chi-square band): θ̂ is "
                  "the best fit of the class, but its σ is not a confidence. Look for what the model lacks "
                  "(an unmodelled mass or damper, a compliant stop, a wrong contact geometry).", ""]
    lines += ["## Estimate", "", "```", run.table(), "```", ""]
    if measurement.q is not None and measurement.u is not None:
        estimates = {"adaptive observer": run.trajectory}
        if fixed is not None:
            estimates["fixed nominal observer"] = fixed
        fig = error_figure(measurement, estimates)
        files.append(save_figure(fig, out / "error.png"))
        plt.close(fig)
        half = len(measurement) // 2
        lines += ["## Errors against the measurement (docs/design.md §6)", "",
                  "| estimate | e_q [%] | e_u [%] | e_q second half [%] | e_u second half [%] |", "|---|---|---|---|---|"]
        for label, est in estimates.items():
            whole = paper_errors(est.q, est.u, measurement.q, measurement.u)
            late = paper_errors(est.q[half:], est.u[half:], measurement.q[half:], measurement.u[half:])
            lines.append(f"| {label} | {whole[0]:.3f} | {whole[1]:.3f} | {late[0]:.3f} | {late[1]:.3f} |")
        lines += ["", "![error](error.png)", ""]
    if identifiability is not None:
        lines += ["## Identifiability (Fisher information of the g_pre sequence)", "", "```",
                  identifiability.table(), "```", ""]
    lines += ["![theta](theta.png)", "", "![g_pre](g_pre.png)", ""]
    files.append(write_text(out / "report.md", "\n".join(lines)))
    return files
