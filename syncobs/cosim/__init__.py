"""The co-simulation: scenario files, the fmpy master, SSP export."""

from .master import RunResult, run_scenario
from .scenario import Scenario, load_scenario, shipped_scenarios

__all__ = ["Scenario", "load_scenario", "shipped_scenarios", "run_scenario", "RunResult"]
