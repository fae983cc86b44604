"""The FMI 3.0 side of the master (a scenario's ``fmi = 3``): an FMU's variables as the scalars the master's
scenario, connections, log and comparison name (the FMI 2.0 names: ``q[1]``, ``M[1,1]``), and the instantiation
(event mode, the parameters set by whole arrays, the discrete states updated before the first step).

An FMI 3.0 array variable is one value reference for its consecutive values (row-major): its scalar ``q[i]`` is
an :class:`Element` of index ``i - 1`` of that value reference. The getters and setters of the loop address whole
variables, so a connected input array is connected entry by entry, all of it (:func:`check_whole_arrays`).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from typing import Any, Callable

from fmpy.fmi3 import FMU3Slave

from ..exceptions import ScenarioError
from . import fmilog

__all__ = ["Element", "scalar_variables", "index_names", "instantiate", "check_whole_arrays", "TYPE_NAMES",
           "EXCHANGED"]

TYPE_NAMES = {"Float64": "Real", "Float32": "Real", "Int8": "Integer", "UInt8": "Integer", "Int16": "Integer",
              "UInt16": "Integer", "Int32": "Integer", "UInt32": "Integer", "Int64": "Integer", "UInt64": "Integer",
              "Boolean": "Boolean", "Enumeration": "Enumeration", "String": "String", "Binary": "Binary",
              "Clock": "Clock"}
"""The FMI 2.0 type name the master knows an FMI 3.0 type by."""

EXCHANGED = ("Float64", "Int32", "Boolean")
"""The FMI 3.0 types the loop exchanges (fmi3Get/SetFloat64, Int32, Boolean)."""


@dataclass
class Element:
    """One scalar of an FMI 3.0 variable, with the attributes of fmpy's FMI 2.0 variables the master reads."""

    name: str
    type: str
    """The FMI 2.0 name of its type (:data:`TYPE_NAMES`): ``Real``, ``Integer``, ``Boolean`` …"""
    fmi3_type: str
    causality: str
    variability: str
    valueReference: int
    start: Any
    declaredType: Any
    clocks: tuple[int, ...]
    """The value references of the clocks of the variable (empty: not clocked)."""
    index: int
    """Its place in its variable's values."""
    extent: int
    """The number of values of its variable."""
    description: str | None = None
    unit: str | None = None


def index_names(name: str, shape: tuple[int, ...]) -> list[str]:
    """The names of the entries of an array of ``shape`` (row-major, from 1): ``q[1]``, ``M[1,2]``; a scalar's."""
    if not shape:
        return [name]
    return [f"{name}[{','.join(str(i + 1) for i in idx)}]" for idx in itertools.product(*(range(d) for d in shape))]


def scalar_variables(md) -> list[Element]:
    """The variables of an FMI 3.0 modelDescription (fmpy's), each array as its entries in order."""
    out = []
    for v in md.modelVariables:
        shape = tuple(int(d) for d in (v.shape or ()))
        n = math.prod(shape)
        if v.start is None:
            starts = [None] * n
        elif n == 1 or v.type == "String":
            starts = [v.start.strip() if isinstance(v.start, str) else v.start] * n
        else:
            starts = str(v.start).split()
        if len(starts) != n:
            starts = [None] * n
        clocks = tuple(c.valueReference for c in (v.clocks or ()))
        unit = getattr(v, "unit", None)
        for i, name in enumerate(index_names(v.name, shape)):
            out.append(Element(name, TYPE_NAMES.get(v.type, v.type), v.type, v.causality, v.variability,
                               v.valueReference, starts[i], v.declaredType, clocks, i, n, v.description, unit))
    return out


def check_whole_arrays(where: str, instance: str, connected: list[Element]) -> None:
    """Every entry of each connected input array is connected: ScenarioError naming the first one left out."""
    by_vr: dict[int, list[Element]] = {}
    for e in connected:
        by_vr.setdefault(e.valueReference, []).append(e)
    for elements in by_vr.values():
        if len(elements) != elements[0].extent:
            base = elements[0].name.split("[")[0]
            raise ScenarioError(f"{where}: {instance}.{base} is an FMI 3.0 array of {elements[0].extent} values set "
                                f"whole: connect all of it, not {len(elements)}")


def _value(element: Element, text: Any) -> Any:
    if element.fmi3_type == "Boolean":
        return text in (True, "true", "1", 1)
    if element.type == "Real":
        return float(text)
    if element.type in ("Integer", "Enumeration"):
        return int(text)
    return text


def instantiate(unit, parameters: list[tuple[Element, Any]], t0: float, call: Callable) -> dict[str, float]:
    """Instantiate (with event mode if the FMU has it, and then early return if it might return early), initialize
    (the scenario's parameters: each array set whole, its other entries at their start values) and, with event
    mode, update the discrete states and enter step mode; ``call(fn, *args)`` makes each
    FMI call (and names a refusal). Returns the clocked outputs' values at the start, by name."""
    md = unit.md
    fmu = FMU3Slave(guid=md.guid, unzipDirectory=unit.unzipdir, modelIdentifier=md.coSimulation.modelIdentifier,
                    instanceName=unit.name)
    unit.fmu = fmu
    event_mode = bool(md.coSimulation.hasEventMode)
    call(fmu.instantiate, loggingOn=True, eventModeUsed=event_mode,
         earlyReturnAllowed=event_mode and bool(md.coSimulation.mightReturnEarlyFromDoStep),
         logMessage=fmilog.logger3(unit.name))
    call(fmu.enterInitializationMode, startTime=t0)
    given: dict[int, dict[int, Any]] = {}
    for element, value in parameters:
        given.setdefault(element.valueReference, {})[element.index] = value
    elements = {}
    for e in unit.variables.values():
        elements.setdefault(e.valueReference, []).append(e)
    setters = {"Float64": fmu.setFloat64, "Float32": fmu.setFloat32, "Int32": fmu.setInt32, "Int64": fmu.setInt64,
               "Enumeration": fmu.setInt64, "Boolean": fmu.setBoolean, "String": fmu.setString}
    for vr, values in given.items():
        entries = sorted(elements[vr], key=lambda e: e.index)
        full = [values[e.index] if e.index in values else _value(e, e.start) for e in entries]
        call(setters[entries[0].fmi3_type], [vr], full)
    call(fmu.exitInitializationMode)
    start = {}
    if event_mode:
        for group in _clocked_outputs(unit):
            read = fmu.getFloat64 if group[0].fmi3_type == "Float64" else fmu.getInt32
            start.update(zip((e.name for e in group), call(read, [group[0].valueReference], group[0].extent)))
        while call(fmu.updateDiscreteStates)[0]:
            pass
        call(fmu.enterStepMode)
    return start


def _clocked_outputs(unit) -> list[list[Element]]:
    """The clocked Float64 and Int32 outputs of an instance, by variable."""
    by_vr: dict[int, list[Element]] = {}
    for e in unit.variables.values():
        if e.causality == "output" and e.clocks and e.fmi3_type in ("Float64", "Int32"):
            by_vr.setdefault(e.valueReference, []).append(e)
    return list(by_vr.values())
