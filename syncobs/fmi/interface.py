"""The variables of the three FMUs (DESIGN §7): one source of truth for the
modelDescription, the FMU scripts, the orchestrator and the README tables.

Names follow the FMI structured naming convention with 1-based indices
(``q[1]``, ``M[1,2]``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from ..model import VibroImpactSystem

__all__ = [
    "VariableSpec",
    "model_parameters",
    "observer_interface",
    "plant_interface",
    "replay_interface",
    "system_from_parameters",
    "system_from_named_values",
    "DEFAULT_STEP",
]

DEFAULT_STEP = 5e-5
"""Default internal step of the observer and the plant, s (the paper's 20 kHz)."""


@dataclass(frozen=True)
class VariableSpec:
    """One FMU variable.

    Attributes
    ----------
    name : str
        FMI name, e.g. ``"q[1]"``.
    type : {"Real", "Integer", "Boolean", "String"}
    causality : {"parameter", "input", "output"}
    description : str
    unit : str or None
        A key of :data:`syncobs.fmi.units.SI_UNITS` (Reals only).
    start : Any
        Start value (parameters and inputs).
    """

    name: str
    type: str
    causality: str
    description: str
    unit: str | None = None
    start: Any = None


_MATRIX_UNITS = {"M": "kg", "C": "N.s/m", "K": "N/m", "B": "1", "W": "1", "W_T": "1"}
_VECTOR_UNITS = {"w": "m", "restitution": "1", "mu": "1", "lambda_N": "N"}
_DESCRIPTIONS = {
    "M": "mass matrix entry",
    "C": "damping matrix entry",
    "K": "stiffness matrix entry",
    "B": "input matrix entry (generalized force per input)",
    "W": "contact direction entry (g = W^T q + w)",
    "W_T": "friction direction entry (gamma_T = W_T^T u)",
    "w": "contact distance offset",
    "restitution": "Newton restitution coefficient, in [0, 1]",
    "mu": "Coulomb friction coefficient",
    "lambda_N": "known normal force of the friction contact",
}


def model_parameters(system: VibroImpactSystem) -> list[VariableSpec]:
    """Parameters for every constant of the system: ``M[i,j]``, …, ``lambda_N[j]``."""
    specs = []
    for field, unit in _MATRIX_UNITS.items():
        a = getattr(system, field)
        for i in range(a.shape[0]):
            for j in range(a.shape[1]):
                specs.append(VariableSpec(f"{field}[{i + 1},{j + 1}]", "Real", "parameter",
                                          f"{_DESCRIPTIONS[field]} ({i + 1},{j + 1})", unit, float(a[i, j])))
    for field, unit in _VECTOR_UNITS.items():
        a = getattr(system, field)
        for i in range(a.shape[0]):
            specs.append(VariableSpec(f"{field}[{i + 1}]", "Real", "parameter",
                                      f"{_DESCRIPTIONS[field]} ({i + 1})", unit, float(a[i])))
    return specs


def system_from_parameters(template: VibroImpactSystem, values: dict[str, Any]) -> VibroImpactSystem:
    """The system whose constants are the parameter values (validated: raises ``ValueError``)."""
    changes = {}
    for field in list(_MATRIX_UNITS) + list(_VECTOR_UNITS):
        a = getattr(template, field).copy()
        for index in ((i, j) for i in range(a.shape[0]) for j in range(a.shape[1])) if a.ndim == 2 else \
                ((i,) for i in range(a.shape[0])):
            name = f"{field}[{','.join(str(i + 1) for i in index)}]"
            a[index] = values[name]
        changes[field] = a
    return template.replace(**changes)


def system_from_named_values(values: dict[str, Any], name: str = "system") -> VibroImpactSystem:
    """A system from parameter values alone (``M[1,1]`` … ``lambda_N[p]``), sizes read from the names."""
    import re

    import numpy as np

    entries: dict[str, dict[tuple[int, ...], float]] = {}
    for key, value in values.items():
        m = re.fullmatch(r"(\w+)\[([\d,]+)\]", key)
        if m and m.group(1) in _MATRIX_UNITS or m and m.group(1) in _VECTOR_UNITS:
            entries.setdefault(m.group(1), {})[tuple(int(i) - 1 for i in m.group(2).split(","))] = float(value)
    n = 1 + max(i for i, _ in entries["M"])
    r = 1 + max((j for _, j in entries.get("B", {})), default=-1)
    m_ = 1 + max((i for (i,) in entries.get("w", {})), default=-1)
    p = 1 + max((i for (i,) in entries.get("mu", {})), default=-1)
    shapes = {"M": (n, n), "C": (n, n), "K": (n, n), "B": (n, r), "W": (n, m_), "W_T": (n, p),
              "w": (m_,), "restitution": (m_,), "mu": (p,), "lambda_N": (p,)}
    arrays = {}
    for field, shape in shapes.items():
        a = np.zeros(shape)
        for index, value in entries.get(field, {}).items():
            a[index] = value
        arrays[field] = a
    return VibroImpactSystem(name=name, **arrays)


def _state_parameters(n: int) -> list[VariableSpec]:
    return ([VariableSpec(f"q0[{i + 1}]", "Real", "parameter", f"initial position q[{i + 1}]", "m", 0.0)
             for i in range(n)]
            + [VariableSpec(f"u0[{i + 1}]", "Real", "parameter", f"initial velocity u[{i + 1}]", "m/s", 0.0)
               for i in range(n)])


def _step_parameter() -> VariableSpec:
    return VariableSpec("h", "Real", "parameter",
                        "internal step of the Moreau-Jean scheme; a communication step must be a whole multiple",
                        "s", DEFAULT_STEP)


def _system_parameters(system: VibroImpactSystem) -> list[VariableSpec]:
    """The model constants, the initial state and the internal step: shared by the observer and the plant."""
    return model_parameters(system) + _state_parameters(system.n) + [_step_parameter()]


def _state_outputs(n: int, what: str) -> list[VariableSpec]:
    return ([VariableSpec(f"q[{i + 1}]", "Real", "output", f"{what} position q[{i + 1}]", "m") for i in range(n)]
            + [VariableSpec(f"u[{i + 1}]", "Real", "output", f"{what} velocity u[{i + 1}]", "m/s")
               for i in range(n)])


def _input_specs(r: int, causality: str, what: str) -> list[VariableSpec]:
    return [VariableSpec(f"F[{j + 1}]", "Real", causality, f"{what} F[{j + 1}]", "N", 0.0 if causality == "input"
                         else None) for j in range(r)]


def observer_interface(system: VibroImpactSystem) -> list[VariableSpec]:
    """SyncObserver: inputs F, chi; outputs q, u, g, g_pre, impacts; model, state and jump parameters."""
    n, r, m = system.n, system.r, system.m
    return (
        _input_specs(r, "input", "measured input force")
        + [VariableSpec(f"chi[{i + 1}]", "Boolean", "input",
                        f"measured contact signal of contact {i + 1} (true while closed)", None, False)
           for i in range(m)]
        + _state_outputs(n, "estimated")
        + [VariableSpec(f"g[{i + 1}]", "Real", "output", f"estimated contact distance g[{i + 1}]", "m")
           for i in range(m)]
        + [VariableSpec(f"g_pre[{i + 1}]", "Real", "output",
                        f"pre-jump contact distance at the latest detected collision of contact {i + 1} "
                        "(0 before any; updated by the doStep that sees the rising edge)", "m")
           for i in range(m)]
        + [VariableSpec(f"impacts[{i + 1}]", "Integer", "output",
                        f"detected collisions (rising edges of chi[{i + 1}]) so far")
           for i in range(m)]
        + _system_parameters(system)
        + [
           VariableSpec("jump", "String", "parameter",
                        "position jump at a detected collision: K (K-metric projection), M, or none", None, "K"),
           VariableSpec("jump_tolerance", "Real", "parameter",
                        "fixed part of the jump tolerance delta: the jump fires only if |g_pre| > delta", "m", 0.0),
           VariableSpec("jump_tolerance_auto", "Boolean", "parameter",
                        "add h*|gamma| (the travel of the contact point in one step) to the jump tolerance",
                        None, True)]
    )


def plant_interface(system: VibroImpactSystem) -> list[VariableSpec]:
    """ImpactPlant: input F; outputs q, u, g, chi; model, state, contact and sensor parameters."""
    n, r, m = system.n, system.r, system.m
    return (
        _input_specs(r, "input", "input force")
        + _state_outputs(n, "measured")
        + [VariableSpec(f"g[{i + 1}]", "Real", "output", f"contact distance g[{i + 1}] (noise-free)", "m")
           for i in range(m)]
        + [VariableSpec(f"chi[{i + 1}]", "Boolean", "output",
                        f"detected contact signal of contact {i + 1} (after threshold and delay)")
           for i in range(m)]
        + _system_parameters(system)
        + [
           VariableSpec("contact", "String", "parameter",
                        "contact model: rigid (Newton impacts) or compliant (Kelvin-Voigt stop)", None, "rigid"),
           VariableSpec("contact_stiffness", "Real", "parameter", "stiffness of the compliant stop", "N/m", 1e8),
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
    """MeasurementReplay: outputs F, chi, q, u of a measurement file."""
    return (
        _input_specs(r, "output", "measured input force")
        + [VariableSpec(f"chi[{i + 1}]", "Boolean", "output", f"measured contact signal of contact {i + 1} (held)")
           for i in range(m)]
        + _state_outputs(n, "measured")
        + [VariableSpec("file", "String", "parameter",
                        "measurement file: CSV (t,F,chi,q1..,u1..) or a syncobs MCAP; empty: the file embedded at build time", None, ""),
           VariableSpec("interpolation", "String", "parameter",
                        "Reals between samples: hold (last sample) or linear; chi is always held", None, "hold")]
    )
