"""The MCAP run log of docs/design.md §9, written while the co-simulation runs.

- publish_time = simulated time in integer nanoseconds, from the step counter; log_time = the
  run's wall-clock start plus the simulated time since t0 (``log_time_origin_ns`` in every
  channel's metadata and the run's metadata), so that a viewer shows the date of the run while
  the messages keep the simulated time ``t``;
- ``/<instance>/block``: full-rate, lossless blocks (``syncobs.Block``);
- ``/<instance>/view``: per-sample messages decimated to at most ``view_rate`` Hz, plus both
  samples around every change of a discrete variable (χ, impacts, jumped), so that no edge is
  lost (gathered into chunks of their own, with the error topics, so that the full-rate data fill
  chunks without them: a reader of the blocks skips the views' chunks);
- ``/error/<instance>``: ‖q̂ − q‖₂ and ‖û − u‖₂ of an estimate against the measurement, at the view rate;
- ``/events``: one ``syncobs.Event`` per detected collision (observers) and per impact (plants);
- ``/health``: one ``syncobs.Health`` per change of an observer's ``synchronized``, per rejected onset and per
  dropped time stamp, with its reason (:mod:`.schema`);
- metadata record ``syncobs`` (scenario, step, stop time, versions, FMU GUIDs, how the run ended);
- attachments: the scenario file and each FMU's modelDescription.xml.

The log is written to a temporary file of its own beside it, ``<file>.<pid>.<random>.part``
(:func:`syncobs.outputs.open_partial`), and renamed when it is closed: leaving a run
by success, exception or a signal, :meth:`RunWriter.close` writes the metadata,
finalizes the file and renames it, so that everything logged so far stays readable;
after a kill, the ``.part`` file holds every complete chunk (the reader finds and recovers it).

The caller's thread only copies what it logs and hands it over: a writer thread, beside the
co-simulation on another core and in the order the calls came, has the native core
(syncobs/native/blockenc.c) encode the blocks, pick and encode their views' samples and build the
Message records and their index entries in a chunk buffer of its own, and compresses the chunks
(zstd at ``ZSTD_LEVEL``) and takes their CRC-32 (``so_crc32``): all of it without the GIL, which the co-simulation's main thread takes back
after each of its calls into the compiled loop. What the writer thread still does with the GIL is a
few Python calls per block and per chunk.
"""

from __future__ import annotations

import ctypes
import json
import os
import queue
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import zstandard
from mcap.opcode import Opcode
from mcap.records import Chunk, ChunkIndex, MessageIndex
from mcap.writer import CompressionType, Writer

from .. import native
from ..exceptions import ShapeError
from ..outputs import open_partial
from .schema import (BLOCK_SCHEMA_NAME, EVENT_SCHEMA_NAME, EVENTS_TOPIC, HEALTH_SCHEMA_NAME, HEALTH_TOPIC,
                     block_schema, encode_event, encode_health, event_schema, field_name,
                     health_schema, sample_schema)

__all__ = ["RunWriter", "METADATA_NAME", "START_METADATA_NAME", "DEFAULT_BLOCK_STEPS", "DEFAULT_VIEW_RATE",
           "ZSTD_LEVEL", "CHUNK_SIZE"]

METADATA_NAME = "syncobs"
START_METADATA_NAME = "syncobs.start"
"""The record written when a run starts: what a log killed before its close says about the run."""
DEFAULT_BLOCK_STEPS = 1000
DEFAULT_VIEW_RATE = 1000.0
ZSTD_LEVEL = -1
"""zstd level of the chunks. The writer thread, which compresses them, is the longer of the run's two
threads: on paper_twin's 4 MB chunks level −1 takes a quarter of the time of level 3 (mcap's, which its
Writer does not let one change) and level 1 about half, for a 7 % (level 1: 2 %) larger log."""
CHUNK_SIZE = 4 * 1024 * 1024
"""Uncompressed bytes after which a chunk is written."""
_BATCH = 8
"""Calls per hand-over to the writer thread (paper_twin: about one flush of the master, 3 blocks, their
errors and events): the thread takes the GIL once per batch, not once per call."""


def _ns(t: float) -> int:
    return int(round(t * 1e9))


