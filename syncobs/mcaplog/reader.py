"""Read a syncobs run log back into numpy arrays, per instance and variable.

A finished log is read by its summary's chunk index. A log that was never finished (the
process killed, the disk full) has no summary: its records are then read one after the
other up to the first incomplete one, so that every complete chunk is recovered. A log
still named ``<file>.<pid>.<random>.part`` (written by a run that did not end) is found from ``<file>``
(the newest, if several).
"""

from __future__ import annotations

import itertools
import json
import re
import struct
from collections import deque
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import BinaryIO, Collection, Iterator

import numpy as np
import zstandard
from mcap.reader import make_reader

from .._checks import input_file
from ..exceptions import RunFileError
from ..outputs import partial_files
from .schema import EVENTS_TOPIC, HEALTH_TOPIC, decode_block, decode_event, decode_health
from .writer import METADATA_NAME, START_METADATA_NAME

__all__ = ["Run", "read_run", "describe", "health_text"]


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
    finished: bool = True
    """False for a log without its summary (the run was killed): what is here is every complete chunk."""
    chunks: int = 0
    """Chunks read."""
    events: list[dict] = field(default_factory=list)
    """The ``/events`` messages in time order (:func:`syncobs.mcaplog.schema.decode_event` dicts)."""
    health: list[dict] = field(default_factory=list)
    """The ``/health`` messages in time order (:func:`syncobs.mcaplog.schema.decode_health` dicts): each change of
    an observer's ``synchronized``, each rejected onset and dropped time stamp, with its reason."""

    @property
    def instances(self) -> list[str]:
        return list(self.data)

    def __getitem__(self, instance: str) -> dict[str, np.ndarray]:
        return self.data[instance]

    def to_dataframe(self, instances=None):
        """The run as a pandas DataFrame: index ``t``, columns ``<instance>.<variable>`` (needs
        ``syncobs[data]``; :func:`syncobs.mcaplog.export.run_dataframe`)."""
        from .export import run_dataframe

        return run_dataframe(self, instances)

    def model_table(self, instance: str) -> dict:
        """The ``[system]`` table an instance ran with: the ``<instance>/model.toml`` the run logged; for a log
        from before that attachment, rebuilt from its modelDescription's parameter starts and the scenario's
        values (the model parameters ``M[1,1]`` … of docs/design.md §1).

        Raises
        ------
        RunFileError
            The log carries neither (an instance without a model).
        """
        import tomllib

        logged = self.attachments.get(f"{instance}/model.toml")
        if logged is not None:
            return tomllib.loads(logged.decode())["system"]
        md = self.attachments.get(f"{instance}/modelDescription.xml")
        if md is None:
            raise RunFileError(f"{self.path}: {instance} logged no model (no model.toml, no modelDescription)")
        import xml.etree.ElementTree as ET

        from ..fmi.interface import system_from_named_values

        values = {sv.get("name"): next(iter(sv)).get("start") for sv in ET.fromstring(md).iter("ScalarVariable")
                  if sv.get("causality") == "parameter"}
        values.update(self.scenario().get("instances", {}).get(instance, {}).get("parameters", {}))
        return system_from_named_values(values, name=instance).to_table()

    def scenario(self) -> dict:
        """The scenario table the run was made from: its file (``scenario.toml``), or for a scenario given as
        a dict, that dict (``scenario.json``).

        Raises
        ------
        RunFileError
            The log carries neither attachment.
        """
        import tomllib

        if "scenario.toml" in self.attachments:
            return tomllib.loads(self.attachments["scenario.toml"].decode())
        if "scenario.json" in self.attachments:
            return json.loads(self.attachments["scenario.json"])
        raise RunFileError(f"{self.path}: the log carries no scenario (no scenario.toml or scenario.json attachment)")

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


def _locate(path: Path) -> Path:
    if not path.exists() and partial_files(path):
        return partial_files(path)[0]
    input_file(path, "run log", RunFileError)
    with path.open("rb") as fh:
        if fh.read(len(_MAGIC)) != _MAGIC:
            raise RunFileError(f"{path}: not an MCAP file (a syncobs run log starts with the MCAP magic)")
    return path


