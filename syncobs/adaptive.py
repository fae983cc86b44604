"""The adaptive observer of docs/design.md §11: the model's parameters updated from the pre-impact gap.

At a detected collision the real system is on its contact surface, ``g_i = 0``; the slave
is at ``g_pre,i = g_i(q_s⁻)``. With θ the model parameters, the slave's pre-impact gap is a
function ``g_pre(θ)`` of the whole past of F and χ, and the "measurement" at every collision is

.. math:: 0 = g_{pre}(\\theta^\\ast) + v, \\qquad v \\sim N(0, \\sigma_g^2),

v the timing and modelling error of one collision. The observer estimates θ by an extended
Kalman (recursive Gauss–Newton) update at each collision:

.. math::

    J = \\partial g_{pre} / \\partial\\theta, \\quad s = J P J^T + \\sigma_g^2, \\quad
    \\hat\\theta \\leftarrow \\hat\\theta - P J^T g_{pre} / s, \\quad
    P \\leftarrow P - P J^T J P / s \\ \\text{(Joseph form)},

then stabilized forgetting (``forgetting`` λ: the collisions of about the last 1/(1 − λ) count, the
prior's information stays), from F and the collision information only (the measured q and u are never used). J comes from
a bank of perturbed slaves run alongside, ``θ̂ + δ_j e_j`` with the same inputs (finite
differences of the forward sensitivity, jumps included); they are themselves observers, so the
differences stay bounded. P starts at the prior covariance (the identification uncertainty):
a direction of θ that the collision times do not determine keeps its prior value and band
instead of drifting (:func:`identify` computes these directions from the Fisher information
``Σ Jᵀ J / σ_g²``). σ_g is estimated on line from the innovations (Sage–Husa), floored by the
sampling's timing error ``h |γ| / √12``.

Every slave jumps at every detected collision (jump tolerance 0): the perturbed slaves then
take the same discrete decisions as the adapted one, which a finite difference needs (docs/design.md §3:
the tolerance changes no twin-experiment error).

The observer itself — the bank, the update, the slaves retuned after it — is the native core's
``so_adaptive`` (adaptive.c), which the AdaptiveSyncObserver FMU steps per doStep; this module is
its Python face, the identifiability analysis and the result.
"""

from __future__ import annotations

import ctypes
import math
import weakref
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from . import native
from ._checks import as_chi, as_collision_inputs, as_samples
from .exceptions import ParameterRangeError, ShapeError
from .mechanics import ContactSolverOptions, MoreauJean
from .model import VibroImpactSystem
from .native.tables import theta_table
from .observer import warn_late_stamps
from .trajectory import Trajectory, sample_times

__all__ = ["THETA", "PARAMETERS", "DEFAULT_PARAMETERS", "PRIOR_STD", "AdaptiveSyncObserver", "AdaptiveRun", "Identifiability",
           "identify", "parameters_of"]

THETA = {p.name: p for p in theta_table()}
"""The parameters θ by name, as the core declares them (``SO_THETA_TABLE``): nominal value, unit, display,
prior σ, additive or relative, bounds."""

PARAMETERS = tuple(THETA)
"""What can be adapted, in the core's order: the factors and the offset of
:meth:`~syncobs.model.VibroImpactSystem.scaled_matrices` (nominal: 1, the offset 0 m)."""

DEFAULT_PARAMETERS = tuple(p for p in PARAMETERS if p not in ("mass", "force_highpass"))
"""Adapted by default: all but the mass, and the force high-pass corner when the DAQ inverted one
(``force_highpass_inverse`` > 0). Scaling M, C, K, the friction forces and B together changes no
motion, so the masses are held and the others are per unit of the model's mass (:func:`parameters_of`
maps a real system onto them)."""

PRIOR_STD = {name: p.prior_std for name, p in THETA.items()}
"""Prior standard deviations (the core's): those of the twin's identification uncertainty
(:data:`syncobs.twin.IDENTIFICATION_UNCERTAINTY`, a uniform on [a, b] has (b − a)/√12); the DAQ's
high-pass corner is known to ±50 %."""


