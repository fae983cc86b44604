"""The plant of docs/design.md §4: the master system, rigid or compliant.

- :class:`RigidPlant`: the geometric unilateral constraint with Newton's law,
  integrated with the same Moreau–Jean scheme as the observer, so plant and
  observer started from different states synchronize. Also the open-loop
  "simulation" of the paper (the model fed the measured F, no χ).
- :class:`CompliantPlant`: a unilateral Kelvin–Voigt stop of stiffness k_c (it
  pushes, never pulls) whose damping gives the restitution ε on the contact's
  effective mass, integrated with internal sub-steps: finite contact duration,
  as in the real setup. The "real" system of twin experiments.

Both count their impacts and locate each inside its step (``Trajectory.impacts``,
``Trajectory.t_impact``): what a DAQ's counter and edge-capture channels record.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from .mechanics import CONTACT_STIFFNESS, ContactSolverOptions, MoreauJean
from .model import VibroImpactSystem
from .trajectory import Trajectory

__all__ = ["RigidPlant", "CompliantPlant"]


@dataclass(frozen=True, eq=False)
class RigidPlant:
    """The model with geometric unilateral constraints (closed iff g(q_M) ≤ 0).

    Parameters
    ----------
    system : VibroImpactSystem
    h : float
        Sample period = integration step, s.
    solver : ContactSolverOptions
    input_hold : {"foh", "zoh"}
        F over a step (docs/design.md §2).
    locate_impacts : bool
        Apply each impact at the instant its free partial step reaches the stop, inside the step (as the
        observer applies a time-stamped collision), instead of the plain closed step (default).
    """

    system: VibroImpactSystem
    h: float
    solver: ContactSolverOptions = field(default_factory=ContactSolverOptions)
    input_hold: str = "foh"
    locate_impacts: bool = False

    @property
    def integrator(self) -> MoreauJean:
        """The Moreau–Jean integrator in geometric mode."""
        return MoreauJean(self.system, self.h, mode="geometric", solver=self.solver, input_hold=self.input_hold,
                          locate_impacts=self.locate_impacts)

    def simulate(self, F, q0=None, u0=None, t0: float = 0.0, label: str = "plant") -> Trajectory:
        """Simulate from ``(q0, u0)`` under the inputs F sampled at ``t_k = t0 + k h``.

        Parameters
        ----------
        F : array_like, shape (N,) or (N, r)
            Inputs, N, held over each step.
        q0, u0 : array_like, shape (n,), optional
            Initial state, m and m/s (zeros by default).

        Returns
        -------
        Trajectory
            N samples; ``chi[k]`` is the contact closed in step k (``g(q_M) ≤ 0``).
        """
        return self.integrator.simulate(F, q0=q0, u0=u0, t0=t0, label=label)


@dataclass(frozen=True, eq=False)
class CompliantPlant:
    """The system with unilateral Kelvin–Voigt stops: ``λ_i = max(0, −k_c g_i − d_c,i γ_i)`` while
    ``g_i < 0`` — the stop pushes, never pulls; the contact ends when the force returns to zero.

    ``d_c,i = 2 ζ_i √(k_c m_eff,i)`` with ``m_eff,i = 1 / (W_iᵀ M⁻¹ W_i)`` and ζ solving
    ``ε(ζ) = ε_i`` for the unilateral oscillator (constants.c: closed forms for the under- and
    overdamped cases, ε(1) = e⁻² ≈ 0.135; ζ at most 10, ε ≈ 0.0024), so that an isolated mass
    rebounds with ε. Per kernel step the spring acts at the midpoint position and the damper at the mean
    of the step's start and end velocities (implicit: second order, so the rebound is ε to 0.1 % at 10
    sub-steps). Friction is the set-valued Coulomb law with the known normal forces.

    Parameters
    ----------
    system : VibroImpactSystem
    h : float
        Sample period, s.
    contact_stiffness : float
        k_c, N/m (default :data:`~syncobs.mechanics.CONTACT_STIFFNESS`).
    substeps : int
        Integration steps per sample (k_c = 10⁸ N/m and h = 50 µs: ω_c h / substeps ≈ 0.06).
    adaptive : bool
        Sub-step only near contact: a sample in which every stop stays open is one
        step of h (:class:`MoreauJean`'s ``adaptive``).
    solver : ContactSolverOptions
    input_hold : {"foh", "zoh"}
        F over a step (docs/design.md §2).
    """

    system: VibroImpactSystem
    h: float
    contact_stiffness: float = CONTACT_STIFFNESS
    substeps: int = 10
    adaptive: bool = True
    solver: ContactSolverOptions = field(default_factory=ContactSolverOptions)
    input_hold: str = "foh"

    @property
    def integrator(self) -> MoreauJean:
        """The Moreau–Jean integrator in compliant mode, at ``h / substeps``."""
        return MoreauJean(self.system, self.h, mode="compliant", contact_stiffness=self.contact_stiffness,
                          substeps=self.substeps, adaptive=self.adaptive, solver=self.solver,
                          input_hold=self.input_hold)

    def simulate(self, F, q0=None, u0=None, t0: float = 0.0, label: str = "real") -> Trajectory:
        """Simulate; as :meth:`RigidPlant.simulate`, with ``chi[k] = g(q_k) ≤ 0`` (stop compressed)."""
        return self.integrator.simulate(F, q0=q0, u0=u0, t0=t0, label=label)
