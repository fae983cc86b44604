"""Error measures of DESIGN §6 for an estimate ``x̂ = (q̂, û)`` against the measured ``x = (q, u)``.

- The paper measure: ``e_q% = 100 · mean_k ‖q̂_k − q_k‖₂ / max_k ‖q_k‖₂``, likewise e_u%.
- The Euclidean error signals ``‖q̂ − q‖₂(t)``, ``‖û − u‖₂(t)`` (the paper's Fig. 5).
- A peaking-free measure in the spirit of Biemond et al. (IEEE TAC 2013):
  ``d_k = min(‖x̂_k − x_k‖_E, ‖x̂_k − J(x_k)‖_E, ‖J(x̂_k) − x_k‖_E)`` with the
  energy norm ``‖x‖_E = √(uᵀMu + qᵀKq)`` and the velocity reset map
  ``J(x) = (q, u + M⁻¹W_A G_AA⁻¹ (γ⁺ − γ)_A)``, ``γ⁺ = −ε γ``, over the contacts
  A that are approaching (γ < 0) and within ``window`` seconds of closing
  (``g ≤ window · |γ|``). Away from impacts J is the identity and d is the plain
  energy-norm error; an impact a sample early or late no longer shows as a spike.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._checks import as_samples
from .exceptions import ParameterRangeError, ShapeError
from .model import VibroImpactSystem

__all__ = [
    "paper_errors",
    "euclidean_errors",
    "energy_norm",
    "reset_map",
    "peaking_free_error",
    "ErrorSummary",
    "summarize",
    "DEFAULT_IMPACT_WINDOW",
]

DEFAULT_IMPACT_WINDOW = 1e-3
"""Time to contact within which the reset map J acts, s."""


def _pair(q_hat, u_hat, q, u) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    q = np.asarray(q, dtype=float)
    n = 1 if q.ndim == 1 else q.shape[1]
    q = as_samples("q", q, n)
    N = q.shape[0]
    return (as_samples("q_hat", q_hat, n, N), as_samples("u_hat", u_hat, n, N), q, as_samples("u", u, n, N))


def paper_errors(q_hat, u_hat, q, u) -> tuple[float, float]:
    """The paper's measure, %.

    Parameters
    ----------
    q_hat, u_hat : array_like, shape (N, n)
        Estimate, m and m/s.
    q, u : array_like, shape (N, n)
        Measurement, m and m/s.

    Returns
    -------
    (e_q, e_u) : (float, float)
        ``100 · mean_k ‖q̂_k − q_k‖₂ / max_k ‖q_k‖₂`` and the same for u, %.
    """
    q_hat, u_hat, q, u = _pair(q_hat, u_hat, q, u)
    qmax = np.max(np.linalg.norm(q, axis=1))
    umax = np.max(np.linalg.norm(u, axis=1))
    if qmax == 0.0 or umax == 0.0:
        raise ParameterRangeError("the measurement never leaves zero: the paper measure is undefined")
    e_q, e_u = euclidean_errors(q_hat, u_hat, q, u)
    return 100.0 * float(np.mean(e_q)) / qmax, 100.0 * float(np.mean(e_u)) / umax


def euclidean_errors(q_hat, u_hat, q, u) -> tuple[np.ndarray, np.ndarray]:
    """``‖q̂_k − q_k‖₂`` (m) and ``‖û_k − u_k‖₂`` (m/s), each of shape (N,)."""
    q_hat, u_hat, q, u = _pair(q_hat, u_hat, q, u)
    return np.linalg.norm(q_hat - q, axis=1), np.linalg.norm(u_hat - u, axis=1)


def energy_norm(system: VibroImpactSystem, dq: np.ndarray, du: np.ndarray) -> np.ndarray:
    """``√(duᵀ M du + dqᵀ K dq)`` per sample, √J; dq, du of shape (N, n)."""
    e = ((du @ system.M) * du).sum(axis=1) + ((dq @ system.K) * dq).sum(axis=1)
    return np.sqrt(np.clip(e, 0.0, None))


def reset_map(system: VibroImpactSystem, q: np.ndarray, u: np.ndarray,
              window: float = DEFAULT_IMPACT_WINDOW) -> np.ndarray:
    """Velocities after the Newton impact of the approaching, nearly closed contacts.

    ``u⁺ = u + M⁻¹W_A G_AA⁻¹ (−(1 + ε_A) γ_A)``, ``G = Wᵀ M⁻¹ W``, over
    ``A = {i : γ_i < 0, g_i ≤ window |γ_i|}``; other samples are returned unchanged.

    Parameters
    ----------
    q, u : ndarray, shape (N, n)
    window : float
        Time to contact, s.

    Returns
    -------
    ndarray, shape (N, n)
        u⁺.
    """
    if not window >= 0.0:
        raise ParameterRangeError(f"window = {window} must be ≥ 0")
    gam = u @ system.W
    g = system.gap(q)
    near = (gam < 0.0) & (g <= window * np.abs(gam))
    out = np.array(u, dtype=float, copy=True)
    if system.m == 0 or not np.any(near):
        return out
    M_inv_W = np.linalg.solve(system.M, system.W)
    G = system.W.T @ M_inv_W
    hit = np.flatnonzero(near.any(axis=1))
    codes = near[hit] @ (1 << np.arange(system.m, dtype=np.int64))  # one integer per set of closing contacts
    for code in np.unique(codes):
        rows = hit[codes == code]
        A = np.flatnonzero((int(code) >> np.arange(system.m)) & 1)
        dgam = -(1.0 + system.restitution[A]) * gam[np.ix_(rows, A)]
        impulse = np.linalg.solve(G[np.ix_(A, A)], dgam.T).T
        out[rows] += impulse @ M_inv_W[:, A].T
    return out


def peaking_free_error(system: VibroImpactSystem, q_hat, u_hat, q, u,
                       window: float = DEFAULT_IMPACT_WINDOW) -> np.ndarray:
    """``d_k = min(‖x̂ − x‖_E, ‖x̂ − J(x)‖_E, ‖J(x̂) − x‖_E)`` per sample, √J; shape (N,)."""
    q_hat, u_hat, q, u = _pair(q_hat, u_hat, q, u)
    if q.shape[1] != system.n:
        raise ShapeError(f"q has {q.shape[1]} coordinates, the system {system.n}")
    dq = q_hat - q
    plain = energy_norm(system, dq, u_hat - u)
    mirrored_meas = energy_norm(system, dq, u_hat - reset_map(system, q, u, window))
    mirrored_est = energy_norm(system, dq, reset_map(system, q_hat, u_hat, window) - u)
    return np.minimum(plain, np.minimum(mirrored_meas, mirrored_est))


@dataclass(frozen=True)
class ErrorSummary:
    """Errors of one estimate against the measurement.

    Attributes
    ----------
    e_q, e_u : float
        The paper measure for positions and velocities, %.
    e_E : float
        Mean energy-norm error ``‖x̂ − x‖_E`` over ``max_k ‖x_k‖_E``, %.
    e_pf : float
        Mean peaking-free error d over ``max_k ‖x_k‖_E``, %.
    """

    e_q: float
    e_u: float
    e_E: float
    e_pf: float


def summarize(system: VibroImpactSystem, q_hat, u_hat, q, u, window: float = DEFAULT_IMPACT_WINDOW,
              d: np.ndarray | None = None) -> ErrorSummary:
    """All scalar measures of an estimate, in %; ``d`` is the peaking-free error if already computed."""
    e_q, e_u = paper_errors(q_hat, u_hat, q, u)
    q_hat, u_hat, q, u = _pair(q_hat, u_hat, q, u)
    scale = float(np.max(energy_norm(system, q, u)))
    plain = energy_norm(system, q_hat - q, u_hat - u)
    if d is None:
        d = peaking_free_error(system, q_hat, u_hat, q, u, window)
    return ErrorSummary(e_q=e_q, e_u=e_u, e_E=100.0 * float(np.mean(plain)) / scale,
                        e_pf=100.0 * float(np.mean(d)) / scale)
