"""The FMUs syncobs builds (docs/design.md §7): one :class:`FmuRecord` per FMU in :data:`FMUS` and the
declaration of its variables, the source of truth for both kinds (pythonfmu and native), their
modelDescriptions, the binding files the C FMI layer reads, the orchestrator and the interface tables of docs/fmus.md.

Names follow the FMI structured naming convention with 1-based indices
(``q[1]``, ``M[1,2]``); value references are the positions in the declaration. Each
variable is bound to a field of the C layer's kind (``field``, ``index``: the field tables of
fmu_observer.c, fmu_plant.c, fmu_replay.c, fmu_adaptive.c), whose causality it has. The outputs are
declared there, in the C kind that computes them (type, unit, description), and read from the library
(:func:`kind_outputs`); the inputs and parameters here. The two observers share their inputs, state and
contact outputs and the model parameters (:func:`_observer_io`; SO_OBSERVER_IO_FIELDS in fmu.h).
"""

from __future__ import annotations

from dataclasses import dataclass
from types import MappingProxyType
from typing import Any, Callable

from ..model import VibroImpactSystem

__all__ = [
    "VariableSpec",
    "EnumerationType",
    "JUMP",
    "CONTACT",
    "INTERPOLATION",
    "model_parameters",
    "observer_interface",
    "adaptive_interface",
    "plant_interface",
    "replay_interface",
    "system_from_parameters",
    "system_from_named_values",
    "kind_outputs",
    "DEFAULT_STEP",
    "FmuRecord",
    "FMUS",
    "record_of",
    "interface_of",
]

DEFAULT_STEP = 5e-5
"""Default internal step of the observer and the plant, s (the paper's 20 kHz)."""


@dataclass(frozen=True)
class EnumerationType:
    """An FMI 2.0 ``<SimpleType>`` with an ``<Enumeration>``: items valued 1, 2, … in order.

    Attributes
    ----------
    name : str
        The type's name (``declaredType`` of its variables).
    description : str
    items : tuple of (str, str)
        Each item's name (what scenarios write, e.g. ``"K"``) and description.
    """

    name: str
    description: str
    items: tuple[tuple[str, str], ...]

    @property
    def names(self) -> list[str]:
        return [name for name, _ in self.items]

    def value_of(self, name: str) -> int:
        """The value of the item ``name`` (1-based); ``ValueError`` naming the items otherwise."""
        if name not in self.names:
            raise ValueError(f"{name!r} is not one of {', '.join(self.names)}")
        return self.names.index(name) + 1


JUMP = EnumerationType("Jump", "position jump of the observer at a detected collision", (
    ("K", "projection in the metric of the stiffness matrix K (docs/design.md §3)"),
    ("M", "projection in the metric of the mass matrix M"),
    ("none", "no position jump (velocity impact law only)"),
))
CONTACT = EnumerationType("Contact", "contact model of the plant", (
    ("rigid", "Newton impact law and Signorini condition"),
    ("compliant", "Kelvin-Voigt stop (spring and damper acting when penetrated)"),
))
INTERPOLATION = EnumerationType("Interpolation", "what the replay outputs between samples", (
    ("hold", "the last sample (zero-order hold)"),
    ("linear", "linear interpolation of the Reals (chi always held)"),
))


@dataclass(frozen=True)
class VariableSpec:
    """One FMU variable.

    Attributes
    ----------
    name : str
        FMI name, e.g. ``"q[1]"``.
    type : {"Real", "Integer", "Boolean", "String", "Enumeration"}
    causality : {"parameter", "input", "output"}
    description : str
    unit : str or None
        A key of :data:`syncobs.fmi.units.SI_UNITS` (Reals only).
    start : Any
        Start value (parameters and inputs); for an Enumeration, the item's name.
    field : str
        The field of the C kind the variable is bound to (default: the name without its index).
    index : int
        The entry of that field (row-major for matrices).
    enumeration : EnumerationType, optional
        The declared type of an Enumeration.
    """

    name: str
    type: str
    causality: str
    description: str
    unit: str | None = None
    start: Any = None
    field: str = ""
    index: int = 0
    enumeration: EnumerationType | None = None

    def __post_init__(self) -> None:
        if not self.field:
            object.__setattr__(self, "field", self.name.split("[", 1)[0])
        if (self.type == "Enumeration") != (self.enumeration is not None):
            raise ValueError(f"{self.name}: an Enumeration variable and only it has an enumeration type")


