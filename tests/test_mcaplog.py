"""The run log's own reader: its chunk reader against mcap's reader on the same blocks."""

import numpy as np
from mcap.writer import Writer

from syncobs.mcaplog import RunWriter, read_run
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
