"""The paper-style error table of a logged run (docs/design.md §6)."""

from __future__ import annotations

import json

from ..mcaplog import Run
from ..metrics import ErrorSummary, summarize_models
from ..model import VibroImpactSystem

__all__ = ["TABLE_VECTORS", "scenario_of_run", "system_of_run", "run_summaries", "comparison_table"]

TABLE_VECTORS = ("q", "u")
"""The variables :func:`run_summaries` reads of each instance: ``read_run(path, vectors=TABLE_VECTORS)`` loads
only those (and ``t``) for :func:`comparison_table`."""


def scenario_of_run(run: Run) -> dict:
    """The scenario table a run was made from: its file (``scenario.toml``), or for a scenario given as
    a dict, that dict (``scenario.json``)."""
    return run.scenario()


def system_of_run(run: Run, instance: str) -> VibroImpactSystem:
    """The model an instance ran with, as its log gives it (:meth:`~syncobs.mcaplog.Run.model_table`)."""
    return VibroImpactSystem.from_table(run.model_table(instance), source=f"{run.path} {instance}")


def run_summaries(run: Run) -> dict[str, ErrorSummary]:
    """Error measures of each estimate of the run's ``compare`` table against its measurement
    (:func:`~syncobs.metrics.summarize` of each; the measurement's reference quantities computed once per model).

    ``run`` is a :class:`~syncobs.mcaplog.Run` read back, or what the master held of a run that just ended
    (:class:`~syncobs.cosim.table_data.TableData`: ``path``, ``metadata``, ``vector`` and ``model_table``).
    """
    compare = json.loads(run.metadata.get("compare", "{}"))
    if not compare:
        raise ValueError(f"{run.path}: the run has no [compare] table (measurement and estimates)")
    ref = compare["measurement"]
    q, u = run.vector(ref, "q"), run.vector(ref, "u")
    estimates = {est: (system_of_run(run, est), run.vector(est, "q"), run.vector(est, "u"))
                 for est in compare.get("estimates", [])}
    return summarize_models(estimates, q, u)


def comparison_table(run: Run) -> str:
    """The error table of a run as text (``run`` as for :func:`run_summaries`)."""
    compare = json.loads(run.metadata.get("compare", "{}"))
    rows = run_summaries(run)
    lines = [f"{run.metadata.get('scenario', '?')}: estimates against {compare['measurement']} "
             f"({run.metadata.get('steps', '?')} steps of {run.metadata.get('step', '?')} s)",
             f"{'estimate':<18}{'e_q [%]':>9}{'e_u [%]':>9}{'e_E [%]':>9}{'peaking-free [%]':>18}"]
    for name, s in rows.items():
        lines.append(f"{name:<18}{s.e_q:>9.2f}{s.e_u:>9.2f}{s.e_E:>9.2f}{s.e_pf:>18.2f}")
    return "\n".join(lines)
