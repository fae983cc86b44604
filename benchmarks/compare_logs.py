"""Two run logs of the same run compared record by record (issue 23: a faster log, the same content).

    .venv/bin/python benchmarks/compare_logs.py OLD.mcap NEW.mcap [--same-layout]

Asserts, with the wall-clock origin of each log taken out of its log times: every message
(topic, publish time, log time, sequence, data, in the order of its topic), the statistics, each
channel's MessageIndex entries (their log times, in order), that every MessageIndex entry of the
new log points at a Message record of its channel and log time in its decompressed chunk, and the
columns :func:`syncobs.mcaplog.read_run` returns (``array_equal``), the metadata records (but for the
run's wall time) and the attachments (name, media type, data; an FMU's ``generationDateAndTime`` is
when it was built). With ``--same-layout`` also the
chunks (uncompressed sizes, channels, spans, in file order) and every entry's offset in its chunk.
What may differ: the compressed bytes, the wall-clock times, the metadata's timings and, without
``--same-layout``, how the messages are cut into chunks and where the chunks lie.
"""

from __future__ import annotations

import argparse
import re
import struct

import numpy as np
import zstandard
from mcap.reader import make_reader
from mcap.records import Chunk, MessageIndex
from mcap.stream_reader import StreamReader

from syncobs.mcaplog import read_run


def _origins(summary) -> dict[int, int]:
    return {c.id: int(c.metadata.get("log_time_origin_ns", 0)) for c in summary.channels.values()}


def _messages(path):
    with open(path, "rb") as fh:
        reader = make_reader(fh)
        summary = reader.get_summary()
        origin = _origins(summary)
        out: dict[str, list] = {}
        for _, channel, m in reader.iter_messages(log_time_order=False):
            out.setdefault(channel.topic, []).append((m.publish_time, m.log_time - origin[channel.id], m.sequence,
                                                      bytes(m.data)))
        stats = summary.statistics
        counts = sorted((summary.channels[k].topic, v) for k, v in stats.channel_message_counts.items())
        chunks = [(c.uncompressed_size, sorted(c.message_index_offsets), c.message_end_time - c.message_start_time)
                  for c in summary.chunk_indexes]
        return out, (stats.message_count, counts), chunks, origin


def _indexes(path, origin):
    with open(path, "rb") as fh:
        return [(r.channel_id, [(t - origin[r.channel_id], o) for t, o in r.records])
                for r in StreamReader(fh, skip_magic=False, emit_chunks=True).records if isinstance(r, MessageIndex)]


def _records(path) -> tuple[dict, list]:
    """The metadata records without the wall-clock ones, and the attachments (name, media type, data)."""
    with open(path, "rb") as fh:
        reader = make_reader(fh)
        metadata = {m.name: {k: v for k, v in m.metadata.items() if k not in ("wall_time", "log_time_origin_ns")}
                    for m in reader.iter_metadata()}
        attachments = [(a.name, a.media_type, re.sub(rb'generationDateAndTime="[^"]*"', b"", bytes(a.data)))
                       for a in reader.iter_attachments()]
    return metadata, attachments


def _by_channel(indexes) -> dict[int, list[int]]:
    """Each channel's index entries' log times, in file order."""
    out: dict[int, list[int]] = {}
    for channel, entries in indexes:
        out.setdefault(channel, []).extend(t for t, _ in entries)
    return out


def _check_offsets(path) -> int:
    """Every MessageIndex entry points at a Message record (opcode 0x05) of its channel and log time in the
    decompressed chunk before it; the number of entries checked."""
    checked, data = 0, b""
    with open(path, "rb") as fh:
        for r in StreamReader(fh, skip_magic=False, emit_chunks=True).records:
            if isinstance(r, Chunk):
                data = zstandard.ZstdDecompressor().decompress(r.data, max_output_size=r.uncompressed_size) \
                    if r.compression == "zstd" else r.data
                assert len(data) == r.uncompressed_size
            elif isinstance(r, MessageIndex):
                for t, o in r.records:
                    op, _, channel, _, log_time = struct.unpack_from("<BQHIQ", data, o)
                    assert (op, channel, log_time) == (0x05, r.channel_id, t), (r.channel_id, t, o)
                    checked += 1
    return checked


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("old")
    ap.add_argument("new")
    ap.add_argument("--same-layout", action="store_true", help="also the chunks and the entries' offsets")
    args = ap.parse_args()
    old, new = args.old, args.new
    (ma, sa, ca, oa), (mb, sb, cb, ob) = _messages(old), _messages(new)
    assert sa == sb, (sa, sb)
    assert ma.keys() == mb.keys(), (ma.keys(), mb.keys())
    for topic in ma:
        assert ma[topic] == mb[topic], topic
    print("messages equal:", {t: len(v) for t, v in ma.items()})
    ia, ib = _indexes(old, oa), _indexes(new, ob)
    assert _by_channel(ia) == _by_channel(ib)
    print("message index entries equal:", sum(len(r) for _, r in ia), "entries")
    print("entries point at their messages:", _check_offsets(new))
    if args.same_layout:
        assert ia == ib
        assert ca == cb
        print("same layout: message index records", len(ia), "chunks", len(ca))
    else:
        print("chunks:", len(ca), "old,", len(cb), "new")
    assert _records(old) == _records(new)
    print("metadata and attachments equal")
    ra, rb = read_run(old), read_run(new)
    assert ra.data.keys() == rb.data.keys()
    for name in ra.data:
        assert ra.data[name].keys() == rb.data[name].keys()
        for column in ra.data[name]:
            assert np.array_equal(ra.data[name][column], rb.data[name][column], equal_nan=True), (name, column)
    print("reader columns equal:", {k: len(v) for k, v in ra.data.items()})


if __name__ == "__main__":
    main()
