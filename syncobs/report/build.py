"""``syncobs report``: a report folder for one run, and ``syncobs compare`` for several.

The folder holds ``report.md`` and ``report.html`` (the table, the observers' health from the log's
``/health`` topic and the figures, embedded in the HTML), the PNG figures and ``metrics.json`` (stable keys,
see docs/cosim.md).
"""

from __future__ import annotations

import base64
import html
import json
from pathlib import Path
from typing import Callable

import numpy as np

from ..exceptions import OutputError
from ..mcaplog import read_run
from ..outputs import write_text
from .adaptation import logged_theta_figure
from .analysis import Comparison, analyse, choose_collision
from .figures import make_figures
from .health import HEALTH_HEADER, health_lines, health_metrics

__all__ = ["make_report", "compare_runs", "parse_window"]

_CAPTIONS = {
    "states": "Measurement, estimates and F over the window (the paper's Fig. 4).",
    "errors": "Euclidean position and velocity errors, and the peaking-free measure (Fig. 5).",
    "collision": "The observer's position jump against the measured kink at a collision (Fig. 6).",
    "g_pre": "Pre-jump contact distance g_pre at every detected collision.",
    "distributions": "Distributions of the errors over the whole run.",
}


def parse_window(text: str | None, comp: Comparison) -> tuple[float, float]:
    """``"40:45"`` → (40.0, 45.0); default: 5 s in the middle of the run (or all of a shorter one)."""
    t0, t1 = float(comp.t[0]), float(comp.t[-1])
    if text is None:
        mid = 0.5 * (t0 + t1)
        return (max(t0, mid - 2.5), min(t1, mid + 2.5))
    try:
        a, b = (float(x) for x in text.split(":"))
    except ValueError:
        raise ValueError(f"--window {text!r}: give start:stop in seconds, e.g. 40:45") from None
    if not b > a:
        raise ValueError(f"--window {text!r}: stop must be after start")
    return a, b


def _table_rows(metrics: dict) -> list[list[str]]:
    rows = []
    for name, e in metrics["estimates"].items():
        g = e.get("g_pre_m")
        rows.append([name, f"{e['e_q_percent']:.2f}", f"{e['e_u_percent']:.2f}", f"{e['e_E_percent']:.2f}",
                     f"{e['e_pf_percent']:.2f}", str(e.get("impacts", "–")),
                     "–" if not g or g["median_abs"] is None else f"{g['median_abs'] * 1e6:.1f}",
                     "–" if e["time_to_synchronize_s"] is None else f"{e['time_to_synchronize_s']:.2f}"])
    return rows


def _md_cell(text: str) -> str:
    return text.replace("\\", "\\\\").replace("|", "\\|")


def _md_row(cells: list[str]) -> str:
    """One Markdown table row; ``|`` (and ``\\``) in a cell escaped so that it stays one cell."""
    return "| " + " | ".join(_md_cell(c) for c in cells) + " |"


def _md_table(header: list[str], rows: list[list[str]]) -> list[str]:
    """The lines of a Markdown table: header, delimiter row, rows (:func:`_md_row` each)."""
    return [_md_row(header), _md_row(["---"] * len(header))] + [_md_row(r) for r in rows]


_HEADER = ["estimate", "e_q [%]", "e_u [%]", "e_E [%]", "peaking-free [%]", "impacts", "median |g_pre| [µm]",
           "sync after [s]"]


