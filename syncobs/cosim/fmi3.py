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

__all__ = ["Element", "ClockError", "scalar_variables", "index_names", "instantiate", "check_whole_arrays",
           "check_clocks", "TYPE_NAMES", "EXCHANGED"]

TYPE_NAMES = {"Float64": "Real", "Float32": "Real", "Int8": "Integer", "UInt8": "Integer", "Int16": "Integer",
              "UInt16": "Integer", "Int32": "Integer", "UInt32": "Integer", "Int64": "Integer", "UInt64": "Integer",
              "Boolean": "Boolean", "Enumeration": "Enumeration", "String": "String", "Binary": "Binary",
              "Clock": "Clock"}
"""The FMI 2.0 type name the master knows an FMI 3.0 type by."""

EXCHANGED = ("Float64", "Int32", "Boolean")
"""The FMI 3.0 types the loop exchanges (fmi3Get/SetFloat64, Int32, Boolean)."""


class ClockError(ScenarioError):
    """An arrangement of FMI 3.0 clocks the master's loop does not run (docs/cosim.md, "FMI 3.0"): a connected
    clocked Boolean, an instance with an output clock and connected clocked inputs, or the clocked values of one
    instance's outputs (or inputs) under more than one clock."""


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


def check_clocks(where: str, instance: str, outputs: list[Element], inputs: list[Element],
                 connected_outputs: set[str]) -> None:
    """The clocks of one instance are ones the loop runs, else :class:`ClockError` naming the variable.

    The loop holds one clock per instance: an output clock, whose clocked outputs it reads when the clock ticks
    (``fmi3GetClock`` after an ``eventHandlingNeeded``), or an input clock, which it sets with the clocked inputs
    of the tick. So an instance may not have both an output clock and connected clocked inputs, its clocked
    outputs (inputs) are all of one output clock (input clock), and its clocked values are Float64 or Int32 (the
    loop keeps the clocked values between ticks as doubles; a clocked Boolean is not kept).

    Parameters
    ----------
    where : str
        The scenario, for the message.
    instance : str
        The instance's name.
    outputs : list of Element
        Its output variables (clocks among them).
    inputs : list of Element
        Its connected inputs.
    connected_outputs : set of str
        The names of its outputs connected to an input.
    """
    for v in [v for v in inputs if v.clocks] + [v for v in outputs if v.clocks and v.name in connected_outputs]:
        if v.fmi3_type == "Boolean":
            raise ClockError(f"{where}: {instance}.{v.name} is a clocked Boolean (FMI 3.0): the loop exchanges "
                             "clocked Float64 and Int32 variables only")
    out_clocks = {v.valueReference for v in outputs if v.fmi3_type == "Clock"}
    clocked_in = [v for v in inputs if v.clocks]
    if out_clocks and clocked_in:
        raise ClockError(f"{where}: {instance} has an output clock and the connected clocked input "
                         f"{clocked_in[0].name} (FMI 3.0): the loop runs an instance with one clock, an output or "
                         "an input one")
    clocked_out = [v for v in outputs if v.clocks and v.fmi3_type in EXCHANGED]
    for kind, group, allowed in (("outputs", clocked_out, out_clocks), ("inputs", clocked_in, None)):
        clocks = {c for v in group for c in v.clocks}
        if len(clocks) > 1 or (allowed is not None and clocks and (len(allowed) != 1 or clocks != allowed)):
            raise ClockError(f"{where}: the clocked {kind} of {instance} ({', '.join(v.name for v in group)}) are of "
                             f"the clocks {', '.join(str(c) for c in sorted(clocks))} (value references), its output "
                             f"clocks {', '.join(str(c) for c in sorted(out_clocks)) or 'none'}: the loop runs one "
                             "clock per instance, the output clock of its clocked outputs")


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
