"""The modelDescription.xml and the binding file of an FMU, both from its declaration
(:mod:`.interface`), for both kinds of FMU (pythonfmu and native).

The binding file (``resources/syncobs_fmu.txt``) tells the C FMI layers (fmu_instance.c, read by fmi2.c
and fmi3.c) each variable's value reference, type, causality, variability, start value and the field of
the kind it is bound to; the C code declares no variable of its own.

FMI 3.0 (``fmi_version="3.0"``) is written from the same declaration: the entries ``q[1] … q[n]`` of a field
become one array variable ``q`` with its ``<Dimension>``s (:func:`fmi3_variables`), whose value reference is that
of its first entry; the binding file then says so (``array <vr> <count>``). The independent variable ``time``
has the value reference after the last variable's; collisions are a clock (:func:`collision_clock`) of the two
after it.
"""

from __future__ import annotations

import dataclasses
import datetime
import hashlib
import re
import uuid
from urllib.parse import quote
from xml.etree.ElementTree import Element, SubElement, indent, tostring

from .. import __version__
from ..exceptions import InterfaceError
from .interface import VariableSpec, record_of
from .units import unit_definitions

__all__ = ["BINDING_FILE", "FMI_VERSIONS", "Fmi3Variable", "fmi3_variables", "guid_of", "check_binding", "binding_text", "read_binding_header", "model_description", "model_description_bytes",
           "enumeration_alias",
           "variability_of", "LOG_CATEGORIES", "build_description",
           "collision_clock", "CLOCKED_FIELDS"]

BINDING_FILE = "syncobs_fmu.txt"
"""Name of the binding file in an FMU's resources (SO_BINDING_FILE in fmu.h)."""

FMI_VERSIONS = ("2.0", "3.0")
"""The FMI versions the native FMUs are made for (fmi2.c, fmi3.c)."""

LOG_CATEGORIES = {
    "logStatusWarning": "Log messages with fmi2Warning status.",
    "logStatusDiscard": "Log messages with fmi2Discard status.",
    "logStatusError": "Log messages with fmi2Error status.",
    "logStatusFatal": "Log messages with fmi2Fatal status.",
    "logAll": "Log all messages.",
}


def enumeration_alias(name: str) -> str:
    """The Integer alias of an Enumeration variable (``jump`` → ``jump_value``): the same value
    reference, for hosts that ignore Enumerations (libcosim 0.x does)."""
    return f"{name}_value"


def variability_of(spec: VariableSpec) -> str:
    """FMI 2.0 variability: parameters are fixed, discrete types discrete, Reals continuous."""
    if spec.causality == "parameter":
        return "fixed"
    return "continuous" if spec.type == "Real" else "discrete"


def guid_of(model_name: str, kind: str, specs: list[VariableSpec], extra: str = "") -> str:
    """A GUID that changes with the interface: model name, kind of FMU, every variable and start value,
    the syncobs version and ``extra`` (e.g. the embedded data's hash)."""
    h = hashlib.sha256(f"{model_name}|{kind}|{__version__}|{extra}".encode())
    for s in specs:
        h.update(repr((s.name, s.type, s.causality, s.unit, s.start, s.field, s.index,
                       s.enumeration.names if s.enumeration else None)).encode())
    return "{" + str(uuid.UUID(bytes=h.digest()[:16], version=5)) + "}"


def _number_text(spec: VariableSpec) -> str:
    """The start value of an Integer, an Enumeration (its item's number) or a Real (17 significant digits:
    round-trips a double) as the binding file and the modelDescription both write it."""
    if spec.type == "Integer":
        return str(int(spec.start))
    if spec.type == "Enumeration":
        return str(spec.enumeration.value_of(spec.start))
    return repr(float(spec.start))


def _start_text(spec: VariableSpec) -> str:
    """The start value as the binding file writes it (Strings: '=' and percent-encoded)."""
    if spec.type == "String":
        return "=" + quote("" if spec.start is None else str(spec.start), safe="")
    if spec.start is None:
        return "0"
    if spec.type == "Boolean":
        return "1" if spec.start else "0"
    return _number_text(spec)


