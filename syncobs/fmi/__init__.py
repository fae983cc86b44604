"""The FMUs: one declaration per FMU (interface), units, their modelDescriptions and binding
files (description), the C FMI layer driven from Python (instance), the builder of both kinds
(build) and the pythonfmu base class (slave, imported only where pythonfmu is available)."""

from .instance import FMUError, NativeInstance
from .interface import VariableSpec, interface_of, observer_interface, plant_interface, replay_interface

__all__ = [
    "VariableSpec",
    "interface_of",
    "observer_interface",
    "plant_interface",
    "replay_interface",
    "FMUError",
    "NativeInstance",
]