def _parameter_fields():
    """The model's fields (``SO_MODEL_TABLE`` of the core), the matrices first (the FMUs' value references)."""
    from ..native.tables import model_fields

    return sorted(model_fields(), key=lambda f: -f.ndim)


def _entries(shape: tuple[int, ...]):
    """The indices of an array of this shape, row-major."""
    return ((i, j) for i in range(shape[0]) for j in range(shape[1])) if len(shape) == 2 else \
        ((i,) for i in range(shape[0]))


def _entry_name(field: str, index: tuple[int, ...]) -> str:
    return f"{field}[{','.join(str(i + 1) for i in index)}]"


def model_parameters(system: VibroImpactSystem) -> list[VariableSpec]:
    """Parameters for every constant of the system: ``M[i,j]``, …, ``lambda_N[j]``."""
    specs = []
    for field in _parameter_fields():
        a = getattr(system, field.name)
        for k, index in enumerate(_entries(a.shape)):
            specs.append(VariableSpec(_entry_name(field.name, index), "Real", "parameter",
                                      f"{field.description} ({','.join(str(i + 1) for i in index)})", field.unit,
                                      float(a[index]), index=k))
    return specs


def system_from_parameters(template: VibroImpactSystem, values: dict[str, Any]) -> VibroImpactSystem:
    """The system whose constants are the parameter values (validated: raises ``ValueError``)."""
    changes = {}
    for field in _parameter_fields():
        a = getattr(template, field.name).copy()
        for index in _entries(a.shape):
            a[index] = values[_entry_name(field.name, index)]
        changes[field.name] = a
    return template.replace(**changes)


def system_from_named_values(values: dict[str, Any], name: str = "system") -> VibroImpactSystem:
    """A system from parameter values alone (``M[1,1]`` … ``lambda_N[p]``), sizes read from the names: each
    dimension of the model's fields is the largest index given along it."""
    import re

    import numpy as np

    fields = _parameter_fields()
    known = {f.name: f for f in fields}
    entries: dict[str, dict[tuple[int, ...], float]] = {}
    dims: dict[str, int] = {}
    for key, value in values.items():
        m = re.fullmatch(r"(\w+)\[([\d,]+)\]", key)
        if m and m.group(1) in known and len(index := tuple(int(i) - 1 for i in m.group(2).split(","))) == \
                known[m.group(1)].ndim:
            entries.setdefault(m.group(1), {})[index] = float(value)
            for d, i in zip(known[m.group(1)].shape, index):
                dims[d] = max(dims.get(d, 0), i + 1)
    arrays = {}
    for field in fields:
        a = np.zeros(tuple(dims.get(d, 0) for d in field.shape))
        for index, value in entries.get(field.name, {}).items():
            a[index] = value
        arrays[field.name] = a
    return VibroImpactSystem(name=name, **arrays)


def _state_parameters(n: int) -> list[VariableSpec]:
    return ([VariableSpec(f"q0[{i + 1}]", "Real", "parameter", f"initial position q[{i + 1}]", "m", 0.0, index=i)
             for i in range(n)]
            + [VariableSpec(f"u0[{i + 1}]", "Real", "parameter", f"initial velocity u[{i + 1}]", "m/s", 0.0, index=i)
               for i in range(n)])


def _step_parameter() -> VariableSpec:
    return VariableSpec("h", "Real", "parameter",
                        "internal step of the Moreau-Jean scheme; a communication step must be a whole multiple",
                        "s", DEFAULT_STEP)


def _system_parameters(system: VibroImpactSystem) -> list[VariableSpec]:
    """The model constants, the initial state and the internal step: shared by the observer and the plant."""
    return model_parameters(system) + _state_parameters(system.n) + [_step_parameter()]


