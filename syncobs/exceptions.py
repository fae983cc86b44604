"""Exceptions raised by syncobs, each subclassed from a builtin.

Catch the builtin (``ValueError``) to handle any bad input, or the specific
class to react to one kind of mistake.
"""

__all__ = [
    "ModelError",
    "ShapeError",
    "NativeArrayError",
    "NativeNameError",
    "NonFiniteError",
    "SymmetryError",
    "DefinitenessError",
    "DependentConstraintsError",
    "ParameterRangeError",
    "MeasurementFileError",
    "InputFileError",
    "ScenarioError",
    "CosimError",
    "LiveViewError",
    "OutputError",
    "RunFileError",
    "InterfaceError",
    "JumpFallbackWarning",
    "LateStampWarning",
    "RejectedOnsetWarning",
]


class ModelError(ValueError):
    """A system description that does not satisfy docs/design.md §1."""


class ShapeError(ModelError):
    """An array of the wrong shape, or shapes that do not fit together."""


class NativeArrayError(ValueError):
    """An array the native core cannot read as given: an element type with no lossless conversion to the
    one it reads, or an array it writes in place that is not already a C-contiguous, aligned, writeable
    array of that type."""


class NativeNameError(LookupError):
    """A name the native core does not define: a block, a group of named constants or one of its names."""


class NonFiniteError(ModelError):
    """An array holding NaN or infinite entries."""


class SymmetryError(ModelError):
    """A matrix that must be symmetric (M, K) is not."""


class DefinitenessError(ModelError):
    """M not positive definite, or C / K not positive semidefinite."""


class DependentConstraintsError(ModelError):
    """Columns of W (the contact directions) are linearly dependent."""


class ParameterRangeError(ValueError):
    """A scalar parameter outside its admissible range (ε ∉ [0, 1], μ < 0, h ≤ 0, …)."""


class MeasurementFileError(ValueError):
    """A measurement file (docs/design.md §8) that cannot be used; the message names file, line, column."""


class InputFileError(ValueError):
    """An input path that is missing, a directory, or not a regular file (a named pipe, a device)."""


class ScenarioError(ValueError):
    """A scenario file that cannot be run; the message names the file, the key and the fault."""


class OutputError(ValueError):
    """An output that would destroy data (an input of the run, an existing file) or leave its folder."""


class RunFileError(ValueError):
    """A file that is not a readable syncobs run log (not MCAP, or nothing of ours in it)."""


class InterfaceError(ValueError):
    """An FMU declaration that its C kind cannot bind: a field the kind lacks, or a causality other than the
    field's (fmu_<kind>.c field tables)."""


class CosimError(RuntimeError):
    """A co-simulation that failed while running (an FMU returned an error status)."""


class LiveViewError(OSError):
    """A live view that cannot serve: its port is in use, or the address is not this machine's."""


class JumpFallbackWarning(UserWarning):
    """The K-metric position jump was asked for with a singular K; the M metric is used."""


class LateStampWarning(UserWarning):
    """Time stamps came later than the observer's declared stamp_latency: counted, not applied."""


class RejectedOnsetWarning(UserWarning):
    """Collision onsets whose predicted gap lay beyond the observer's onset gate: counted, not applied."""
