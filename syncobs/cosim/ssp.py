"""Export a scenario as an SSP 1.0 file (System Structure and Parameterization).

The ``.ssp`` archive holds ``SystemStructure.ssd`` — the components (one per
instance, each pointing at its FMU in ``resources/``), their connectors, the
parameter values inline, the connections, the default experiment and the Open
Simulation Platform's fixed-step annotation — and the FMUs themselves, so
libcosim (or any SSP importer) runs the same co-simulation.
"""

from __future__ import annotations

import zipfile
from pathlib import Path
from typing import Callable
from xml.etree.ElementTree import Element, SubElement, register_namespace, tostring

from fmpy import read_model_description

from .fmus import resolve_fmu, resolve_model
from .master import _Setup
from .scenario import Scenario

__all__ = ["export_ssp"]

SSD = "http://ssp-standard.org/SSP1/SystemStructureDescription"
SSC = "http://ssp-standard.org/SSP1/SystemStructureCommon"
SSV = "http://ssp-standard.org/SSP1/SystemStructureParameterValues"
OSP = "http://opensimulationplatform.com/SSP/OSPAnnotations"

for _prefix, _uri in (("ssd", SSD), ("ssc", SSC), ("ssv", SSV), ("osp", OSP)):
    register_namespace(_prefix, _uri)

_TYPES = {"Real": "Real", "Integer": "Integer", "Boolean": "Boolean", "String": "String", "Enumeration": "Integer"}


def _value_attr(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    return str(value)


def export_ssp(scenario: Scenario, out: str | Path | None = None, log: Callable[[str], None] | None = None) -> Path:
    """Write ``scenario`` as an SSP file; returns its path (default: the run output with ``.ssp``)."""
    say = log or (lambda line: None)
    setup = _Setup(scenario, say)  # validates everything and prepares the measurement file
    out = Path(out) if out is not None else scenario.output.with_suffix(".ssp")
    out.parent.mkdir(parents=True, exist_ok=True)
    model = resolve_model(scenario.model)

    root = Element(f"{{{SSD}}}SystemStructureDescription", {"version": "1.0", "name": scenario.name})
    system = SubElement(root, f"{{{SSD}}}System", {"name": scenario.name, "description": scenario.description})
    elements = SubElement(system, f"{{{SSD}}}Elements")
    sources: dict[str, Path] = {}
    for inst in scenario.instances.values():
        fmu_path = resolve_fmu(inst.fmu, model, say)
        source = f"resources/{fmu_path.name}"
        sources[source] = fmu_path
        comp = SubElement(elements, f"{{{SSD}}}Component", {"name": inst.name, "source": source,
                                                              "type": "application/x-fmu-sharedlibrary"})
        connectors = SubElement(comp, f"{{{SSD}}}Connectors")
        md = read_model_description(str(fmu_path))
        for v in md.modelVariables:
            if v.causality in ("input", "output", "parameter"):
                c = SubElement(connectors, f"{{{SSD}}}Connector", {"name": v.name, "kind": v.causality})
                SubElement(c, f"{{{SSC}}}{_TYPES[v.type]}")
        params = setup.parameters[inst.name]
        if params:
            bindings = SubElement(comp, f"{{{SSD}}}ParameterBindings")
            binding = SubElement(bindings, f"{{{SSD}}}ParameterBinding")
            values = SubElement(binding, f"{{{SSD}}}ParameterValues")
            pset = SubElement(values, f"{{{SSV}}}ParameterSet", {"version": "1.0", "name": f"{inst.name}_parameters"})
            plist = SubElement(pset, f"{{{SSV}}}Parameters")
            for var, value in params:
                p = SubElement(plist, f"{{{SSV}}}Parameter", {"name": var.name})
                SubElement(p, f"{{{SSV}}}{_TYPES[var.type]}", {"value": _value_attr(value)})
    connections = SubElement(system, f"{{{SSD}}}Connections")
    for s, sv, d, dv in setup.links:
        SubElement(connections, f"{{{SSD}}}Connection", {"startElement": s, "startConnector": sv.name,
                                                         "endElement": d, "endConnector": dv.name})
    SubElement(root, f"{{{SSD}}}DefaultExperiment", {"startTime": repr(scenario.start),
                                                     "stopTime": repr(scenario.stop)})
    annotations = SubElement(root, f"{{{SSD}}}Annotations")
    ann = SubElement(annotations, f"{{{SSC}}}Annotation", {"type": "com.opensimulationplatform"})
    SubElement(ann, f"{{{OSP}}}FixedStepMaster", {"description": "FixedStepAlgorithm",
                                                  "stepSize": repr(scenario.step)})
    xml = b'<?xml version="1.0" encoding="UTF-8"?>\n' + tostring(root)
    with zipfile.ZipFile(out, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        zf.writestr("SystemStructure.ssd", xml)
        for source, path in sources.items():
            zf.write(path, source)
    say(f"SSP written: {out} ({len(scenario.instances)} components, {len(setup.links)} connections)")
    return out
