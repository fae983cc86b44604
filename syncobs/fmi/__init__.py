"""What build_fmu.py and the FMU scripts in fmu_src/ share: the variables of each
FMU (interface), units, the cores that compute (runtime) and the pythonfmu base
class (slave, imported only where pythonfmu is available)."""

from .interface import VariableSpec, observer_interface, plant_interface, replay_interface
from .runtime import FMUError, ObserverCore, PlantCore, ReplayCore

__all__ = [
    "VariableSpec",
    "observer_interface",
    "plant_interface",
    "replay_interface",
    "FMUError",
    "ObserverCore",
    "PlantCore",
    "ReplayCore",
]
