"""Export a scenario as an SSP 1.0 file (System Structure and Parameterization).

The ``.ssp`` archive holds ``SystemStructure.ssd`` and, in ``resources/``, one FMU per
component, bound by relative URIs: nothing outside the archive is needed. The SSD has

- the components with their connectors (type, and unit from the FMU's modelDescription);
- each component's parameter values inline (``ssv:ParameterSet``); an Enumeration parameter
  (``jump``, ``contact``, ``interpolation``) is set through its Integer alias (``jump_value``),
  because SSP tools that do not know FMI Enumerations (libcosim) can set an Integer;
- a replay's measurement embedded in that replay's FMU (``resources/<instance>.fmu``, the
  data in the FMU's ``resources/data.csv``), so the archive runs anywhere;
- the connections, the SSP units, and the default experiment with the Open Simulation
  Platform's fixed-step algorithm in the annotation libcosim reads
  (``DefaultExperiment/Annotations/Annotation[com.opensimulationplatform]/Algorithm/
  FixedStepAlgorithm@baseStepSize``): ``CosimExecution.from_ssp_file(path)`` needs no step.

For a scenario with ``fmi = 3`` the connectors are the FMI 3.0 variables (an array once, by its name, as SSP 1.0
names an FMU variable), the connections connect them whole, and the clocks are named: a Clock connector has no
SSP 1.0 type, but the annotation ``org.syncobs.fmi3`` (``<Clock clocks="collision"/>`` on a clocked connector,
``<Clock/>`` on the clock itself), and each connection of clocked variables comes with the connection of their
clocks (``replay.collision -> observer.collision``).
"""

from __future__ import annotations

import tempfile
import zipfile
from pathlib import Path
from typing import Callable
from xml.etree.ElementTree import Element, SubElement, register_namespace, tostring

from ..fmi.description import enumeration_alias
from ..fmi.units import SI_UNITS
from ..outputs import atomic_write, check_output
from .master import _Setup, scenario_inputs
from .scenario import Scenario

__all__ = ["export_ssp", "SSD", "SSC", "SSV", "OSP"]

SSD = "http://ssp-standard.org/SSP1/SystemStructureDescription"
SSC = "http://ssp-standard.org/SSP1/SystemStructureCommon"
SSV = "http://ssp-standard.org/SSP1/SystemStructureParameterValues"
OSP = "http://opensimulationplatform.com/SSP/OSPAnnotations"

for _prefix, _uri in (("ssd", SSD), ("ssc", SSC), ("ssv", SSV), ("osp", OSP)):
    register_namespace(_prefix, _uri)  # libcosim matches the prefixes literally


