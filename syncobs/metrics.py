"""Error measures of docs/design.md §6 for an estimate ``x̂ = (q̂, û)`` against the measured ``x = (q, u)``.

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
from . import native
from ._checks import as_native, as_samples
from .exceptions import ParameterRangeError
from .model import VibroImpactSystem

__all__ = [
    "paper_errors",
    "euclidean_errors",
    "energy_norm",
    "reset_map",
    "peaking_free_error",
    "ErrorSummary",
    "summarize",
    "summarize_estimates",
    "summarize_models",
    "DEFAULT_IMPACT_WINDOW",
]

DEFAULT_IMPACT_WINDOW = 1e-3
"""Time to contact within which the reset map J acts, s."""

_DEPENDENT = "the reset map met contacts whose directions are dependent"


def _pair(q_hat, u_hat, q, u, n: int | str = "n") -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The four records checked against q: finite, shape (N, n) (n: the system's, or q's own)."""
    q = as_native("q", q, ("N", n), finite=True)
    N, n = q.shape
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
    qmax, umax = _maxima(q, u)
    e_q, e_u = euclidean_errors(q_hat, u_hat, q, u)
    return 100.0 * float(np.mean(e_q)) / qmax, 100.0 * float(np.mean(e_u)) / umax


def _maxima(q: np.ndarray, u: np.ndarray) -> tuple[float, float]:
    """``max_k ‖q_k‖₂`` and ``max_k ‖u_k‖₂``, the paper measure's scales (refused when zero)."""
    return _refuse_zero(float(np.max(_row_norms(q))), float(np.max(_row_norms(u))))


def _refuse_zero(qmax: float, umax: float) -> tuple[float, float]:
    if qmax == 0.0 or umax == 0.0:
        raise ParameterRangeError("the measurement never leaves zero: the paper measure is undefined")
    return qmax, umax


def _scales(system: VibroImpactSystem, q: np.ndarray, u: np.ndarray) -> tuple[float, float, float]:
    """:func:`_maxima` and ``max_k ‖x_k‖_E`` of checked, finite records in one pass (``so_reference_scales``)."""
    out = np.empty(3)
    native.lib().so_reference_scales(q.shape[0], q.shape[1], native.pointer(system.M), native.pointer(system.K),
                                     native.pointer(q), native.pointer(u), native.pointer(out))
    return (*_refuse_zero(float(out[0]), float(out[1])), float(out[2]))


def euclidean_errors(q_hat, u_hat, q, u) -> tuple[np.ndarray, np.ndarray]:
    """``‖q̂_k − q_k‖₂`` (m) and ``‖û_k − u_k‖₂`` (m/s), each of shape (N,)."""
    q_hat, u_hat, q, u = _pair(q_hat, u_hat, q, u)
    return _row_norms(q_hat, q), _row_norms(u_hat, u)


def _row_norms(a: np.ndarray, b: np.ndarray | None = None) -> np.ndarray:
    """``‖a_k − b_k‖₂`` per row (``‖a_k‖₂`` without b); a, b of shape (N, n) (``so_row_norms``)."""
    a = np.ascontiguousarray(a, dtype=float)
    b = None if b is None else np.ascontiguousarray(b, dtype=float)
    out = np.empty(a.shape[0])
    native.lib().so_row_norms(a.shape[0], a.shape[1], native.pointer(a), None if b is None else native.pointer(b),
                              native.pointer(out))
    return out


def energy_norm(system: VibroImpactSystem, dq: np.ndarray, du: np.ndarray) -> np.ndarray:
    """``√(duᵀ M du + dqᵀ K dq)`` per sample, √J; dq, du of shape (N, n)."""
    dq = as_native("dq", dq, ("N", system.n))
    du = as_native("du", du, (dq.shape[0], system.n))
    out = np.empty(dq.shape[0])
    native.lib().so_energy_norms(dq.shape[0], dq.shape[1], native.pointer(system.M), native.pointer(system.K),
                                 native.pointer(dq), native.pointer(du), native.pointer(out))
    return out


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
    q = as_native("q", q, ("N", system.n))
    u = as_native("u", u, (q.shape[0], system.n))
    out = np.empty_like(u)
    arrays = _reset_operators(system)
    if arrays is None:
        out[:] = u
        return out
    if native.lib().so_reset_map(u.shape[0], system.n, system.m, *(native.pointer(a) for a in arrays),
                                 float(window), native.pointer(q), native.pointer(u),
                                 native.pointer(out)) != native.status("ok"):
        raise ParameterRangeError(_DEPENDENT)
    return out


