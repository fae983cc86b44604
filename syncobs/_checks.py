"""Boundary checks shared by the plant, the observer, the metrics and the native core's bindings."""

from __future__ import annotations

import numpy as np

from .exceptions import NativeArrayError, ParameterRangeError, ShapeError

__all__ = ["as_native", "as_samples", "as_chi", "as_positive", "as_collision_inputs", "refuse_lone_onset_times"]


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


def refuse_lone_onset_times(collisions, t_collision) -> None:
    """Onset times belong to an onset counter: alone they would be ignored, so they are refused."""
    if collisions is None and t_collision is not None:
        raise ShapeError("t_collision was given without collisions, the onset counter it belongs to")


def as_collision_inputs(collisions, t_collision, width: int, length: int):
    """The observer's optional collision inputs (DESIGN §3): the onset counter as floats (N, width), and with
    it the onset times (N, width; negative: none). Either may be None; the times only with the counter (alone
    they are refused, not ignored)."""
    refuse_lone_onset_times(collisions, t_collision)
    if collisions is None:
        return None, None
    counts = as_samples("collisions", collisions, width, length)
    if t_collision is None:
        return counts, None
    return counts, as_native("t_collision", t_collision, (length, width))
