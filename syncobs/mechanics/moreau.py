"""The Moreau–Jean midpoint integrator of DESIGN §2 as a Python object over the compiled kernel.

:class:`MoreauJean` precomputes everything constant once per system and step
(``M⁻¹``, the Delassus matrix, the jump projector) and owns the flat state that
the kernel advances. The plant, the observer and the FMUs all use it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .._checks import as_chi, as_samples
from ..exceptions import ParameterRangeError, ShapeError
from ..model import VibroImpactSystem
from ..trajectory import Trajectory, sample_times
from . import kernel

__all__ = ["ContactSolverOptions", "MoreauJean", "JUMP_OPTIONS"]

JUMP_OPTIONS = ("K", "M", "none")
"""Position-jump options of the observer (DESIGN §3)."""

_MODES = {"geometric": kernel.MODE_GEOMETRIC, "switched": kernel.MODE_SWITCHED, "compliant": kernel.MODE_COMPLIANT}


@dataclass(frozen=True)
class ContactSolverOptions:
    """Settings of the per-step contact solver (projected Gauss–Seidel).

    Attributes
    ----------
    tol : float
        Relative tolerance ``‖ΔP‖ ≤ tol ‖P‖`` over a sweep (DESIGN §2: 1e-12).
    alpha : float
        Relaxation in ``r = α / diag(G)``, in (0, 2).
    max_iter : int
        Sweeps before the step is counted as unconverged.
    """

    tol: float = 1e-12
    alpha: float = 1.0
    max_iter: int = 1000

    def __post_init__(self) -> None:
        if not (0.0 < self.tol < 1.0):
            raise ParameterRangeError(f"solver tol = {self.tol} must lie in (0, 1)")
        if not (0.0 < self.alpha < 2.0):
            raise ParameterRangeError(f"solver alpha = {self.alpha} must lie in (0, 2)")
        if self.max_iter < 1:
            raise ParameterRangeError(f"solver max_iter = {self.max_iter} must be ≥ 1")


def _check_step(h: float) -> float:
    h = float(h)
    if not (h > 0.0 and math.isfinite(h)):
        raise ParameterRangeError(f"step size h = {h} must be positive and finite")
    return h


@dataclass(frozen=True, eq=False)
class MoreauJean:
    """Moreau–Jean midpoint scheme (θ = ½) for a :class:`VibroImpactSystem`.

    .. math::

        q_M = q_k + \\tfrac{h}{2} u_k, \\quad
        M (u_{k+1} - u_k) = h \\big(B F_k - C \\tfrac{u_k + u_{k+1}}{2} - K q_M\\big)
        + W_A P_A + W_T P_T, \\quad q_{k+1} = q_M + \\tfrac{h}{2} u_{k+1}

    The damping acts at the midpoint velocity (DESIGN §2 writes ``C u_k``, which
    is first order and does not keep the discrete dissipation inequality; the
    midpoint form is second order between impacts at no extra cost).

    Parameters
    ----------
    system : VibroImpactSystem
    h : float
        Kernel step, s. With ``substeps`` > 1 this is the sample period and the
        kernel runs at ``h / substeps``.
    mode : {"geometric", "switched", "compliant"}
        How the active set is found: from ``g(q_M) ≤ 0`` (rigid plant), from the
        input χ (observer), or none with a Kelvin–Voigt force (compliant plant).
    jump : {"K", "M", "none"}
        Position jump at rising edges of χ (switched mode only).
    jump_tolerance : float or array_like of shape (m,) or None
        δ of DESIGN §3, m. ``None``: ``δ_i = h |γ_i(u⁻)|``; a number: that fixed δ.
    jump_tolerance_auto : bool or None
        Add ``h |γ_i(u⁻)|`` to the fixed δ; default: only when ``jump_tolerance`` is None.
    contact_stiffness : float
        Kelvin–Voigt stiffness k_c of the compliant stop, N/m.
    substeps : int
        Kernel steps per sample.
    adaptive : bool
        Compliant mode with sub-steps: take a sample in one step of h while every
        stop stays open (it does not close within the sample or the next at the
        velocity it ends with), and sub-step only near contact.
    solver : ContactSolverOptions
    """

    system: VibroImpactSystem
    h: float
    mode: str = "geometric"
    jump: str = "K"
    jump_tolerance: float | np.ndarray | None = None
    jump_tolerance_auto: bool | None = None
    contact_stiffness: float = 1e8
    substeps: int = 1
    adaptive: bool = True
    solver: ContactSolverOptions = field(default_factory=ContactSolverOptions)
    consts: np.ndarray = field(init=False, repr=False)
    dims: np.ndarray = field(init=False, repr=False)
    jump_metric: str = field(init=False)

    def __post_init__(self) -> None:
        h = _check_step(self.h)
        if self.mode not in _MODES:
            raise ParameterRangeError(f"mode {self.mode!r} is not one of {', '.join(_MODES)}")
        if self.jump not in JUMP_OPTIONS:
            raise ParameterRangeError(f"jump {self.jump!r} is not one of {', '.join(JUMP_OPTIONS)}")
        if int(self.substeps) != self.substeps or self.substeps < 1:
            raise ParameterRangeError(f"substeps = {self.substeps} must be a positive integer")
        if not (self.contact_stiffness > 0.0 and math.isfinite(self.contact_stiffness)):
            raise ParameterRangeError(f"contact_stiffness = {self.contact_stiffness} must be positive and finite")
        sysm = self.system
        n, r, m, p = sysm.n, sysm.r, sysm.m, sysm.p
        metric = self.jump
        if metric == "K" and m > 0 and np.min(np.linalg.eigvalsh(sysm.K)) <= 1e-12 * max(np.max(np.abs(sysm.K)), 1.0):
            metric = "M"
        delta = np.broadcast_to(np.asarray(0.0 if self.jump_tolerance is None else self.jump_tolerance,
                                           dtype=float), (m,)).copy()
        if np.any(delta < 0.0) or not np.all(np.isfinite(delta)):
            raise ParameterRangeError(f"jump_tolerance = {self.jump_tolerance} must be ≥ 0 and finite")
        auto = self.jump_tolerance is None if self.jump_tolerance_auto is None else bool(self.jump_tolerance_auto)
        coarse = self.mode == "compliant" and self.adaptive and int(self.substeps) > 1
        sets = [self._constants(h / int(self.substeps), metric, delta)]
        if coarse:
            sets.append(self._constants(h, metric, delta))
        consts = np.concatenate(sets)
        opts = self.solver
        dims = np.array(
            [n, r, m, p, _MODES[self.mode], 0 if self.jump == "none" else 1, int(auto), opts.max_iter, int(coarse)],
            dtype=np.int64,
        )
        object.__setattr__(self, "h", h)
        object.__setattr__(self, "substeps", int(self.substeps))
        object.__setattr__(self, "consts", consts)
        object.__setattr__(self, "dims", dims)
        object.__setattr__(self, "jump_metric", "none" if self.jump == "none" else metric)

    def _constants(self, hk: float, metric: str, delta: np.ndarray) -> np.ndarray:
        """The kernel's constant set for the step hk (module docstring of :mod:`.kernel`)."""
        sysm = self.system
        n, m, p = sysm.n, sysm.m, sysm.p
        # damping at the midpoint velocity ½(u_k + u_{k+1}): the effective mass is M + h/2 C
        M_eff_inv = np.linalg.inv(sysm.M + 0.5 * hk * sysm.C)
        H = np.hstack([sysm.W, sysm.W_T]).reshape(n, m + p)
        MinvH = M_eff_inv @ H
        G = H.T @ MinvH
        A_u = M_eff_inv @ (sysm.M - 0.5 * hk * sysm.C)
        A_F = hk * M_eff_inv @ sysm.B
        A_q = hk * M_eff_inv @ sysm.K
        bound = hk * sysm.mu * sysm.lambda_N
        X = sysm.K if metric == "K" else sysm.M
        XW = np.linalg.solve(X, sysm.W) if m > 0 else np.zeros((n, 0))
        S = sysm.W.T @ XW
        # Kelvin–Voigt damping for restitution ε on the contact's effective mass:
        # ε = exp(−ζπ/√(1−ζ²))  ⇔  ζ = −ln ε / √(π² + ln² ε), d_c = 2ζ √(k_c m_eff)
        k_c = np.full(m, float(self.contact_stiffness))
        m_eff = 1.0 / np.diag(G)[:m] if m > 0 else np.zeros(0)
        ln_e = np.log(np.clip(sysm.restitution, 1e-300, 1.0))
        zeta = np.where(sysm.restitution > 0.0, -ln_e / np.sqrt(math.pi**2 + ln_e**2), 1.0)
        d_c = 2.0 * zeta * np.sqrt(k_c * m_eff)
        opts = self.solver
        return np.concatenate(
            [np.array([hk, opts.tol, opts.alpha])]
            + [a.ravel() for a in (A_u, A_F, A_q, H, MinvH, G, sysm.w, sysm.restitution, bound, XW, S, delta, k_c, d_c)]
        )

    @property
    def kernel_step(self) -> float:
        """The step the kernel takes, ``h / substeps``, s."""
        return self.h / self.substeps

    # -- state ---------------------------------------------------------------
    def new_state(self, q0=None, u0=None) -> np.ndarray:
        """A flat kernel state at ``(q0, u0)`` (zeros by default), no contact closed yet."""
        n, m = self.system.n, self.system.m
        state = np.zeros(kernel.state_size(n, m))
        state[:n] = self._vector("q0", q0, n)
        state[n:2 * n] = self._vector("u0", u0, n)
        return state

    def new_work(self) -> tuple[np.ndarray, np.ndarray]:
        """Scratch arrays for the kernel."""
        fw, iw = kernel.work_sizes(self.system.n, self.system.m, self.system.p)
        return np.zeros(fw), np.zeros(iw, dtype=np.int64)

    @staticmethod
    def _vector(name: str, value, length: int) -> np.ndarray:
        if value is None:
            return np.zeros(length)
        a = np.asarray(value, dtype=float).reshape(-1)
        if a.shape != (length,):
            raise ShapeError(f"{name} has {a.size} entries, expected {length}")
        if not np.all(np.isfinite(a)):
            raise ShapeError(f"{name} has non-finite entries")
        return a

    def split_state(self, state: np.ndarray) -> dict[str, np.ndarray]:
        """Named views into a flat state: q, u, g_pre, chi_prev, impacts, unconverged."""
        n, m = self.system.n, self.system.m
        return {
            "q": state[:n],
            "u": state[n:2 * n],
            "g_pre": state[2 * n:2 * n + m],
            "chi_prev": state[2 * n + m:2 * n + 2 * m],
            "impacts": state[2 * n + 2 * m:2 * n + 3 * m],
            "unconverged": state[2 * n + 3 * m:],
        }

    def project(self, q, contacts) -> np.ndarray:
        """The observer's position jump alone: ``q − X⁻¹W_J (W_Jᵀ X⁻¹ W_J)⁻¹ g_J(q)``.

        Parameters
        ----------
        q : array_like, shape (n,)
        contacts : sequence of int
            The contacts J to close (0-based).

        Returns
        -------
        ndarray, shape (n,)
            The projection of q onto ``{g_J = 0}`` in the metric of :attr:`jump_metric` (K or M).
        """
        if self.jump == "none":
            raise ParameterRangeError("jump 'none' has no projection")
        contacts = np.asarray(contacts, dtype=np.int64).reshape(-1)
        if contacts.size == 0 or np.any((contacts < 0) | (contacts >= self.system.m)) \
                or np.unique(contacts).size != contacts.size:
            raise ShapeError(f"contacts {contacts.tolist()} must be distinct indices in 0…{self.system.m - 1}")
        state = self.new_state(q, None)
        kernel.project_positions(self.consts, self.dims, state, contacts)
        return state[:self.system.n].copy()

    # -- running -------------------------------------------------------------
    def advance(self, state: np.ndarray, F: np.ndarray, chi: np.ndarray, work, iwork) -> None:
        """One sample (``substeps`` kernel steps) with F (shape (1, r)) and χ (shape (1, m))
        held, in place on ``state``."""
        kernel.advance(self.consts, self.dims, state, F, chi, 1, self.substeps, work, iwork)

    def run(self, state: np.ndarray, F: np.ndarray, chi: np.ndarray) -> dict[str, np.ndarray]:
        """Run a whole record from ``state`` (advanced in place).

        Parameters
        ----------
        state : ndarray
            From :meth:`new_state`.
        F : ndarray, shape (N, r)
            Inputs at the samples, N.
        chi : ndarray, shape (N, m)
            Switching signal at the samples (switched mode; ignored otherwise).

        Returns
        -------
        dict
            ``q``, ``u`` (N, n); ``g_pre``, ``impacts``, ``closed`` (N, m).
        """
        N = F.shape[0]
        n, m = self.system.n, self.system.m
        out = {
            "q": np.empty((N, n)),
            "u": np.empty((N, n)),
            "g_pre": np.empty((N, m)),
            "impacts": np.empty((N, m)),
            "closed": np.empty((N, m)),
        }
        work, iwork = self.new_work()
        kernel.run_record(
            self.consts, self.dims, state, np.ascontiguousarray(F, dtype=float), np.ascontiguousarray(chi, dtype=float),
            self.substeps, out["q"], out["u"], out["g_pre"], out["impacts"], out["closed"], work, iwork,
        )
        return out

    def simulate(self, F, chi=None, q0=None, u0=None, t0: float = 0.0, label: str = "") -> Trajectory:
        """Run a record from ``(q0, u0)`` at ``t0`` and return it as a :class:`Trajectory`.

        Parameters
        ----------
        F : array_like, shape (N,) or (N, r)
            Inputs at the samples ``t_k = t0 + k h``, held over each step, N.
        chi : array_like, shape (N, m) or (N,), optional
            Switching signal, 0/1 (switched mode; required there).
        q0, u0 : array_like, shape (n,), optional
            Initial state (zeros by default).
        """
        sysm = self.system
        F = as_samples("F", F, sysm.r)
        N = F.shape[0]
        if chi is None:
            if self.mode == "switched":
                raise ShapeError("the switched mode needs the contact signal chi")
            chi = np.zeros((N, sysm.m))
        else:
            chi = as_chi(chi, sysm.m, N)
        state = self.new_state(q0, u0)
        out = self.run(state, F, chi)
        closed = out["closed"].astype(np.int8)
        impacts = out["impacts"].astype(np.int64)
        g_pre = out["g_pre"]
        collisions = None
        if self.mode == "switched":
            g_pre = np.where(impacts > 0, g_pre, np.nan)
            collisions = self._collisions(chi, g_pre, out["q"], out["u"], t0)
        return Trajectory(
            t=sample_times(N, self.h, t0),
            q=out["q"],
            u=out["u"],
            g=sysm.gap(out["q"]),
            chi=closed,
            F=F,
            g_pre=g_pre if self.mode == "switched" else None,
            impacts=impacts,
            collisions=collisions,
            unconverged_steps=int(self.split_state(state)["unconverged"][0]),
            label=label,
        )

    def _collisions(self, chi, g_pre, q, u, t0) -> np.ndarray:
        prev = np.vstack([np.zeros((1, chi.shape[1])), chi[:-1]])
        ks, contacts = np.nonzero((chi > 0.5) & (prev < 0.5))
        ks, contacts = ks[ks < chi.shape[0] - 1], contacts[ks < chi.shape[0] - 1]
        rows = np.zeros(ks.size, dtype=[("k", np.int64), ("contact", np.int64), ("t", float),
                                        ("g_pre", float), ("jumped", bool)])
        rows["k"], rows["contact"] = ks, contacts
        rows["t"] = t0 + ks * self.h
        rows["g_pre"] = g_pre[ks, contacts]
        if self.jump != "none":
            off = kernel.const_offsets(self.dims)
            delta = self.consts[off[11]:off[11] + self.system.m][contacts]
            if self.dims[6]:
                delta = delta + self.kernel_step * np.abs(np.einsum("kn,nk->k", u[ks], self.system.W[:, contacts]))
            rows["jumped"] = np.abs(rows["g_pre"]) > delta
        return rows
