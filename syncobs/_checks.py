"""Boundary checks shared by the plant, the observer and the metrics."""

from __future__ import annotations

import numpy as np

from .exceptions import ParameterRangeError, ShapeError

__all__ = ["as_samples", "as_chi", "as_positive", "as_collision_inputs"]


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