def check_binding(model_name: str, specs: list[VariableSpec], fields: dict[str, str]) -> None:
    """Check that every variable is bound to a field of its FMU's C kind with the field's causality.

    Parameters
    ----------
    fields : dict
        The kind's field table, field name → causality (:func:`.instance.kind_fields`).

    Raises
    ------
    InterfaceError
        Naming the first variable whose field the kind lacks or whose causality differs from its field's.
    """
    kind = record_of(model_name).kind
    for s in specs:
        if s.field not in fields:
            raise InterfaceError(f"{model_name}: {s.name} is bound to field {s.field!r}, which the C {kind} kind "
                                 f"does not have (fmu_{kind}.c)")
        if s.causality != fields[s.field]:
            raise InterfaceError(f"{model_name}: {s.name} is declared {s.causality} but field {s.field} of the C "
                                 f"{kind} kind is {fields[s.field]} (fmu_{kind}.c)")


def binding_text(model_name: str, specs: list[VariableSpec], dims: tuple[int, int, int, int], guid: str,
                 experiment: dict[str, float], fmi_version: str = "2.0") -> str:
    """The binding file of an FMU (format: fmu_instance.c ``so_fmu_read_binding``; the C layer skips the
    ``experiment`` line, the modelDescription's DefaultExperiment), checked against its C kind's field table
    (:func:`check_binding`). For FMI 3.0 it says so (``fmi 3``) and lists the arrays (``array <vr> <count>``,
    :func:`fmi3_variables`) after the variables."""
    from .instance import kind_fields

    kind = record_of(model_name).kind
    check_binding(model_name, specs, kind_fields(kind))
    lines = ["syncobs-fmu 1", f"kind {kind}", f"guid {guid}", "dims {} {} {} {}".format(*dims),
             "experiment " + " ".join(f"{k}={float(v)!r}" for k, v in experiment.items()), f"vars {len(specs)}"]
    for vr, s in enumerate(specs):
        stored = "Integer" if s.type == "Enumeration" else s.type  # an Enumeration is an Integer of 1 … k
        lines.append(f"var {vr} {stored} {s.causality} {variability_of(s)} {s.name} {s.field} {s.index} "
                     f"{_start_text(s)}")
        if s.enumeration is not None:
            lines.append(f"items {vr} " + " ".join(quote(name, safe="") for name in s.enumeration.names))
    if fmi_version == "3.0":
        lines.append("fmi 3")
        lines += [f"array {v.value_reference} {v.size}" for v in fmi3_variables(specs) if v.shape]
    return "\n".join(lines) + "\n"


def read_binding_header(resources) -> tuple[str, dict[str, float]]:
    """The GUID and the default experiment in a resources folder's binding file."""
    from pathlib import Path
    guid, experiment = "", {}
    for line in (Path(resources) / BINDING_FILE).read_text(encoding="utf-8").splitlines():
        if line.startswith("guid "):
            guid = line.split(None, 1)[1].strip()
        elif line.startswith("experiment "):
            experiment = {k: float(v) for k, v in (item.split("=") for item in line.split()[1:])}
        elif line.startswith("var "):
            break
    return guid, experiment


def _xml_start(spec: VariableSpec) -> str | None:
    if spec.causality == "output" or spec.start is None:
        return None if spec.type != "String" or spec.causality == "output" else ""
    if spec.type == "Boolean":
        return "true" if spec.start else "false"
    if spec.type == "String":
        return str(spec.start)
    return _number_text(spec)


