"""The run log's own reader: its chunk reader against mcap's reader on the same blocks."""

import numpy as np
import pytest
from mcap.writer import Writer

from syncobs.mcaplog import RunWriter, read_run
from syncobs.mcaplog.schema import BLOCK_SCHEMA_NAME, BlockEncoder, SampleEncoder, block_schema, encode_block, sample_schema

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


def test_block_encoder_equals_encode_block():
    # the templated encoder against the field-by-field one, on strided column slices of a wider
    # block (as the master hands them), for full, short and empty blocks and multi-byte varints
    rng = np.random.default_rng(5)
    names = [f"q[{i}]" for i in range(1, 15)] + ["a_long_signal_name_" * 8]
    wide = rng.normal(size=(1000, 40))
    encoder = BlockEncoder("observer", H, names)
    for rows in (1000, 17, 1, 0, 1000):
        values = wide[:rows, 3:3 + len(names)]
        t = 2.0 + np.arange(rows) * H
        for first in (0, 127, 128, 2 ** 40):
            assert encoder.encode(first, t, values) == encode_block("observer", first, H, t, names, values)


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


@pytest.mark.parametrize("n_values", [1, 14, 15, 40])
def test_sample_encoder_messages_decode_with_protobuf(n_values):
    # the encoder's fixed-size messages parsed by protobuf from the schema written beside them
    # (one-byte tags up to field 15, two-byte ones beyond), on a strided slice as the writer passes
    from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

    names = [f"x[{i}]" for i in range(1, n_values + 1)]
    pool = descriptor_pool.DescriptorPool()
    pool.Add(descriptor_pb2.FileDescriptorSet.FromString(sample_schema("s_view", names)).file[0])
    message = message_factory.GetMessageClass(pool.FindMessageTypeByName("syncobs.s_view"))
    rng = np.random.default_rng(n_values)
    wide = rng.normal(size=(60, n_values + 7))
    t, values = rng.normal(size=60)[::3], wide[::3, 2:2 + n_values]
    encoder = SampleEncoder(n_values)
    blob = encoder.encode(t, values)
    assert len(blob) == t.size * encoder.size and encoder.encode(t[:0], values[:0]) == b""
    for i in range(t.size):
        decoded = message.FromString(blob[i * encoder.size:(i + 1) * encoder.size])
        assert decoded.t == t[i]
        assert [getattr(decoded, f"x_{j}") for j in range(1, n_values + 1)] == values[i].tolist()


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
    encoder = BlockEncoder("observer", H, names)
    for rows in (1000, 3, 0):
        values = rng.normal(size=(rows, len(names)))
        t = np.arange(rows) * H
        data = encoder.encode(2 ** 35, t, values)
        instance, first, step, t_out, signals = decode_block(data)
        parsed = message.FromString(data)
        assert (instance, first, step) == (parsed.instance, parsed.first_step, parsed.step) == ("observer", 2 ** 35, H)
        assert t_out.tolist() == list(parsed.t) == t.tolist()
        assert list(signals) == [s.name for s in parsed.signals] == names
        for j, s in enumerate(parsed.signals):
            assert signals[s.name].tolist() == list(s.values) == values[:, j].tolist()
