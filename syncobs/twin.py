"""The twin experiment: the paper's comparison with a simulated "real" system.

A compliant plant whose parameters deviate from the model by a few per cent
stands in for the laboratory setup; the sensor models turn its motion into a
measurement (F, χ, q, u). The observer (fed F and χ) and the open-loop
simulation (fed F only) are then compared with the measurement by the
measures of docs/design.md §6, as in the paper's results section.
"""

from __future__ import annotations

import concurrent.futures
import dataclasses
import functools
import math
import os
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Callable

import numpy as np

from ._checks import as_chi, as_collision_inputs, as_nonnegative, as_positive, as_samples
from .excitation import ModulatedExcitation
from .exceptions import ParameterRangeError
from .measurement import Measurement
from .mechanics import CONTACT_STIFFNESS, MoreauJean
from .metrics import ErrorSummary, summarize_estimates
from .model import VibroImpactSystem, paper_2dof
from .observer import SyncObserver
from .plant import CompliantPlant, RigidPlant
from .sensors import SensorModel
from .trajectory import Trajectory, sample_times

if TYPE_CHECKING:
    from .adaptive import AdaptiveRun

__all__ = ["Mismatch", "Unmodelled", "TwinExperiment", "TwinResult", "PAPER_RESULTS", "IDENTIFICATION_UNCERTAINTY", "drawn_system",
           "COLLISION_INPUTS"]

PAPER_RESULTS = {"observer": (2.9, 2.4), "simulation": (8.5, 6.8)}
"""The paper's (e_q %, e_u %) on its experiment."""


@dataclass(frozen=True)
class Mismatch:
    """How the "real" plant deviates from the model: factors on the model's matrices (all 1 and no
    offset by default: the exact model; :func:`drawn_system` draws one from the identification uncertainty).

    Attributes
    ----------
    mass, damping, stiffness : float
        Factors on M, C, K (the friction normal forces scale with the mass).
    coupling_stiffness : float
        Extra factor on the off-diagonal entries of K (changes the mode shapes).
    friction, restitution : float
        Factors on μ and ε (ε clipped to [0, 1]).
    stop_offset : float
        Added to the contact offsets w, m.
    """

    mass: float = 1.0
    damping: float = 1.0
    stiffness: float = 1.0
    coupling_stiffness: float = 1.0
    friction: float = 1.0
    restitution: float = 1.0
    stop_offset: float = 0.0

    def __post_init__(self) -> None:
        for name in ("mass", "damping", "stiffness", "coupling_stiffness", "friction", "restitution"):
            as_nonnegative(f"mismatch {name}", getattr(self, name))
        if self.mass <= 0.0:
            raise ParameterRangeError(f"mismatch mass = {self.mass} must be > 0")
        if not math.isfinite(self.stop_offset):
            raise ParameterRangeError(f"mismatch stop_offset = {self.stop_offset} must be finite")

    def apply(self, model: VibroImpactSystem) -> VibroImpactSystem:
        """The real system: the model with these deviations."""
        return model.scaled(name=f"{model.name} (real)", **dataclasses.asdict(self))


