"""The MCAP run log of docs/design.md §9: writer, reader and the protobuf schemas."""

from .reader import Run, describe, read_run
from .writer import RunWriter

__all__ = ["RunWriter", "Run", "read_run", "describe"]