def kind_outputs(kind: str, dims: dict[str, int]) -> list[VariableSpec]:
    """The output variables of a kind of the C FMI layer, in its field table's order, as it declares them
    (``so_fmu_kind_output``: fmu_<kind>.c, and SO_OBSERVER_IO_FIELDS for the observers).

    Parameters
    ----------
    kind : str
        ``"observer"``, ``"plant"``, ``"replay"``, ``"adaptive"``.
    dims : dict
        The sizes ``n``, ``r``, ``m`` the fields' entries run over.

    Returns
    -------
    list of VariableSpec
        ``name`` for a field of one entry, ``name[i]`` (1-based) for each entry of a field of size n, r or m,
        ``name_<θ name>`` for each parameter of the core's θ table for a field of size theta (its unit the
        parameter's).
    """
    from ..adaptive import THETA
    from .instance import kind_output_fields

    specs = []
    for field, dim, typ, unit, description in kind_output_fields(kind):
        unit_of = unit or None
        if dim == "theta":
            specs += [VariableSpec(f"{field}_{p.name}", typ, "output",
                                   description.format(theta=p.name, theta_description=p.description), p.unit,
                                   field=field, index=p.index) for p in THETA.values()]
        elif dim:
            specs += [VariableSpec(f"{field}[{i + 1}]", typ, "output", description.format(i=i + 1), unit_of,
                                   index=i) for i in range(dims[dim])]
        else:
            specs.append(VariableSpec(field, typ, "output", description, unit_of))
    return specs


def _dims(system: VibroImpactSystem) -> dict[str, int]:
    return {"n": system.n, "r": system.r, "m": system.m}


def _input_specs(r: int, what: str) -> list[VariableSpec]:
    """The inputs F and their slope over the step (F at the steps' midpoints, docs/design.md §2)."""
    return ([VariableSpec(f"F[{j + 1}]", "Real", "input", f"{what} F[{j + 1}]", "N", 0.0, index=j) for j in range(r)]
            + [VariableSpec(f"F_rate[{j + 1}]", "Real", "input",
                            f"dF[{j + 1}]/dt over the coming step (0: F held; a replay's F_rate, or, in the "
                            "native FMI 2.0 kind, the derivative passed with fmi2SetRealInputDerivatives)", "N/s", 0.0, index=j)
               for j in range(r)])


def _per_contact(m: int, name: str, type_: str, causality: str, description, unit: str | None = None,
                 start: Any = None) -> list[VariableSpec]:
    """``name[1] … name[m]``; description(i) gives each one's text (i 1-based)."""
    return [VariableSpec(f"{name}[{i + 1}]", type_, causality, description(i + 1), unit, start, index=i)
            for i in range(m)]


def _observer_io(system: VibroImpactSystem) -> tuple[list[VariableSpec], list[VariableSpec]]:
    """The inputs and parameters both observers have (SO_OBSERVER_IO_FIELDS, whose outputs q, u, g, g_pre,
    impacts and stamps_dropped the C layer declares): the inputs F, F_rate, chi, collisions, t_collision; the
    model, state, step, jump and stamp_latency parameters. Returned as (inputs, parameters), each observer
    placing its own after each part."""
    m = system.m
    inputs = (
        _input_specs(system.r, "measured input force")
        + _per_contact(m, "chi", "Boolean", "input",
                       lambda i: f"measured contact signal of contact {i} (true while closed)", None, False)
        + _per_contact(m, "collisions", "Integer", "input",
                       lambda i: f"counter of contact onsets of contact {i} (a DAQ counter channel): a rise is a "
                       "collision even if chi was never seen closed; leave unconnected for chi alone", None, 0)
        + _per_contact(m, "t_collision", "Real", "input",
                       lambda i: f"time of the latest onset of contact {i} (negative: none): places the impact "
                       "inside the step it happened in", "s", -1.0))
    parameters = _system_parameters(system) + [
        VariableSpec("jump", "Enumeration", "parameter",
                     "position jump at a detected collision: K (K-metric projection), M, or none", None, "K",
                     enumeration=JUMP),
        VariableSpec("stamp_latency", "Integer", "parameter",
                     "samples a time stamp may come late and still be applied (the observer takes the samples "
                     "since its impact again; 0 ... 64); also the window that merges the level edge, counter "
                     "rise and stamp of one impact", None, 20)]
    return inputs, parameters


