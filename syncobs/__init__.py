"""syncobs: a synchronization-based state observer for vibro-impact systems that uses
only collision time information (Preiswerk & Leine, after Baumann & Leine).

The engine (Moreau–Jean kernel, plants, observer, sensor stage, error measures) is the C99 core in
syncobs/native, bound with ctypes; see docs/design.md for the equations.
"""

from .exceptions import (
    CosimError,
    DefinitenessError,
    DependentConstraintsError,
    JumpFallbackWarning,
    LateStampWarning,
    MeasurementFileError,
    ModelError,
    NativeArrayError,
    NonFiniteError,
    OutputError,
    ParameterRangeError,
    RejectedOnsetWarning,
    RunFileError,
    ScenarioError,
    ShapeError,
    SymmetryError,
)

_LAZY = {
    "AdaptiveSyncObserver": "adaptive", "identify": "adaptive",
    "ModulatedExcitation": "excitation",
    "Measurement": "measurement", "read_csv": "measurement", "write_csv": "measurement",
    "ContactSolverOptions": "mechanics", "MoreauJean": "mechanics", "OnsetGate": "mechanics", "RECOMMENDED_GATE": "mechanics",
    "ErrorSummary": "metrics", "euclidean_errors": "metrics", "paper_errors": "metrics",
    "peaking_free_error": "metrics", "summarize": "metrics",
    "VibroImpactSystem": "model", "load_system": "model", "paper_2dof": "model", "save_system": "model",
    "SyncObserver": "observer", "lyapunov": "observer",
    "CompliantPlant": "plant", "RigidPlant": "plant",
    "SensorModel": "sensors",
    "Trajectory": "trajectory",
    "Mismatch": "twin", "Unmodelled": "twin", "TwinExperiment": "twin", "TwinResult": "twin",
}
"""Public name → the module that defines it, imported on first use: an FMU or a command
loads only the parts it needs."""


def __getattr__(name: str):
    if name in _LAZY:
        import importlib

        value = getattr(importlib.import_module(f".{_LAZY[name]}", __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'syncobs' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(__all__)


__version__ = "0.1.0"

__all__ = [
    "VibroImpactSystem",
    "paper_2dof",
    "load_system",
    "save_system",
    "ContactSolverOptions",
    "MoreauJean",
    "RigidPlant",
    "CompliantPlant",
    "SyncObserver",
    "AdaptiveSyncObserver",
    "identify",
    "lyapunov",
    "Trajectory",
    "ModulatedExcitation",
    "SensorModel",
    "Measurement",
    "read_csv",
    "write_csv",
    "paper_errors",
    "euclidean_errors",
    "peaking_free_error",
    "summarize",
    "ErrorSummary",
    "Mismatch",
    "Unmodelled",
    "TwinExperiment",
    "TwinResult",
    "ModelError",
    "ShapeError",
    "NonFiniteError",
    "NativeArrayError",
    "SymmetryError",
    "DefinitenessError",
    "DependentConstraintsError",
    "ParameterRangeError",
    "MeasurementFileError",
    "ScenarioError",
    "CosimError",
    "OutputError",
    "RunFileError",
    "JumpFallbackWarning",
    "LateStampWarning",
    "RejectedOnsetWarning",
    "OnsetGate",
    "RECOMMENDED_GATE",
    "__version__",
]
