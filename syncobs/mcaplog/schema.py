"""Protobuf schemas of the run log (docs/design.md §9), and encoders and decoders for them.

Two kinds of message, each with a real schema (a serialized
``FileDescriptorSet``) so that Foxglove and generic readers decode them
without our code:

``syncobs.Block`` (topic ``/<instance>/block``)
    One message per block of steps, lossless:
    ``instance`` (1), ``first_step`` (2), ``step`` (3, s), ``t`` (4, packed
    doubles, s) and ``signals`` (5, repeated ``syncobs.Signal`` with ``name`` (1)
    and packed double ``values`` (2)).
``syncobs.<Name>`` per-sample messages (topics ``/<instance>/view`` and ``/error/<instance>``)
    One double field per variable, field 1 being ``t``; variable names are
    sanitized for plot paths (``q[1]`` → ``q_1``).
``syncobs.Event`` (topic ``/events``)
    One message per detected collision or plant impact: ``t`` (1, s), ``instance`` (2),
    ``kind`` (3: ``collision`` or ``impact``), ``contact`` (4, 1-based), ``g_pre`` (5, m; NaN
    for an impact), ``jumped`` (6), ``sample`` (7, the step index k of t = t0 + k h).
``syncobs.Health`` (topic ``/health``)
    What an observer's health outputs did, from its logged ``synchronized``, ``rejected[i]`` and
    ``stamps_dropped[i]``: one message at the first sample (the state it starts in), at every change of
    ``synchronized``, per onset the gate rejected and per time stamp dropped. ``t`` (1, s), ``instance`` (2),
    ``kind`` (3, :data:`HEALTH_KINDS`: ``warm-up``, ``synchronized``, ``lost``, ``rejected``,
    ``stamp_dropped``), ``contact`` (4, 1-based; 0 for a state), ``sample`` (5, k of t = t0 + k h: the
    communication point at which the FMU output it), ``synchronized`` (6, the output at that sample), ``count``
    (7, the contact's rejections or dropped stamps so far; 0 for a state), ``g_pre`` (8, m: the rejected onset's
    pre-jump gap, ``rejected_g_pre[i]``; NaN where none is logged or for the other kinds), ``reason`` (9, a
    sentence: why, with the bound in force).

The run log's blocks and per-sample messages are encoded by the native core as it builds the chunks
(``so_block_record``, ``so_sample_records`` of syncobs/native/blockenc.c, without the GIL);
:func:`encode_block` here writes the same bytes, field by field, for a block handed to mcap directly.
"""

from __future__ import annotations

import re

import numpy as np
from google.protobuf import descriptor_pb2

__all__ = ["BLOCK_SCHEMA_NAME", "EVENT_SCHEMA_NAME", "EVENTS_TOPIC", "HEALTH_SCHEMA_NAME", "HEALTH_TOPIC",
           "HEALTH_STATES", "HEALTH_KINDS", "block_schema", "encode_block", "decode_block",
           "sample_schema", "field_name", "event_schema", "encode_event", "decode_event",
           "health_schema", "encode_health", "decode_health"]

BLOCK_SCHEMA_NAME = "syncobs.Block"
EVENT_SCHEMA_NAME = "syncobs.Event"
EVENTS_TOPIC = "/events"
HEALTH_SCHEMA_NAME = "syncobs.Health"
HEALTH_TOPIC = "/health"


def _varint(value: int) -> bytes:
    out = bytearray()
    while True:
        byte = value & 0x7F
        value >>= 7
        if value:
            out.append(byte | 0x80)
        else:
            out.append(byte)
            return bytes(out)


def _read_varint(buf: memoryview, pos: int) -> tuple[int, int]:
    shift = 0
    result = 0
    while True:
        b = buf[pos]
        pos += 1
        result |= (b & 0x7F) << shift
        if not b & 0x80:
            return result, pos
        shift += 7


def field_name(variable: str) -> str:
    """A protobuf field name for an FMI variable name: ``q[1]`` → ``q_1``, ``M[1,2]`` → ``M_1_2``."""
    name = re.sub(r"[^0-9A-Za-z_]+", "_", variable).strip("_")
    return name if name and not name[0].isdigit() else f"v_{name}"


def _file_set(file_proto: descriptor_pb2.FileDescriptorProto) -> bytes:
    fds = descriptor_pb2.FileDescriptorSet()
    fds.file.append(file_proto)
    return fds.SerializeToString()