@dataclass(frozen=True)
class Unmodelled:
    """What a "real" system has that the model class lacks: a twin outside the model class, on which the
    adaptive observer's model-misfit test must say so (docs/design.md §3). The real system gets extra coordinates
    (measured are the model's n); all zero by default: in the class.

    Attributes
    ----------
    third_mass : float
        A mass hanging on coordinate ``on`` by a spring and a damper, as a fraction of that coordinate's
        mass (0: none; a few per cent is a loose sensor, a cable, a bolted part).
    third_mass_frequency : float
        Natural frequency of that mass on its spring with its host held, Hz.
    third_mass_damping_ratio : float
        Its damping ratio.
    on : int
        The coordinate it hangs on, 0-based (the paper preset: 1, mass 2).
    inter_mass_damping : float
        A damper between coordinates 0 and 1, N s/m: the one the paper's identification dropped.
    """

    third_mass: float = 0.0
    third_mass_frequency: float = 25.0
    third_mass_damping_ratio: float = 0.02
    on: int = 1
    inter_mass_damping: float = 0.0

    def __post_init__(self) -> None:
        for name in ("third_mass", "third_mass_damping_ratio", "inter_mass_damping"):
            as_nonnegative(f"unmodelled {name}", getattr(self, name))
        as_positive("third_mass_frequency", self.third_mass_frequency)
        if not (isinstance(self.on, int) and self.on >= 0):
            raise ParameterRangeError(f"unmodelled on = {self.on!r} must be a coordinate index ≥ 0")

    def apply(self, system: VibroImpactSystem) -> VibroImpactSystem:
        """The real system: ``system`` with the inter-mass damper in C and the third mass as coordinate n
        (``M_nn = ratio · M_on,on``, spring ``k = M_nn (2π f)²`` and damper ``2 ζ √(k M_nn)`` between it and
        coordinate ``on``; no contact, friction or input acts on it)."""
        n = system.n
        if self.on >= n or (self.inter_mass_damping > 0.0 and n < 2):
            raise ParameterRangeError(f"unmodelled: {system.name} has {n} coordinates")
        C = system.C.copy()
        C[:2, :2] += self.inter_mass_damping * np.array([[1.0, -1.0], [-1.0, 1.0]])
        if self.third_mass == 0.0:
            return system.replace(C=C, name=f"{system.name} (unmodelled damper)")
        m3 = self.third_mass * system.M[self.on, self.on]
        k = m3 * (2.0 * math.pi * self.third_mass_frequency) ** 2
        c = 2.0 * self.third_mass_damping_ratio * math.sqrt(k * m3)
        link = np.zeros((n + 1, n + 1))
        link[[self.on, n], [self.on, n]] = 1.0
        link[[self.on, n], [n, self.on]] = -1.0

        def grown(A: np.ndarray, extra: np.ndarray) -> np.ndarray:
            out = np.zeros((n + 1, n + 1))
            out[:n, :n] = A
            return out + extra

        def padded(A: np.ndarray) -> np.ndarray:
            return np.vstack([A, np.zeros((1, A.shape[1]))])

        M = grown(system.M, 0.0)
        M[n, n] = m3
        return system.replace(M=M, C=grown(C, c * link), K=grown(system.K, k * link), B=padded(system.B),
                              W=padded(system.W), W_T=padded(system.W_T), name=f"{system.name} (unmodelled mass)")


IDENTIFICATION_UNCERTAINTY = {
    "mismatch.mass": {"normal": [1.0, 0.01]},
    "mismatch.stiffness": {"normal": [1.0, 0.03]},
    "mismatch.coupling_stiffness": {"normal": [1.0, 0.05]},
    "mismatch.damping": {"uniform": [0.8, 1.25]},
    "mismatch.friction": {"uniform": [0.7, 1.3]},
    "mismatch.restitution": {"uniform": [0.6, 1.6]},
    "mismatch.stop_offset": {"normal": [0.0, 2e-5]},
    "sensors.force_gain_error": {"normal": [0.0, 0.01]},
}
"""How well the model is known (docs/design.md §4): one distribution per parameter of the "real" system, as a
sweep's [parameters] table (factors on the model; the stop offset in m; the DAQ's force gain error).
Masses from a scale (1 %), stiffnesses from static tests (3 %, the coupling 5 %), damping from decay
records (±20 %), friction (±30 %) and restitution (−40 … +60 %) the least known, the stop within
20 µm, the force sensor's calibration 1 %."""

UNCERTAINTY_SEED = 20260
"""Seed of the draws of :data:`IDENTIFICATION_UNCERTAINTY`: draw i is the same system everywhere."""


def drawn_system(draw: int) -> tuple[Mismatch, float]:
    """Draw ``draw`` of the identification uncertainty: the real system's mismatch and the force gain
    error of its DAQ."""
    from .draws import sample_values

    values = sample_values({"seed": UNCERTAINTY_SEED, "parameters": IDENTIFICATION_UNCERTAINTY}, int(draw))
    mismatch = Mismatch(**{k.split(".", 1)[1]: v for k, v in values.items() if k.startswith("mismatch.")})
    return mismatch, values["sensors.force_gain_error"]