def model_description(model_name: str, description: str, specs: list[VariableSpec], guid: str, *,
                      generation_tool: str, needs_execution_tool: bool, default_experiment: dict[str, float],
                      source_files: list[str] | None = None, interpolates_inputs: bool = False,
                      fmi_version: str = "2.0") -> Element:
    """The ``fmiModelDescription`` element of a co-simulation FMU.

    Parameters
    ----------
    specs : list of VariableSpec
        The declaration; value reference = position.
    generation_tool : str
        ``PythonFMU …`` for the pythonfmu kind (the master keys its library handling on it).
    default_experiment : dict
        Attributes of ``<DefaultExperiment>`` (``startTime``, ``stopTime``, ``stepSize``).
    source_files : list of str, optional
        C files in ``sources/`` (a source FMU).
    interpolates_inputs : bool
        The FMU takes input derivatives (``fmi2SetRealInputDerivatives``: the native kind; pythonfmu's
        wrapper does not pass them on).
    fmi_version : {"2.0", "3.0"}
        FMI 3.0: arrays (:func:`fmi3_variables`), ``instantiationToken`` = ``guid``; its source files are in
        ``sources/buildDescription.xml`` (:func:`build_description`), its inputs take no derivatives.
    """
    if fmi_version not in FMI_VERSIONS:
        raise ValueError(f"FMI version {fmi_version!r}: expected one of {', '.join(FMI_VERSIONS)}")
    if fmi_version == "3.0":
        return _model_description_3(model_name, description, specs, guid, generation_tool=generation_tool,
                                    needs_execution_tool=needs_execution_tool, default_experiment=default_experiment)
    now = datetime.datetime.now(datetime.timezone.utc).replace(microsecond=0).isoformat().replace("+00:00", "Z")
    root = Element("fmiModelDescription", {
        "fmiVersion": "2.0", "modelName": model_name, "guid": guid, "description": description,
        "author": "syncobs", "license": "MIT", "version": __version__, "generationTool": generation_tool,
        "generationDateAndTime": now, "variableNamingConvention": "structured",
        "numberOfEventIndicators": "0",
    })
    cs = SubElement(root, "CoSimulation", {
        "modelIdentifier": model_name, "needsExecutionTool": str(needs_execution_tool).lower(),
        "canHandleVariableCommunicationStepSize": "true",
        "canInterpolateInputs": str(interpolates_inputs and any(sp.causality == "input" and sp.type == "Real"
                                                                for sp in specs)).lower(),
        "maxOutputDerivativeOrder": "0", "canRunAsynchronuously": "false",
        "canBeInstantiatedOnlyOncePerProcess": "false", "canNotUseMemoryManagementFunctions": "true",
        "canGetAndSetFMUstate": "true", "canSerializeFMUstate": "true",
        "providesDirectionalDerivative": "false",
    })
    if source_files:
        files = SubElement(cs, "SourceFiles")
        for name in source_files:
            SubElement(files, "File", {"name": name})
    units = sorted({s.unit for s in specs if s.type == "Real" and s.unit is not None})
    if units:
        root.append(unit_definitions(units))
    enumerations = {s.enumeration.name: s.enumeration for s in specs if s.enumeration is not None}
    if enumerations:
        types = SubElement(root, "TypeDefinitions")
        for enum in enumerations.values():
            simple = SubElement(types, "SimpleType", {"name": enum.name, "description": enum.description})
            items = SubElement(simple, "Enumeration")
            for value, (name, text) in enumerate(enum.items, start=1):
                SubElement(items, "Item", {"name": name, "value": str(value), "description": text})
    categories = SubElement(root, "LogCategories")
    for name, text in LOG_CATEGORIES.items():
        SubElement(categories, "Category", {"name": name, "description": text})
    SubElement(root, "DefaultExperiment", {k: repr(float(v)) for k, v in default_experiment.items()})
    variables = SubElement(root, "ModelVariables")
    outputs = []
    for vr, s in enumerate(specs):
        attrs = {"name": s.name, "valueReference": str(vr), "description": s.description, "causality": s.causality}
        variability = variability_of(s)
        if variability != "continuous":
            attrs["variability"] = variability
        sv = SubElement(variables, "ScalarVariable", attrs)
        typed = {}
        start = _xml_start(s)
        if start is not None:
            typed["start"] = start
        if s.type == "Real" and s.unit is not None:
            typed["unit"] = s.unit
        if s.enumeration is not None:
            typed = {"declaredType": s.enumeration.name, **typed}
        SubElement(sv, s.type, typed)
        if s.causality == "output":
            outputs.append(vr + 1)
    for vr, s in enumerate(specs):  # after the others: the ModelStructure indices stay positions
        if s.enumeration is not None:
            items = ", ".join(f"{value} {name}" for value, name in enumerate(s.enumeration.names, start=1))
            alias = SubElement(variables, "ScalarVariable", {
                "name": enumeration_alias(s.name), "valueReference": str(vr),
                "description": f"{s.name} as an Integer ({items}): an alias for hosts without Enumerations",
                "causality": s.causality, "variability": variability_of(s)})
            SubElement(alias, "Integer", {"start": _xml_start(s)})
    structure = SubElement(root, "ModelStructure")
    if outputs:
        out = SubElement(structure, "Outputs")
        for index in outputs:  # no direct feedthrough: an output depends on no input
            SubElement(out, "Unknown", {"index": str(index), "dependencies": ""})
        initial = SubElement(structure, "InitialUnknowns")
        for index in outputs:
            SubElement(initial, "Unknown", {"index": str(index)})
    return root