def _value_attr(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    return str(value)


def _replay_with_data(unit, data: Path, scenario: Scenario, staging: Path) -> Path:
    """A replay FMU of the unit's kind with the measurement embedded."""
    from ..fmi.build import build_fmus
    from ..shipped import fmu_scripts_dir

    native = not unit.md.generationTool.startswith("PythonFMU")
    out = staging / unit.name
    (fmu,) = build_fmus(fmu_scripts_dir(), out, model=scenario.system, data=data,
                        only=("MeasurementReplay",), native=native, fmi_version=scenario.fmi_version)
    return fmu


FMI3_ANNOTATION = "org.syncobs.fmi3"
"""The annotation type of the FMI 3.0 clocks on the connectors of an ``fmi = 3`` export."""


def _variable_name(v) -> str:
    """The FMU variable a connector names: an FMI 3.0 array by its name (``q``), else the variable's name."""
    return v.name.split("[")[0] if getattr(v, "extent", 1) > 1 or getattr(v, "fmi3_type", None) else v.name


def _clock_names(unit) -> dict[int, str]:
    return {v.valueReference: v.name for v in unit.md.modelVariables if v.type == "Clock"}


def _component(elements: Element, unit, source: str, params, units: set[str]) -> None:
    comp = SubElement(elements, f"{{{SSD}}}Component", {"name": unit.name, "source": source,
                                                         "type": "application/x-fmu-sharedlibrary"})
    connectors = SubElement(comp, f"{{{SSD}}}Connectors")
    clocks = _clock_names(unit)
    named = set()
    for v in unit.md.modelVariables:
        if v.causality not in ("input", "output", "parameter") or v.type == "Enumeration":
            continue  # an Enumeration is reached through its Integer alias
        name = _variable_name(v)
        if name in named:
            continue
        named.add(name)
        c = SubElement(connectors, f"{{{SSD}}}Connector", {"name": name, "kind": v.causality})
        attrs = {}
        if v.type == "Real" and v.unit:
            attrs["unit"] = v.unit
            units.add(v.unit)
        if v.type != "Clock":
            SubElement(c, f"{{{SSC}}}{v.type}", attrs)
        if v.type == "Clock" or getattr(v, "clocks", ()):
            note = SubElement(SubElement(c, f"{{{SSD}}}Annotations"), f"{{{SSC}}}Annotation",
                              {"type": FMI3_ANNOTATION})
            SubElement(note, "Clock", {"clocks": " ".join(clocks[r] for r in v.clocks)} if v.type != "Clock" else {})
    if not params:
        return
    bindings = SubElement(comp, f"{{{SSD}}}ParameterBindings")
    binding = SubElement(bindings, f"{{{SSD}}}ParameterBinding")
    values = SubElement(binding, f"{{{SSD}}}ParameterValues")
    pset = SubElement(values, f"{{{SSV}}}ParameterSet", {"version": "1.0", "name": f"{unit.name}_parameters"})
    plist = SubElement(pset, f"{{{SSV}}}Parameters")
    for var, value in params:
        name, kind = (enumeration_alias(var.name), "Integer") if var.type == "Enumeration" else (var.name, var.type)
        p = SubElement(plist, f"{{{SSV}}}Parameter", {"name": name})
        attrs = {"value": _value_attr(value)}
        if kind == "Real" and var.unit:
            attrs["unit"] = var.unit
            units.add(var.unit)
        SubElement(p, f"{{{SSV}}}{kind}", attrs)


def _connections(setup) -> list[tuple[str, str, str, str]]:
    """(source, connector, target, connector) of the scenario's connections: those of the scalars with FMI 2.0;
    with FMI 3.0 those of whole variables, each clocked one followed by the connection of the clocks."""
    out: list[tuple[str, str, str, str]] = []
    for s, sv, d, dv in setup.links:
        link = (s, _variable_name(sv), d, _variable_name(dv))
        clocked = getattr(sv, "clocks", ()) and getattr(dv, "clocks", ())
        for item in [link] + ([(s, _clock_names(setup.units[s])[sv.clocks[0]], d,
                                _clock_names(setup.units[d])[dv.clocks[0]])] if clocked else []):
            if item not in out:
                out.append(item)
    return out


def _units(root: Element, names: set[str]) -> None:
    if not names:
        return
    units = SubElement(root, f"{{{SSD}}}Units")
    for name in sorted(names):
        unit = SubElement(units, f"{{{SSC}}}Unit", {"name": name})
        SubElement(unit, f"{{{SSC}}}BaseUnit", {k: str(v) for k, v in SI_UNITS[name].items()})


def export_ssp(scenario: Scenario, out: str | Path | None = None, log: Callable[[str], None] | None = None, *,
               force: bool = False) -> Path:
    """Write ``scenario`` as a self-contained SSP file.

    Parameters
    ----------
    scenario : Scenario
    out : path-like, optional
        The ``.ssp`` file (default: the scenario's output with the suffix ``.ssp``).
    log : callable, optional
        Receives progress lines.
    force : bool
        Replace an existing file (as ``overwrite = true`` does for files syncobs wrote).

    Returns
    -------
    Path
        The SSP file.

    Raises
    ------
    ScenarioError, OutputError
        A scenario that cannot run, or an output that would destroy data.
    """
    say = log or (lambda line: None)
    out = Path(out) if out is not None else scenario.output.with_suffix(".ssp")
    check_output(out, inputs=scenario_inputs(scenario), force=force, overwrite=scenario.overwrite, what="SSP file")
    setup = _Setup(scenario, say)  # validates everything and prepares the measurement file
    try:
        with tempfile.TemporaryDirectory(prefix="syncobs_ssp_") as tmp:
            root = Element(f"{{{SSD}}}SystemStructureDescription", {"version": "1.0", "name": scenario.name})
            system = SubElement(root, f"{{{SSD}}}System", {"name": scenario.name,
                                                           "description": scenario.description})
            elements = SubElement(system, f"{{{SSD}}}Elements")
            sources: dict[str, Path] = {}
            units: set[str] = set()
            for name, unit in setup.units.items():
                params = setup.parameters[name]
                fmu_path = unit.path
                data = next((value for var, value in params if var.name == "file" and value), None)
                if unit.md.modelName == "MeasurementReplay" and data:
                    fmu_path = _replay_with_data(unit, Path(data), scenario, Path(tmp))
                    params = [(var, value) for var, value in params if var.name != "file"]
                    source = f"resources/{name}.fmu"
                else:
                    source = f"resources/{fmu_path.name}"
                sources[source] = fmu_path
                _component(elements, unit, source, params, units)
            connections = SubElement(system, f"{{{SSD}}}Connections")
            for s, start, d, end in _connections(setup):
                SubElement(connections, f"{{{SSD}}}Connection", {"startElement": s, "startConnector": start,
                                                                 "endElement": d, "endConnector": end})
            _units(root, units)
            experiment = SubElement(root, f"{{{SSD}}}DefaultExperiment", {"startTime": repr(scenario.start),
                                                                           "stopTime": repr(scenario.stop)})
            annotation = SubElement(SubElement(experiment, f"{{{SSD}}}Annotations"), f"{{{SSC}}}Annotation",
                                    {"type": "com.opensimulationplatform"})
            SubElement(SubElement(annotation, f"{{{OSP}}}Algorithm"), f"{{{OSP}}}FixedStepAlgorithm",
                       {"baseStepSize": repr(scenario.step)})
            xml = b'<?xml version="1.0" encoding="UTF-8"?>\n' + tostring(root)
            with atomic_write(out) as fh, zipfile.ZipFile(fh, "w", compression=zipfile.ZIP_DEFLATED) as zf:
                zf.writestr("SystemStructure.ssd", xml)
                for source, path in sources.items():
                    zf.write(path, source)
    finally:
        setup.cleanup()
    say(f"SSP written: {out} ({len(scenario.instances)} components, {len(_connections(setup))} connections)")
    return out