REAL_KERNEL_STEP = 5e-6
"""The longest kernel step of a twin's real (compliant) plant, s: the paper's 20 kHz with 10 sub-steps."""

COLLISION_INPUTS = ("level", "counter", "time")
"""What a twin's observers get of the collisions (docs/design.md §3)."""


@dataclass(frozen=True)
class TwinExperiment:
    """A twin experiment's settings.

    Parameters
    ----------
    model : VibroImpactSystem
        The observer's and the simulation's model (default: the paper preset).
    duration : float
        Record length, s (paper: 130 s).
    rate : float
        Sampling rate, Hz (paper: 20 kHz).
    seed : int
        Seed of the excitation (the sensor noise uses ``sensors.seed``).
    mismatch : Mismatch or None
        The real plant's deviation from the model; None (default): draw ``draw`` of
        :data:`IDENTIFICATION_UNCERTAINTY` (with its force gain error added to the sensors').
    draw : int
        Which draw of the identification uncertainty the real system is (when ``mismatch`` is None).
    sensors : SensorModel
        The measurement chain (default: small noise and the DAQ's 0.5 Hz high-pass,
        inverted with a 0.34 Hz estimate: about 2 % force error near 8 Hz).
    contact_stiffness : float
        Stiffness of the real plant's compliant stop, N/m.
    jumps : tuple of str
        The observer variants to run.
    q0_observer, u0_observer : array_like or None
        The observer's initial state (the paper: the correct one, zero).
    collision_input : {"level", "counter", "time"} or tuple of them
        What the observers get of the collisions (docs/design.md §3): the sampled contact level χ (the
        paper), also the DAQ's onset counter, or also the onset time stamps; several: one observer per
        variant and input (labels ``observer (K, counter)``).
    adaptive : bool
        Also run the adaptive observer (docs/design.md §11, from the model, on the first collision input) and,
        as its yardstick, the oracle observer: the fixed observer given the real system's parameters
        (per unit mass, :func:`syncobs.adaptive.parameters_of`).
    unmodelled : Unmodelled or None
        What the real system has beyond the model class (None: nothing); its extra coordinates are not
        measured, and the oracle gets the in-class part only.
    """

    model: VibroImpactSystem = field(default_factory=paper_2dof)
    duration: float = 130.0
    rate: float = 20e3
    seed: int = 0
    mismatch: Mismatch | None = None
    sensors: SensorModel = field(default_factory=lambda: SensorModel(
        noise_q=1e-6, noise_u=2e-4, noise_F=5e-3, force_highpass=0.5, force_highpass_inverse=0.34, seed=1))
    contact_stiffness: float = CONTACT_STIFFNESS
    jumps: tuple[str, ...] = ("K", "none")
    q0_observer: tuple[float, ...] | None = None
    u0_observer: tuple[float, ...] | None = None
    collision_input: str | tuple[str, ...] = "level"
    draw: int = 0
    adaptive: bool = False
    unmodelled: Unmodelled | None = None

    def __post_init__(self) -> None:
        as_positive("duration", self.duration)
        as_positive("rate", self.rate)
        if not self.rate > self.lowest_rate:
            omega_model = 2.0 * math.pi * float(self.model.eigenfrequencies()[-1])
            raise ParameterRangeError(
                f"rate = {self.rate:g} Hz is too low for this twin: it must exceed {self.lowest_rate:.4g} Hz "
                f"(the scheme is stable for ω h < 2 with the model's highest eigenfrequency ω = {omega_model:.4g} "
                f"rad/s, and the excitation's highest frequency {self._excitation_top / (2.0 * math.pi):.4g} Hz "
                "needs more than two samples a period)")
        steps = self.duration * self.rate
        if not (round(steps) >= 1 and steps < 2.0 ** 53):
            raise ParameterRangeError(
                f"duration × rate = {steps:.4g} steps: a record needs at least one and fewer than 2**53 (the "
                "sample counter k of t = t0 + k h, exact in a double)")
        if not self.jumps:
            raise ParameterRangeError("jumps must name at least one observer variant")
        for ci in self.collision_inputs:
            if ci not in COLLISION_INPUTS:
                raise ParameterRangeError(f"collision_input {ci!r} is not one of {', '.join(COLLISION_INPUTS)}")

    @property
    def collision_inputs(self) -> tuple[str, ...]:
        return (self.collision_input,) if isinstance(self.collision_input, str) else tuple(self.collision_input)

    @property
    def real(self) -> tuple[Mismatch, SensorModel]:
        """The real system's mismatch and the measurement chain (a draw when ``mismatch`` is None)."""
        if self.mismatch is not None:
            return self.mismatch, self.sensors
        mismatch, gain = drawn_system(self.draw)
        return mismatch, dataclasses.replace(self.sensors, force_gain_error=self.sensors.force_gain_error + gain)

    @property
    def _excitation_top(self) -> float:
        return ModulatedExcitation(self.duration, seed=self.seed).omega[1]

    @property
    def lowest_rate(self) -> float:
        """The sampling rate, Hz, a twin needs more than: ``max(ω_max / 2, 2 f_exc)``.

        The midpoint scheme (docs/design.md §2) is the Störmer–Verlet of the free motion, stable for
        ``ω_max h < 2`` with ω_max (rad/s) the model's highest undamped eigenfrequency (a closed
        contact only lowers it); the excitation's highest frequency ``f_exc = ω(t)_max / 2π`` needs
        more than two samples a period. Paper preset: 46.26 Hz (ω_max = 92.51 rad/s; f_exc = 10 Hz).
        """
        omega_model = 2.0 * math.pi * float(self.model.eigenfrequencies()[-1])
        return max(omega_model / 2.0, self._excitation_top / math.pi)

    @property
    def h(self) -> float:
        """Sample period, s."""
        return 1.0 / self.rate

    @property
    def n_samples(self) -> int:
        """Samples in the record, ``round(duration · rate) + 1``."""
        return int(round(self.duration * self.rate)) + 1

    def real_motion(self, records: bool = True) -> Trajectory:
        """The real plant's motion under the excitation: what :meth:`measure` measures. It depends on the
        model, the mismatch (or draw), the unmodelled part, the contact stiffness, the duration, the rate and
        the seed, not on the sensors or the observers: experiments that differ only there can share it.

        ``records`` False: only what this experiment's measurement is made of (t, q, u, g, F, chi; the onset
        counts and times only for a collision input other than the level), no impact counts.
        """
        F = _excitation(self.duration, self.seed, self.n_samples, self.h)
        real_system = self.real[0].apply(self.model)
        if self.unmodelled is not None:
            real_system = self.unmodelled.apply(real_system)
        # the stiff stop resolved whatever the sampling rate: kernel steps of at most 5 µs (ω_c h ≈ 0.06)
        substeps = max(10, math.ceil(self.h / REAL_KERNEL_STEP - 1e-9))
        plant = CompliantPlant(real_system, self.h, contact_stiffness=self.contact_stiffness, substeps=substeps)
        real = plant.simulate(F) if records else _plant_motion(plant, F, self.collision_inputs != ("level",))
        n = self.model.n
        if real.q.shape[1] > n:  # the unmodelled coordinates are not measured
            real = dataclasses.replace(real, q=np.ascontiguousarray(real.q[:, :n]),
                                       u=np.ascontiguousarray(real.u[:, :n]))
        return real

    def measure(self, real: Trajectory | None = None) -> tuple[Trajectory, Measurement]:
        """Simulate the real plant under the excitation (or take ``real``, this experiment's
        :meth:`real_motion` computed before) and measure it."""
        real = self.real_motion() if real is None else real
        return real, self.real[1].measure(real)

    def run(self) -> TwinResult:
        """Measure, then run the observers and the open-loop simulation on the measurement (side by
        side on the cores: the native core releases the GIL)."""
        real, meas = self.measure()
        results = _side_by_side(self._jobs(meas, records=True), None)
        adaptation = results.pop("observer (adaptive)", None)
        estimates: dict[str, Trajectory] = dict(results)
        if adaptation is not None:
            estimates["observer (adaptive)"] = adaptation.trajectory
        summaries = summarize_estimates(self.model, {label: (est.q, est.u) for label, est in estimates.items()},
                                        meas.q, meas.u)
        return TwinResult(self, real, meas, estimates, summaries, adaptation)

    def summaries(self, real: Trajectory | None = None, threads: int | None = None) -> dict[str, ErrorSummary]:
        """The error summaries of :meth:`run`, bit for bit, without its records: the observers and the
        simulation record q and u only (what the measures read), the sample times and collision tables are
        not built.

        Parameters
        ----------
        real : Trajectory, optional
            This experiment's :meth:`real_motion` (that of ``records=False`` is enough), computed before (it
            is not changed).
        threads : int, optional
            Estimates run side by side (default: one per core; 1: one after the other, for a process
            among others that already fill the cores).
        """
        _, meas = self.measure(self.real_motion(records=False) if real is None else real)
        results = _side_by_side(self._jobs(meas, records=False), threads)
        adaptation = results.pop("observer (adaptive)", None)
        estimates = {label: (est.q, est.u) if isinstance(est, Trajectory) else est for label, est in results.items()}
        if adaptation is not None:
            estimates["observer (adaptive)"] = (adaptation.trajectory.q, adaptation.trajectory.u)
        return summarize_estimates(self.model, estimates, meas.q, meas.u)

    def _jobs(self, meas: Measurement, records: bool) -> dict[str, Callable[[], object]]:
        """The estimates to run on a measurement, by label: each job returns a Trajectory (``records``) or
        its ``(q, u)``; the adaptive observer's its AdaptiveRun."""
        several = len(self.collision_inputs) > 1
        jobs: dict[str, Callable[[], object]] = {}
        if not records:  # the inputs checked and converted once, F's rates made once, for every estimate
            F = as_samples("F", meas.F, self.model.r)
            chi = as_chi(meas.chi, self.model.m, F.shape[0])
            rates: dict[tuple[float, str], np.ndarray | None] = {}
        for ci in self.collision_inputs:
            extra = _collision_kwargs(meas, ci)
            for jump in self.jumps:
                label = f"observer ({jump}, {ci})" if several else f"observer ({jump})"
                if records:
                    observer = SyncObserver(self.model, self.h, jump=jump)
                    jobs[label] = functools.partial(observer.run, meas.F, meas.chi, q0=self.q0_observer,
                                                    u0=self.u0_observer, **extra)
                else:
                    observer = _observer(self.model, self.h, jump)
                    jobs[label] = functools.partial(_observer_states, observer, F, chi,
                                                    _rates(rates, observer.integrator, F), q0=self.q0_observer,
                                                    u0=self.u0_observer, **extra)
        if records:
            jobs["simulation"] = functools.partial(RigidPlant(self.model, self.h).simulate, meas.F,
                                                   label="simulation")
        else:
            integ = _simulation_integrator(self.model, self.h)
            jobs["simulation"] = functools.partial(_simulation_states, integ, F, _rates(rates, integ, F))
        if self.adaptive:
            jobs["observer (adaptive)"], jobs["observer (oracle)"] = self._adaptive_jobs(meas)
        return jobs

    def true_parameters(self) -> dict[str, float]:
        """The real system's parameters as the adaptive observer sees them (per unit of the model's mass,
        the DAQ's force gain error in ``force_gain``)."""
        from .adaptive import parameters_of

        mismatch, sensors = self.real
        return parameters_of(self.model, **dataclasses.asdict(mismatch), force_gain_error=sensors.force_gain_error,
                             force_highpass=sensors.force_highpass, force_highpass_inverse=self.force_inversion)

    @property
    def force_inversion(self) -> float:
        """The corner (Hz) the measurement chain inverts its force high-pass with (0: none): what the
        adaptive observer is told."""
        s = self.sensors
        return s.force_highpass_inverse if s.force_highpass > 0.0 else 0.0

    def _adaptive_jobs(self, meas: Measurement):
        from .adaptive import AdaptiveSyncObserver

        extra = _collision_kwargs(meas, self.collision_inputs[0])
        truth = {k: v for k, v in self.true_parameters().items() if k != "force_highpass"}
        oracle = self.model.scaled(name=f"{self.model.name} (oracle)", **truth)
        adaptive = AdaptiveSyncObserver(self.model, self.h, force_highpass_inverse=self.force_inversion)
        return (functools.partial(adaptive.run, meas.F, meas.chi, q0=self.q0_observer,
                                  u0=self.u0_observer, **extra),
                functools.partial(SyncObserver(oracle, self.h).run, meas.F, meas.chi, q0=self.q0_observer,
                                  u0=self.u0_observer, label="observer (oracle)", **extra))


