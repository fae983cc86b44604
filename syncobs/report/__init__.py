"""Tables, figures and report folders of logged runs."""

from .analysis import Comparison, ReportError, analyse
from .build import compare_runs, make_report
from .table import comparison_table, run_summaries, system_of_run

__all__ = ["comparison_table", "run_summaries", "system_of_run", "analyse", "Comparison", "ReportError",
           "make_report", "compare_runs"]