def _reset_operators(system: VibroImpactSystem) -> list[np.ndarray] | None:
    """What ``so_reset_map`` reads of the model: W, w, ε, M⁻¹W and G = WᵀM⁻¹W (None without contacts)."""
    if system.m == 0:
        return None
    M_inv_W = np.ascontiguousarray(np.linalg.solve(system.M, system.W))
    G = np.ascontiguousarray(system.W.T @ M_inv_W)
    return [np.ascontiguousarray(a, dtype=float) for a in (system.W, system.w, system.restitution, M_inv_W, G)]


def _error_terms(M, K, q_hat, u_hat, u_hat_reset, q, u, u_reset,
                 d_out: np.ndarray | None = None) -> tuple[float, float, float, float]:
    """One pass over the samples (``so_error_terms``): ``d_k`` of :func:`peaking_free_error` into
    ``d_out`` (if given); returns the sums of ``‖dq‖₂, ‖du‖₂, ‖dx‖_E`` and d."""
    arrays = [np.ascontiguousarray(a, dtype=float) for a in (M, K, q_hat, u_hat, u_hat_reset, q, u, u_reset)]
    sums = np.empty(4)
    N, n = arrays[5].shape
    native.lib().so_error_terms(N, n, *(native.pointer(a) for a in arrays),
                                None if d_out is None else native.pointer(d_out), native.pointer(sums))
    return tuple(float(v) for v in sums)


def _summary_terms(system: VibroImpactSystem, operators: list[np.ndarray] | None, q_hat: np.ndarray,
                   u_hat: np.ndarray, q: np.ndarray, u: np.ndarray,
                   window: float) -> tuple[float, float, float, float]:
    """:func:`_error_terms`' sums with the reset maps ``J(x)`` and ``J(x̂)`` taken sample by sample in the same
    pass (``so_summary_terms``), bit for bit those of :func:`reset_map`; checked records, the model's
    :func:`_reset_operators`."""
    if not window >= 0.0:
        raise ParameterRangeError(f"window = {window} must be ≥ 0")
    M, K = (np.ascontiguousarray(a, dtype=float) for a in (system.M, system.K))
    pointers = [None] * 5 if operators is None else [native.pointer(a) for a in operators]
    sums = np.empty(4)
    if native.lib().so_summary_terms(q.shape[0], system.n, system.m, native.pointer(M), native.pointer(K), *pointers,
                                     float(window), *(native.pointer(a) for a in (q_hat, u_hat, q, u)),
                                     native.pointer(sums)) != native.status("ok"):
        raise ParameterRangeError(_DEPENDENT)
    return tuple(float(v) for v in sums)


def peaking_free_error(system: VibroImpactSystem, q_hat, u_hat, q, u,
                       window: float = DEFAULT_IMPACT_WINDOW, u_reset: np.ndarray | None = None) -> np.ndarray:
    """``d_k = min(‖x̂ − x‖_E, ‖x̂ − J(x)‖_E, ‖J(x̂) − x‖_E)`` per sample, √J; shape (N,).

    ``u_reset`` is the measurement's ``reset_map(system, q, u, window)`` if already computed.
    """
    q_hat, u_hat, q, u = _pair(q_hat, u_hat, q, u, system.n)
    u_reset = reset_map(system, q, u, window) if u_reset is None else as_native("u_reset", u_reset, q.shape)
    d = np.empty(q.shape[0])
    _error_terms(system.M, system.K, q_hat, u_hat, reset_map(system, q_hat, u_hat, window), q, u, u_reset, d)
    return d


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
    q_hat, u_hat, q, u = _pair(q_hat, u_hat, q, u, system.n)
    if d is not None:
        d = as_native("d", d, (q.shape[0],))
    return _Reference(system, q, u, window).summary(q_hat, u_hat, d)


