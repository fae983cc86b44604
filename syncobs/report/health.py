"""The health of a run's observers, from its ``/health`` topic: the share of time synchronized and the inputs
counted and not used (onsets the gate rejected, time stamps later than ``stamp_latency``)."""

from __future__ import annotations

import numpy as np

from ..mcaplog import Run
from ..mcaplog.schema import HEALTH_STATES

__all__ = ["health_metrics", "health_lines", "HEALTH_HEADER", "FIRST_SHOWN"]

FIRST_SHOWN = 3
"""How many of a kind's first messages the rejections table gives the times of."""
HEALTH_HEADER = ["instance", "contact", "what", "count", "first at [s]"]
_WHAT = {"rejected": "onset rejected by the gate", "stamp_dropped": "time stamp later than stamp_latency"}


def _shares(states: list[dict], n: int) -> tuple[float | None, float | None, bool | None]:
    """(share of the n samples synchronized, share of the samples from n // 2 on, synchronized at the last)
    from the state messages (each holds from its sample to the next one's)."""
    if not states or n == 0:
        return None, None, None
    sync = np.zeros(n, dtype=bool)
    starts = [min(int(m["sample"]), n) for m in states] + [n]
    for m, a, b in zip(states, starts[:-1], starts[1:]):
        sync[a:b] = bool(m["synchronized"])
    return float(sync.mean()), float(sync[n // 2:].mean()), bool(sync[-1])


def health_metrics(run: Run) -> dict[str, dict]:
    """Per instance with ``/health`` messages: ``synchronized_share``, ``synchronized_share_second_half`` and
    ``synchronized_at_end`` (None without state messages), and ``unused``: one entry per contact and kind
    (``rejected``, ``stamp_dropped``) with ``count``, ``what`` and the first :data:`FIRST_SHOWN` as
    ``first`` (``t`` s, ``g_pre`` m or None, ``reason``)."""
    out: dict[str, dict] = {}
    for instance in dict.fromkeys(m["instance"] for m in run.health):
        mine = [m for m in run.health if m["instance"] == instance]
        n = run[instance]["t"].size if instance in run.data else 0
        share, second, end = _shares([m for m in mine if m["kind"] in HEALTH_STATES], n)
        unused: dict[tuple[int, str], dict] = {}
        for m in mine:
            if m["kind"] not in _WHAT:
                continue
            entry = unused.setdefault((m["contact"], m["kind"]), {"contact": m["contact"], "kind": m["kind"],
                                                                  "what": _WHAT[m["kind"]], "count": 0, "first": []})
            entry["count"] += 1
            if len(entry["first"]) < FIRST_SHOWN:
                g_pre = m["g_pre"] if np.isfinite(m["g_pre"]) else None
                entry["first"].append({"t": m["t"], "g_pre": g_pre, "reason": m["reason"]})
        out[instance] = {"synchronized_share": share, "synchronized_share_second_half": second,
                         "synchronized_at_end": end, "unused": sorted(unused.values(),
                                                                      key=lambda e: (e["contact"], e["kind"]))}
    return out


def _first_text(entry: dict) -> str:
    items = [f"{f['t']:.4f}" + (f" (|g_pre| {abs(f['g_pre']) * 1e3:.3g} mm)" if f["g_pre"] is not None else "")
             for f in entry["first"]]
    return ", ".join(items) + (" …" if entry["count"] > len(entry["first"]) else "")


def health_lines(health: dict[str, dict]) -> tuple[list[str], list[list[str]]]:
    """What the report says of :func:`health_metrics`: one sentence per instance, and the rows of the table of
    inputs not used (:data:`HEALTH_HEADER`; none when every input was used)."""
    sentences, rows = [], []
    for instance, h in health.items():
        if h["synchronized_share"] is None:
            text = f"{instance}: no synchronization signal logged"
        else:
            text = (f"{instance}: synchronized {100 * h['synchronized_share']:.1f} % of the run, "
                    f"{100 * h['synchronized_share_second_half']:.1f} % of its second half; "
                    f"{'synchronized' if h['synchronized_at_end'] else 'not synchronized'} at the end")
        counts = {kind: sum(e["count"] for e in h["unused"] if e["kind"] == kind) for kind in _WHAT}
        text += f"; {counts['rejected']} onsets rejected, {counts['stamp_dropped']} time stamps dropped."
        sentences.append(text)
        rows += [[instance, str(e["contact"]), e["what"], str(e["count"]), _first_text(e)] for e in h["unused"]]
    return sentences, rows
