"""Foxglove layouts for run logs: positions of measurement and estimates, their errors, the contact
signals with the pre-jump distances of the collisions an observer detected (and the impacts of a
plant), the event list and the observers' health messages. The full-rate ``/<instance>/block`` topics
have no panel: they are for analysis, and their per-sample views are what the plots draw.

``syncobs layout RUN.mcap`` writes one for any run with a ``[compare]`` table; the one for the
shipped paper_twin scenario (replay, observer, simulation) ships as ``foxglove_layout.json``
beside this module (Foxglove: Layouts → Import from file).
"""

from __future__ import annotations

import json
from importlib import resources
from pathlib import Path

from .schema import EVENTS_TOPIC, HEALTH_TOPIC, field_name

__all__ = ["foxglove_layout", "layout_text", "shipped_layout", "event_kinds", "SHIPPED_LAYOUT", "SHIPPED_KINDS"]

SHIPPED_LAYOUT = "foxglove_layout.json"
"""The layout of the paper_twin scenario, shipped with the package."""
SHIPPED_KINDS = {"observer": "collision", "simulation": "impact"}
"""The events of paper_twin's estimates: the SyncObserver's detected collisions, the ImpactPlant's impacts."""
_EVENT_COUNTERS = {"impacts": "collision", "collisions": "impact"}
"""The counter an instance logs per contact → the kind of its ``/events`` (syncobs.cosim.master: an
observer's ``impacts[i]`` are detected collisions, with ``g_pre[i]``; a plant's ``collisions[i]``
are impacts, without)."""

_COLORS = ["#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b"]


def _path(value: str, label: str, i: int, *, lines: bool = True) -> dict:
    return {"value": value, "enabled": True, "timestampMethod": "receiveTime", "label": label,
            "color": _COLORS[i % len(_COLORS)], "showLine": lines}


def _plot(title: str, paths: list[dict], y_label: str) -> dict:
    return {"title": title, "paths": paths, "showXAxisLabels": True, "showYAxisLabels": True, "showLegend": True,
            "legendDisplay": "top", "isSynced": True, "xAxisVal": "timestamp", "yAxisLabel": y_label}


def _raw_messages(topic: str) -> dict:
    return {"topicPath": topic, "diffEnabled": False, "diffMethod": "custom", "diffTopicPath": "",
            "showFullMessageForDiff": False}


def _split(first, second, direction: str, percentage: float = 50.0) -> dict:
    return {"first": first, "second": second, "direction": direction, "splitPercentage": percentage}


def foxglove_layout(measurement: str, estimates: list[str], coordinate: int = 1, contact: int = 1,
                    kinds: dict[str, str] | None = None) -> dict:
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
    kinds : dict, optional
        Estimate → the kind of its events (:func:`event_kinds`): ``"collision"`` (an observer) plots
        ``g_pre`` (m) at each detected collision, ``"impact"`` (a plant) a mark at height ``contact``
        at each impact; an estimate without events (or not in ``kinds``) plots none.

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
                              + [_event_path(name, (kinds or {}).get(name), contact, i + 1)
                                 for i, name in enumerate(estimates) if (kinds or {}).get(name) in _EVENT_FIELDS],
                              "χ (0 or 1), g_pre [m]"),
        "RawMessages!events": _raw_messages(EVENTS_TOPIC),
        "RawMessages!health": _raw_messages(HEALTH_TOPIC),
    }
    tree = _split(_split("Plot!positions", "Plot!errors", "column"),
                  _split("Plot!contact", _split("RawMessages!events", "RawMessages!health", "column"), "column",
                         60.0), "row", 65.0)
    return {"configById": config, "globalVariables": {}, "userNodes": {}, "linkedGlobalVariables": [],
            "playbackConfig": {"speed": 1.0, "messageOrder": "receiveTime"}, "layout": tree}


_EVENT_FIELDS = {"collision": ("g_pre", "g_pre"), "impact": ("contact", "impacts")}
"""Event kind → the field plotted and its label."""


def _event_path(name: str, kind: str, contact: int, i: int) -> dict:
    field, label = _EVENT_FIELDS[kind]
    return _path(f'{EVENTS_TOPIC}{{instance=="{name}"}}{{kind=="{kind}"}}{{contact=={contact}}}.{field}',
                 f"{name} {label}", i, lines=False)


def event_kinds(path: str | Path, contact: int = 1) -> dict[str, str]:
    """Instance → the kind of the events it logs for ``contact``, from the variables of its block topic
    (``impacts[i]``: collisions an observer detected; ``collisions[i]``: a plant's impacts).
    ``path`` is a run log (:func:`syncobs.mcaplog.read_run` checks it); one never closed is read up
    to where it was cut."""
    from mcap.reader import make_reader

    with open(path, "rb") as fh:
        try:
            summary = make_reader(fh).get_summary()
        except Exception:  # noqa: BLE001 - a log never closed has no summary: its channels are read below
            summary = None
        channels = list(summary.channels.values()) if summary is not None else _channels_of_unfinished(fh)
    kinds = {}
    for channel in channels:
        if channel.topic.startswith("/") and channel.topic.endswith("/block"):
            variables = json.loads(channel.metadata.get("variables", "[]"))
            kind = next((k for counter, k in _EVENT_COUNTERS.items() if f"{counter}[{contact}]" in variables), None)
            if kind is not None:
                kinds[channel.topic[1:-len("/block")]] = kind
    return kinds


def _channels_of_unfinished(fh) -> list:
    """The Channel records of a log without its summary, up to where it was cut."""
    from mcap.records import Channel
    from mcap.stream_reader import StreamReader

    fh.seek(0)
    channels = []
    try:
        for record in StreamReader(fh, skip_magic=False).records:
            if isinstance(record, Channel):
                channels.append(record)
    except Exception:  # noqa: BLE001 - the cut end of the file
        pass
    return channels


def shipped_layout() -> Path:
    """The shipped layout file (paper_twin: replay vs observer and simulation)."""
    return Path(str(resources.files(__package__) / SHIPPED_LAYOUT))


def layout_text(layout: dict) -> str:
    """The layout as the JSON text of a layout file."""
    return json.dumps(layout, indent=2, ensure_ascii=False) + "\n"