def model_description_bytes(root: Element) -> bytes:
    """The modelDescription.xml file content."""
    indent(root, space="  ")
    return b'<?xml version="1.0" encoding="UTF-8"?>\n' + tostring(root, encoding="utf-8") + b"\n"


# ---- FMI 3.0 ---------------------------------------------------------------------------------------------------

_ENTRY = re.compile(r"(\w+)\[(\d+(?:,\d+)*)\]")
_FMI3_TYPES = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean", "String": "String",
               "Enumeration": "Enumeration"}
"""The FMI 3.0 element of each type of the declaration (an Enumeration is an Int64 at the C interface)."""


@dataclasses.dataclass(frozen=True)
class Fmi3Variable:
    """One FMI 3.0 variable: a scalar of the declaration, or the entries ``name[1] …`` of one field as an array.

    Attributes
    ----------
    name : str
        ``q`` for the entries ``q[1] … q[n]``; a scalar's own name.
    value_reference : int
        The value reference of its first entry (the entries follow it: fmi3.c addresses ``size`` values from it).
    shape : tuple of int
        Its dimensions, row-major like the entries (``()``: a scalar).
    specs : tuple of VariableSpec
        Its entries in the declaration.
    """

    name: str
    value_reference: int
    shape: tuple[int, ...]
    specs: tuple[VariableSpec, ...]

    @property
    def size(self) -> int:
        return len(self.specs)


def _row_major(shape: tuple[int, ...]) -> list[tuple[int, ...]]:
    """The 1-based indices of an array of this shape, row-major."""
    out = [()]
    for extent in shape:
        out = [index + (i,) for index in out for i in range(1, extent + 1)]
    return out


def fmi3_variables(specs: list[VariableSpec]) -> list[Fmi3Variable]:
    """The FMI 3.0 variables of a declaration: each run of consecutive entries ``base[i]`` or ``base[i,j]`` of
    one field, complete and row-major, is one array; every other variable is a scalar.

    Raises
    ------
    InterfaceError
        For entries of one name that are not a complete row-major array of one type, causality, unit and field,
        or an array whose name is also a scalar's.
    """
    out: list[Fmi3Variable] = []
    i = 0
    while i < len(specs):
        m = _ENTRY.fullmatch(specs[i].name)
        if m is None:
            out.append(Fmi3Variable(specs[i].name, i, (), (specs[i],)))
            i += 1
            continue
        j, indices = i, []
        while j < len(specs) and (mj := _ENTRY.fullmatch(specs[j].name)) and mj.group(1) == m.group(1):
            indices.append(tuple(int(x) for x in mj.group(2).split(",")))
            j += 1
        group = tuple(specs[i:j])
        shape = tuple(max(index[d] for index in indices) for d in range(len(indices[0])))
        first = group[0]
        if indices != _row_major(shape) or any(
                (s.type, s.causality, s.unit, s.field, s.enumeration) !=
                (first.type, first.causality, first.unit, first.field, first.enumeration) for s in group) \
                or [s.index for s in group] != list(range(first.index, first.index + len(group))):
            raise InterfaceError(f"{m.group(1)}: its entries {', '.join(s.name for s in group)} are not one "
                                 "complete row-major array of one type, causality, unit and field")
        out.append(Fmi3Variable(m.group(1), i, shape, group))
        i = j
    names = [v.name for v in out]
    if len(set(names)) != len(names):
        raise InterfaceError("FMI 3.0 variable names twice: "
                             + ", ".join(sorted({n for n in names if names.count(n) > 1})))
    return out