def observer_interface(system: VibroImpactSystem) -> list[VariableSpec]:
    """SyncObserver: the observers' variables (:func:`_observer_io`) and the outputs of fmu_observer.c (jumped,
    rejected, rejected_g_pre, synchronized); the jump tolerance and onset-gate parameters."""
    from ..mechanics import OnsetGate

    gate = OnsetGate()
    inputs, parameters = _observer_io(system)
    return (
        inputs
        + kind_outputs("observer", _dims(system))
        + parameters
        + [
           VariableSpec("gate", "Real", "parameter",
                        "onset gate: an onset with |g_pre| beyond gate times the contact's robust |g_pre| scale (and "
                        "beyond gate_floor) is rejected; 0: none", "1", gate.gate),
           VariableSpec("gate_floor", "Real", "parameter", "noise floor of g_pre: the onset gate is never below it",
                        "m", gate.floor),
           VariableSpec("gate_warmup", "Integer", "parameter",
                        "accepted collisions of a contact before its onset gate acts", None, gate.warmup),
           VariableSpec("sync_multiple", "Real", "parameter",
                        "synchronized needs the robust |g_pre| scale within this multiple of gate_floor", "1",
                        gate.sync_multiple),
           VariableSpec("sync_rejected", "Real", "parameter",
                        "synchronized needs at most this weighted share of onsets rejected", "1", gate.sync_rejected),
           VariableSpec("jump_tolerance", "Real", "parameter",
                        "fixed part of the jump tolerance delta: the jump fires only if |g_pre| > delta", "m", 0.0),
           VariableSpec("jump_tolerance_auto", "Boolean", "parameter",
                        "add h*|gamma| (the travel of the contact point in one step) to the jump tolerance",
                        None, True)]
    )


def adaptive_interface(system: VibroImpactSystem) -> list[VariableSpec]:
    """AdaptiveSyncObserver: the observers' variables (:func:`_observer_io`), and θ̂ with its standard deviation
    (``theta_<name>``, ``theta_std_<name>`` for each parameter of the core's θ table) and σ_g; a prior σ per
    parameter (``prior_std_<name>``, 0: held) and the settings of the update (docs/design.md §11). Its slaves jump at
    every detected collision."""
    from ..adaptive import DEFAULT_PARAMETERS, THETA, AdaptiveSyncObserver

    defaults = AdaptiveSyncObserver.__dataclass_fields__

    inputs, parameters = _observer_io(system)
    return (
        inputs
        + kind_outputs("adaptive", _dims(system))
        + parameters
        + [VariableSpec(f"prior_std_{p.name}", "Real", "parameter",
                        f"prior standard deviation of theta_{p.name} (0: held at the model's value)", p.unit,
                        p.prior_std if p.name in DEFAULT_PARAMETERS else 0.0, field="prior_std", index=p.index)
           for p in THETA.values()]
        + [VariableSpec(name, "Real", "parameter", text, unit, float(defaults[name].default))
           for name, text, unit in (
               ("gap_noise", "initial standard deviation of the pre-impact gap", "m"),
               ("noise_floor", "least standard deviation of the pre-impact gap", "m"),
               ("noise_adaptation", "weight of a collision in the running gap variance", "1"),
               ("forgetting", "stabilized forgetting factor, in (0, 1]: about the last 1/(1 - forgetting) collisions "
                "count (1: all)", "1"),
               ("fd_fraction", "finite-difference step of the perturbed slaves, fraction of each prior sigma", "1"),
               ("gate", "innovations beyond this many predicted standard deviations are not used", "1"),
               ("warmup", "time before the first update", "s"),
               ("force_highpass_inverse", "corner the DAQ inverted its force high-pass with (0: none); with a "
                "prior_std for force_highpass the real corner is adapted and F corrected", "Hz"),
               ("misfit_z", "one-sided normal quantile of the misfit test's chi-square band (3.09: 1e-3)", "1"))]
        + [VariableSpec("misfit_window", "Integer", "parameter", "collisions over which the misfit test averages",
                        None, int(defaults["misfit_window"].default))]
    )