def read_run(path: str | Path, instances: list[str] | None = None, vectors: Collection[str] | None = None) -> Run:
    """Load a run: every block topic (or those of ``instances``) into arrays, plus metadata and attachments.

    ``vectors`` keeps only ``t`` and the variables ``<name>[i]`` of those names (``("q", "u")``: what
    :meth:`Run.vector` stacks for ``q`` and ``u``); None keeps every variable.

    Raises
    ------
    RunFileError
        Not a file, not MCAP.
    """
    path = _locate(Path(path))
    blocks: dict[str, list[tuple[int, np.ndarray, dict[str, np.ndarray]]]] = {}
    with path.open("rb") as fh:
        reader = make_reader(fh)
        try:
            summary = reader.get_summary()
        except Exception:  # noqa: BLE001 - a file without its footer (never closed): recovered below
            summary = None
        events: list[dict] = []
        if summary is None or not summary.chunk_indexes:
            recovered = _recover(path, instances)
            health: list[dict] = []
            for topic, data in recovered.payloads:
                if topic == EVENTS_TOPIC:
                    events.append(decode_event(data))
                    continue
                if topic == HEALTH_TOPIC:
                    health.append(decode_health(data))
                    continue
                name, first, _, t, signals = decode_block(data)
                blocks.setdefault(name, []).append((first, t, signals))
            data = _common_span(_columns(blocks, vectors))
            t_end = max((cols["t"][-1] for cols in data.values() if cols["t"].size), default=-np.inf)
            events = [e for e in events if e["t"] <= t_end]
            health = [e for e in health if e["t"] <= t_end]
            run = Run(path=path, metadata=recovered.metadata, data=_theta_by_name(data, recovered.attachments),
                      attachments=recovered.attachments, channels=recovered.counts, finished=False,
                      chunks=recovered.chunks, events=_in_time_order(events), health=_in_time_order(health))
            if recovered.metadata.get("ended") and summary is not None:
                run.finished = True
            return run
        counts = summary.statistics.channel_message_counts if summary.statistics is not None else {}
        channels = {ch.topic: counts.get(cid, 0) for cid, ch in summary.channels.items()}
        topics = [f"/{name}/block" for name in instances] if instances is not None else \
            [ch.topic for ch in summary.channels.values() if ch.topic.endswith("/block")]
        event_ids = {cid for cid, ch in summary.channels.items() if ch.topic == EVENTS_TOPIC}
        health_ids = {cid for cid, ch in summary.channels.items() if ch.topic == HEALTH_TOPIC}
        ids = {cid for cid, ch in summary.channels.items() if ch.topic in topics} | event_ids | health_ids
        health = []
        for cid, data in _chunked_messages(fh, summary.chunk_indexes, ids):
            if cid in event_ids:
                events.append(decode_event(data))
                continue
            if cid in health_ids:
                health.append(decode_health(data))
                continue
            name, first, _, t, signals = decode_block(data)
            blocks.setdefault(name, []).append((first, t, signals))
        records = {record.name: dict(record.metadata) for record in reader.iter_metadata()}
        metadata = records.get(METADATA_NAME, records.get(START_METADATA_NAME, {}))
        attachments = {a.name: bytes(a.data) for a in reader.iter_attachments()}
    return Run(path=path, metadata=metadata, data=_theta_by_name(_columns(blocks, vectors), attachments),
               attachments=attachments, channels=channels, chunks=len(summary.chunk_indexes), events=_in_time_order(events),
               health=_in_time_order(health))


