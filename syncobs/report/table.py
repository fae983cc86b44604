"""The paper-style error table of a logged run (DESIGN §6)."""

from __future__ import annotations

import json
import tomllib
import xml.etree.ElementTree as ET

from ..fmi.interface import system_from_named_values
from ..mcaplog import Run
from ..metrics import ErrorSummary, summarize
from ..model import VibroImpactSystem

__all__ = ["scenario_of_run", "system_of_run", "run_summaries", "comparison_table"]


def scenario_of_run(run: Run) -> dict:
    """The scenario table a run was made from: its file (``scenario.toml``), or for a scenario given as
    a dict, that dict (``scenario.json``)."""
    if "scenario.toml" in run.attachments:
        return tomllib.loads(run.attachments["scenario.toml"].decode())
    if "scenario.json" in run.attachments:
        return json.loads(run.attachments["scenario.json"])
    raise ValueError(f"{run.path}: the log carries no scenario (no scenario.toml or scenario.json attachment)")


def system_of_run(run: Run, instance: str) -> VibroImpactSystem:
    """The model an instance ran with: the ``<instance>/model.toml`` the run logged; for logs from
    before that attachment, rebuilt from the modelDescription's parameter starts and the scenario's values."""
    logged = run.attachments.get(f"{instance}/model.toml")
    if logged is not None:
        return VibroImpactSystem.from_table(tomllib.loads(logged.decode())["system"], source=f"{run.path} {instance}")
    md = ET.fromstring(run.attachments[f"{instance}/modelDescription.xml"])
    values = {sv.get("name"): next(iter(sv)).get("start") for sv in md.iter("ScalarVariable")
              if sv.get("causality") == "parameter"}
    scenario = scenario_of_run(run)
    values.update(scenario.get("instances", {}).get(instance, {}).get("parameters", {}))
    return system_from_named_values(values, name=instance)


def run_summaries(run: Run) -> dict[str, ErrorSummary]:
    """Error measures of each estimate of the run's ``compare`` table against its measurement."""
    compare = json.loads(run.metadata.get("compare", "{}"))
    if not compare:
        raise ValueError(f"{run.path}: the run has no [compare] table (measurement and estimates)")
    ref = compare["measurement"]
    q, u = run.vector(ref, "q"), run.vector(ref, "u")
    out = {}
    for est in compare.get("estimates", []):
        system = system_of_run(run, est)
        out[est] = summarize(system, run.vector(est, "q"), run.vector(est, "u"), q, u)
    return out


def comparison_table(run: Run) -> str:
    """The error table of a run as text."""
    compare = json.loads(run.metadata.get("compare", "{}"))
    rows = run_summaries(run)
    lines = [f"{run.metadata.get('scenario', '?')}: estimates against {compare['measurement']} "
             f"({run.metadata.get('steps', '?')} steps of {run.metadata.get('step', '?')} s)",
             f"{'estimate':<18}{'e_q [%]':>9}{'e_u [%]':>9}{'e_E [%]':>9}{'peaking-free [%]':>18}"]
    for name, s in rows.items():
        lines.append(f"{name:<18}{s.e_q:>9.2f}{s.e_u:>9.2f}{s.e_E:>9.2f}{s.e_pf:>18.2f}")
    return "\n".join(lines)