def block_schema() -> bytes:
    """The ``FileDescriptorSet`` of ``syncobs.Block`` and ``syncobs.Signal``."""
    F = descriptor_pb2.FieldDescriptorProto
    fp = descriptor_pb2.FileDescriptorProto(name="syncobs_block.proto", package="syncobs", syntax="proto3")
    sig = fp.message_type.add(name="Signal")
    sig.field.add(name="name", number=1, type=F.TYPE_STRING, label=F.LABEL_OPTIONAL)
    sig.field.add(name="values", number=2, type=F.TYPE_DOUBLE, label=F.LABEL_REPEATED)
    blk = fp.message_type.add(name="Block")
    blk.field.add(name="instance", number=1, type=F.TYPE_STRING, label=F.LABEL_OPTIONAL)
    blk.field.add(name="first_step", number=2, type=F.TYPE_UINT64, label=F.LABEL_OPTIONAL)
    blk.field.add(name="step", number=3, type=F.TYPE_DOUBLE, label=F.LABEL_OPTIONAL)
    blk.field.add(name="t", number=4, type=F.TYPE_DOUBLE, label=F.LABEL_REPEATED)
    blk.field.add(name="signals", number=5, type=F.TYPE_MESSAGE, label=F.LABEL_REPEATED,
                  type_name=".syncobs.Signal")
    return _file_set(fp)


def _length_delimited(tag: int, payload: bytes) -> bytes:
    return bytes([tag]) + _varint(len(payload)) + payload


def encode_block(instance: str, first_step: int, step: float, t: np.ndarray, names: list[str],
                 values: np.ndarray) -> bytes:
    """A ``syncobs.Block``: ``t`` of shape (N,), ``values`` of shape (N, len(names)) float64."""
    parts = [_length_delimited(0x0A, instance.encode()), b"\x10" + _varint(int(first_step)),
             b"\x19" + np.float64(step).tobytes(), _length_delimited(0x22, np.ascontiguousarray(t, "<f8").tobytes())]
    for j, name in enumerate(names):
        signal = (_length_delimited(0x0A, name.encode())
                  + _length_delimited(0x12, np.ascontiguousarray(values[:, j], "<f8").tobytes()))
        parts.append(_length_delimited(0x2A, signal))
    return b"".join(parts)


def _signal_as_encoded(chunk: memoryview) -> tuple[str, np.ndarray] | None:
    """A ``syncobs.Signal`` laid out as :func:`encode_block` writes it (name of < 128 bytes, then the
    values), read without the general field loop; None for any other layout."""
    n = len(chunk)
    if n < 3 or chunk[0] != 0x0A or chunk[1] >= 0x80:
        return None
    end = 2 + chunk[1]
    if end >= n or chunk[end] != 0x12:
        return None
    length, pos = _read_varint(chunk, end + 1)
    if pos + length != n or length % 8:
        return None
    return bytes(chunk[2:end]).decode(), np.frombuffer(chunk[pos:], "<f8")


def decode_block(data: bytes) -> tuple[str, int, float, np.ndarray, dict[str, np.ndarray]]:
    """Inverse of :func:`encode_block` for our own messages: ``(instance, first_step, step, t, signals)``."""
    buf = memoryview(data)
    pos = 0
    instance, first_step, step, t = "", 0, 0.0, np.zeros(0)
    signals: dict[str, np.ndarray] = {}
    while pos < len(buf):
        key, pos = _read_varint(buf, pos)
        field, wire = key >> 3, key & 7
        if wire == 0:
            value, pos = _read_varint(buf, pos)
            if field == 2:
                first_step = value
        elif wire == 1:
            if field == 3:
                step = float(np.frombuffer(buf[pos:pos + 8], "<f8")[0])
            pos += 8
        elif wire == 2:
            length, pos = _read_varint(buf, pos)
            chunk = buf[pos:pos + length]
            pos += length
            if field == 1:
                instance = bytes(chunk).decode()
            elif field == 4:
                t = np.frombuffer(chunk, "<f8")
            elif field == 5:
                signal = _signal_as_encoded(chunk)
                if signal is not None:
                    signals[signal[0]] = signal[1]
                    continue
                name, values, p = "", np.zeros(0), 0
                while p < len(chunk):
                    k2, p = _read_varint(chunk, p)
                    l2, p = _read_varint(chunk, p)
                    if k2 >> 3 == 1:
                        name = bytes(chunk[p:p + l2]).decode()
                    else:
                        values = np.frombuffer(chunk[p:p + l2], "<f8")
                    p += l2
                signals[name] = values
        else:
            raise ValueError(f"unexpected wire type {wire} in a syncobs.Block")
    return instance, first_step, step, t, signals


def sample_schema(message: str, variables: list[str]) -> bytes:
    """``FileDescriptorSet`` of a per-sample message ``syncobs.<message>`` with ``t`` and one double per variable."""
    F = descriptor_pb2.FieldDescriptorProto
    fp = descriptor_pb2.FileDescriptorProto(name=f"syncobs_{message}.proto", package="syncobs", syntax="proto3")
    msg = fp.message_type.add(name=message)
    for number, name in enumerate(["t"] + [field_name(v) for v in variables], start=1):
        msg.field.add(name=name, number=number, type=F.TYPE_DOUBLE, label=F.LABEL_OPTIONAL)
    return _file_set(fp)


