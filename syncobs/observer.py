"""The synchronization-based state observer of docs/design.md §3 (Baumann & Leine; Preiswerk & Leine).

A copy of the model, the slave, whose unilateral constraints are switched by
the measured contact signal χ(t) of the real system, eq. (6):
``−λ_i ∈ Upr(γ_i)`` while ``χ_i = 1`` and ``λ_i = 0`` while ``χ_i = 0``.
At a detected collision (rising edge of χ_i) the slave records how far it was
from the contact, ``g_pre,i = g_i(q_s⁻)``, and its position jumps onto
``{g_i = 0}``. With an exact model the error Lyapunov function, eq. (11),

.. math:: V = \\tfrac12 (e_u^T M e_u + e_q^T K e_q), \\quad e = x_m - x_s,

never increases, and goes to zero while collisions keep coming.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field

import numpy as np

from .exceptions import JumpFallbackWarning, LateStampWarning, RejectedOnsetWarning
from .mechanics import ContactSolverOptions, MoreauJean, OnsetGate
from .model import VibroImpactSystem
from .trajectory import Trajectory

__all__ = ["SyncObserver", "lyapunov"]


@dataclass(frozen=True, eq=False)
class SyncObserver:
    """The slave system driven by (F, χ).

    Parameters
    ----------
    system : VibroImpactSystem
        The model (friction included).
    h : float
        Sample period of F and χ = integration step, s.
    jump : {"K", "M", "none"}
        Position jump at a detected collision: K-metric projection onto
        ``{g_i = 0}`` (default; never increases V), M-metric projection, or none
        (the original observer). With a singular K, "K" falls back to "M" with a
        :class:`~syncobs.exceptions.JumpFallbackWarning`.
    jump_tolerance : float or array_like (m,) or None
        δ, m: the jump fires only if ``|g_pre,i| > δ_i``. ``None`` (default):
        ``δ_i = h |γ_i(u_s⁻)|``, the distance the contact point travels in one
        sample, below which a sampled χ cannot tell the slave is off. 0: always jump.
    solver : ContactSolverOptions
    input_hold : {"foh", "zoh"}
        F over a step (docs/design.md §2): at its midpoint (default, second order) or held.
    stamp_latency : int
        How many samples late a time stamp may come and still be applied (0 … 64, default 20): the
        observer keeps its last samples and, when a stamp for a past time arrives, takes them again from
        the sample before t_c with the impact placed at t_c. A later stamp is counted per contact
        (``stamps_dropped`` of the run's state) and not applied. Within the same bound a level edge, a
        counter rise and a stamp of one impact are merged into one collision.
    onset_gate : OnsetGate or None
        The onset gate and the synchronization signal (docs/design.md §3). The default :class:`OnsetGate`
        (``gate = 0``) rejects no onset: it keeps the robust scale of the accepted |g_pre|, the statistics
        and ``synchronized``. With ``gate =`` :data:`~syncobs.mechanics.RECOMMENDED_GATE` (6) an onset
        beyond 6 robust scales and beyond 0.2 mm, after 10 accepted collisions of its contact, is
        rejected. None: every onset is applied and ``synchronized`` stays false.
    """

    system: VibroImpactSystem
    h: float
    jump: str = "K"
    jump_tolerance: float | np.ndarray | None = None
    solver: ContactSolverOptions = field(default_factory=ContactSolverOptions)
    input_hold: str = "foh"
    stamp_latency: int = 20
    onset_gate: OnsetGate | None = field(default_factory=OnsetGate)
    integrator: MoreauJean = field(init=False, repr=False)

    def __post_init__(self) -> None:
        integ = MoreauJean(self.system, self.h, mode="switched", jump=self.jump,
                           jump_tolerance=self.jump_tolerance, solver=self.solver, input_hold=self.input_hold,
                           stamp_latency=self.stamp_latency, onset_gate=self.onset_gate)
        if self.jump == "K" and integ.jump_metric == "M":
            warnings.warn("K is singular: the position jump uses the M metric instead", JumpFallbackWarning,
                          stacklevel=3)
        object.__setattr__(self, "integrator", integ)

    def run(self, F, chi, q0=None, u0=None, t0: float = 0.0, label: str | None = None, collisions=None,
            t_collision=None) -> Trajectory:
        """Run the observer over a record of inputs.

        Parameters
        ----------
        F : array_like, shape (N,) or (N, r)
            Measured inputs at ``t_k = t0 + k h``, N.
        chi : array_like, shape (N,) or (N, m)
            Measured contact signal, 0/1.
        q0, u0 : array_like, shape (n,), optional
            The observer's initial state, m and m/s (zeros by default).
        collisions : array_like, shape (N, m), optional
            A counter of contact onsets: a rise is a collision even if χ was never sampled closed.
        t_collision : array_like, shape (N, m), optional
            With ``collisions``: the time of the latest onset, s; the impact and the position jump are
            then placed at that time, inside the sample (docs/design.md §3), and the jump tolerance needs no
            allowance for timing (only the fixed part of δ applies).

        Returns
        -------
        Trajectory
            The estimate at the samples, with ``g_pre`` (held, NaN before the first
            collision), ``impacts``, one ``collisions`` row per detected collision and ``stamps_dropped``
            (a :class:`~syncobs.exceptions.LateStampWarning` when any), ``rejected`` and ``rejections`` (the
            onsets the gate refused, a :class:`~syncobs.exceptions.RejectedOnsetWarning` when any),
            ``synchronized`` (N,) and ``gate`` (N, m). The record is causal, what the
            observer FMU outputs: sample k as estimated at t_k; a late stamp corrects the samples from its
            arrival on.
        """
        traj = self.integrator.simulate(F, chi=chi, q0=q0, u0=u0, t0=t0,
                                        label=label if label is not None else f"observer ({self.jump})",
                                        collisions=collisions, t_collision=t_collision)
        warn_late_stamps(traj.stamps_dropped, self.stamp_latency)
        for i in np.flatnonzero(traj.rejected):
            rows = traj.rejections[traj.rejections["contact"] == i]
            worst = rows[np.argmax(np.abs(rows["g_pre"]))]
            warnings.warn(f"{traj.rejected[i]} onsets of contact {i + 1} were rejected by the onset gate: their "
                          f"predicted gap lay beyond the gate (largest |g_pre| = {abs(worst['g_pre']):.3g} m at "
                          f"t = {worst['t']:.6g} s, gate {worst['gate']:.3g} m; see rejections)",
                          RejectedOnsetWarning, stacklevel=2)
        return traj


def warn_late_stamps(stamps_dropped: np.ndarray, stamp_latency: int) -> None:
    """One :class:`~syncobs.exceptions.LateStampWarning` per contact with dropped time stamps, naming the contact
    (1-based) and the count; attributed to the caller of the observer's ``run``.

    Parameters
    ----------
    stamps_dropped : ndarray of int, shape (m,)
        Per contact, the time stamps that came later than ``stamp_latency`` samples.
    stamp_latency : int
        The observer's bound, samples.
    """
    for i in np.flatnonzero(stamps_dropped):
        warnings.warn(f"{stamps_dropped[i]} time stamps of contact {i + 1} came later than stamp_latency = "
                      f"{stamp_latency} samples and were not applied (see stamps_dropped)", LateStampWarning,
                      stacklevel=3)


def lyapunov(system: VibroImpactSystem, master: Trajectory, slave: Trajectory) -> np.ndarray:
    """``V_k = ½ (e_uᵀ M e_u + e_qᵀ K e_q)`` of the error ``e = x_m − x_s``, eq. (11), J; shape (N,)."""
    eq = master.q - slave.q
    eu = master.u - slave.u
    return 0.5 * (np.einsum("ki,ij,kj->k", eu, system.M, eu) + np.einsum("ki,ij,kj->k", eq, system.K, eq))

