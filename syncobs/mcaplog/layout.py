"""Foxglove layouts for run logs: positions of measurement and estimates, their errors, the contact
signals with the pre-jump distances of the detected collisions, and the event list.

``syncobs layout RUN.mcap`` writes one for any run with a ``[compare]`` table; the one for the
shipped paper_twin scenario (replay, observer, simulation) ships as ``foxglove_layout.json``
beside this module (Foxglove: Layouts → Import from file).
"""

from __future__ import annotations

import json
from importlib import resources
from pathlib import Path

from .schema import EVENTS_TOPIC, field_name

__all__ = ["foxglove_layout", "layout_text", "shipped_layout", "SHIPPED_LAYOUT"]

SHIPPED_LAYOUT = "foxglove_layout.json"
"""The layout of the paper_twin scenario, shipped with the package."""

_COLORS = ["#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b"]


def _path(value: str, label: str, i: int, *, lines: bool = True) -> dict:
    return {"value": value, "enabled": True, "timestampMethod": "receiveTime", "label": label,
            "color": _COLORS[i % len(_COLORS)], "showLine": lines}


def _plot(title: str, paths: list[dict], y_label: str) -> dict:
    return {"title": title, "paths": paths, "showXAxisLabels": True, "showYAxisLabels": True, "showLegend": True,
            "legendDisplay": "top", "isSynced": True, "xAxisVal": "timestamp", "yAxisLabel": y_label}


def _split(first, second, direction: str, percentage: float = 50.0) -> dict:
    return {"first": first, "second": second, "direction": direction, "splitPercentage": percentage}


def foxglove_layout(measurement: str, estimates: list[str], coordinate: int = 1, contact: int = 1) -> dict:
    """A Foxglove layout for a run whose ``[compare]`` table has ``measurement`` and ``estimates``.

    Parameters
    ----------
    measurement : str
        The instance holding the measured (or true) states.
    estimates : list of str
        Instances compared with it (observers, the open-loop simulation).
    coordinate : int
        The position plotted (1-based, ``q[coordinate]``).
    contact : int
        The contact whose signal χ is plotted.

    Returns
    -------
    dict
        The layout (``configById``, ``layout``, …), as Foxglove exports it.
    """
    q, chi = field_name(f"q[{coordinate}]"), field_name(f"chi[{contact}]")
    everyone = [measurement] + list(estimates)
    config = {
        "Plot!positions": _plot(f"q[{coordinate}] [m]", [_path(f"/{name}/view.{q}", name, i)
                                                        for i, name in enumerate(everyone)], "m"),
        "Plot!errors": _plot("‖q̂ − q‖₂ [m]", [_path(f"/error/{name}.e_q", name, i + 1)
                                              for i, name in enumerate(estimates)], "m"),
        "Plot!contact": _plot(f"χ[{contact}] and g_pre at detected collisions [m]",
                              [_path(f"/{name}/view.{chi}", f"{name} χ", i) for i, name in enumerate(everyone)]
                              + [_path(f'{EVENTS_TOPIC}{{instance=="{name}"}}{{kind=="collision"}}.g_pre',
                                       f"{name} g_pre", i + 1, lines=False) for i, name in enumerate(estimates)],
                              "χ (0 or 1), g_pre [m]"),
        "RawMessages!events": {"topicPath": EVENTS_TOPIC, "diffEnabled": False, "diffMethod": "custom",
                               "diffTopicPath": "", "showFullMessageForDiff": False},
    }
    tree = _split(_split("Plot!positions", "Plot!errors", "column"),
                  _split("Plot!contact", "RawMessages!events", "column", 70.0), "row", 65.0)
    return {"configById": config, "globalVariables": {}, "userNodes": {}, "linkedGlobalVariables": [],
            "playbackConfig": {"speed": 1.0, "messageOrder": "receiveTime"}, "layout": tree}


def shipped_layout() -> Path:
    """The shipped layout file (paper_twin: replay vs observer and simulation)."""
    return Path(str(resources.files(__package__) / SHIPPED_LAYOUT))


def layout_text(layout: dict) -> str:
    """The layout as the JSON text of a layout file."""
    return json.dumps(layout, indent=2, ensure_ascii=False) + "\n"