def _collision_kwargs(meas: Measurement, collision_input: str) -> dict:
    """The observer's collision inputs from a measurement for one of :data:`COLLISION_INPUTS`."""
    extra = {}
    if collision_input != "level":
        extra["collisions"] = meas.collisions
    if collision_input == "time":
        extra["t_collision"] = meas.t_collision
    return extra


def _side_by_side(jobs: dict[str, Callable[[], object]], threads: int | None) -> dict[str, object]:
    """Each job's result by label, ``threads`` of them at a time (default: one per core; the native core
    releases the GIL)."""
    workers = min(len(jobs), threads or os.cpu_count() or 1)
    if workers == 1:
        return {label: job() for label, job in jobs.items()}
    with concurrent.futures.ThreadPoolExecutor(max_workers=workers) as pool:
        futures = {label: pool.submit(job) for label, job in jobs.items()}
    return {label: f.result() for label, f in futures.items()}


@functools.lru_cache(maxsize=16)
def _observer(model: VibroImpactSystem, h: float, jump: str) -> SyncObserver:
    """The twin's observer of a model (kept for the next experiments on the same model object: it is immutable
    and its runs take their state from the caller; a singular K warns at the first only)."""
    return SyncObserver(model, h, jump=jump)


@functools.lru_cache(maxsize=16)
def _simulation_integrator(model: VibroImpactSystem, h: float) -> MoreauJean:
    """The integrator of the twin's open-loop simulation of a model (kept as :func:`_observer`)."""
    return RigidPlant(model, h).integrator