def summarize_estimates(system: VibroImpactSystem, estimates, q, u,
                        window: float = DEFAULT_IMPACT_WINDOW) -> dict[str, ErrorSummary]:
    """:func:`summarize` for several estimates of one measurement (whose norms and reset map are computed once).

    Parameters
    ----------
    estimates : mapping of str to (q_hat, u_hat)
        Each of shape (N, n), like q and u.

    Returns
    -------
    dict of str to ErrorSummary
    """
    return summarize_models({label: (system, q_hat, u_hat) for label, (q_hat, u_hat) in estimates.items()}, q, u,
                            window)


def summarize_models(estimates, q, u, window: float = DEFAULT_IMPACT_WINDOW) -> dict[str, ErrorSummary]:
    """:func:`summarize` for several estimates of one measurement, each with the model it ran with: the
    measurement's maxima, energy-norm scale ``max_k ‖x_k‖_E`` and reset map ``J(x)`` are computed once per
    distinct model (its M, K, W, w and ε: the arrays they depend on).

    Parameters
    ----------
    estimates : mapping of str to (VibroImpactSystem, q_hat, u_hat)
        The model of each estimate and its records, of shape (N, n) like q and u.

    Returns
    -------
    dict of str to ErrorSummary
        ``summarize(system, q_hat, u_hat, q, u, window)`` of each, bit for bit.
    """
    refs: dict[tuple, _Reference] = {}
    checked: dict[int, tuple[np.ndarray, np.ndarray]] = {}
    out = {}
    for label, (system, q_hat, u_hat) in estimates.items():
        if system.n in checked:
            q_checked, u_checked = checked[system.n]
            N = q_checked.shape[0]
            q_hat, u_hat = as_samples("q_hat", q_hat, system.n, N), as_samples("u_hat", u_hat, system.n, N)
        else:
            q_hat, u_hat, q_checked, u_checked = _pair(q_hat, u_hat, q, u, system.n)
            checked[system.n] = q_checked, u_checked
        key = _model_key(system)
        if key not in refs:
            refs[key] = _Reference(system, q_checked, u_checked, window)
        out[label] = refs[key].summary(q_hat, u_hat)
    return out


def _model_key(system: VibroImpactSystem) -> tuple:
    """What a measurement's reference quantities depend on (M, K for the energy norm; W, w, ε for the reset
    map): equal keys, equal quantities."""
    return tuple((a.shape, a.dtype.str, a.tobytes()) for a in
                 (np.asarray(x) for x in (system.M, system.K, system.W, system.w, system.restitution)))


class _Reference:
    """A measurement's maxima, energy-norm scale and the model's reset operators, shared by the summaries of its
    estimates."""

    def __init__(self, system: VibroImpactSystem, q: np.ndarray, u: np.ndarray, window: float) -> None:
        self.system, self.q, self.u, self.window = system, q, u, window
        self.qmax, self.umax, self.scale = _scales(system, q, u)
        self.operators = _reset_operators(system)

    def summary(self, q_hat: np.ndarray, u_hat: np.ndarray, d: np.ndarray | None = None) -> ErrorSummary:
        N = self.q.shape[0]
        if d is None:
            s_q, s_u, s_e, s_d = _summary_terms(self.system, self.operators, q_hat, u_hat, self.q, self.u,
                                                self.window)
        else:
            s_q, s_u, s_e, _ = _error_terms(self.system.M, self.system.K, q_hat, u_hat, u_hat, self.q, self.u,
                                            self.u)
            s_d = float(np.sum(d))
        return ErrorSummary(e_q=100.0 * s_q / N / self.qmax, e_u=100.0 * s_u / N / self.umax,
                            e_E=100.0 * s_e / N / self.scale, e_pf=100.0 * s_d / N / self.scale)