def _array_description(v: Fmi3Variable) -> str:
    """The entries' description with their index written ``i`` (``i,j``); the first's when they differ beyond it."""
    if not v.shape:
        return v.specs[0].description
    letters = "ij"[:len(v.shape)] if len(v.shape) <= 2 else ",".join(f"i{d + 1}" for d in range(len(v.shape)))
    generic = ",".join(letters)
    texts = set()
    for s, index in zip(v.specs, _row_major(v.shape)):
        text, at = s.description, ",".join(map(str, index))
        for before, after in ((f"[{at}]", f"[{generic}]"), (f"({at})", f"({generic})"),
                              (f"contact {at}", f"contact {generic}")):
            text = text.replace(before, after)
        texts.add(text)
    return texts.pop() if len(texts) == 1 else v.specs[0].description


def _fmi3_start(v: Fmi3Variable) -> str | None:
    """The start attribute (space-separated for an array); None for outputs and Strings (a <Start> element)."""
    starts = [_xml_start(s) for s in v.specs]
    if v.specs[0].type == "String" or any(x is None for x in starts):
        return None
    return " ".join(starts)


CLOCKED_FIELDS = ("collisions", "t_collision")
"""The fields of a collision (its counter and located time) whose FMI 3.0 variables the collision clock clocks."""


def collision_clock(specs: list[VariableSpec]) -> str | None:
    """The causality of the FMI 3.0 collision clock of a declaration: ``"output"`` when it has the output
    counters ``collisions`` (the plant, the replay: the clock ticks at the communication point after a step in
    which one rose, with the clocked Int32 ``collision_contact``), ``"input"`` when it has them as inputs (the
    observers), else None. Its value reference is ``len(specs) + 1``, the contact's ``len(specs) + 2`` (fmi3.c)."""
    causalities = {s.causality for s in specs if s.field == "collisions"}
    return "output" if "output" in causalities else "input" if "input" in causalities else None


def _returns_early(specs: list[VariableSpec]) -> bool:
    """Whether the FMU returns early at an onset (earlyReturnAllowed): an output clock and an internal step ``h``."""
    return collision_clock(specs) == "output" and any(s.name == "h" and s.causality == "parameter" for s in specs)