def _rates(made: dict, integ, F: np.ndarray) -> np.ndarray | None:
    """``integ.force_rates(F)``, made once for every integrator of the same step and input hold (kept in
    ``made``)."""
    key = (integ.h, integ.input_hold)
    if key not in made:
        made[key] = integ.force_rates(F)
    return made[key]


def _observer_states(observer: SyncObserver, F: np.ndarray, chi: np.ndarray, rates: np.ndarray | None, q0=None,
                     u0=None, collisions=None, t_collision=None) -> tuple[np.ndarray, np.ndarray]:
    """The q and u of ``observer.run(F, chi, …)``, recording nothing else (F checked, chi as floats, ``rates``
    the integrator's ``force_rates(F)``); a run that dropped a time stamp or rejected an onset is taken again by
    :meth:`SyncObserver.run`, which warns of it."""
    integ = observer.integrator
    counts, t_c = as_collision_inputs(collisions, t_collision, integ.system.m, F.shape[0])
    state = integ.new_state(q0, u0)
    out = integ.run(state, F, chi, rates, counts, t_c, outputs=())
    ended = integ.split_state(state)
    if ended["stamps_dropped"].any() or ended["rejected"].any():
        traj = observer.run(F, chi, q0=q0, u0=u0, collisions=collisions, t_collision=t_collision)
        return traj.q, traj.u
    return out["q"], out["u"]