class _BulkMessageIndex(MessageIndex):
    """A MessageIndex record (opcode 0x07) whose entries are kept as arrays and written with one
    ``tobytes``: the same record as ``MessageIndex.write`` makes from its list of (log_time, offset)."""

    def __init__(self, channel_id: int) -> None:
        super().__init__(channel_id=channel_id, records=[])
        self._entries: list[np.ndarray] = []

    def add(self, log_times: np.ndarray, offsets: np.ndarray) -> None:
        entries = np.empty((log_times.size, 2), "<u8")
        entries[:, 0], entries[:, 1] = log_times, offsets
        self._entries.append(entries)

    def write(self, stream) -> None:
        entries = np.concatenate(self._entries) if self._entries else np.zeros((0, 2), "<u8")
        stream.start_record(Opcode.MESSAGE_INDEX)
        stream.write2(self.channel_id)
        stream.write4(entries.size * 8)
        stream.write(entries.tobytes())
        stream.finish_record()


class _ChunkWriter(Writer):
    """mcap 1.6's Writer (the version is pinned in pyproject.toml) for the records around the messages,
    which writes chunks built elsewhere (:meth:`write_chunk`, :class:`_Chunks`) compressed with zstd at
    :data:`ZSTD_LEVEL` (its own chunks take no level), and its schemas and channels outside the chunks."""

    def __init__(self, stream) -> None:
        super().__init__(stream, compression=CompressionType.ZSTD)
        self._zstd = zstandard.ZstdCompressor(level=ZSTD_LEVEL)

    def register_schema(self, *args, **kwargs) -> int:
        """``Writer.register_schema``, the record written outside the chunks (see :meth:`register_channel`)."""
        return self._unchunked(super().register_schema, *args, **kwargs)

    def register_channel(self, *args, **kwargs) -> int:
        """``Writer.register_channel``, the record written outside the chunks, before the next chunk: the
        blocks' and the views' chunks are written in turn, and each must come after its channels."""
        return self._unchunked(super().register_channel, *args, **kwargs)

    def _unchunked(self, register, *args, **kwargs) -> int:
        builder, self._Writer__chunk_builder = self._Writer__chunk_builder, None
        try:
            return register(*args, **kwargs)
        finally:
            self._Writer__chunk_builder = builder

    def write_chunk(self, data, crc: int, indices: dict[int, MessageIndex], start: int, end: int) -> None:
        """A Chunk record of the records ``data`` (bytes-like, of CRC-32 ``crc``; log times ``start`` … ``end``, ns),
        then the MessageIndex records ``indices`` (by channel), and its ChunkIndex for the summary: what ``Writer``
        writes for the chunk it builds, and the statistics' span of log times. The messages' counts are the
        caller's."""
        stats = self._Writer__statistics
        stats.message_start_time = start if stats.chunk_count == 0 else min(stats.message_start_time, start)
        stats.message_end_time = max(stats.message_end_time, end)
        stats.chunk_count += 1
        compressed = self._zstd.compress(data)
        chunk = Chunk(compression="zstd", data=compressed, message_start_time=start, message_end_time=end,
                      uncompressed_crc=crc, uncompressed_size=len(data))
        records, stream = self._Writer__record_builder, self._Writer__stream
        self._Writer__flush()
        offset = stream.tell()
        chunk.write(records)
        index = ChunkIndex(message_start_time=start, message_end_time=end, chunk_start_offset=offset,
                           chunk_length=records.count, message_index_offsets={}, message_index_length=0,
                           compression=chunk.compression, compressed_size=len(compressed),
                           uncompressed_size=len(data))
        self._Writer__flush()
        first = stream.tell()
        for channel, message_index in indices.items():
            index.message_index_offsets[channel] = first + records.count
            message_index.write(records)
        index.message_index_length = records.count
        self._Writer__flush()
        self._Writer__chunk_indices.append(index)


_RECORD_HEADER = 31
"""Bytes of a Message record before its data: opcode, length, channel, sequence, log and publish time."""


class _Strided:
    """A float64 block of values as blockenc.c reads it: value (k, j) at ``pointer[k * row_stride + j * col_stride]``
    (a contiguous copy where the array's strides are no whole number of elements); holds the array."""

    __slots__ = ("values", "pointer", "row_stride", "col_stride")

    def __init__(self, values: np.ndarray) -> None:
        if values.strides[0] % 8 or values.strides[1] % 8 or not values.flags.aligned:
            values = np.ascontiguousarray(values)
        self.values = values
        self.pointer = values.ctypes.data_as(ctypes.POINTER(ctypes.c_double))
        self.row_stride, self.col_stride = values.strides[0] // 8, values.strides[1] // 8