_PROTO_TYPES = {"double": descriptor_pb2.FieldDescriptorProto.TYPE_DOUBLE,
                "string": descriptor_pb2.FieldDescriptorProto.TYPE_STRING,
                "uint32": descriptor_pb2.FieldDescriptorProto.TYPE_UINT32,
                "uint64": descriptor_pb2.FieldDescriptorProto.TYPE_UINT64,
                "bool": descriptor_pb2.FieldDescriptorProto.TYPE_BOOL}


class _FlatMessage:
    """A protobuf message of scalar fields numbered 1, 2, … in order (``(name, type)``, type one of
    double, string, uint32, uint64, bool): its schema, and an encoder that writes every field, zeros included."""

    def __init__(self, name: str, fields: tuple[tuple[str, str], ...]) -> None:
        self.name, self.fields = name, fields
        self.names = tuple(f for f, _ in fields)

    def schema(self) -> bytes:
        F = descriptor_pb2.FieldDescriptorProto
        fp = descriptor_pb2.FileDescriptorProto(name=f"syncobs_{self.name.lower()}.proto", package="syncobs",
                                                syntax="proto3")
        msg = fp.message_type.add(name=self.name)
        for number, (name, type_) in enumerate(self.fields, start=1):
            msg.field.add(name=name, number=number, type=_PROTO_TYPES[type_], label=F.LABEL_OPTIONAL)
        return _file_set(fp)

    def encode(self, *values) -> bytes:
        parts = []
        for number, ((_, type_), value) in enumerate(zip(self.fields, values, strict=True), start=1):
            if type_ == "double":
                parts.append(bytes([number << 3 | 1]) + np.float64(value).tobytes())
            elif type_ == "string":
                parts.append(_length_delimited(number << 3 | 2, str(value).encode()))
            else:
                parts.append(bytes([number << 3]) + _varint(int(value)))
        return b"".join(parts)

    def decode(self, data: bytes) -> dict:
        """A dict of the fields (zeros for the absent ones)."""
        out: dict = {name: {"double": 0.0, "string": ""}.get(type_, False if type_ == "bool" else 0)
                     for name, type_ in self.fields}
        buf = memoryview(data)
        pos = 0
        while pos < len(buf):
            key, pos = _read_varint(buf, pos)
            name, type_ = self.fields[(key >> 3) - 1]
            wire = key & 7
            if wire == 0:
                value, pos = _read_varint(buf, pos)
                out[name] = bool(value) if type_ == "bool" else value
            elif wire == 1:
                out[name] = float(np.frombuffer(buf[pos:pos + 8], "<f8")[0])
                pos += 8
            elif wire == 2:
                length, pos = _read_varint(buf, pos)
                out[name] = bytes(buf[pos:pos + length]).decode()
                pos += length
            else:
                raise ValueError(f"unexpected wire type {wire} in a syncobs.{self.name}")
        return out


_EVENT = _FlatMessage("Event", (("t", "double"), ("instance", "string"), ("kind", "string"), ("contact", "uint32"),
                                ("g_pre", "double"), ("jumped", "bool"), ("sample", "uint64")))
_HEALTH = _FlatMessage("Health", (("t", "double"), ("instance", "string"), ("kind", "string"), ("contact", "uint32"),
                                  ("sample", "uint64"), ("synchronized", "bool"), ("count", "uint64"),
                                  ("g_pre", "double"), ("reason", "string")))
HEALTH_STATES = ("warm-up", "synchronized", "lost")
HEALTH_KINDS = HEALTH_STATES + ("rejected", "stamp_dropped")
"""The ``kind`` of a ``syncobs.Health`` message: a state the observer's ``synchronized`` output entered
(:data:`HEALTH_STATES`: ``warm-up``, not yet synchronized; ``synchronized``; ``lost``, not synchronized after having
been), an onset the gate rejected, a time stamp dropped as later than ``stamp_latency``."""


def event_schema() -> bytes:
    """The ``FileDescriptorSet`` of ``syncobs.Event``."""
    return _EVENT.schema()


def encode_event(t: float, instance: str, kind: str, contact: int, g_pre: float, jumped: bool, sample: int) -> bytes:
    """A ``syncobs.Event`` (every field written, zeros included)."""
    return _EVENT.encode(t, instance, kind, contact, g_pre, bool(jumped), sample)


def decode_event(data: bytes) -> dict:
    """Inverse of :func:`encode_event`: a dict with the fields of ``syncobs.Event``."""
    return _EVENT.decode(data)


def health_schema() -> bytes:
    """The ``FileDescriptorSet`` of ``syncobs.Health``."""
    return _HEALTH.schema()


def encode_health(t: float, instance: str, kind: str, contact: int, sample: int, synchronized: bool, count: int,
                  g_pre: float, reason: str) -> bytes:
    """A ``syncobs.Health`` (every field written, zeros included)."""
    return _HEALTH.encode(t, instance, kind, contact, sample, bool(synchronized), count, g_pre, reason)


def decode_health(data: bytes) -> dict:
    """Inverse of :func:`encode_health`: a dict with the fields of ``syncobs.Health``."""
    return _HEALTH.decode(data)