def _nominal(name: str) -> float:
    return THETA[name].nominal


def _shown(name: str) -> tuple[float, str]:
    """The display scale of a parameter and the unit to print after it (none for a factor)."""
    p = THETA[name]
    return p.display_scale, f" {p.display_unit}" if p.additive else ""


def parameters_of(nominal: VibroImpactSystem, mass: float = 1.0, damping: float = 1.0, stiffness: float = 1.0,
                  coupling_stiffness: float = 1.0, friction: float = 1.0, restitution: float = 1.0,
                  stop_offset: float = 0.0, force_gain_error: float = 0.0, force_highpass: float = 0.0,
                  force_highpass_inverse: float = 0.0) -> dict[str, float]:
    """The parameters θ (masses held) that give the same motion under the measured force as a real
    system ``nominal.scaled(mass=…, …)`` measured with a DAQ force gain error: the real equation
    divided by ``mass``, ``F_measured = (1 + force_gain_error) F``; the DAQ's high-pass of corner
    ``force_highpass`` (Hz) inverted with ``force_highpass_inverse`` gives ``force_highpass`` as their ratio
    (1 without either).

    Returns
    -------
    dict
        ``stiffness``, ``coupling_stiffness``, ``damping``, ``friction``, ``restitution``,
        ``stop_offset`` (m), ``force_gain``, ``force_highpass`` and ``mass`` (= 1).
    """
    corner = force_highpass / force_highpass_inverse if force_highpass > 0 and force_highpass_inverse > 0 else 1.0
    eps = float(np.max(nominal.restitution)) if nominal.m else 0.0
    return {"stiffness": stiffness / mass, "coupling_stiffness": coupling_stiffness, "damping": damping / mass,
            "friction": friction, "restitution": min(restitution, 1.0 / eps) if eps > 0 else restitution,
            "stop_offset": stop_offset, "force_gain": 1.0 / ((1.0 + force_gain_error) * mass),
            "force_highpass": corner, "mass": 1.0}


