"""syncobs: a synchronization-based state observer for vibro-impact systems that uses
only collision time information (Preiswerk & Leine, after Baumann & Leine).

The engine (model, Moreau–Jean kernel, plant, observer, metrics) in plain numpy
arrays; see DESIGN.md for the equations.
"""

from .excitation import ModulatedExcitation
from .exceptions import (
    CosimError,
    DefinitenessError,
    DependentConstraintsError,
    JumpFallbackWarning,
    MeasurementFileError,
    ModelError,
    NonFiniteError,
    OutputError,
    ParameterRangeError,
    RunFileError,
    ScenarioError,
    ShapeError,
    SymmetryError,
)
from .measurement import Measurement, read_csv, write_csv
from .mechanics import ContactSolverOptions, MoreauJean
from .metrics import ErrorSummary, euclidean_errors, paper_errors, peaking_free_error, summarize
from .model import VibroImpactSystem, load_system, paper_2dof, save_system
from .observer import SyncObserver, lyapunov
from .plant import CompliantPlant, RigidPlant
from .sensors import SensorModel
from .trajectory import Trajectory
from .twin import Mismatch, TwinExperiment, TwinResult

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
    "TwinExperiment",
    "TwinResult",
    "ModelError",
    "ShapeError",
    "NonFiniteError",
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
    "__version__",
]