def _theta_by_name(data: dict[str, dict[str, np.ndarray]], attachments: dict[str, bytes]):
    """Logs from before the FMUs named θ (``theta[i]``, ``theta_std[i]``): those channels renamed ``theta_<name>``
    and ``theta_std_<name>`` with the names the log's own modelDescription gives them ("adapted <name> (…)");
    without that attachment they stay as logged."""
    import xml.etree.ElementTree as ET

    for instance, cols in data.items():
        md = attachments.get(f"{instance}/modelDescription.xml")
        if "theta[1]" not in cols or md is None:
            continue
        for sv in ET.fromstring(md).iter("ScalarVariable"):
            index = re.fullmatch(r"theta\[(\d+)\]", sv.get("name", ""))
            named = re.match(r"adapted (\w+) \(", sv.get("description", ""))
            if index and named:
                for old, new in ((f"theta[{index.group(1)}]", f"theta_{named.group(1)}"),
                                 (f"theta_std[{index.group(1)}]", f"theta_std_{named.group(1)}")):
                    if old in cols:
                        cols[new] = cols.pop(old)
    return data


def _in_time_order(events: list[dict]) -> list[dict]:
    """By sample, instance and contact; messages of the same key keep the order they were written in."""
    return sorted(events, key=lambda e: (e["sample"], e["instance"], e["contact"]))


def _common_span(data: dict[str, dict[str, np.ndarray]]) -> dict[str, dict[str, np.ndarray]]:
    """An unfinished log's instances cut to the samples they all have (their last blocks may lie in
    different chunks, one of them cut off by the kill): every instance on one time grid."""
    n = min((cols["t"].size for cols in data.values()), default=0)
    return {name: {var: values[:n] for var, values in cols.items()} for name, cols in data.items()}


def _columns(blocks, vectors: Collection[str] | None = None) -> dict[str, dict[str, np.ndarray]]:
    data = {}
    for name, items in blocks.items():
        items.sort(key=lambda item: item[0])
        cols = {"t": np.concatenate([t for _, t, _ in items])}
        for var in items[0][2]:
            if vectors is None or _element_of(var, vectors):
                cols[var] = np.concatenate([s[var] for _, _, s in items])
        data[name] = cols
    return data


def _element_of(var: str, vectors: Collection[str]) -> bool:
    """Whether ``var`` is ``<name>[i]`` for a name of ``vectors``."""
    element = re.fullmatch(r"(.+)\[\d+\]", var)
    return element is not None and element.group(1) in vectors


@dataclass
class _Recovered:
    payloads: list
    metadata: dict[str, str]
    attachments: dict[str, bytes]
    counts: dict[str, int]
    chunks: int


_MAGIC = b"\x89MCAP0\r\n"
_OP_CHANNEL, _OP_ATTACHMENT, _OP_METADATA = 0x04, 0x09, 0x0C


def _string(buf, pos: int) -> tuple[str, int]:
    (n,) = struct.unpack_from("<I", buf, pos)
    return bytes(buf[pos + 4:pos + 4 + n]).decode("utf-8", "replace"), pos + 4 + n


def _string_map(buf, pos: int) -> tuple[dict[str, str], int]:
    (n,) = struct.unpack_from("<I", buf, pos)
    end, pos, out = pos + 4 + n, pos + 4, {}
    while pos < end:
        key, pos = _string(buf, pos)
        value, pos = _string(buf, pos)
        out[key] = value
    return out, end


def _records(buf, pos: int, end: int) -> Iterator[tuple[int, memoryview]]:
    """The complete records in ``buf[pos:end]`` (MCAP: opcode u8, length u64, body), up to the first cut one."""
    while pos + 9 <= end:
        op = buf[pos]
        (length,) = struct.unpack_from("<Q", buf, pos + 1)
        if pos + 9 + length > end:
            return
        yield op, buf[pos + 9:pos + 9 + length]
        pos += 9 + length