def _check_parameters(system: VibroImpactSystem, parameters: Sequence[str] | None, prior_std: Mapping | None,
                      force_highpass_inverse: float):
    native.tables.check_setting("adaptive", "force_highpass_inverse", force_highpass_inverse)
    if parameters is None:
        parameters = DEFAULT_PARAMETERS + (("force_highpass",) if force_highpass_inverse > 0 else ())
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
    if "force_highpass" in names and not force_highpass_inverse > 0:
        raise ParameterRangeError("force_highpass needs force_highpass_inverse: the corner (Hz) the DAQ inverted its "
                                  "force high-pass with")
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
        The adapted slave's estimate at the samples (g_pre, impacts, collisions and stamps_dropped as for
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
    misfit_statistic : ndarray, shape (K,)
        The model-misfit test after each collision: the mean normalized innovation squared
        ``ν² / (J P Jᵀ + σ₀²)`` over the last ``misfit_window`` collisions after the warm-up, with σ₀² the
        variance no parameter explains (the sampling's timing error and ``noise_floor``²); 0 before one.
    misfit : ndarray of bool, shape (K,)
        Whether the test was raised at each collision: from the 2W-th collision after the warm-up on (the
        first W let a wrong initial state synchronize), a window whose statistic is above the upper end of
        its chi-square band, ``χ²_{W, 1−α} / W``.
    misfit_band : float
        That upper end.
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
    misfit_statistic: np.ndarray
    misfit: np.ndarray
    misfit_band: float

    @property
    def model_misfit(self) -> bool:
        """The model-misfit verdict: the test was raised at some collision (a misfit shows where the motion
        reaches what the model class lacks). Then no θ of the class explains the collisions: θ̂ is the best
        fit, but ``theta_std`` is no confidence."""
        return bool(np.any(self.misfit))

    @property
    def stamps_dropped(self) -> np.ndarray:
        """Per contact, the time stamps that came later than ``stamp_latency`` samples (counted, not applied; a
        :class:`~syncobs.exceptions.LateStampWarning` when any), shape (m,), int64."""
        return self.trajectory.stamps_dropped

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
        """The adapted model: the nominal one at the final θ̂ (the force high-pass corner, a property of the
        measurement chain, is not part of it)."""
        return self.nominal.scaled(name=f"{self.nominal.name} (adapted)",
                                   **{k: v for k, v in self.estimate.items() if k != "force_highpass"})

    def held(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """θ̂ and its standard deviation held between collisions at the times ``t``: (N, p) each."""
        i = np.searchsorted(self.t[1:], np.asarray(t, dtype=float), side="right")
        return self.theta[i], self.theta_std[i]

    def table(self) -> str:
        """The estimate as text: start, final value and 1-σ band per parameter."""
        lines = [f"{'parameter':<20}{'start':>12}{'estimate':>14}{'1-σ':>12}{'prior σ':>12}"]
        for j, name in enumerate(self.parameters):
            scale, unit = _shown(name)
            lines.append(f"{name:<20}{self.theta[0, j] * scale:>12.5g}{self.theta[-1, j] * scale:>14.6g}"
                         f"{self.theta_std[-1, j] * scale:>12.3g}{self.theta_std[0, j] * scale:>12.3g}{unit}")
        rejected = int(np.sum(~self.accepted))
        lines.append(f"{self.g_pre.size} collisions ({rejected} rejected as outliers); "
                     f"final σ_g {self.gap_noise[-1] * 1e6 if self.gap_noise.size else float('nan'):.3g} µm")
        lines.append(self.misfit_summary())
        return "\n".join(lines)

    def misfit_summary(self) -> str:
        """One line: the verdict of the model-misfit test and its statistic against the band."""
        top = float(np.max(self.misfit_statistic)) if self.misfit_statistic.size else 0.0
        verdict = ("yes: the collisions are not explained by the model class; the 1-σ column is no confidence"
                   if self.model_misfit else "no")
        return (f"model misfit: {verdict} (largest window mean of the normalized innovations squared {top:.3g}, "
                f"band's upper end {self.misfit_band:.3g})")


@dataclass(frozen=True, eq=False)
class AdaptiveSyncObserver:
    """The synchronization-based observer (docs/design.md §3) that also adapts model parameters θ (§11).

    Parameters
    ----------
    system : VibroImpactSystem
        The nominal model: the start, θ = (1, …, 1; stop offset 0).
    h : float
        Sample period, s.
    parameters : sequence of str
        Which of :data:`PARAMETERS` to adapt (default :data:`DEFAULT_PARAMETERS`, and ``force_highpass``
        with a ``force_highpass_inverse``).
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
        λ ∈ (0, 1], stabilized forgetting after each update: in the prior-whitened coordinates z
        (prior N(0, I)) ``P⁻¹ ← λ P⁻¹ + (1 − λ) I`` and ``P⁻¹ z ← λ P⁻¹ z`` (the posterior to the
        power λ times the prior to 1 − λ), so about the last ``1 / (1 − λ)`` collisions count, P never
        exceeds the prior, and a direction the collisions do not determine returns to it. 1: every
        collision counts for ever. The default 0.995 (about 200 collisions, 40 s of the paper's record):
        the rigid-impact model's best parameters for a compliant stop move with the operating point, and a
        filter that keeps all the past becomes sure of an early, biased estimate — on twin experiments
        its σ was half the real error, with 0.995 it is about right (benchmarks/README.md).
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
    force_highpass_inverse : float
        The corner (Hz) with which the DAQ inverted the high-pass of its force sensor (0: none). The
        parameter ``force_highpass`` (the real corner over this one) then corrects the measured F by
        ``(1 − a'/z) / (1 − b/z)``, a' and b the discrete poles of the two corners.
    misfit_window : int
        W, the collisions over which the model-misfit test averages the normalized innovations squared
        (see :attr:`AdaptiveRun.misfit_statistic`).
    misfit_z : float
        The test's one-sided normal quantile: the band's upper end is ``χ²_{W, p} / W`` with p = Φ(z)
        (Wilson–Hilferty); 3.09, a false alarm rate of 1e-3 per window of independent innovations.
    stamp_latency : int
        How many samples late a time stamp may come and still be applied (0 … 64), as
        :class:`~syncobs.observer.SyncObserver`'s.
    adapt : bool
        False: θ stays at the start; the run only computes the sensitivities (see :func:`identify`).
    jump : {"K", "M", "none"}
    solver : ContactSolverOptions
    input_hold : {"foh", "zoh"}
    """

    system: VibroImpactSystem
    h: float
    parameters: tuple[str, ...] | None = None
    prior_std: Mapping[str, float] | None = None
    directions: np.ndarray | None = None
    gap_noise: float = 10e-6
    noise_adaptation: float = 0.02
    forgetting: float = 0.995
    fd_fraction: float = 0.1
    gate: float = 5.0
    noise_floor: float = 10e-6
    warmup: float = 5.0
    force_highpass_inverse: float = 0.0
    misfit_window: int = 50
    misfit_z: float = 3.09
    stamp_latency: int = 20
    adapt: bool = True
    jump: str = "K"
    solver: ContactSolverOptions = field(default_factory=ContactSolverOptions)
    input_hold: str = "foh"

    def __post_init__(self) -> None:
        names, std = _check_parameters(self.system, self.parameters, self.prior_std, self.force_highpass_inverse)
        object.__setattr__(self, "parameters", names)
        object.__setattr__(self, "_prior", std)
        for name, value in self._settings().items():  # the core's ranges (so_check_setting), the FMU's check
            native.tables.check_setting("adaptive", name, value)
        if self.directions is not None:
            V = np.asarray(self.directions, dtype=float)
            V = V[:, None] if V.ndim == 1 else V
            if V.ndim != 2 or V.shape[0] != len(names) or V.shape[1] == 0 or not np.all(np.isfinite(V)):
                raise ShapeError(f"directions must have shape ({len(names)}, d ≥ 1), got {np.shape(self.directions)}")
            object.__setattr__(self, "directions", V)
        template = MoreauJean(self.system, self.h, mode="switched", jump=self.jump, jump_tolerance=0.0,
                              solver=self.solver, input_hold=self.input_hold, stamp_latency=self.stamp_latency)
        object.__setattr__(self, "_template", template)

    @property
    def start(self) -> np.ndarray:
        """θ_0: the nominal model, shape (p,)."""
        return np.array([_nominal(n) for n in self.parameters])

    def _settings(self) -> dict[str, float]:
        """These settings by their names in the core's ``SO_ADAPTIVE_FIELDS``."""
        return {"gap_noise": self.gap_noise, "noise_floor": self.noise_floor,
                "noise_adaptation": self.noise_adaptation, "forgetting": self.forgetting,
                "fd_fraction": self.fd_fraction, "gate": self.gate, "warmup": self.warmup,
                "adapt": float(self.adapt), "force_highpass_inverse": self.force_highpass_inverse,
                "misfit_window": float(self.misfit_window), "misfit_z": self.misfit_z}

    def _settings_block(self) -> np.ndarray:
        """The core's ``SO_ADAPTIVE_FIELDS`` block of these settings."""
        layout = native.Layout("adaptive", self._template._native.dims)
        block = layout.new()
        values = self._settings()
        for name, view in layout.views(block).items():
            view[:] = values[name]
        return block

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
            Called as ``progress(k, N)`` after each block of samples.

        Returns
        -------
        AdaptiveRun
            With :attr:`AdaptiveRun.stamps_dropped` and, when any, one
            :class:`~syncobs.exceptions.LateStampWarning` per contact, as :meth:`SyncObserver.run
            <syncobs.observer.SyncObserver.run>`.
        """
        sysm, tmpl = self.system, self._template
        F = as_samples("F", F, sysm.r)
        N = F.shape[0]
        chi = np.ascontiguousarray(as_chi(chi, sysm.m, N), dtype=float)
        counts, tc = as_collision_inputs(collisions, t_collision, sysm.m, N)
        Fdot = tmpl.force_rates(F)
        core = _NativeAdaptive(self, q0, u0, t0)
        p, n, m = len(self.parameters), sysm.n, sysm.m
        closed = chi > 0.5
        detections = int(np.sum(closed[0]) + np.sum(closed[1:] & ~closed[:-1]))
        if counts is not None:
            detections += int(np.sum(np.diff(counts, axis=0) > 0))
        cap = detections + m + 1
        log = {"t": np.empty(cap), "contact": np.empty(cap, dtype=np.int32), "g": np.empty(cap),
               "J": np.empty((cap, p)), "theta": np.empty((cap, p)), "std": np.empty((cap, p)),
               "sigma": np.empty(cap), "ok": np.empty(cap, dtype=np.int8), "nis": np.empty(cap),
               "misfit": np.empty(cap, dtype=np.int8)}
        count = np.zeros(1, dtype=np.int64)
        lib, ptr = native.lib(), native.pointer
        lib.so_adaptive_log_to(core.handle, cap, ptr(log["t"]), ptr(log["contact"], ctypes.c_int32), ptr(log["g"]),
                               ptr(log["J"]), ptr(log["theta"]), ptr(log["std"]), ptr(log["sigma"]),
                               ptr(log["ok"], ctypes.c_int8), ptr(count, ctypes.c_int64))
        lib.so_adaptive_log_misfit_to(core.handle, ptr(log["nis"]), ptr(log["misfit"], ctypes.c_int8))
        out = {"q": np.empty((N, n)), "u": np.empty((N, n)), "g": np.empty((N, m)), "g_pre": np.empty((N, m)),
               "jumped": np.empty((N, m), dtype=np.int8), "impacts": np.empty((N, m), dtype=np.int64),
               "closed": np.empty((N, m), dtype=np.int8)}
        block = max(1, N // 100)
        a = 0
        while True:   # blocks of samples for the progress bar; a block's last row is taken by the next one
            b = min(a + block, N - 1)
            seg = slice(a, b + 1)
            status = lib.so_adaptive_run_record(
                core.handle, ptr(F[seg]), None if Fdot is None else ptr(Fdot[seg]), ptr(chi[seg]),
                None if counts is None else ptr(counts[seg]), None if tc is None else ptr(tc[seg]), b + 1 - a,
                *_row_pointers(out, a))
            if status == native.status("failed"):
                raise MemoryError(f"the native core could not allocate its scratch space: {core.error()}")
            if status == native.status("model_refused"):
                raise ParameterRangeError(f"{sysm.name}: the model at θ̂ = {core.estimate()[0].tolist()} was refused: "
                                          f"{core.error()}")
            if progress is not None:
                progress(b + 1, N)
            if b == N - 1:
                break
            a = b
        k = int(count[0])
        theta0, std0 = self.start, self._prior.copy()
        if self.directions is not None:
            T = self._prior[:, None] * self.directions
            std0 = np.sqrt(np.diag(T @ T.T))
        state = tmpl.split_state(core.state())
        traj = Trajectory(
            t=sample_times(N, self.h, t0), q=out["q"], u=out["u"], g=out["g"], chi=out["closed"], F=F,
            g_pre=out["g_pre"], impacts=out["impacts"],
            collisions=tmpl._collisions(out["impacts"], out["g_pre"], out["jumped"], None, t0),
            unconverged_steps=int(state["unconverged"][0]), stamps_dropped=state["stamps_dropped"].astype(np.int64),
            label=label)
        warn_late_stamps(traj.stamps_dropped, self.stamp_latency)
        return AdaptiveRun(
            trajectory=traj, parameters=self.parameters, t=np.concatenate([[t0], log["t"][:k]]),
            theta=np.vstack([theta0[None, :], log["theta"][:k]]),
            theta_std=np.vstack([std0[None, :], log["std"][:k]]), g_pre=log["g"][:k].copy(),
            sensitivity=log["J"][:k].copy(), contact=log["contact"][:k].astype(np.int64),
            gap_noise=log["sigma"][:k].copy(), accepted=log["ok"][:k] != 0, nominal=self.system,
            misfit_statistic=log["nis"][:k].copy(), misfit=log["misfit"][:k] != 0, misfit_band=core.misfit()[1])


def _row_pointers(out: dict[str, np.ndarray], a: int) -> list:
    """Pointers to row a of the outputs of a record."""
    kinds = {"jumped": ctypes.c_int8, "impacts": ctypes.c_int64, "closed": ctypes.c_int8}
    return [native.pointer(out[k][a:], kinds.get(k, ctypes.c_double))
            for k in ("q", "u", "g", "g_pre", "jumped", "impacts", "closed")]


class _NativeAdaptive:
    """An ``so_adaptive`` of the native core, freed with its owner."""

    def __init__(self, obs: AdaptiveSyncObserver, q0, u0, t0: float) -> None:
        lib, ptr = native.lib(), native.pointer
        tmpl = obs._template
        integ = tmpl._native
        model = integ.model
        self.settings = obs._settings_block()
        params = np.array([PARAMETERS.index(nm) for nm in obs.parameters], dtype=np.int32)
        prior = np.ascontiguousarray(obs._prior)
        T = None if obs.directions is None else np.ascontiguousarray(obs.directions)
        n = obs.system.n
        q0 = tmpl._vector("q0", q0, n)
        u0 = tmpl._vector("u0", u0, n)
        err = ctypes.create_string_buffer(512)
        handle = lib.so_adaptive_new(ptr(integ.dims, ctypes.c_int32), ptr(model), ptr(integ.options), ptr(self.settings),
                                     params.size, ptr(params, ctypes.c_int32), ptr(prior),
                                     0 if T is None else T.shape[1], None if T is None else ptr(T), ptr(q0), ptr(u0),
                                     float(t0), err, len(err))
        if not handle:
            raise ParameterRangeError(f"{obs.system.name}: {err.value.decode()}")
        self.handle = ctypes.c_void_p(handle)
        self.p = params.size
        self._finalizer = weakref.finalize(self, lib.so_adaptive_free, self.handle)

    def state(self) -> np.ndarray:
        """A copy of the adapted slave's state block."""
        lib = native.lib()
        size = int(lib.so_adaptive_state_size(self.handle))
        return np.ctypeslib.as_array(lib.so_adaptive_state(self.handle), shape=(size,)).copy()

    def error(self) -> str:
        """The message of the latest failure of the core (``so_adaptive_error``)."""
        return native.lib().so_adaptive_error(self.handle).decode("utf-8", "replace")

    def misfit(self) -> tuple[bool, float]:
        """Whether the model-misfit test is raised now, and the upper end of its band."""
        band = np.empty(1)
        raised = native.lib().so_adaptive_misfit(self.handle, None, native.pointer(band))
        return bool(raised), float(band[0])

    def estimate(self) -> tuple[np.ndarray, np.ndarray, float]:
        """θ̂, its standard deviations and σ_g now."""
        theta, std, sigma = np.empty(self.p), np.empty(self.p), np.empty(1)
        native.lib().so_adaptive_estimate(self.handle, native.pointer(theta), native.pointer(std),
                                          native.pointer(sigma))
        return theta, std, float(sigma[0])


@dataclass(frozen=True, eq=False)
class Identifiability:
    """What the collision times of a record tell about θ (docs/design.md §11).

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
            scale, unit = _shown(name)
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
             parameters: Sequence[str] | None = None, prior_std: Mapping[str, float] | None = None,
             threshold: float = 100.0, gap_noise: float | None = None, q0=None, u0=None,
             t0: float = 0.0, force_highpass_inverse: float = 0.0) -> Identifiability:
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
        Default: all of :data:`PARAMETERS` (the mass included, to show what it shares with the others;
        ``force_highpass`` with a ``force_highpass_inverse``).
    prior_std : mapping, optional
    threshold : float
        Eigenvalue from which a direction counts as identifiable (100: posterior σ ≤ 10 % of the prior's).
    gap_noise : float, optional
        σ_g, m.

    Returns
    -------
    Identifiability
    """
    if parameters is None:
        parameters = tuple(p for p in PARAMETERS if p != "force_highpass" or force_highpass_inverse > 0)
    obs = AdaptiveSyncObserver(system, h, parameters=tuple(parameters), prior_std=prior_std, adapt=False,
                               force_highpass_inverse=force_highpass_inverse,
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
