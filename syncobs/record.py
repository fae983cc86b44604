"""The measured record (docs/design.md §8) as arrays: what the measurement files hold, below both
the CSV (:mod:`syncobs.measurement`) and the MCAP (:mod:`syncobs.mcaplog.measurement`) formats."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Measurement"]


@dataclass(frozen=True, eq=False)
class Measurement:
    """A measured record.

    Attributes
    ----------
    t : ndarray, shape (N,)
        Sample times, s, uniformly spaced.
    F : ndarray, shape (N, r)
        Measured inputs, N.
    chi : ndarray, shape (N, m), int8
        Measured contact signal.
    q, u : ndarray, shape (N, n), or None
        Measured positions (m) and velocities (m/s), if any.
    collisions : ndarray of int64, shape (N, m), or None
        Count of contact onsets up to t (a DAQ's counter channel), if measured.
    t_collision : ndarray, shape (N, m), or None
        Time of the latest onset at or before t, s, if measured.
    """

    t: np.ndarray
    F: np.ndarray
    chi: np.ndarray
    q: np.ndarray | None = None
    u: np.ndarray | None = None
    collisions: np.ndarray | None = None
    t_collision: np.ndarray | None = None

    @property
    def h(self) -> float:
        """Sample period, s."""
        return float((self.t[-1] - self.t[0]) / (len(self.t) - 1)) if len(self.t) > 1 else float("nan")

    def __len__(self) -> int:
        return int(self.t.shape[0])

    def window(self, start: float, stop: float) -> Measurement:
        """The samples with ``start ≤ t ≤ stop``."""
        sel = (self.t >= start) & (self.t <= stop)
        pick = lambda a: None if a is None else a[sel]  # noqa: E731
        return Measurement(self.t[sel], self.F[sel], self.chi[sel], pick(self.q), pick(self.u),
                           pick(self.collisions), pick(self.t_collision))
