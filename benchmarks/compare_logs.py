"""Two run logs of the same run compared record by record (issue 23: a faster log, the same content).

    .venv/bin/python benchmarks/compare_logs.py OLD.mcap NEW.mcap

Asserts, with the wall-clock origin of each log taken out of its log times: every message
(topic, publish time, log time, sequence, data), the statistics, every MessageIndex record
(log time, offset in its chunk), the chunks' uncompressed sizes, channels and spans, and the
columns :func:`syncobs.mcaplog.read_run` returns (``array_equal``). What may differ: the
compressed bytes, the wall-clock times, the metadata's timings.
"""

from __future__ import annotations

import sys

import numpy as np
from mcap.reader import make_reader
from mcap.records import MessageIndex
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


def main() -> None:
    old, new = sys.argv[1], sys.argv[2]
    (ma, sa, ca, oa), (mb, sb, cb, ob) = _messages(old), _messages(new)
    assert sa == sb, (sa, sb)
    assert ma.keys() == mb.keys(), (ma.keys(), mb.keys())
    for topic in ma:
        assert ma[topic] == mb[topic], topic
    print("messages equal:", {t: len(v) for t, v in ma.items()})
    ia, ib = _indexes(old, oa), _indexes(new, ob)
    assert ia == ib
    print("message indexes equal:", len(ia), "records,", sum(len(r) for _, r in ia), "entries")
    assert ca == cb
    print("chunks equal (uncompressed sizes, channels, spans):", len(ca))
    ra, rb = read_run(old), read_run(new)
    assert ra.data.keys() == rb.data.keys()
    for name in ra.data:
        assert ra.data[name].keys() == rb.data[name].keys()
        for column in ra.data[name]:
            assert np.array_equal(ra.data[name][column], rb.data[name][column], equal_nan=True), (name, column)
    print("reader columns equal:", {k: len(v) for k, v in ra.data.items()})


if __name__ == "__main__":
    main()
