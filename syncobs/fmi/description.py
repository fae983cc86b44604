"""The modelDescription.xml and the binding file of an FMU, both from its declaration
(:mod:`.interface`), for both kinds of FMU (pythonfmu and native).

The binding file (``resources/syncobs_fmu.txt``) tells the C FMI layer (fmi2.c) each
variable's value reference, type, causality, variability, start value and the field of the
kind it is bound to; the C code declares no variable of its own.
"""

from __future__ import annotations

import datetime
import hashlib
import uuid
from urllib.parse import quote
from xml.etree.ElementTree import Element, SubElement, indent, tostring

from .. import __version__
from ..exceptions import InterfaceError
from .interface import VariableSpec, record_of
from .units import unit_definitions

__all__ = ["BINDING_FILE", "guid_of", "check_binding", "binding_text", "read_binding_header", "model_description", "model_description_bytes",
           "enumeration_alias",
           "variability_of", "LOG_CATEGORIES"]

BINDING_FILE = "syncobs_fmu.txt"
"""Name of the binding file in an FMU's resources (SO_BINDING_FILE in fmu.h)."""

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
                 experiment: dict[str, float]) -> str:
    """The binding file of an FMU (format: fmi2.c ``read_binding``; the C layer skips the
    ``experiment`` line, the modelDescription's DefaultExperiment), checked against its C kind's field table
    (:func:`check_binding`)."""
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
                      source_files: list[str] | None = None, interpolates_inputs: bool = False) -> Element:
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
    """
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
