"""Read a syncobs run log back into numpy arrays, per instance and variable."""

from __future__ import annotations

import itertools
import json
import struct
from collections import deque
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import BinaryIO, Iterator

import numpy as np
import zstandard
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
        if summary is not None and summary.chunk_indexes:
            ids = {cid for cid, ch in summary.channels.items() if topics is None or ch.topic in topics}
            payloads = _chunked_messages(fh, summary.chunk_indexes, ids)
        else:  # a file without a summary (never closed): mcap's own linear reader
            payloads = (message.data for _, _, message in reader.iter_messages(topics=topics))
        for data in payloads:
            name, first, _, t, signals = decode_block(data)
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


_CHUNK_HEADER = struct.Struct("<QQQIi")  # start, end, uncompressed size, crc, length of the compression name
_MESSAGE_HEADER = struct.Struct("<HIQQ")  # channel id, sequence, log time, publish time
_OP_CHUNK, _OP_MESSAGE = 0x06, 0x05


def _decompress(compression: str, data: bytes, size: int) -> bytes:
    if compression == "zstd":
        return zstandard.ZstdDecompressor().decompress(data, max_output_size=size)
    if compression == "lz4":
        import lz4.frame
        return lz4.frame.decompress(data)
    if compression == "":
        return data
    raise ValueError(f"chunk compression {compression!r} is not supported")


def _chunked_messages(fh: BinaryIO, chunk_indexes, channel_ids: set[int]) -> Iterator[memoryview]:
    """The payloads of the messages on ``channel_ids``, chunk by chunk in file order.

    Chunks are located by the summary's chunk index (those without the channels are
    skipped) and decompressed two at a time on worker threads (zstd releases the GIL),
    while this thread splits the previous chunk into its records (MCAP spec: opcode u8,
    length u64, body; a Message body is channel u16, sequence u32, log and publish time
    u64, then the payload).
    """
    wanted = sorted((ci for ci in chunk_indexes if channel_ids & set(ci.message_index_offsets)),
                    key=lambda ci: ci.chunk_start_offset)

    def load(ci):
        fh.seek(ci.chunk_start_offset)
        raw = fh.read(ci.chunk_length)
        if raw[0] != _OP_CHUNK:
            raise ValueError(f"no chunk record at offset {ci.chunk_start_offset}")
        _, _, size, _, n_name = _CHUNK_HEADER.unpack_from(raw, 9)
        pos = 9 + _CHUNK_HEADER.size
        compression = raw[pos:pos + n_name].decode()
        pos += n_name
        (n_records,) = struct.unpack_from("<Q", raw, pos)
        return compression, raw[pos + 8:pos + 8 + n_records], size

    chunks = iter(wanted)
    with ThreadPoolExecutor(max_workers=2) as pool:
        window = deque(pool.submit(_decompress, *load(ci)) for ci in itertools.islice(chunks, 3))
        while window:
            records = memoryview(window.popleft().result())
            ci = next(chunks, None)
            if ci is not None:
                window.append(pool.submit(_decompress, *load(ci)))
            pos, end = 0, len(records)
            while pos < end:
                (length,) = struct.unpack_from("<Q", records, pos + 1)
                body = pos + 9
                if records[pos] == _OP_MESSAGE and _MESSAGE_HEADER.unpack_from(records, body)[0] in channel_ids:
                    yield records[body + _MESSAGE_HEADER.size:body + length]
                pos = body + length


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