def plant_interface(system: VibroImpactSystem) -> list[VariableSpec]:
    """ImpactPlant: input F; outputs q, u, g, chi, collisions, t_collision; model, state, contact and sensor
    parameters."""
    from ..mechanics import CONTACT_STIFFNESS

    return (
        _input_specs(system.r, "input force")
        + kind_outputs("plant", _dims(system))
        + _system_parameters(system)
        + [
           VariableSpec("contact", "Enumeration", "parameter",
                        "contact model: rigid (Newton impacts) or compliant (Kelvin-Voigt stop)", None, "rigid",
                        enumeration=CONTACT),
           VariableSpec("contact_stiffness", "Real", "parameter", "stiffness of the compliant stop", "N/m", CONTACT_STIFFNESS),
           VariableSpec("substeps", "Integer", "parameter", "internal sub-steps per step of the compliant plant",
                        None, 10),
           VariableSpec("chi_threshold", "Real", "parameter", "chi is true while g <= chi_threshold (compliant)",
                        "m", 0.0),
           VariableSpec("chi_delay", "Real", "parameter", "detection delay of chi, rounded to whole steps", "s", 0.0),
           VariableSpec("noise_q", "Real", "parameter", "standard deviation of white noise on q", "m", 0.0),
           VariableSpec("noise_u", "Real", "parameter", "standard deviation of white noise on u", "m/s", 0.0),
           VariableSpec("seed", "Integer", "parameter", "seed of the sensor noise", None, 0)]
    )


def replay_interface(r: int, m: int, n: int) -> list[VariableSpec]:
    """MeasurementReplay: outputs F, chi, q, u, collisions, t_collision and der(F) of a measurement file."""
    return (
        kind_outputs("replay", {"n": n, "r": r, "m": m})
        + [VariableSpec("file", "String", "parameter",
                        "measurement file: CSV (t,F,chi,q1..,u1..) or a syncobs MCAP; empty: the file embedded at build time", None, ""),
           VariableSpec("interpolation", "Enumeration", "parameter",
                        "Reals between samples: hold (last sample) or linear; chi is always held", None, "hold",
                        enumeration=INTERPOLATION)]
    )


def _replay_of(system: VibroImpactSystem) -> list[VariableSpec]:
    return replay_interface(system.r, system.m, system.n)


@dataclass(frozen=True)
class FmuRecord:
    """One FMU syncobs builds: all that the builder, the C layer, the master and the docs need to know of it.

    Attributes
    ----------
    model_name : str
        Its modelName and modelIdentifier (``"SyncObserver"``).
    kind : str
        The kind of the C FMI layer that runs it: ``so_<kind>_kind`` in fmu_<kind>.c (SO_FMU_KINDS in fmu.h).
    description : str
        The description in its modelDescription.
    interface : callable
        ``interface(system) -> list[VariableSpec]``: its variables, sized for a system.
    host_packages : tuple of str
        What its pythonfmu kind imports from the host's Python.
    embeds_data : bool
        Whether a measurement given to the builder is embedded in its resources (``data.csv``).
    """

    model_name: str
    kind: str
    description: str
    interface: Callable[[VibroImpactSystem], list[VariableSpec]]
    host_packages: tuple[str, ...] = ("numpy",)
    embeds_data: bool = False

    @property
    def script(self) -> str:
        """Its pythonfmu script in fmu_src/ (a module name of its own, a class named :attr:`model_name`)."""
        return f"syncobs_{self.kind}_fmu.py"


FMUS = MappingProxyType({record.model_name: record for record in (
    FmuRecord("SyncObserver", "observer",
              "Synchronization-based state observer using only collision time information (syncobs)",
              observer_interface),
    FmuRecord("ImpactPlant", "plant",
              "Vibro-impact plant with rigid (Newton) or compliant (Kelvin-Voigt) stops and a contact sensor (syncobs)",
              plant_interface),
    FmuRecord("MeasurementReplay", "replay",
              "Replay of a logged measurement (t, F, chi, q, u) at the communication points (syncobs)",
              _replay_of, host_packages=("numpy", "mcap", "zstandard", "protobuf"), embeds_data=True),
    FmuRecord("AdaptiveSyncObserver", "adaptive",
              "Synchronization-based observer that adapts its model parameters from the pre-impact gaps (syncobs)",
              adaptive_interface),
)})
"""The FMUs syncobs builds, by model name; adding one is a record here, its C kind and its script."""


def record_of(model_name: str) -> FmuRecord:
    """The record of one of the FMUs syncobs builds; ``ValueError`` naming the known ones otherwise."""
    try:
        return FMUS[model_name]
    except KeyError:
        raise ValueError(f"unknown FMU {model_name!r}; known: {', '.join(FMUS)}") from None


def interface_of(model_name: str, system: VibroImpactSystem) -> list[VariableSpec]:
    """The declaration of one of the FMUs, sized for ``system``."""
    return record_of(model_name).interface(system)
