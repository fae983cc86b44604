"""Boundary checks shared by the plant, the observer, the metrics and the native core's bindings, and by
everything that reads an input file (measurements, models, scenarios, sweeps, run logs)."""

from __future__ import annotations

import math
import stat
import tomllib
from pathlib import Path

import numpy as np

from .exceptions import InputFileError, NativeArrayError, ParameterRangeError, ShapeError

__all__ = ["as_native", "as_samples", "as_chi", "as_positive", "as_nonnegative", "as_collision_inputs",
           "refuse_lone_onset_times", "input_file", "load_toml"]


def _describe(value) -> str:
    if isinstance(value, np.ndarray):
        layout = "" if value.flags.c_contiguous else "non-contiguous "
        return f"a {layout}{value.dtype} array of shape {value.shape}"
    return f"a {type(value).__name__}"


def _ints_fit(a: np.ndarray, dtype: np.dtype) -> bool:
    """Integers (or booleans) whose values all fit in the integer type ``dtype``."""
    if dtype.kind not in "iu" or a.dtype.kind not in "biu":
        return False
    info = np.iinfo(dtype)
    return a.size == 0 or (int(a.min()) >= info.min and int(a.max()) <= info.max)


def as_native(name: str, value, shape: tuple[int | str, ...], dtype=np.float64, *, finite: bool = False,
              in_place: bool = False) -> np.ndarray:
    """``value`` as the native core reads it: a C-contiguous array of ``dtype`` and ``shape``.

    Parameters
    ----------
    name : str
        The argument, as the messages name it.
    value : array_like
    shape : tuple of int or str
        The expected shape; a str names an axis of any length of at least 1 (``"N"``).
        A 1-D value is read as one column where two axes are expected and the second is 1 or free.
    dtype : numpy dtype
        What the core reads. Another element type is converted when numpy casts it safely (bool or int
        to float, float32 to float64) or, to an integer type, when it holds integers that fit; any other
        (float to int, complex, str, object) is refused.
    finite : bool
        Refuse NaN and infinite entries.
    in_place : bool
        The core writes into the array: it must already be a C-contiguous, aligned, writeable ndarray of
        ``dtype`` (a converted copy would lose what the core writes).

    Raises
    ------
    ShapeError
        A shape other than ``shape``, an empty free axis, or (``finite``) a non-finite entry.
    NativeArrayError
        An element type without a lossless conversion to ``dtype``; for ``in_place``, any array that
        would need a copy.
    """
    dtype = np.dtype(dtype)
    if in_place:
        if not (isinstance(value, np.ndarray) and value.dtype == dtype and value.flags.c_contiguous
                and value.flags.aligned and value.flags.writeable):
            raise NativeArrayError(f"{name} is written in place: it must be a C-contiguous, writeable {dtype} "
                                   f"array, got {_describe(value)}")
        a = value
    else:
        try:
            a = np.asarray(value)
        except (TypeError, ValueError) as exc:
            raise ShapeError(f"{name} is not an array of numbers ({exc})") from None
        if a.dtype != dtype and not np.can_cast(a.dtype, dtype, casting="safe") and not _ints_fit(a, dtype):
            raise NativeArrayError(f"{name} has element type {a.dtype}, which does not convert losslessly to {dtype}")
        if a.ndim == 1 and len(shape) == 2 and (shape[1] == 1 or isinstance(shape[1], str)):
            a = a[:, None]
    if a.ndim != len(shape) or any(not isinstance(want, str) and got != want for got, want in zip(a.shape, shape)):
        expected = ", ".join(str(want) for want in shape)
        raise ShapeError(f"{name} has shape {a.shape}, expected ({expected}{',' if len(shape) == 1 else ''})")
    for axis, (got, want) in enumerate(zip(a.shape, shape)):
        if isinstance(want, str) and got == 0:
            raise ShapeError(f"{name} is empty: it needs at least one row" if axis == 0 else
                             f"{name} has shape {a.shape}: its axis {axis} ({want}) is empty")
    a = np.ascontiguousarray(a, dtype=dtype)
    if finite and not np.all(np.isfinite(a)):
        k = int(np.flatnonzero(~np.isfinite(a.reshape(a.shape[0] if a.ndim else 1, -1)).all(axis=1))[0])
        raise ShapeError(f"{name} has a non-finite value at sample {k}")
    return a


def as_samples(name: str, value, width: int, length: int | None = None) -> np.ndarray:
    """A finite float array of shape (N, width); a 1-D array is taken as one column when width is 1."""
    a = as_native(name, value, ("N", width), finite=True)
    if length is not None and a.shape[0] != length:
        raise ShapeError(f"{name} has {a.shape[0]} samples, expected {length}")
    return a


def as_chi(value, width: int, length: int) -> np.ndarray:
    """The contact signal χ as a float array of 0.0/1.0, shape (N, width)."""
    a = as_native("chi", value, ("N", width))
    if a.shape[0] != length:
        raise ShapeError(f"chi has {a.shape[0]} samples, expected {length}")
    good = (a == 0.0) | (a == 1.0)   # false for NaN too: one pass checks both
    if not good.all():
        k, i = np.argwhere(~good)[0]
        if not np.isfinite(a[k, i]):
            raise ShapeError(f"chi has a non-finite value at sample {k}")
        raise ShapeError(f"chi must be 0 or 1; sample {k}, contact {i} holds {a[k, i]}")
    return a


def as_positive(name: str, value) -> float:
    """A positive finite float."""
    v = float(value)
    if not (v > 0.0 and np.isfinite(v)):
        raise ParameterRangeError(f"{name} = {value} must be positive and finite")
    return v


def as_nonnegative(name: str, value) -> float:
    """``value``, unchanged, if it is a finite number ≥ 0."""
    if not (math.isfinite(value) and value >= 0.0):
        raise ParameterRangeError(f"{name} = {value} must be finite and ≥ 0")
    return value


def refuse_lone_onset_times(collisions, t_collision) -> None:
    """Onset times belong to an onset counter: alone they would be ignored, so they are refused."""
    if collisions is None and t_collision is not None:
        raise ShapeError("t_collision was given without collisions, the onset counter it belongs to")


def as_collision_inputs(collisions, t_collision, width: int, length: int):
    """The observer's optional collision inputs (docs/design.md §3): the onset counter as floats (N, width), and with
    it the onset times (N, width; negative: none). Either may be None; the times only with the counter (alone
    they are refused, not ignored)."""
    refuse_lone_onset_times(collisions, t_collision)
    if collisions is None:
        return None, None
    counts = as_samples("collisions", collisions, width, length)
    if t_collision is None:
        return counts, None
    return counts, as_native("t_collision", t_collision, (length, width))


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
