"""Boundary checks shared by the plant, the observer and the metrics, and by everything that reads an
input file (measurements, models, scenarios, sweeps, run logs)."""

from __future__ import annotations

import stat
import tomllib
from pathlib import Path

import numpy as np

from .exceptions import InputFileError, ParameterRangeError, ShapeError

__all__ = ["as_samples", "as_chi", "as_positive", "as_collision_inputs", "input_file", "load_toml"]


def as_samples(name: str, value, width: int, length: int | None = None) -> np.ndarray:
    """A finite float array of shape (N, width); a 1-D array is taken as one column when width is 1."""
    a = np.asarray(value, dtype=float)
    if a.ndim == 1 and width == 1:
        a = a[:, None]
    if a.ndim != 2 or a.shape[1] != width:
        raise ShapeError(f"{name} has shape {a.shape}, expected (N, {width})")
    if length is not None and a.shape[0] != length:
        raise ShapeError(f"{name} has {a.shape[0]} samples, expected {length}")
    if a.shape[0] < 1:
        raise ShapeError(f"{name} holds no samples")
    if not np.all(np.isfinite(a)):
        k = int(np.flatnonzero(~np.all(np.isfinite(a), axis=1))[0])
        raise ShapeError(f"{name} has a non-finite value at sample {k}")
    return np.ascontiguousarray(a)


def as_chi(value, width: int, length: int) -> np.ndarray:
    """The contact signal χ as a float array of 0.0/1.0, shape (N, width)."""
    a = as_samples("chi", value, width, length)
    bad = (a != 0.0) & (a != 1.0)
    if np.any(bad):
        k, i = np.argwhere(bad)[0]
        raise ShapeError(f"chi must be 0 or 1; sample {k}, contact {i} holds {a[k, i]}")
    return a


def as_positive(name: str, value) -> float:
    """A positive finite float."""
    v = float(value)
    if not (v > 0.0 and np.isfinite(v)):
        raise ParameterRangeError(f"{name} = {value} must be positive and finite")
    return v


def as_collision_inputs(collisions, t_collision, width: int, length: int):
    """The observer's optional collision inputs (DESIGN §3): the onset counter as floats (N, width), and with
    it the onset times (N, width; negative: none). Either may be None; the times only with the counter."""
    if collisions is None:
        return None, None
    counts = as_samples("collisions", collisions, width, length)
    if t_collision is None:
        return counts, None
    tc = np.asarray(t_collision, dtype=float)
    tc = tc[:, None] if tc.ndim == 1 and width == 1 else tc
    if tc.shape != (length, width):
        raise ShapeError(f"t_collision has shape {tc.shape}, expected ({length}, {width})")
    return counts, np.ascontiguousarray(tc)


def _kind(mode: int) -> str:
    if stat.S_ISFIFO(mode):
        return "a named pipe"
    if stat.S_ISSOCK(mode):
        return "a socket"
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        return "a device"
    return "a special file"


def input_file(path, what: str = "input file", error: type[ValueError] = InputFileError) -> Path:
    """The path of an input that is a regular file (after symbolic links), checked without opening it:
    a named pipe, a device or a socket would block the reader or feed it endless data.

    Raises
    ------
    error (default InputFileError)
        Missing, a directory, or not a regular file: one line naming the path and what it is.
    """
    p = Path(path)
    try:
        mode = p.stat().st_mode
    except FileNotFoundError:
        raise error(f"{p}: no such {what}") from None
    except OSError as exc:
        raise error(f"{p}: cannot open the {what}: {exc.strerror}") from None
    if stat.S_ISDIR(mode):
        raise error(f"{p}: is a directory, not a {what}")
    if not stat.S_ISREG(mode):
        raise error(f"{p}: is {_kind(mode)}, not a regular {what}")
    return p


def load_toml(path, what: str, error: type[ValueError]) -> tuple[dict, str]:
    """The document and the text of a TOML input file (:func:`input_file` first).

    Raises
    ------
    error
        Not a regular file, not UTF-8, not valid TOML, or nested too deeply for the parser (tomllib
        recurses once per level of arrays and inline tables): one line naming the file.
    """
    p = input_file(path, what, error)
    try:
        text = p.read_bytes().decode("utf-8")
    except UnicodeDecodeError as exc:
        raise error(f"{p}: not UTF-8 text (byte {exc.start}); a TOML file is UTF-8") from None
    try:
        return tomllib.loads(text), text
    except tomllib.TOMLDecodeError as exc:
        raise error(f"{p}: not valid TOML: {exc}") from None
    except RecursionError:
        raise error(f"{p}: arrays or inline tables nested too deeply to read as TOML") from None