class _Chunks:
    """Messages gathered into chunks (the full-rate ones in one, the per-sample ones in another), in the
    order they come, each chunk written once it exceeds the chunk size: what ``Writer.add_message`` does
    with its chunk builder. The Message records and their index entries are built by the native core
    (``so_chunk_*``, ``so_block_record``, ``so_sample_records`` of blockenc.c), which runs without the GIL,
    into a buffer of its own; the messages' counts are kept as ``Writer.add_message`` keeps them."""

    def __init__(self, writer: _ChunkWriter, chunk_size: int, step: float, t0: float, log_origin: int) -> None:
        self._writer, self._chunk_size = writer, chunk_size
        self._step, self._t0, self._origin = step, t0, log_origin
        self._stats = writer._Writer__statistics
        self._lib = native.lib()
        self._chunk = self._lib.so_chunk_new()
        if not self._chunk:
            raise MemoryError("no memory for a chunk of the run log")
        self._size = 0

    def _appended(self, channel: int, count: int, size: int) -> None:
        if size < 0:
            raise MemoryError(f"no memory for {count} more messages in a chunk of {self._size} bytes of the run log")
        self._size = size
        self._stats.channel_message_counts[channel] += count
        self._stats.message_count += count
        if size > self._chunk_size:
            self.flush()

    def message(self, channel: int, log_time: int, publish_time: int, data: bytes) -> None:
        """One message (sequence 0)."""
        self._appended(channel, 1, self._lib.so_chunk_message(self._chunk, channel, log_time, publish_time, data,
                                                             len(data)))

    def block(self, channel: int, encoded: _BlockNames, first_step: int, values: _Strided) -> int:
        """One ``syncobs.Block`` of ``values`` (N, its signals), steps ``first_step …``; the bytes of its data."""
        before = self._size
        size = self._lib.so_block_record(self._chunk, channel, self._origin, encoded.instance, len(encoded.instance),
                                         encoded.names, encoded.lengths_pointer, encoded.lengths.size, self._t0,
                                         self._step, first_step, values.values.shape[0], values.pointer,
                                         values.row_stride, values.col_stride)
        self._appended(channel, 1, size)
        return size - before - _RECORD_HEADER

    def samples(self, channel: int, first_step: int, rows: np.ndarray, rows_pointer, values: _Strided,
                taps: tuple = (), topic: str = "") -> None:
        """Per-sample messages ``(t, values[k])`` of the rows ``rows`` (int64, at ``rows_pointer``) of a block of
        steps ``first_step …``, appended in slices of about a chunk; each slice also handed to ``taps``."""
        n_values = values.values.shape[1]
        size = int(self._lib.so_sample_size(n_values))
        per = max(1, self._chunk_size // (_RECORD_HEADER + size))
        for first in range(0, rows.size, per):
            part = rows[first:first + per]
            grown = self._lib.so_sample_records(self._chunk, channel, self._origin, self._t0, self._step, first_step,
                                                native.pointer(part, ctypes.c_int64) if first else rows_pointer,
                                                part.size, n_values,
                                                values.pointer, values.row_stride, values.col_stride)
            if taps and grown >= 0:
                records = np.frombuffer(self._bytes()[self._size:grown], dtype=_record_dtype(size))
                log_times, blob = records["log_time"].astype(np.int64), records["data"].tobytes()
                for tap in taps:
                    tap.messages(topic, log_times, blob, size)
            self._appended(channel, part.size, grown)

    def _bytes(self) -> memoryview:
        size = ctypes.c_int64()
        address = self._lib.so_chunk_data(self._chunk, ctypes.byref(size))
        return memoryview((ctypes.c_ubyte * size.value).from_address(address)).cast("B") if size.value else \
            memoryview(b"")

    def flush(self) -> None:
        """Write the chunk gathered so far (none if empty)."""
        if self._size == 0:
            return
        count = ctypes.c_int64()
        index = self._lib.so_chunk_index(self._chunk, ctypes.byref(count))
        entries = np.ctypeslib.as_array(index, shape=(count.value, 3))
        channels, first = np.unique(entries[:, 0], return_index=True)
        indices: dict[int, _BulkMessageIndex] = {}
        for channel in channels[np.argsort(first)].tolist():
            mine = entries[entries[:, 0] == channel]
            indices[channel] = _BulkMessageIndex(channel)
            indices[channel].add(mine[:, 1], mine[:, 2])
        size = ctypes.c_int64()
        address = self._lib.so_chunk_data(self._chunk, ctypes.byref(size))
        self._writer.write_chunk(self._bytes(), int(self._lib.so_crc32(address, size.value, 0)), indices,
                                 int(entries[:, 1].min()), int(entries[:, 1].max()))
        self._lib.so_chunk_clear(self._chunk)
        self._size = 0

    def free(self) -> None:
        """Release the native buffer (the chunk gathered so far is dropped: :meth:`flush` first)."""
        if self._chunk:
            self._lib.so_chunk_free(self._chunk)
            self._chunk = None


def _record_dtype(size: int) -> np.dtype:
    """Message records (MCAP opcode 0x05) of ``size`` bytes of data, as blockenc.c writes them."""
    return np.dtype([("op", "u1"), ("length", "<u8"), ("channel", "<u2"), ("sequence", "<u4"), ("log_time", "<u8"),
                     ("publish_time", "<u8"), ("data", f"V{size}")])


@dataclass
class _BlockNames:
    """An instance's name and its signals' names, encoded for ``so_block_record``."""

    instance: bytes
    names: bytes
    """The names one after the other (UTF-8)."""
    lengths: np.ndarray
    """Bytes of each name (int64)."""
    lengths_pointer: object = field(init=False)

    def __post_init__(self) -> None:
        self.lengths_pointer = native.pointer(self.lengths, ctypes.c_int64)

    @classmethod
    def of(cls, instance: str, names: list[str]) -> "_BlockNames":
        encoded = [name.encode() for name in names]
        return cls(instance.encode(), b"".join(encoded), np.array([len(e) for e in encoded], dtype=np.int64))


@dataclass
class _Instance:
    """An instance's topics, or an estimate's error topic (no block topic)."""

    name: str
    variables: list[str]
    block_channel: int | None
    """None: no block topic (an error topic)."""
    view_channel: int | None
    """None: no view topic."""
    names: _BlockNames | None
    stride: int
    discrete: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    """Columns of discrete variables, whose changes the view keeps."""
    last: np.ndarray = field(init=False)
    """The discrete values of the last row written (``so_view_rows``)."""
    has_last: np.ndarray = field(default_factory=lambda: np.zeros(1, dtype=np.int32))
    """1 once a row was written (int32, shape (1,))."""

    def __post_init__(self) -> None:
        self.last = np.zeros(self.discrete.size)
        self._pointers = (native.pointer(self.discrete, ctypes.c_int64), self.discrete.size, native.pointer(self.last),
                          native.pointer(self.has_last, ctypes.c_int32))
        self._rows = np.zeros(0, dtype=np.int64)

    def view_rows(self, first_step: int, values: _Strided) -> np.ndarray:
        """The rows of a block its view keeps (``so_view_rows``: every ``stride``-th step, both rows around
        every change of a discrete variable), in order (a view of a buffer of the instance's, valid until the
        next call); updates :attr:`last`."""
        n = values.values.shape[0]
        if self._rows.size < n:
            self._rows = np.empty(n, dtype=np.int64)
            self.rows_pointer = native.pointer(self._rows, ctypes.c_int64)
        if n == 0:
            return self._rows[:0]
        count = native.lib().so_view_rows(values.pointer, values.row_stride, values.col_stride, n, first_step,
                                          self.stride, *self._pointers, self.rows_pointer)
        return self._rows[:count]


class RunWriter:
    """Streams a run into an MCAP file.

    Parameters
    ----------
    path : path-like
        The MCAP file (written as ``<path>.<pid>.<random>.part`` until :meth:`close`; the caller checks that it
        may be written, :func:`syncobs.outputs.check_output`).
    step : float
        Communication step h, s: sample k is at ``t0 + k h``.
    t0 : float
        Start time, s.
    view_rate : float
        Upper bound of the per-sample view topics' rate, Hz.
    taps : sequence, optional
        Receivers of the per-sample and event messages as they are made (a live view,
        :class:`syncobs.cosim.live.LiveView`): ``channel(topic, schema_name, schema_data)`` once per
        topic, then ``messages(topic, log_times, blob, size)`` for fixed-size messages and
        ``message(topic, log_time, data)``. The file is the same with or without them.
    """

    def __init__(self, path, step: float, t0: float = 0.0, view_rate: float = DEFAULT_VIEW_RATE,
                 taps: tuple = ()) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.step = float(step)
        self.t0 = float(t0)
        self.stride = max(1, int(round(1.0 / (view_rate * self.step))))
        self.origin_ns = time.time_ns()
        """log_time of the sample at t0: the wall-clock time the run started."""
        self._file, self.part = open_partial(self.path)
        self._writer = _ChunkWriter(self._file)
        self._writer.start(profile="", library="syncobs")
        log_origin = self.origin_ns - _ns(self.t0)
        self._full_rate = _Chunks(self._writer, CHUNK_SIZE, self.step, self.t0, log_origin)
        """The blocks, events and health messages."""
        self._samples = _Chunks(self._writer, CHUNK_SIZE, self.step, self.t0, log_origin)
        """The views and error signals."""
        self._block_schema = self._writer.register_schema(name=BLOCK_SCHEMA_NAME, encoding="protobuf",
                                                          data=block_schema())
        self._instances: dict[str, _Instance] = {}
        self._errors: dict[str, _Instance] = {}
        self._events_channel: int | None = None
        self._health_channel: int | None = None
        self._taps = tuple(taps)
        self._topics: dict[int, str] = {}
        self._closed = False
        self._batch: list[tuple] = []
        """Calls for the writer thread: (function, arguments)."""
        self._queue: queue.Queue = queue.Queue(maxsize=8)
        self._thread: threading.Thread | None = None
        self._thread_error: BaseException | None = None
        self.bytes_logged = 0
        """Bytes of the block messages (complete once the log is closed)."""
        self.seconds = 0.0
        """Seconds the caller's thread spent in this writer's calls, waiting for the writer thread when it was
        behind included (the writer thread's own work is beside it)."""

    def _register(self, topic: str, schema_name: str, schema_data: bytes, schema_id: int, metadata: dict) -> int:
        channel = self._writer.register_channel(topic=topic, message_encoding="protobuf", schema_id=schema_id,
                                                metadata=metadata)
        self._topics[channel] = topic
        for tap in self._taps:
            tap.channel(topic, schema_name, schema_data)
        return channel

    def _times(self, t) -> tuple[int, int] | tuple[np.ndarray, np.ndarray]:
        """(log_time, publish_time) in ns of simulated times ``t`` (see the module docstring)."""
        sim = np.rint(np.asarray(t) * 1e9).astype(np.int64)
        log = self.origin_ns + sim - _ns(self.t0)
        return (int(log), int(sim)) if np.ndim(t) == 0 else (log, sim)

    def _channel_metadata(self, **extra: str) -> dict[str, str]:
        return {"log_time_origin_ns": str(self.origin_ns - _ns(self.t0)), **extra}

    def add_instance(self, name: str, variables: list[str], discrete: list[str] | None = None,
                     view: bool = True) -> None:
        """Declare an instance and the variables logged for it (their order is the column order of
        blocks); its view topic (unless ``view`` is false) keeps every change of the ``discrete`` ones."""
        self._join()
        view_name, view_data = f"syncobs.{field_name(name)}_view", sample_schema(f"{field_name(name)}_view", variables)
        if view:
            view_schema = self._writer.register_schema(name=view_name, encoding="protobuf", data=view_data)
        meta = self._channel_metadata(variables=json.dumps(list(variables)))
        block_channel = self._writer.register_channel(topic=f"/{name}/block", message_encoding="protobuf",
                                                      schema_id=self._block_schema, metadata=meta)
        view_channel = self._register(f"/{name}/view", view_name, view_data, view_schema,
                                      {**meta, "stride": str(self.stride)}) if view else None
        self._instances[name] = _Instance(
            name=name, variables=list(variables), block_channel=block_channel, view_channel=view_channel,
            names=_BlockNames.of(name, list(variables)), stride=self.stride,
            discrete=np.array([variables.index(v) for v in discrete or []], dtype=np.int64))

    def add_events_topic(self) -> None:
        """Declare ``/events`` (``syncobs.Event``: t, instance, kind, contact, g_pre, jumped, sample)."""
        self._join()
        schema = self._writer.register_schema(name=EVENT_SCHEMA_NAME, encoding="protobuf", data=event_schema())
        self._events_channel = self._register(EVENTS_TOPIC, EVENT_SCHEMA_NAME, event_schema(), schema,
                                              self._channel_metadata())

    def write_event(self, t: float, instance: str, kind: str, contact: int, g_pre: float, jumped: bool,
                    sample: int) -> None:
        """One event: a collision an observer detected (``kind="collision"``) or a plant's impact
        (``kind="impact"``) of contact ``contact`` (1-based) at sample ``sample``, time ``t`` (s)."""
        log_time, publish_time = self._times(t)
        data = encode_event(t, instance, kind, contact, g_pre, jumped, sample)
        self._submit(self._message, self._events_channel, EVENTS_TOPIC, log_time, data, publish_time)

    def add_health_topic(self) -> None:
        """Declare ``/health`` (``syncobs.Health``: t, instance, kind, contact, sample, synchronized, count,
        g_pre, reason)."""
        self._join()
        schema = self._writer.register_schema(name=HEALTH_SCHEMA_NAME, encoding="protobuf", data=health_schema())
        self._health_channel = self._register(HEALTH_TOPIC, HEALTH_SCHEMA_NAME, health_schema(), schema,
                                              self._channel_metadata())

    def write_health(self, t: float, instance: str, kind: str, contact: int, sample: int, synchronized: bool,
                     count: int, g_pre: float, reason: str) -> None:
        """One health message of an observer at sample ``sample``, time ``t`` (s): a state it entered
        (``kind`` ``warm-up``, ``synchronized``, ``lost``; ``contact`` 0), an onset of contact ``contact``
        (1-based) the gate rejected (``rejected``) or a time stamp it dropped (``stamp_dropped``), the
        ``count``-th of that contact, with ``reason``."""
        log_time, publish_time = self._times(t)
        data = encode_health(t, instance, kind, contact, sample, synchronized, count, g_pre, reason)
        self._submit(self._message, self._health_channel, HEALTH_TOPIC, log_time, data, publish_time)

    def add_error_topic(self, estimate: str) -> None:
        """Declare ``/error/<estimate>`` (fields ``t, e_q, e_u``)."""
        self._join()
        name, data = f"syncobs.{field_name(estimate)}_error", sample_schema(f"{field_name(estimate)}_error", ["e_q", "e_u"])
        schema = self._writer.register_schema(name=name, encoding="protobuf", data=data)
        self._errors[estimate] = _Instance(estimate, ["e_q", "e_u"], None,
                                           self._register(f"/error/{estimate}", name, data, schema,
                                                          self._channel_metadata()), None, self.stride)

    def write_block(self, name: str, first_step: int, values: np.ndarray) -> None:
        """Log ``values`` (shape (N, n_variables)) for steps ``first_step … first_step + N − 1`` (copied: the
        caller may reuse its array at once)."""
        started = time.perf_counter()
        inst = self._instances[name]
        on_thread = self._on_thread()
        values = np.asarray(values, dtype=np.float64) if on_thread else np.array(values, dtype=np.float64)
        if values.ndim != 2 or values.shape[1] != len(inst.variables):
            raise ShapeError(f"a block of {name}: shape {values.shape}, expected (N, {len(inst.variables)}) for its "
                             f"variables {inst.variables}")
        self._submit(self._block, inst, int(first_step), values)
        if not on_thread:
            self.seconds += time.perf_counter() - started

    def write_errors(self, estimate: str, first_step: int, e_q: np.ndarray, e_u: np.ndarray) -> None:
        """Log the error signals of an estimate for steps ``first_step …`` (decimated like the views)."""
        started = time.perf_counter()
        on_thread = self._on_thread()
        keep = np.asarray if on_thread else np.array
        self._submit(self._error_samples, self._errors[estimate], int(first_step), keep(e_q, dtype=np.float64),
                     keep(e_u, dtype=np.float64))
        if not on_thread:
            self.seconds += time.perf_counter() - started

    # -- the writer thread's side of the calls -----------------------------------------------------------
    def _block(self, inst: _Instance, first_step: int, values: np.ndarray) -> None:
        strided = _Strided(values)
        self.bytes_logged += self._full_rate.block(inst.block_channel, inst.names, first_step, strided)
        if inst.view_channel is not None:
            self._write_samples(inst, first_step, strided)

    def _error_samples(self, errors: _Instance, first_step: int, e_q: np.ndarray, e_u: np.ndarray) -> None:
        self._write_samples(errors, first_step, _Strided(np.column_stack([e_q, e_u])))

    def _message(self, channel: int, topic: str, log_time: int, data: bytes, publish_time: int) -> None:
        self._full_rate.message(channel, log_time, publish_time, data)
        for tap in self._taps:
            tap.message(topic, log_time, data)

    def _write_samples(self, inst: _Instance, first_step: int, values: _Strided) -> None:
        rows = inst.view_rows(first_step, values)
        if rows.size:
            self._samples.samples(inst.view_channel, first_step, rows, inst.rows_pointer, values, self._taps,
                                  self._topics[inst.view_channel])

    def defer(self, call, *args) -> None:
        """Run ``call(*args)`` on the writer thread, after everything handed over before it. What it logs
        through this writer is written there and then (a master's flush: its blocks, errors and events, in
        their order). Its arguments must not change until it has run (:meth:`wait`). The time it takes here,
        waiting for the writer thread if that is behind, counts in :attr:`seconds`."""
        started = time.perf_counter()
        self._submit(call, *args)
        self._hand_over()
        self.seconds += time.perf_counter() - started

    def wait(self) -> None:
        """Wait until every call handed over is done (what a deferred call updates is then final); re-raise
        the writer thread's error."""
        self._join()

    def _on_thread(self) -> bool:
        return self._thread is not None and threading.current_thread() is self._thread

    def _submit(self, call, *args) -> None:
        """Hand a call to the writer thread (started with the first one), in batches: the thread then takes
        the GIL once per batch. On the writer thread (a deferred call), the call is made at once."""
        if self._on_thread():
            call(*args)
            return
        if self._thread_error is not None:
            raise self._thread_error
        self._batch.append((call, args))
        if len(self._batch) >= _BATCH:
            self._hand_over()

    def _hand_over(self) -> None:
        if not self._batch:
            return
        if self._thread is None:
            self._thread = threading.Thread(target=self._drain, name=f"syncobs-mcap-{self.path.name}", daemon=True)
            self._thread.start()
        batch, self._batch = self._batch, []
        self._queue.put(batch)

    def _drain(self) -> None:
        while True:
            batch = self._queue.get()
            if batch is None:
                return
            if self._thread_error is None:
                try:
                    for call, args in batch:
                        call(*args)
                except BaseException as exc:  # noqa: BLE001 - re-raised on the caller's thread
                    self._thread_error = exc

    def _join(self) -> None:
        """Wait until everything handed over is written; re-raise the writer thread's error."""
        self._hand_over()
        if self._thread is not None:
            self._queue.put(None)
            self._thread.join()
            self._thread = None
        if self._thread_error is not None:
            raise self._thread_error

    def _run_metadata(self, metadata: dict[str, str]) -> dict[str, str]:
        return {**{k: str(v) for k, v in metadata.items()}, "log_time_origin_ns": str(self.origin_ns - _ns(self.t0))}

    def write_start(self, metadata: dict[str, str]) -> None:
        """The ``syncobs.start`` metadata record: what the run is, for a log killed before :meth:`close`."""
        self._join()
        self._writer.add_metadata(START_METADATA_NAME, self._run_metadata(metadata))

    def attach(self, name: str, data: bytes, media_type: str = "application/octet-stream") -> None:
        """An attachment (the scenario file, a modelDescription.xml)."""
        self._join()
        now = time.time_ns()
        self._writer.add_attachment(create_time=now, log_time=now, name=name, media_type=media_type, data=data)

    def close(self, metadata: dict[str, str]) -> None:
        """Write the ``syncobs`` metadata record and finalize the file (idempotent)."""
        if self._closed:
            return
        self._closed = True
        started = time.perf_counter()
        try:
            self._join()
            self._samples.flush()
            self._full_rate.flush()
            self.seconds += time.perf_counter() - started
            self._writer.add_metadata(METADATA_NAME, self._run_metadata(metadata))
            self._writer.finish()
            self._file.flush()
            os.fsync(self._file.fileno())
        finally:
            self._file.close()
            self._free_chunks()
        os.replace(self.part, self.path)

    def abort(self) -> None:
        """Drop the file (a measurement that could not be written whole): nothing is renamed into place."""
        if self._closed:
            return
        self._closed = True
        try:
            if self._thread is not None:
                self._queue.put(None)
                self._thread.join()
        finally:
            self._file.close()
            self._free_chunks()
            self.part.unlink(missing_ok=True)

    def _free_chunks(self) -> None:
        self._samples.free()
        self._full_rate.free()
