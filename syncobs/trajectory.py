"""A sampled trajectory of a plant or an observer: plain numpy arrays."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["Trajectory", "sample_times"]


def sample_times(n_samples: int, h: float, t0: float = 0.0) -> np.ndarray:
    """``t_k = t0 + k h`` for ``k = 0 … n_samples − 1`` (from the integer counter, never ``t += h``)."""
    return t0 + np.arange(n_samples) * h


@dataclass(frozen=True, eq=False)
class Trajectory:
    """States at the samples ``t_k = t0 + k h``.

    Attributes
    ----------
    t : ndarray, shape (N,)
        Sample times, s.
    q, u : ndarray, shape (N, n)
        Generalized positions (m) and velocities (m/s) at ``t_k`` (before any
        position jump made at ``t_k``).
    g : ndarray, shape (N, m)
        Contact distances ``g(q_k)``, m.
    chi : ndarray, shape (N, m), int8
        Contacts closed at ``t_k``: the plant's contact signal, or the observer's input.
    F : ndarray, shape (N, r)
        Inputs, N.
    g_pre : ndarray, shape (N, m)
        Observer only: the pre-jump contact distance of the latest collision up to ``t_k`` (NaN before any).
    impacts : ndarray, shape (N, m), int64
        Collisions (rising edges of chi) up to and including ``t_k``.
    collisions : ndarray, structured
        Observer only: one row per detected collision with fields ``k`` (sample),
        ``contact``, ``t`` (s), ``g_pre`` (m), ``jumped`` (bool).
    t_impact : ndarray, shape (N, m)
        Plants only: the time of each contact's latest impact up to ``t_k``, located inside its
        step (NaN before one), s.
    onsets : ndarray, shape (N, m), int64
        Plants only: the impacts located up to ``t_k``; with ``t_impact`` what a DAQ's counter and
        edge-capture channels record at ``t_k``.
    unconverged_steps : int
        Steps whose contact problem missed the solver tolerance.
    stamps_dropped : ndarray, shape (m,), int64
        Observer only: per contact, the time stamps that came later than the declared ``stamp_latency``
        (counted, not applied).
    rejected : ndarray, shape (m,), int64
        Observer only: per contact, the onsets the onset gate rejected (docs/design.md §3).
    rejections : ndarray, structured
        Observer only: one row per rejected onset with fields ``k``, ``contact``, ``t`` (s), ``g_pre``
        (its predicted gap, m) and ``gate`` (the gate it exceeded, m).
    synchronized : ndarray, shape (N,), bool
        Observer only: the synchronization signal at ``t_k`` (after its collisions).
    gate : ndarray, shape (N, m)
        Observer only: the gate in force at ``t_k`` (after its collisions), m; inf while it does not act.
    label : str
    """

    t: np.ndarray
    q: np.ndarray
    u: np.ndarray
    g: np.ndarray
    chi: np.ndarray
    F: np.ndarray
    g_pre: np.ndarray | None = None
    impacts: np.ndarray | None = None
    collisions: np.ndarray | None = None
    t_impact: np.ndarray | None = None
    onsets: np.ndarray | None = None
    unconverged_steps: int = 0
    stamps_dropped: np.ndarray | None = None
    rejected: np.ndarray | None = None
    rejections: np.ndarray | None = None
    synchronized: np.ndarray | None = None
    gate: np.ndarray | None = None
    label: str = ""
    meta: dict = field(default_factory=dict)

    @property
    def h(self) -> float:
        """Sample period, s."""
        return float(self.t[1] - self.t[0]) if self.t.size > 1 else float("nan")

    def __len__(self) -> int:
        return int(self.t.shape[0])

    @property
    def x(self) -> np.ndarray:
        """The state ``(q, u)`` stacked, shape (N, 2n)."""
        return np.hstack([self.q, self.u])