def _model_description_3(model_name: str, description: str, specs: list[VariableSpec], token: str, *,
                         generation_tool: str, needs_execution_tool: bool,
                         default_experiment: dict[str, float]) -> Element:
    now = datetime.datetime.now(datetime.timezone.utc).replace(microsecond=0).isoformat().replace("+00:00", "Z")
    root = Element("fmiModelDescription", {
        "fmiVersion": "3.0", "modelName": model_name, "instantiationToken": token, "description": description,
        "author": "syncobs", "license": "MIT", "version": __version__, "generationTool": generation_tool,
        "generationDateAndTime": now, "variableNamingConvention": "structured",
    })
    SubElement(root, "CoSimulation", {
        "modelIdentifier": model_name, "needsExecutionTool": str(needs_execution_tool).lower(),
        "canBeInstantiatedOnlyOncePerProcess": "false", "canGetAndSetFMUState": "true",
        "canSerializeFMUState": "true", "providesDirectionalDerivatives": "false",
        "providesAdjointDerivatives": "false", "providesPerElementDependencies": "false",
        "canHandleVariableCommunicationStepSize": "true", "maxOutputDerivativeOrder": "0",
        "providesIntermediateUpdate": "false",
        "mightReturnEarlyFromDoStep": "true" if _returns_early(specs) else "false",
        "canReturnEarlyAfterIntermediateUpdate": "false",
        "hasEventMode": "true" if collision_clock(specs) else "false",
        "providesEvaluateDiscreteStates": "false",
    })
    root.append(unit_definitions({s.unit for s in specs if s.type == "Real" and s.unit is not None} | {"s"}))
    enumerations = {s.enumeration.name: s.enumeration for s in specs if s.enumeration is not None}
    if enumerations:
        types = SubElement(root, "TypeDefinitions")
        for enum in enumerations.values():
            simple = SubElement(types, "EnumerationType", {"name": enum.name, "description": enum.description})
            for value, (name, text) in enumerate(enum.items, start=1):
                SubElement(simple, "Item", {"name": name, "value": str(value), "description": text})
    categories = SubElement(root, "LogCategories")
    for name, text in LOG_CATEGORIES.items():
        SubElement(categories, "Category", {"name": name, "description": text.replace("fmi2", "fmi3")})
    SubElement(root, "DefaultExperiment", {k: repr(float(v)) for k, v in default_experiment.items()})
    variables = SubElement(root, "ModelVariables")
    SubElement(variables, "Float64", {"name": "time", "valueReference": str(len(specs)), "causality": "independent",
                                      "variability": "continuous", "description": "simulation time", "unit": "s"})
    clock, clock_vr = collision_clock(specs), len(specs) + 1
    outputs, clocked = [], set()
    if clock is not None:
        SubElement(variables, "Clock", {
            "name": "collision", "valueReference": str(clock_vr), "causality": clock, "intervalVariability": "triggered",
            "description": ("ticks at the communication point after a step in which a contact closed (a collisions "
                            "counter rose); collisions, t_collision and collision_contact are its variables"
                            if clock == "output" else
                            "a collision was detected: collisions and t_collision are set with it (event mode)")})
    for v in fmi3_variables(specs):
        s = v.specs[0]
        attrs = {"name": v.name, "valueReference": str(v.value_reference), "description": _array_description(v),
                 "causality": s.causality}
        variability = variability_of(s)
        if clock is not None and s.field in CLOCKED_FIELDS and s.causality == clock:
            attrs["clocks"] = str(clock_vr)
            variability = "discrete"
            clocked.add(v.value_reference)
        if variability != "continuous":
            attrs["variability"] = variability
        if s.enumeration is not None:
            attrs["declaredType"] = s.enumeration.name
        start = _fmi3_start(v)
        if start is not None:
            attrs["start"] = start
        if s.type == "Real" and s.unit is not None:
            attrs["unit"] = s.unit
        element = SubElement(variables, _FMI3_TYPES[s.type], attrs)
        for extent in v.shape:
            SubElement(element, "Dimension", {"start": str(extent)})
        if s.type == "String" and s.causality != "output":
            for entry in v.specs:
                SubElement(element, "Start", {"value": _xml_start(entry) or ""})
        if s.causality == "output":
            outputs.append(v.value_reference)
    if clock == "output":
        SubElement(variables, "Int32", {
            "name": "collision_contact", "valueReference": str(clock_vr + 1), "causality": "output",
            "variability": "discrete", "clocks": str(clock_vr),
            "description": "the contact (1 ... m) of the latest onset, the one of the largest t_collision (0 before any)"})
        outputs += [clock_vr, clock_vr + 1]
        clocked.add(clock_vr + 1)  # the clock itself is an initial unknown (it is clocked by nothing)
    structure = SubElement(root, "ModelStructure")
    for vr in sorted(outputs):  # no direct feedthrough: an output depends on no input
        SubElement(structure, "Output", {"valueReference": str(vr), "dependencies": ""})
    for vr in outputs:  # a clocked output has no initial value to compute
        if vr not in clocked:
            SubElement(structure, "InitialUnknown", {"valueReference": str(vr)})
    return root


def build_description(model_name: str, source_files: list[str]) -> Element:
    """``sources/buildDescription.xml`` (FMI 3.0) of a source FMU: one C99 build configuration of its C files."""
    root = Element("fmiBuildDescription", {"fmiVersion": "3.0"})
    config = SubElement(root, "BuildConfiguration", {"modelIdentifier": model_name})
    files = SubElement(config, "SourceFileSet", {"language": "C99"})
    for name in source_files:
        SubElement(files, "SourceFile", {"name": name})
    return root