def make_report(run_path: str | Path, out: str | Path | None = None, window: str | None = None,
                log: Callable[[str], None] | None = None, collision: float | str | None = None) -> Path:
    """Write the report folder of a run.

    Parameters
    ----------
    run_path : str or Path
        The MCAP log.
    out : str or Path, optional
        The report folder (default: ``<run>_report`` next to the run).
    window : str, optional
        ``"start:stop"`` [s] of the time-series figures (:func:`parse_window`).
    log : callable, optional
        Receives notes (an unfinished log).
    collision : float, optional
        A time [s]: the close-up (collision.png) shows the collision nearest to it. By default a
        representative collision after the observer has synchronized
        (:func:`~syncobs.report.analysis.choose_collision`). metrics.json records the one shown
        (``collision_shown_s``, ``collision_g_pre_m``, ``collision_reason``).

    Returns
    -------
    Path
        The folder.

    Raises
    ------
    ReportError
        A run without measurement or estimate.
    ValueError
        A window or collision time outside the run.
    """
    run = read_run(run_path)
    comp = analyse(run)
    win = parse_window(window, comp)
    if isinstance(collision, str):
        try:
            collision = float(collision)
        except ValueError:
            raise ValueError(f"--collision {collision!r}: give a time in seconds, e.g. 42.5") from None
    choice = choose_collision(comp, collision)
    out = Path(out) if out is not None else Path(run_path).with_suffix("").with_name(Path(run_path).stem + "_report")
    if out.exists() and not out.is_dir():
        raise OutputError(f"report folder {out} is a file: choose another --out")
    out.mkdir(parents=True, exist_ok=True)
    metrics = comp.metrics()
    metrics["window_s"] = list(win)
    metrics["collision_shown_s"] = choice.t if choice else None
    metrics["collision_g_pre_m"] = choice.g_pre if choice else None
    metrics["collision_reason"] = choice.reason if choice else None
    misfits = {i: bool(np.any(run[i]["model_misfit"] > 0.5)) for i in run.instances if "model_misfit" in run[i]}
    if misfits:
        metrics["model_misfit"] = misfits
    health = health_metrics(run)
    if health:
        metrics["health"] = health
    write_text(out / "metrics.json", json.dumps(metrics, indent=2) + "\n")
    figures = make_figures(comp, out, win, collision=choice)
    captions = dict(_CAPTIONS)
    instance = logged_theta_figure(run, out / "theta.png")
    if instance is not None:
        figures["theta"] = out / "theta.png"
        captions["theta"] = (f"The parameters {instance} adapted from the pre-impact gaps (docs/design.md §11), with their "
                             "1-σ band.")
        if instance in misfits:
            verdict = ("yes — the collisions are not explained by the model class; the band is no confidence"
                       if misfits[instance] else "no")
            captions["theta"] += f" Model misfit: {verdict}."
    if choice is not None:
        captions["collision"] = f"{_CAPTIONS['collision']} Shown: {choice.describe()}."
    rows = _table_rows(metrics)
    title = f"syncobs report — {comp.scenario}"
    intro = (f"Run `{Path(run_path).name}`: {metrics['samples']} samples of {comp.step:g} s "
             f"({metrics['duration_s']:g} s), {metrics['collisions']} detected collisions; estimates against "
             f"`{comp.measurement}`. e_q, e_u: 100 · mean ‖x̂ − x‖₂ / max ‖x‖₂ (docs/design.md §6); e_E: the same in "
             "the energy norm; peaking-free: with impact-mirrored states.")
    if not run.finished:
        note = (f"This log is unfinished (the run was killed before it closed the file): the report covers its "
                f"{run.chunks} complete chunks, t = {comp.t[0]:g} … {comp.t[-1]:g} s.")
        intro = f"{note} {intro}"
        if log:
            log(note)
    md = [f"# {title}", "", intro, ""] + _md_table(_HEADER, rows)
    sentences, health_rows = health_lines(health)
    if health:
        md += ["", "## Health", ""] + [f"- {text}" for text in sentences]
        md += ["", *_md_table(HEALTH_HEADER, health_rows)] if health_rows else []
    for name, path in figures.items():
        md += ["", f"![{name}]({path.name})", "", f"*{captions[name]}*"]
    write_text(out / "report.md", "\n".join(md) + "\n")
    body = [f"<h1>{html.escape(title)}</h1>", f"<p>{html.escape(intro)}</p>", "<table border='1' cellpadding='4'>",
            "<tr>" + "".join(f"<th>{html.escape(h)}</th>" for h in _HEADER) + "</tr>"]
    body += ["<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in r) + "</tr>" for r in rows]
    body.append("</table>")
    if health:
        body += ["<h2>Health</h2>", "<ul>"] + [f"<li>{html.escape(text)}</li>" for text in sentences] + ["</ul>"]
        if health_rows:
            body += ["<table border='1' cellpadding='4'>",
                     "<tr>" + "".join(f"<th>{html.escape(h)}</th>" for h in HEALTH_HEADER) + "</tr>"]
            body += ["<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in r) + "</tr>" for r in health_rows]
            body.append("</table>")
    for name, path in figures.items():
        data = base64.b64encode(path.read_bytes()).decode()
        body.append(f"<figure><img alt='{name}' src='data:image/png;base64,{data}'/>"
                    f"<figcaption>{html.escape(captions[name])}</figcaption></figure>")
    write_text(out / "report.html", "<!doctype html><html><head><meta charset='utf-8'><title>"
                                     + html.escape(title) + "</title></head><body>" + "\n".join(body)
                                     + "</body></html>\n")
    return out


def compare_runs(paths: list[str | Path]) -> str:
    """One table of the figures of several runs."""
    rows = []
    for path in paths:
        metrics = analyse(read_run(path)).metrics()
        rows += [[Path(path).name, *row] for row in _table_rows(metrics)]
    return "\n".join(_md_table(["run", *_HEADER], rows))