def _recover(path: Path, instances: list[str] | None) -> _Recovered:
    """Every complete record of a log without its summary: channels, the messages of the block topics
    (in complete chunks only), metadata and attachments."""
    topics: dict[int, str] = {}
    counts: dict[str, int] = {}
    payloads: list[bytes] = []
    metadata: dict[str, str] = {}
    attachments: dict[str, bytes] = {}
    chunks = 0

    def visit(op: int, body, inside: bool) -> None:
        if op == _OP_CHANNEL:
            (cid,) = struct.unpack_from("<H", body, 0)
            topics[cid], _ = _string(body, 4)
        elif op == _OP_MESSAGE:
            topic = topics.get(struct.unpack_from("<H", body, 0)[0], "")
            counts[topic] = counts.get(topic, 0) + 1
            wanted_block = topic.endswith("/block") and (instances is None or topic[1:-len("/block")] in instances)
            if topic in (EVENTS_TOPIC, HEALTH_TOPIC) or wanted_block:
                payloads.append((topic, bytes(body[_MESSAGE_HEADER.size:])))
        elif op == _OP_METADATA and not inside:
            name, pos = _string(body, 0)
            if name == METADATA_NAME or (name == START_METADATA_NAME and not metadata.get("wall_time")):
                metadata.clear()  # the record of the close, else the one of the start
                metadata.update(_string_map(body, pos)[0])
        elif op == _OP_ATTACHMENT and not inside:
            name, pos = _string(body, 16)  # after log and create time
            _, pos = _string(body, pos)  # media type
            (n,) = struct.unpack_from("<Q", body, pos)
            attachments[name] = bytes(body[pos + 8:pos + 8 + n])

    buf = memoryview(path.read_bytes())
    for op, body in _records(buf, len(_MAGIC), len(buf)):
        if op != _OP_CHUNK:
            visit(op, body, False)
            continue
        _, _, size, _, n_name = _CHUNK_HEADER.unpack_from(body, 0)
        pos = _CHUNK_HEADER.size
        compression = bytes(body[pos:pos + n_name]).decode()
        pos += n_name
        (n_records,) = struct.unpack_from("<Q", body, pos)
        inner = memoryview(_decompress(compression, bytes(body[pos + 8:pos + 8 + n_records]), size))
        for op2, body2 in _records(inner, 0, len(inner)):
            visit(op2, body2, True)
        chunks += 1
    return _Recovered(payloads, metadata, attachments, counts, chunks)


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


def _chunked_messages(fh: BinaryIO, chunk_indexes, channel_ids: set[int]) -> Iterator[tuple[int, memoryview]]:
    """(channel id, payload) of the messages on ``channel_ids``, chunk by chunk in file order.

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
                if records[pos] == _OP_MESSAGE:
                    cid = _MESSAGE_HEADER.unpack_from(records, body)[0]
                    if cid in channel_ids:
                        yield cid, records[body + _MESSAGE_HEADER.size:body + length]
                pos = body + length


def health_text(health: dict) -> str:
    """One observer's entry of the run metadata's ``health`` as a phrase: its synchronization (at the end, the
    share of the samples) and the inputs it counted and did not use."""
    share, end = health.get("synchronized_share"), health.get("synchronized_at_end")
    parts = [] if share is None else [f"{'synchronized' if end else 'not synchronized'} at the end, synchronized "
                                      f"{100 * share:.1f} % of the run"]
    parts.append(f"{sum(health.get('rejected', []))} onsets rejected, {sum(health.get('stamps_dropped', []))} "
                 "time stamps dropped")
    return "; ".join(parts)


def describe(run: Run) -> str:
    """A human-readable summary of a run (what ``syncobs info`` prints)."""
    md = run.metadata
    lines = [f"{run.path}"]
    if not run.finished:
        t_end = max((float(cols["t"][-1]) for cols in run.data.values() if cols["t"].size), default=float("nan"))
        t_start = min((float(cols["t"][0]) for cols in run.data.values() if cols["t"].size), default=float("nan"))
        lines.append(f"  unfinished: {run.chunks} complete chunks, t = {t_start:g} … {t_end:g} s (the run did not "
                     "end: killed, or the disk was full; what is here is read)")
    lines += [f"  scenario: {md.get('scenario', '?')}   ended: {md.get('ended', 'unknown')}",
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
    for name, health in json.loads(md.get("health") or "{}").items():
        lines.append(f"  health {name}: {health_text(health)}")
    return "\n".join(lines)
