"""The run log: its chunk reader against mcap's reader on the same blocks, and the native core's records
(blockenc.c: blocks, views, error signals) read back by mcap's reader and decoded by protobuf from the
schemas in the file, against the values written and the view rule computed here."""

import numpy as np
import pytest
from mcap.writer import Writer

from syncobs.mcaplog import RunWriter, read_run
from syncobs.mcaplog import writer as writer_module
from syncobs.mcaplog.schema import BLOCK_SCHEMA_NAME, block_schema, encode_block

H = 5e-5


def _blocks(rng, n_blocks, rows, names):
    return [rng.normal(size=(rows if b < n_blocks - 1 else rows // 3, len(names))) for b in range(n_blocks)]


def test_chunk_reader_equals_mcaps_linear_reader(tmp_path):
    # the same blocks in a finalized RunWriter file (chunked, zstd: our chunk reader, two
    # decompression threads, many chunks) and in an unchunked file (no chunk index: mcap's reader)
    rng = np.random.default_rng(3)
    layout = {"a": ["x", "y"], "b": ["p", "q", "r"]}
    data = {name: _blocks(rng, 40, 5000, names) for name, names in layout.items()}
    chunked = tmp_path / "chunked.mcap"
    writer = RunWriter(chunked, H)
    for name, names in layout.items():
        writer.add_instance(name, names)
    for b in range(40):
        for name in layout:
            writer.write_block(name, 5000 * b, data[name][b])
    writer.close({"steps": "1"})

    plain = tmp_path / "plain.mcap"
    with plain.open("wb") as fh:
        mw = Writer(fh, use_chunking=False)
        mw.start()
        schema = mw.register_schema(BLOCK_SCHEMA_NAME, "protobuf", block_schema())
        channels = {name: mw.register_channel(f"/{name}/block", "protobuf", schema) for name in layout}
        for b in range(40):
            for name, names in layout.items():
                steps = 5000 * b + np.arange(data[name][b].shape[0])
                mw.add_message(channels[name], log_time=b, publish_time=b,
                               data=encode_block(name, 5000 * b, H, steps * H, names, data[name][b]))
        mw.finish()

    ours, theirs = read_run(chunked), read_run(plain)
    assert len(ours.data) == len(theirs.data) == 2
    for name, names in layout.items():
        expected = np.vstack(data[name])
        assert ours[name]["t"].size == expected.shape[0] == theirs[name]["t"].size
        np.testing.assert_array_equal(ours[name]["t"], theirs[name]["t"])
        for j, var in enumerate(names):
            np.testing.assert_array_equal(ours[name][var], expected[:, j])
            np.testing.assert_array_equal(theirs[name][var], expected[:, j])
    assert read_run(chunked, instances=["b"]).data.keys() == {"b"}


def _decoded(path):
    """Every message of the file through mcap's reader (its chunk and message indices), by topic:
    (log_time − the channel's log_time_origin_ns, publish_time, sequence, data, the message parsed by protobuf
    from the channel's schema)."""
    from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
    from mcap.reader import make_reader

    pool, classes, out = descriptor_pool.DescriptorPool(), {}, {}
    with open(path, "rb") as fh:
        for schema, channel, message in make_reader(fh).iter_messages(log_time_order=False):
            if schema.name not in classes:
                for proto in descriptor_pb2.FileDescriptorSet.FromString(schema.data).file:
                    pool.Add(proto)
                classes[schema.name] = message_factory.GetMessageClass(pool.FindMessageTypeByName(schema.name))
            origin = int(channel.metadata["log_time_origin_ns"])
            out.setdefault(channel.topic, []).append((message.log_time - origin, message.publish_time, message.sequence,
                                                      message.data, classes[schema.name].FromString(message.data)))
    return out


def _view_rows(values, first_step, stride, discrete, last):
    """The rows a view keeps, one by one: every stride-th step, and both rows around a change of a
    discrete column (row 0 against ``last``, the previous block's last row, or None)."""
    keep = set()
    for k in range(values.shape[0]):
        before = values[k - 1, discrete] if k else (last if last is not None else values[0, discrete])
        if (first_step + k) % stride == 0:
            keep.add(k)
        if np.any(values[k, discrete] != before):
            keep.update({k, k - 1} if k else {k})
    return sorted(keep)


def test_native_block_records_are_encode_blocks_at_their_times(tmp_path):
    # blocks from strided column slices of a wider buffer (as the master hands them), full, short and one-row,
    # multi-byte varints (first_step ≥ 128, 2**40) and a name of 128 bytes and more: read back through mcap's
    # reader, each message's data must be encode_block's and its times t_0's, in ns, from t0 + first_step h
    rng = np.random.default_rng(5)
    names = [f"q[{i}]" for i in range(1, 15)] + ["a_long_signal_name_" * 8]
    wide = rng.normal(size=(1000, 40))
    t0, path = 2.0, tmp_path / "blocks.mcap"
    writer = RunWriter(path, H, t0=t0)
    writer.add_instance("observer", names, view=False)
    handed = []
    for rows, first in ((1000, 0), (17, 127), (1, 128), (1000, 2 ** 40), (3, 7)):
        values = wide[:rows, 3:3 + len(names)]
        writer.write_block("observer", first, values)
        handed.append((first, values.copy()))
    writer.close({"steps": "1"})
    messages = _decoded(path)["/observer/block"]
    assert len(messages) == len(handed)
    for (log_time, publish_time, sequence, data, parsed), (first, values) in zip(messages, handed):
        t = t0 + (first + np.arange(values.shape[0])) * H
        assert data == encode_block("observer", first, H, t, names, values)
        assert log_time == publish_time == round(t[0] * 1e9) and sequence == 0
        assert parsed.first_step == first and list(parsed.t) == t.tolist()
    assert writer.bytes_logged == sum(len(m[3]) for m in messages)


@pytest.mark.parametrize("n_values", [1, 14, 15, 40])
def test_native_view_and_error_records_decode_with_protobuf_as_the_view_rule_picks(tmp_path, n_values):
    # views of blocks (some discrete columns changing at random rows, at block edges too, one with NaN) and
    # error signals: every message parsed by protobuf (one-byte tags up to field 15, two-byte ones beyond)
    # must hold the row's t and values, for exactly the rows the view rule written out here keeps
    rng = np.random.default_rng(n_values)
    names = [f"x[{i}]" for i in range(1, n_values + 1)]
    discrete = names[-2:] if n_values > 2 else names[:1]
    columns = [names.index(d) for d in discrete]
    path, t0, stride = tmp_path / "views.mcap", 0.5, 7
    writer = RunWriter(path, H, t0=t0, view_rate=1.0 / (stride * H))
    writer.add_instance("a", names, discrete=discrete)
    writer.add_error_topic("a")
    wide = rng.normal(size=(400, n_values + 5))
    expected_view, expected_errors, last, first = [], [], None, 3
    for rows in (100, 1, 57, 100, 13):
        values = wide[:rows, 2:2 + n_values].copy()
        values[:, columns] = rng.integers(0, 2, size=(rows, len(columns))) * (rng.random((rows, 1)) < 0.05)
        if rows == 57:
            values[10, columns[0]] = np.nan
        e_q, e_u = rng.normal(size=rows), rng.normal(size=rows)
        writer.write_block("a", first, values)
        writer.write_errors("a", first, e_q, e_u)
        expected_view += [(first + k, values[k]) for k in _view_rows(values, first, stride, columns, last)]
        expected_errors += [(first + k, np.array([e_q[k], e_u[k]])) for k in range(rows) if (first + k) % stride == 0]
        last, first = values[-1, columns], first + rows
    writer.close({"steps": str(first)})
    topics = _decoded(path)
    for topic, expected, fields in (("/a/view", expected_view, [f"x_{j}" for j in range(1, n_values + 1)]),
                                    ("/error/a", expected_errors, ["e_q", "e_u"])):
        messages = topics[topic]
        assert len(messages) == len(expected)
        for (log_time, publish_time, sequence, data, parsed), (step, values) in zip(messages, expected):
            t = t0 + step * H
            assert parsed.t == t and log_time == publish_time == round(t * 1e9) and sequence == 0
            np.testing.assert_array_equal([getattr(parsed, f) for f in fields], values)
            assert len(data) == sum(9 + (number >= 16) for number in range(1, len(fields) + 2))  # every field


def test_small_chunks_keep_every_message_and_the_taps_see_the_file(tmp_path, monkeypatch):
    # chunks of 2 kB: the views' records (58 bytes each) are cut into slices of a chunk within a call, a chunk
    # written after at most two, and the blocks fill a chunk each; mcap's reader (through the chunk and
    # message indices) must find every message, and a tap get the same messages as the file holds
    class Tap:
        def __init__(self):
            self.seen = {}

        def channel(self, topic, schema_name, schema_data):
            self.seen[topic] = []

        def messages(self, topic, log_times, blob, size):
            self.seen[topic] += [(int(t), blob[i * size:(i + 1) * size]) for i, t in enumerate(log_times)]

        def message(self, topic, log_time, data):
            self.seen[topic].append((int(log_time), data))

    monkeypatch.setattr(writer_module, "CHUNK_SIZE", 2000)
    rng = np.random.default_rng(4)
    path, tap = tmp_path / "small.mcap", Tap()
    writer = RunWriter(path, H, view_rate=1.0 / H, taps=(tap,))
    writer.add_instance("a", ["x", "y"])
    writer.add_events_topic()
    blocks = [rng.normal(size=(300, 2)) for _ in range(6)]
    for b, values in enumerate(blocks):
        writer.write_block("a", 300 * b, values)
        writer.write_event(300 * b * H, "a", "impact", 1, float("nan"), False, 300 * b)
    writer.close({"steps": "1799"})
    topics = _decoded(path)
    assert [len(topics[t]) for t in ("/a/block", "/a/view", "/events")] == [6, 1800, 6]
    np.testing.assert_array_equal(np.concatenate([[[m[4].x, m[4].y] for m in topics["/a/view"]]]), np.vstack(blocks))
    origin = writer.origin_ns
    for topic in ("/a/view", "/events"):
        assert tap.seen[topic] == [(log_time + origin, data) for log_time, _, _, data, _ in topics[topic]]
    from mcap.reader import make_reader

    with open(path, "rb") as fh:
        summary = make_reader(fh).get_summary()
    assert summary.statistics.message_count == 1812 and summary.statistics.chunk_count > 1800 * 58 // 4000
    assert summary.statistics.message_start_time == origin and summary.statistics.message_end_time == origin + round(
        1799 * H * 1e9)


def test_native_crc32_is_zlibs_and_every_chunk_carries_its_crc(tmp_path):
    # so_crc32 (carry-less multiplication over 16-byte lanes where the CPU has it, a table for the rest) against
    # zlib.crc32 on lengths around its 64- and 16-byte steps and a chunk's size, from several starting values; then
    # every Chunk record of a log checked with zlib on its decompressed records
    import ctypes
    import zlib

    import zstandard
    from mcap.records import Chunk
    from mcap.stream_reader import StreamReader

    from syncobs import native

    rng = np.random.default_rng(9)
    for length in [*range(0, 200), 1023, 4096, 4 * 1024 * 1024 + 13]:
        data = rng.integers(0, 256, size=length, dtype=np.uint8)
        for start in (0, 1, 2 ** 32 - 1):
            assert native.lib().so_crc32(data.ctypes.data_as(ctypes.c_void_p), length, start) == zlib.crc32(data, start)
    path = tmp_path / "crc.mcap"
    writer = RunWriter(path, H)
    writer.add_instance("a", ["x", "y", "z"])
    for b in range(60):
        writer.write_block("a", 1000 * b, rng.normal(size=(1000, 3)))
    writer.close({"steps": "59999"})
    chunks = 0
    with path.open("rb") as fh:
        for record in StreamReader(fh, skip_magic=False, emit_chunks=True).records:
            if isinstance(record, Chunk):
                inner = zstandard.ZstdDecompressor().decompress(record.data, max_output_size=record.uncompressed_size)
                assert record.uncompressed_crc == zlib.crc32(inner) != 0
                chunks += 1
    assert chunks >= 2


@pytest.mark.parametrize("rows", [0, 1, 2, 7, 1000])
def test_column_distances_are_numpys_norms_to_the_bit(rows):
    # the master's error signals (so_column_distances below 8 column pairs, numpy beyond) against
    # np.linalg.norm(axis=1) on the fancy-indexed difference, group by group, with magnitudes that overflow and
    # underflow and NaNs
    from syncobs import native
    from syncobs.exceptions import ShapeError

    rng = np.random.default_rng(rows)
    values = rng.normal(size=(rows + 3, 40)) * 10.0 ** rng.uniform(-170, 170, size=(rows + 3, 40))
    values[rng.random(values.shape) < 0.02] = np.nan
    groups = [(rng.choice(40, m, replace=False).tolist(), rng.choice(40, m, replace=False).tolist())
              for m in (1, 2, 3, 7, 8, 12, 2)]
    with np.errstate(over="ignore", invalid="ignore"):
        got = native.column_distances(values, rows, groups)
        assert got.shape == (len(groups), rows)
        for g, (a, b) in enumerate(groups):
            assert np.array_equal(got[g], np.linalg.norm(values[:rows, a] - values[:rows, b], axis=1), equal_nan=True)
    with pytest.raises(ShapeError, match=r"4 rows and column groups \(\[0, 9\], \[1, 2\]\) of a block of "
                                          r"shape \(4, 5\)"):
        native.column_distances(np.zeros((4, 5)), 4, [([0, 9], [1, 2])])
    with pytest.raises(ShapeError, match=r"groups \(\[0, 1\], \[2\]\) do not pair"):
        native.column_distances(np.zeros((4, 5)), 4, [([0, 1], [2])])


def test_bulk_message_index_equals_mcaps(tmp_path):
    # the view messages' index written in bulk against mcap's own MessageIndex of the same entries
    from mcap.records import MessageIndex
    from mcap.data_stream import RecordBuilder

    from syncobs.mcaplog.writer import _BulkMessageIndex

    times = np.array([0, 1, 2 ** 53 + 1, 2 ** 62 + 3], dtype=np.int64)
    offsets = np.array([5, 2 ** 33, 7, 9], dtype=np.uint64)
    bulk, plain = _BulkMessageIndex(4), MessageIndex(channel_id=4, records=[])
    bulk.add(times[:1], offsets[:1])
    bulk.add(times[1:], offsets[1:])
    plain.records.extend(zip(times.tolist(), offsets.tolist()))
    ours, theirs = RecordBuilder(), RecordBuilder()
    bulk.write(ours)
    plain.write(theirs)
    assert ours.end() == theirs.end()


def test_a_block_is_logged_as_it_was_when_handed_over(tmp_path):
    # the writer thread encodes blocks later: what the caller does with its buffer after the call (the
    # master's loop fills it again at once) must not reach the log; checked against copies kept here
    rng = np.random.default_rng(11)
    path = tmp_path / "reuse.mcap"
    writer = RunWriter(path, H)
    writer.add_instance("a", ["x", "y", "k"], discrete=["k"])
    buffer, kept = np.empty((1000, 3)), []
    for b in range(30):
        buffer[:] = rng.normal(size=buffer.shape)
        buffer[:, 2] = rng.integers(0, 3, size=1000)
        kept.append(buffer.copy())
        writer.write_block("a", 1000 * b, buffer)
        buffer[:] = np.nan
    writer.close({"steps": "29999"})
    run = read_run(path)
    np.testing.assert_array_equal(np.column_stack([run["a"][v] for v in ("x", "y", "k")]), np.vstack(kept))


def test_deferred_calls_run_in_order_on_the_writer_thread(tmp_path):
    # defer() runs after what was handed over before it, on the writer thread; what it logs there goes in
    # in its place; wait() returns once it has run
    import threading

    path = tmp_path / "deferred.mcap"
    writer = RunWriter(path, H)
    writer.add_instance("a", ["x"])
    seen = []

    def later(first):
        seen.append((first, threading.current_thread() is not threading.main_thread()))
        writer.write_block("a", first, np.full((10, 1), float(first)))

    writer.write_block("a", 0, np.zeros((10, 1)))
    writer.defer(later, 10)
    writer.write_block("a", 20, np.full((10, 1), 20.0))
    writer.defer(later, 30)
    writer.wait()
    assert seen == [(10, True), (30, True)]
    writer.close({"steps": "39"})
    np.testing.assert_array_equal(read_run(path)["a"]["x"], np.repeat([0.0, 10.0, 20.0, 30.0], 10))


def test_a_block_of_the_wrong_width_is_refused_at_the_call(tmp_path):
    from syncobs.exceptions import ShapeError

    writer = RunWriter(tmp_path / "w.mcap", H)
    writer.add_instance("a", ["x", "y"])
    with pytest.raises(ShapeError, match=r"a block of a: shape \(10, 3\), expected \(N, 2\)"):
        writer.write_block("a", 0, np.zeros((10, 3)))
    writer.close({"steps": "0"})


def test_view_chunks_come_after_their_channels_and_apart_from_the_blocks(tmp_path):
    # the views are written into chunks of their own while the blocks go on (no chunk holds both), every
    # chunk after the Channel records of its messages (a KeyError here otherwise): the file read record by
    # record with mcap's stream reader, each chunk's records split by the MCAP spec (opcode u8, length u64)
    import struct

    import zstandard
    from mcap.records import Channel, Chunk
    from mcap.stream_reader import StreamReader

    rng = np.random.default_rng(2)
    path = tmp_path / "views.mcap"
    writer = RunWriter(path, H, view_rate=20000.0)  # every sample in the view: many view chunks
    writer.add_instance("a", [f"x[{i}]" for i in range(1, 9)])
    for b in range(120):
        writer.write_block("a", 1000 * b, rng.normal(size=(1000, 8)))
    writer.close({"steps": "119999"})
    channels, kinds = {}, []
    with path.open("rb") as fh:
        for record in StreamReader(fh, skip_magic=False, emit_chunks=True).records:
            if isinstance(record, Channel):
                channels[record.id] = record.topic
            elif isinstance(record, Chunk):
                inner = zstandard.ZstdDecompressor().decompress(record.data, max_output_size=record.uncompressed_size)
                topics, pos = set(), 0
                while pos < len(inner):
                    op, length = struct.unpack_from("<BQ", inner, pos)
                    if op == 0x05:
                        topics.add(channels[struct.unpack_from("<H", inner, pos + 9)[0]])
                    pos += 9 + length
                assert len(topics) == 1, topics
                kinds.append(topics.pop())
    assert kinds.count("/a/view") >= 3 and kinds.count("/a/block") >= 3
    assert kinds.index("/a/view") < len(kinds) - 1 - kinds[::-1].index("/a/block")  # interleaved, not all at the end


def test_decode_block_equals_protobufs_decoding():
    # our block decoder (its fast path for the layout we write, the general loop for a name of 128 bytes
    # or more) against protobuf's parser built from the schema written in every log
    from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

    from syncobs.mcaplog.schema import decode_block

    pool = descriptor_pool.DescriptorPool()
    for proto in descriptor_pb2.FileDescriptorSet.FromString(block_schema()).file:
        pool.Add(proto)
    message = message_factory.GetMessageClass(pool.FindMessageTypeByName(BLOCK_SCHEMA_NAME))
    rng = np.random.default_rng(8)
    names = ["q[1]", "chi[1]", "x" * 127, "a_long_signal_name_" * 8]
    for rows in (1000, 3, 0):
        values = rng.normal(size=(rows, len(names)))
        t = np.arange(rows) * H
        data = encode_block("observer", 2 ** 35, H, t, names, values)
        instance, first, step, t_out, signals = decode_block(data)
        parsed = message.FromString(data)
        assert (instance, first, step) == (parsed.instance, parsed.first_step, parsed.step) == ("observer", 2 ** 35, H)
        assert t_out.tolist() == list(parsed.t) == t.tolist()
        assert list(signals) == [s.name for s in parsed.signals] == names
        for j, s in enumerate(parsed.signals):
            assert signals[s.name].tolist() == list(s.values) == values[:, j].tolist()
