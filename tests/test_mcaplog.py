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