def _plant_motion(plant: CompliantPlant, F, onsets: bool) -> Trajectory:
    """``plant.simulate(F)`` with only what a measurement is made of: t, q, u, g, F and chi, and with ``onsets``
    the onset counts and impact times (a DAQ's counter and edge capture); no impact counts."""
    integ = plant.integrator
    F = as_samples("F", F, integ.system.r)
    N, t0 = F.shape[0], 0.0
    state = integ.new_state()
    out = integ.run(state, F, np.zeros((N, integ.system.m)), integ.force_rates(F), t0=t0,
                    outputs=("g", "closed") + (("onset", "count") if onsets else ()))
    return Trajectory(t=sample_times(N, integ.h, t0), q=out["q"], u=out["u"], g=out["g"], chi=out["closed"], F=F,
                      t_impact=np.where(out["onset"] >= 0.0, t0 + out["onset"], np.nan) if onsets else None,
                      onsets=out["count"].astype(np.int64) if onsets else None,
                      unconverged_steps=int(integ.split_state(state)["unconverged"][0]), label="real")


def _simulation_states(integ: MoreauJean, F: np.ndarray, rates: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
    """The q and u of a :class:`RigidPlant`'s ``simulate(F)``, ``integ`` its integrator, recording nothing else
    (F checked, ``rates`` the integrator's ``force_rates(F)``)."""
    out = integ.run(integ.new_state(), F, np.zeros((F.shape[0], integ.system.m)), rates, outputs=())
    return out["q"], out["u"]


@functools.lru_cache(maxsize=2)
def _excitation(duration: float, seed: int, n_samples: int, h: float) -> np.ndarray:
    """The §5 force at the samples, read-only (kept: a sweep's samples share their excitation)."""
    F = ModulatedExcitation(duration, seed=seed).force(sample_times(n_samples, h))
    F.setflags(write=False)
    return F


@dataclass(frozen=True, eq=False)
class TwinResult:
    """What a twin experiment produced: the real motion, its measurement, the estimates and their errors."""

    experiment: TwinExperiment
    real: Trajectory
    measurement: Measurement
    estimates: dict[str, Trajectory]
    summaries: dict[str, ErrorSummary]
    adaptation: AdaptiveRun | None = None

    def table(self) -> str:
        """The paper-style error table as text."""
        exp = self.experiment
        impacts = int(np.sum(np.diff(self.measurement.chi, axis=0) > 0))
        lines = [
            f"twin experiment: {exp.model.name}, {exp.duration:g} s at {exp.rate / 1e3:g} kHz, "
            f"{impacts} detected collisions, seed {exp.seed}",
            "",
            f"{'estimate':<18}{'e_q [%]':>9}{'e_u [%]':>9}{'e_E [%]':>9}{'peaking-free [%]':>18}",
        ]
        for label, s in self.summaries.items():
            lines.append(f"{label:<18}{s.e_q:>9.2f}{s.e_u:>9.2f}{s.e_E:>9.2f}{s.e_pf:>18.2f}")
        po, ps = PAPER_RESULTS["observer"], PAPER_RESULTS["simulation"]
        lines += [
            "",
            f"paper (experiment): observer {po[0]} / {po[1]} %, simulation {ps[0]} / {ps[1]} %",
            "e_q, e_u: 100 · mean ‖x̂ − x‖₂ / max ‖x‖₂ (docs/design.md §6); e_E: the same in the energy norm;",
            "peaking-free: energy-norm error with the impact-mirrored states (docs/design.md §6).",
        ]
        if self.adaptation is not None:
            from .adaptive import THETA

            truth = self.experiment.true_parameters()
            run = self.adaptation
            lines += ["", "adaptive observer (docs/design.md §11): θ̂ at the end, the real system's value, and how far off",
                      run.table(), ""]
            for name, value, sd in zip(run.parameters, run.theta[-1], run.theta_std[-1]):
                off = value - truth[name]
                p = THETA[name]
                shown = f"{p.shown(off):+.2f} {p.display_unit}" if p.additive else f"{100 * off / truth[name]:+.2f} %"
                lines.append(f"  {name:<20} truth {truth[name]:.6g}, off by {shown} ({abs(off) / sd:.1f} σ)")
        return "\n".join(lines)
