"""Tables (and, later, figures) of logged runs."""

from .table import comparison_table, run_summaries, system_of_run

__all__ = ["comparison_table", "run_summaries", "system_of_run"]
