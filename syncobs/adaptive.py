"""The adaptive observer of DESIGN §11: the model's parameters updated from the pre-impact gap.

At a detected collision the real system is on its contact surface, ``g_i = 0``; the slave
is at ``g_pre,i = g_i(q_s⁻)``. With θ the model parameters, the slave's pre-impact gap is a
function ``g_pre(θ)`` of the whole past of F and χ, and the "measurement" at every collision is

.. math:: 0 = g_{pre}(\\theta^\\ast) + v, \\qquad v \\sim N(0, \\sigma_g^2),

v the timing and modelling error of one collision. The observer estimates θ by an extended
Kalman (recursive Gauss–Newton) update at each collision:

.. math::

    J = \\partial g_{pre} / \\partial\\theta, \\quad s = J P J^T + \\sigma_g^2, \\quad
    \\hat\\theta \\leftarrow \\hat\\theta - P J^T g_{pre} / s, \\quad
    P \\leftarrow (P - P J^T J P / s) / \\lambda,

from F and the collision information only (the measured q and u are never used). J comes from
a bank of perturbed slaves run alongside, ``θ̂ + δ_j e_j`` with the same inputs (finite
differences of the forward sensitivity, jumps included); they are themselves observers, so the
differences stay bounded. P starts at the prior covariance (the identification uncertainty):
a direction of θ that the collision times do not determine keeps its prior value and band
instead of drifting (:func:`identify` computes these directions from the Fisher information
``Σ Jᵀ J / σ_g²``). σ_g is estimated on line from the innovations (Sage–Husa), floored by the
sampling's timing error ``h |γ| / √12``.

Every slave jumps at every detected collision (jump tolerance 0): the perturbed slaves then
take the same discrete decisions as the adapted one, which a finite difference needs (DESIGN §3:
the tolerance changes no twin-experiment error).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from ._checks import as_chi, as_samples
from .exceptions import ParameterRangeError, ShapeError
from .mechanics import ContactSolverOptions, MoreauJean
from .mechanics.bank import SlaveBank
from .model import VibroImpactSystem
from .trajectory import Trajectory, sample_times

__all__ = ["PARAMETERS", "DEFAULT_PARAMETERS", "PRIOR_STD", "AdaptiveSyncObserver", "AdaptiveRun", "Identifiability",
           "identify", "parameters_of"]

PARAMETERS = ("stiffness", "coupling_stiffness", "damping", "friction", "restitution", "stop_offset", "force_gain",
              "mass")
"""What can be adapted: the factors and the offset of
:meth:`~syncobs.model.VibroImpactSystem.scaled_matrices` (nominal: 1, the offset 0 m)."""

DEFAULT_PARAMETERS = PARAMETERS[:-1]
"""Adapted by default: all but the mass. Scaling M, C, K, the friction forces and B together
changes no motion, so the masses are held and the others are per unit of the model's mass
(:func:`parameters_of` maps a real system onto them)."""

PRIOR_STD = {"stiffness": 0.03, "coupling_stiffness": 0.05, "damping": 0.45 / math.sqrt(12),
             "friction": 0.6 / math.sqrt(12), "restitution": 1.0 / math.sqrt(12), "stop_offset": 2e-5,
             "force_gain": 0.01, "mass": 0.01}
"""Prior standard deviations: those of the twin's identification uncertainty
(:data:`syncobs.twin.IDENTIFICATION_UNCERTAINTY`, a uniform on [a, b] has (b − a)/√12)."""

_BOUNDS = {"stiffness": (0.2, 5.0), "coupling_stiffness": (0.2, 5.0), "damping": (0.0, 20.0),
           "friction": (0.0, 20.0), "restitution": (0.0, math.inf), "stop_offset": (-math.inf, math.inf),
           "force_gain": (0.2, 5.0), "mass": (0.2, 5.0)}


def _nominal(name: str) -> float:
    return 0.0 if name == "stop_offset" else 1.0


def parameters_of(nominal: VibroImpactSystem, mass: float = 1.0, damping: float = 1.0, stiffness: float = 1.0,
                  coupling_stiffness: float = 1.0, friction: float = 1.0, restitution: float = 1.0,
                  stop_offset: float = 0.0, force_gain_error: float = 0.0) -> dict[str, float]:
    """The parameters θ (masses held) that give the same motion under the measured force as a real
    system ``nominal.scaled(mass=…, …)`` measured with a DAQ force gain error: the real equation
    divided by ``mass``, ``F_measured = (1 + force_gain_error) F``.

    Returns
    -------
    dict
        ``stiffness``, ``coupling_stiffness``, ``damping``, ``friction``, ``restitution``,
        ``stop_offset`` (m), ``force_gain`` and ``mass`` (= 1).
    """
    eps = float(np.max(nominal.restitution)) if nominal.m else 0.0
    return {"stiffness": stiffness / mass, "coupling_stiffness": coupling_stiffness, "damping": damping / mass,
            "friction": friction, "restitution": min(restitution, 1.0 / eps) if eps > 0 else restitution,
            "stop_offset": stop_offset, "force_gain": 1.0 / ((1.0 + force_gain_error) * mass), "mass": 1.0}


def _check_parameters(system: VibroImpactSystem, parameters: Sequence[str], prior_std: Mapping | None):
    names = tuple(parameters)
    if not names:
        raise ParameterRangeError("name at least one parameter to adapt")
    for name in names:
        if name not in PARAMETERS:
            raise ParameterRangeError(f"parameter {name!r} is not one of {', '.join(PARAMETERS)}")
    if len(set(names)) != len(names):
        raise ParameterRangeError(f"parameters {list(names)} name one twice")
    absent = {"coupling_stiffness": system.n < 2 or not np.any(system.K - np.diag(np.diag(system.K))),
              "friction": system.p == 0 or not np.any(system.mu), "restitution": not np.any(system.restitution),
              "damping": not np.any(system.C), "stop_offset": system.m == 0}
    for name in names:
        if absent.get(name, False):
            raise ParameterRangeError(f"{system.name} has no {name.replace('_', ' ')} to adapt")
    std = dict(PRIOR_STD)
    for name, value in (prior_std or {}).items():
        if name not in PARAMETERS:
            raise ParameterRangeError(f"prior_std names {name!r}, not one of {', '.join(PARAMETERS)}")
        if not (math.isfinite(value) and value > 0.0):
            raise ParameterRangeError(f"prior_std {name} = {value} must be positive and finite")
        std[name] = float(value)
    return names, np.array([std[n] for n in names])


@dataclass(frozen=True, eq=False)
class AdaptiveRun:
    """What an adaptive (or a sensitivity-only) observer run produced.

    Attributes
    ----------
    trajectory : Trajectory
        The adapted slave's estimate at the samples (g_pre, impacts, collisions as for
        :class:`~syncobs.observer.SyncObserver`).
    parameters : tuple of str
    t : ndarray, shape (K + 1,)
        The start time, then the time of each detected collision, s.
    theta, theta_std : ndarray, shape (K + 1, p)
        θ̂ and its standard deviation after each collision (row 0: the start, the prior).
    g_pre : ndarray, shape (K,)
        The adapted slave's pre-impact gap at each collision, m (the innovation is −g_pre).
    sensitivity : ndarray, shape (K, p)
        ``∂g_pre/∂θ_j`` at each collision (m per unit of θ_j).
    contact : ndarray of int, shape (K,)
    gap_noise : ndarray, shape (K,)
        σ_g used at each collision, m.
    accepted : ndarray of bool, shape (K,)
        False where the innovation was rejected as an outlier (beyond ``gate`` standard deviations).
    nominal : VibroImpactSystem
        The model the run started from.
    """

    trajectory: Trajectory
    parameters: tuple[str, ...]
    t: np.ndarray
    theta: np.ndarray
    theta_std: np.ndarray
    g_pre: np.ndarray
    sensitivity: np.ndarray
    contact: np.ndarray
    gap_noise: np.ndarray
    accepted: np.ndarray
    nominal: VibroImpactSystem

    @property
    def estimate(self) -> dict[str, float]:
        """The final θ̂ by name."""
        return dict(zip(self.parameters, self.theta[-1].tolist()))

    @property
    def std(self) -> dict[str, float]:
        """The final standard deviation of θ̂ by name."""
        return dict(zip(self.parameters, self.theta_std[-1].tolist()))

    @property
    def model(self) -> VibroImpactSystem:
        """The adapted model: the nominal one at the final θ̂."""
        return self.nominal.scaled(name=f"{self.nominal.name} (adapted)", **self.estimate)

    def held(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """θ̂ and its standard deviation held between collisions at the times ``t``: (N, p) each."""
        i = np.searchsorted(self.t[1:], np.asarray(t, dtype=float), side="right")
        return self.theta[i], self.theta_std[i]

    def table(self) -> str:
        """The estimate as text: start, final value and 1-σ band per parameter."""
        lines = [f"{'parameter':<20}{'start':>12}{'estimate':>14}{'1-σ':>12}{'prior σ':>12}"]
        for j, name in enumerate(self.parameters):
            scale, unit = (1e6, " µm") if name == "stop_offset" else (1.0, "")
            lines.append(f"{name:<20}{self.theta[0, j] * scale:>12.5g}{self.theta[-1, j] * scale:>14.6g}"
                         f"{self.theta_std[-1, j] * scale:>12.3g}{self.theta_std[0, j] * scale:>12.3g}{unit}")
        rejected = int(np.sum(~self.accepted))
        lines.append(f"{self.g_pre.size} collisions ({rejected} rejected as outliers); "
                     f"final σ_g {self.gap_noise[-1] * 1e6 if self.gap_noise.size else float('nan'):.3g} µm")
        return "\n".join(lines)


@dataclass(frozen=True, eq=False)
class AdaptiveSyncObserver:
    """The synchronization-based observer (DESIGN §3) that also adapts model parameters θ (§11).

    Parameters
    ----------
    system : VibroImpactSystem
        The nominal model: the start, θ = (1, …, 1; stop offset 0).
    h : float
        Sample period, s.
    parameters : sequence of str
        Which of :data:`PARAMETERS` to adapt (default :data:`DEFAULT_PARAMETERS`).
    prior_std : mapping, optional
        Standard deviations of the start (default :data:`PRIOR_STD`), by name.
    directions : ndarray, shape (p, d), optional
        Adapt only along these directions of the prior-whitened θ, ``(θ − θ_0) / σ_prior``
        (e.g. :attr:`Identifiability.directions`): θ = θ_0 + diag(σ) V z, z updated.
    gap_noise : float
        Initial σ_g, m, then estimated from the innovations.
    noise_adaptation : float
        Weight of each collision in the running σ_g² (0: keep ``gap_noise``).
    forgetting : float
        λ ∈ (0, 1]: P is divided by λ after each collision (1: constant parameters).
    fd_fraction : float
        Finite-difference step of the perturbed slaves, as a fraction of each prior σ.
    gate : float
        Innovations beyond ``gate`` predicted standard deviations are not used.
    noise_floor : float
        Least σ_g, m (added in quadrature to the sampled χ's timing error ``h |γ| / √12``): the part of
        g_pre no parameter explains (on the twin, the oracle observer's g_pre is about 20 µm rms; the
        rigid model's impact is not the real stop's 0.26 ms contact). It keeps the band honest: the
        innovations are correlated through the slave's state, which a smaller σ_g would count as
        independent information.
    warmup : float
        Seconds before the first update: the state error from a wrong initial state decays first,
        instead of being taken for a parameter error.
    adapt : bool
        False: θ stays at the start; the run only computes the sensitivities (see :func:`identify`).
    jump : {"K", "M", "none"}
    solver : ContactSolverOptions
    input_hold : {"foh", "zoh"}
    """

    system: VibroImpactSystem
    h: float
    parameters: tuple[str, ...] = DEFAULT_PARAMETERS
    prior_std: Mapping[str, float] | None = None
    directions: np.ndarray | None = None
    gap_noise: float = 10e-6
    noise_adaptation: float = 0.02
    forgetting: float = 1.0
    fd_fraction: float = 0.1
    gate: float = 5.0
    noise_floor: float = 10e-6
    warmup: float = 5.0
    adapt: bool = True
    jump: str = "K"
    solver: ContactSolverOptions = field(default_factory=ContactSolverOptions)
    input_hold: str = "foh"

    def __post_init__(self) -> None:
        names, std = _check_parameters(self.system, self.parameters, self.prior_std)
        object.__setattr__(self, "parameters", names)
        object.__setattr__(self, "_prior", std)
        for label, value, ok in (("gap_noise", self.gap_noise, self.gap_noise > 0.0),
                                 ("noise_adaptation", self.noise_adaptation, 0.0 <= self.noise_adaptation < 1.0),
                                 ("forgetting", self.forgetting, 0.0 < self.forgetting <= 1.0),
                                 ("fd_fraction", self.fd_fraction, 0.0 < self.fd_fraction <= 1.0),
                                 ("gate", self.gate, self.gate > 0.0)):
            if not (ok and (math.isfinite(value) or label == "gate")):
                raise ParameterRangeError(f"{label} = {value} is out of range")
        if self.directions is not None:
            V = np.asarray(self.directions, dtype=float)
            V = V[:, None] if V.ndim == 1 else V
            if V.ndim != 2 or V.shape[0] != len(names) or V.shape[1] == 0 or not np.all(np.isfinite(V)):
                raise ShapeError(f"directions must have shape ({len(names)}, d ≥ 1), got {np.shape(self.directions)}")
            object.__setattr__(self, "directions", V)
        template = MoreauJean(self.system, self.h, mode="switched", jump=self.jump, jump_tolerance=0.0,
                              solver=self.solver, input_hold=self.input_hold)
        object.__setattr__(self, "_template", template)

    @property
    def start(self) -> np.ndarray:
        """θ_0: the nominal model, shape (p,)."""
        return np.array([_nominal(n) for n in self.parameters])

    def matrices(self, theta) -> dict[str, np.ndarray]:
        """The model matrices at θ (:meth:`~syncobs.model.VibroImpactSystem.scaled_matrices`)."""
        return self.system.scaled_matrices(**dict(zip(self.parameters, np.asarray(theta, dtype=float).tolist())))

    def run(self, F, chi, q0=None, u0=None, t0: float = 0.0, collisions=None, t_collision=None,
            label: str = "observer (adaptive)", progress=None) -> AdaptiveRun:
        """Run the adaptive observer over a record (inputs as :meth:`SyncObserver.run
        <syncobs.observer.SyncObserver.run>`).

        Parameters
        ----------
        F : array_like, shape (N,) or (N, r)
        chi : array_like, shape (N,) or (N, m)
        q0, u0 : array_like, shape (n,), optional
        t0 : float
        collisions, t_collision : array_like, shape (N, m), optional
        label : str
        progress : callable, optional
            Called as ``progress(k, N)`` after each segment between collisions.

        Returns
        -------
        AdaptiveRun
        """
        sysm, tmpl = self.system, self._template
        F = as_samples("F", F, sysm.r)
        N = F.shape[0]
        chi = as_chi(chi, sysm.m, N)
        counts = tc = None
        if collisions is not None:
            counts = np.ascontiguousarray(as_samples("collisions", collisions, sysm.m, N))
            if t_collision is not None:
                tc = np.asarray(t_collision, dtype=float)
                tc = np.ascontiguousarray(tc[:, None] if tc.ndim == 1 and sysm.m == 1 else tc)
                if tc.shape != (N, sysm.m):
                    raise ShapeError(f"t_collision has shape {tc.shape}, expected ({N}, {sysm.m})")
        chi = np.ascontiguousarray(chi, dtype=float)
        F = np.ascontiguousarray(F)
        Fdot = tmpl.force_rates(F)

        prior = self._prior
        p = prior.size
        V = np.eye(p) if self.directions is None else self.directions
        d = V.shape[1]
        T = prior[:, None] * V                      # θ = θ_0 + T z
        z = np.zeros(d)
        P = np.eye(d)
        theta0 = self.start
        steps = self.fd_fraction * prior            # perturbed slave j: θ̂ + δ_j e_j
        lo = np.array([_BOUNDS[n][0] for n in self.parameters])
        hi = np.array([_BOUNDS[n][1] for n in self.parameters])
        if "restitution" in self.parameters:
            hi[self.parameters.index("restitution")] = 1.0 / float(np.max(sysm.restitution))

        def theta_of(zv):
            return np.clip(theta0 + T @ zv, lo, hi)

        theta = theta_of(z)
        bank = SlaveBank(tmpl, [self.matrices(theta)] + [self.matrices(theta + steps[j] * np.eye(p)[j])
                                                         for j in range(p)], q0, u0)
        n, m = sysm.n, sysm.m
        out = {"q": np.empty((N, n)), "u": np.empty((N, n)), "g": np.empty((N, m)), "g_pre": np.empty((N, m)),
               "jumped": np.empty((N, m), dtype=np.int8), "impacts": np.empty((N, m), dtype=np.int64),
               "closed": np.empty((N, m), dtype=np.int8)}
        ends = _segment_ends(chi, counts, N)
        R = self.gap_noise ** 2
        rows_t, rows_theta, rows_std = [t0], [theta.copy()], [np.sqrt(np.diag(T @ P @ T.T))]
        rows_g, rows_J, rows_c, rows_sigma, rows_ok = [], [], [], [], []
        start = 0
        for end in ends:
            seg = slice(start, end + 1)
            length = end + 1 - start
            ts = t0 + start * self.h
            args = (F[seg], None if Fdot is None else Fdot[seg], chi[seg], None if counts is None else counts[seg],
                    None if tc is None else tc[seg], ts)
            view = {k: v[seg] for k, v in out.items()}
            bank.run(0, *args, view)
            g_bank = np.empty((p, length, m))
            scratch = {k: np.empty((length,) + v.shape[1:], dtype=v.dtype) for k, v in out.items()}
            for j in range(p):
                bank.run(j + 1, *args, scratch)
                g_bank[j] = scratch["g_pre"]
            before = out["impacts"][start - 1] if start > 0 else np.zeros(m, dtype=np.int64)
            counts_seg = np.vstack([before[None, :], out["impacts"][start:end]])  # rows start … end−1 stepped
            ks, cs = np.nonzero(counts_seg[1:] > counts_seg[:-1])
            changed = False
            for kr, i in zip(ks.tolist(), cs.tolist()):
                gamma = float(sysm.W[:, i] @ view["u"][kr])
                # the innovation: the real gap expected at the detection, minus the slave's
                g0 = float(view["g_pre"][kr, i]) - (0.0 if tc is not None else 0.5 * self.h * gamma)
                J = (g_bank[:, kr, i] - view["g_pre"][kr, i]) / steps
                Jz = J @ T
                floor = (0.0 if tc is not None else (self.h * gamma) ** 2 / 12.0) + self.noise_floor ** 2
                predicted = float(Jz @ P @ Jz)
                s = predicted + R
                ok = g0 * g0 <= self.gate ** 2 * s
                if ok:
                    R = max(floor, (1.0 - self.noise_adaptation) * R + self.noise_adaptation * (g0 * g0 - predicted))
                    s = predicted + R
                    if self.adapt and ts + kr * self.h >= t0 + self.warmup:
                        gain = P @ Jz / s
                        z = z - gain * g0
                        A = np.eye(d) - np.outer(gain, Jz)  # Joseph form: P stays symmetric positive
                        P = (A @ P @ A.T + R * np.outer(gain, gain)) / self.forgetting
                        changed = True
                rows_t.append(ts + kr * self.h)
                rows_g.append(g0)
                rows_J.append(J)
                rows_c.append(i)
                rows_sigma.append(math.sqrt(R))
                rows_ok.append(ok)
                rows_theta.append(theta_of(z))
                rows_std.append(np.sqrt(np.diag(T @ P @ T.T)))
            if changed:
                theta = theta_of(z)
                bank.retune(0, self.matrices(theta))
                for j in range(p):
                    bank.retune(j + 1, self.matrices(theta + steps[j] * np.eye(p)[j]))
            start = end
            if progress is not None:
                progress(end, N)
        traj = Trajectory(
            t=sample_times(N, self.h, t0), q=out["q"], u=out["u"], g=out["g"], chi=out["closed"], F=F,
            g_pre=out["g_pre"], impacts=out["impacts"],
            collisions=tmpl._collisions(out["impacts"], out["g_pre"], out["jumped"], t0),
            unconverged_steps=int(tmpl.split_state(bank.states[0])["unconverged"][0]), label=label)
        return AdaptiveRun(
            trajectory=traj, parameters=self.parameters, t=np.array(rows_t), theta=np.array(rows_theta),
            theta_std=np.array(rows_std), g_pre=np.array(rows_g), sensitivity=np.array(rows_J).reshape(-1, p),
            contact=np.array(rows_c, dtype=np.int64), gap_noise=np.array(rows_sigma),
            accepted=np.array(rows_ok, dtype=bool), nominal=self.system)


def _segment_ends(chi: np.ndarray, counts: np.ndarray | None, N: int) -> list[int]:
    """The record cut after each detected collision: segment ends ``k_c + 1`` (the collision step
    k_c runs inside its segment), then N − 1."""
    closed = chi > 0.5
    rise = np.zeros_like(closed)
    rise[0] = closed[0]
    rise[1:] = closed[1:] & ~closed[:-1]
    if counts is not None:
        rise[1:] |= counts[1:] > counts[:-1]
    ks = np.nonzero(rise.any(axis=1))[0] + 1
    ks = ks[ks < N - 1]
    return ks.tolist() + [N - 1]


@dataclass(frozen=True, eq=False)
class Identifiability:
    """What the collision times of a record tell about θ (DESIGN §11).

    Attributes
    ----------
    parameters : tuple of str
    prior_std : ndarray, shape (p,)
    gap_noise : float
        σ_g, m: the residual of the collisions' pre-impact gaps after a linearized fit.
    information : ndarray, shape (p, p)
        Fisher information of the prior-whitened θ, ``D Jᵀ J D / σ_g²`` (D = diag prior σ).
    eigenvalues : ndarray, shape (p,)
        Its eigenvalues, largest first: a direction with eigenvalue λ has its posterior σ at
        ``1/√(1 + λ)`` of the prior's.
    eigenvectors : ndarray, shape (p, p)
        The directions (columns), in the whitened θ.
    posterior_std : ndarray, shape (p,)
        Per parameter, the linearized posterior standard deviation ``√diag((D⁻² + JᵀJ/σ_g²)⁻¹)``.
    collisions : int
    threshold : float
        Directions with eigenvalue ≥ threshold are identifiable.
    """

    parameters: tuple[str, ...]
    prior_std: np.ndarray
    gap_noise: float
    information: np.ndarray
    eigenvalues: np.ndarray
    eigenvectors: np.ndarray
    posterior_std: np.ndarray
    collisions: int
    threshold: float

    @property
    def identifiable(self) -> np.ndarray:
        """Per direction, True if its eigenvalue reaches the threshold."""
        return self.eigenvalues >= self.threshold

    @property
    def directions(self) -> np.ndarray:
        """The identifiable directions, shape (p, d) (for :attr:`AdaptiveSyncObserver.directions`)."""
        return self.eigenvectors[:, self.identifiable]

    @property
    def determined(self) -> tuple[str, ...]:
        """Parameters whose posterior σ is at most ``1/√(1 + threshold)`` of their prior's."""
        ratio = self.posterior_std / self.prior_std
        return tuple(n for n, r in zip(self.parameters, ratio) if r <= 1.0 / math.sqrt(1.0 + self.threshold))

    def table(self) -> str:
        """The identifiability report as text."""
        lines = [f"{self.collisions} collisions, σ_g = {self.gap_noise * 1e6:.3g} µm "
                 f"(residual of the linearized fit); identifiable: eigenvalue ≥ {self.threshold:g}", "",
                 f"{'parameter':<20}{'prior σ':>12}{'posterior σ':>14}{'ratio':>9}"]
        for name, s0, s1 in zip(self.parameters, self.prior_std, self.posterior_std):
            scale, unit = (1e6, " µm") if name == "stop_offset" else (1.0, "")
            lines.append(f"{name:<20}{s0 * scale:>12.3g}{s1 * scale:>14.3g}{s1 / s0:>9.3f}{unit}")
        lines += ["", "directions of the whitened θ = (θ − θ_0)/σ_prior, by Fisher eigenvalue:"]
        for k, lam in enumerate(self.eigenvalues):
            v = self.eigenvectors[:, k]
            v = v * np.sign(v[np.argmax(np.abs(v))])
            terms = " ".join(f"{c:+.2f}·{n}" for c, n in sorted(zip(v, self.parameters), key=lambda t: -abs(t[0]))
                             if abs(c) >= 0.1)
            lines.append(f"  {lam:>12.4g}  {'identifiable' if self.identifiable[k] else 'not determined':<15} {terms}")
        return "\n".join(lines)


def identify(system: VibroImpactSystem, h: float, F, chi, collisions=None, t_collision=None,
             parameters: Sequence[str] = PARAMETERS, prior_std: Mapping[str, float] | None = None,
             threshold: float = 100.0, gap_noise: float | None = None, q0=None, u0=None,
             t0: float = 0.0) -> Identifiability:
    """The identifiability of θ from a record's collision times, at the nominal model.

    The sensitivities ``J_k = ∂g_pre,k/∂θ`` of the nominal observer's pre-impact gaps (perturbed
    slaves, θ held) give the Fisher information ``Σ_k J_kᵀ J_k / σ_g²``; σ_g is the residual of the
    gaps after one linearized (Gauss–Newton) fit, unless given.

    Parameters
    ----------
    system : VibroImpactSystem
    h : float
    F, chi, collisions, t_collision
        The record's inputs (as for :meth:`AdaptiveSyncObserver.run`).
    parameters : sequence of str
        Default: all of :data:`PARAMETERS` (the mass included, to show what it shares with the others).
    prior_std : mapping, optional
    threshold : float
        Eigenvalue from which a direction counts as identifiable (100: posterior σ ≤ 10 % of the prior's).
    gap_noise : float, optional
        σ_g, m.

    Returns
    -------
    Identifiability
    """
    obs = AdaptiveSyncObserver(system, h, parameters=tuple(parameters), prior_std=prior_std, adapt=False,
                               gate=math.inf)
    result = obs.run(F, chi, q0=q0, u0=u0, t0=t0, collisions=collisions, t_collision=t_collision)
    J, g = result.sensitivity, result.g_pre
    if g.size == 0:
        raise ShapeError("the record has no detected collision: nothing to identify")
    D = obs._prior
    Jw = J * D                                       # whitened sensitivities
    if gap_noise is None:
        A = np.eye(D.size) + Jw.T @ Jw / float(np.mean(g * g))
        zhat = -np.linalg.solve(A, Jw.T @ g) / float(np.mean(g * g))
        resid = g + Jw @ zhat
        gap_noise = math.sqrt(max(float(np.sum(resid ** 2)) / max(g.size - D.size, 1), 1e-24))
    info = Jw.T @ Jw / gap_noise ** 2
    lam, vec = np.linalg.eigh(info)
    order = np.argsort(lam)[::-1]
    lam, vec = np.maximum(lam[order], 0.0), vec[:, order]
    post = D * np.sqrt(np.diag(np.linalg.inv(np.eye(D.size) + info)))
    return Identifiability(parameters=obs.parameters, prior_std=D, gap_noise=gap_noise, information=info,
                           eigenvalues=lam, eigenvectors=vec, posterior_std=post, collisions=int(g.size),
                           threshold=float(threshold))
