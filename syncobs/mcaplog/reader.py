"""Read a syncobs run log back into numpy arrays, per instance and variable."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from mcap.reader import make_reader

from .schema import decode_block
from .writer import METADATA_NAME

__all__ = ["Run", "read_run", "describe"]


@dataclass
class Run:
    """A logged run.

    Attributes
    ----------
    path : Path
    metadata : dict
        The ``syncobs`` metadata record (scenario, step, versions, ``ended``, ``steps`` …).
    data : dict
        ``data[instance][variable]`` → ndarray of shape (N,); ``data[instance]["t"]`` the times, s.
    attachments : dict
        Attachment name → bytes.
    channels : dict
        Topic → message count.
    """

    path: Path
    metadata: dict[str, str]
    data: dict[str, dict[str, np.ndarray]]
    attachments: dict[str, bytes] = field(default_factory=dict)
    channels: dict[str, int] = field(default_factory=dict)

    @property
    def instances(self) -> list[str]:
        return list(self.data)

    def __getitem__(self, instance: str) -> dict[str, np.ndarray]:
        return self.data[instance]

    def vector(self, instance: str, name: str) -> np.ndarray:
        """Stack ``name[1]``, ``name[2]``, … of an instance into shape (N, k)."""
        cols = []
        i = 1
        while f"{name}[{i}]" in self.data[instance]:
            cols.append(self.data[instance][f"{name}[{i}]"])
            i += 1
        if not cols:
            raise KeyError(f"{instance} has no variable {name}[1]")
        return np.column_stack(cols)


def read_run(path: str | Path, instances: list[str] | None = None) -> Run:
    """Load a run: every block topic (or those of ``instances``) into arrays, plus metadata and attachments."""
    path = Path(path)
    blocks: dict[str, list[tuple[int, np.ndarray, dict[str, np.ndarray]]]] = {}
    with path.open("rb") as fh:
        reader = make_reader(fh)
        summary = reader.get_summary()
        channels = {}
        if summary is not None and summary.statistics is not None:
            channels = {summary.channels[cid].topic: count
                        for cid, count in summary.statistics.channel_message_counts.items()}
        topics = None
        if instances is not None:
            topics = [f"/{name}/block" for name in instances]
        elif summary is not None:
            topics = [ch.topic for ch in summary.channels.values() if ch.topic.endswith("/block")]
        for _, _, message in reader.iter_messages(topics=topics):
            name, first, _, t, signals = decode_block(message.data)
            blocks.setdefault(name, []).append((first, t, signals))
        metadata = {}
        for record in reader.iter_metadata():
            if record.name == METADATA_NAME:
                metadata = dict(record.metadata)
        attachments = {a.name: bytes(a.data) for a in reader.iter_attachments()}
    data = {}
    for name, items in blocks.items():
        items.sort(key=lambda item: item[0])
        cols = {"t": np.concatenate([t for _, t, _ in items])}
        for var in items[0][2]:
            cols[var] = np.concatenate([s[var] for _, _, s in items])
        data[name] = cols
    return Run(path=path, metadata=metadata, data=data, attachments=attachments, channels=channels)


def describe(run: Run) -> str:
    """A human-readable summary of a run (what ``syncobs info`` prints)."""
    md = run.metadata
    lines = [f"{run.path}", f"  scenario: {md.get('scenario', '?')}   ended: {md.get('ended', 'unknown')}",
             f"  steps: {md.get('steps', '?')} of {md.get('planned_steps', '?')}, h = {md.get('step', '?')} s, "
             f"t = {md.get('start_time', '?')} … {md.get('end_time', '?')} s"]
    if md.get("versions"):
        lines.append(f"  versions: {md['versions']}")
    for name, cols in run.data.items():
        variables = [v for v in cols if v != "t"]
        lines.append(f"  {name}: {cols['t'].size} samples, {len(variables)} variables: {', '.join(variables)}")
    for topic, count in sorted(run.channels.items()):
        lines.append(f"    {topic}: {count} messages")
    if run.attachments:
        lines.append(f"  attachments: {', '.join(run.attachments)}")
    if md.get("fmus"):
        for name, guid in json.loads(md["fmus"]).items():
            lines.append(f"  fmu {name}: {guid}")
    return "\n".join(lines)
