"""The pythonfmu base class of the syncobs FMUs: pythonfmu's wrapper in front, the C FMI layer
behind (:class:`~syncobs.fmi.instance.NativeInstance`).

Every call is carried out by the same C code as in the native FMUs (checks, statuses,
numerics, FMU state), so the two kinds agree bit for bit. What pythonfmu needs from Python:

- the modelDescription: made by :mod:`.description` from the FMU's declaration, like the
  native one (units, descriptions, ``dependencies=""``, DefaultExperiment);
- values: outputs are read from a view of the C layer's value array (after the C layer has
  checked the value references once), everything else goes through the C calls;
- errors: logged with ``fmi2Error`` and raised, which pythonfmu turns into an error status.

The FMU scripts in ``fmu_src/`` subclass :class:`SyncobsSlave` (imported under the name
``Fmi2Slave``, which pythonfmu's loader looks for) and only name their FMU.
"""

from __future__ import annotations

import ctypes
import sys
import tomllib
from pathlib import Path
from typing import Any
from xml.etree.ElementTree import Element

from pythonfmu import Fmi2Slave
from pythonfmu.enums import Fmi2Status

from .. import __version__
from ..measurement import as_csv
from ..model import VibroImpactSystem, paper_2dof
from .build import MODEL_RESOURCE, description_of
from .description import read_binding_header
from .instance import FMUError, NativeInstance
from .interface import interface_of

__all__ = ["SyncobsSlave", "load_resource_model"]

_STATUS = {0: Fmi2Status.ok, 1: Fmi2Status.warning, 2: Fmi2Status.discard, 3: Fmi2Status.error,
           4: Fmi2Status.fatal}


def load_resource_model(resources: str | None) -> VibroImpactSystem:
    """The system in ``resources/model.toml``, or the paper preset when there is none."""
    if resources:
        path = Path(resources) / MODEL_RESOURCE
        if path.is_file():
            with path.open("rb") as fh:
                return VibroImpactSystem.from_table(tomllib.load(fh)["system"], source=str(path))
    return paper_2dof()


class SyncobsSlave(Fmi2Slave):
    """Base of the syncobs pythonfmu FMUs; a subclass sets :attr:`model_name`."""

    author = "syncobs"
    license = "MIT"
    version = __version__
    model_name = ""

    def __init_subclass__(cls, **kwargs: Any) -> None:
        """pythonfmu 0.7's C++ wrapper, for every instance, executes the FMU script again in its
        module's globals and then releases that dict, a borrowed reference, once (``findClass``).
        A script whose class defines no function holds no other reference to its globals: the
        dict is freed and the process crashes later. Each execution of the class statement takes
        the reference that the release takes away."""
        super().__init_subclass__(**kwargs)
        frame = sys._getframe(1)
        while frame is not None and frame.f_globals.get("__name__") != cls.__module__:
            frame = frame.f_back  # past the metaclass (abc) to the frame of the class statement
        if frame is not None:
            ctypes.pythonapi.Py_IncRef(ctypes.py_object(frame.f_globals))

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.system = load_resource_model(self.resources)
        self.modelName = self.model_name
        self.native = NativeInstance(self.resources, self.instance_name, log=self._relay)
        self._outputs: dict[tuple, Any] = {}
        self._setters: dict[tuple, Any] = {}
        self._step = self.native.step_function()
        specs = interface_of(self.model_name, self.system)
        self._file_vrs = {vr for vr, spec in enumerate(specs) if spec.name == "file"}

    def _relay(self, status: int, category: str, message: str) -> None:
        self.log(message, _STATUS.get(status, Fmi2Status.error), category or None)

    def _fail(self, exc: BaseException) -> None:
        """Log the error with ``fmi2Error`` and raise: pythonfmu returns an error status for the call.

        pythonfmu 0.7's C++ wrapper, on a Python exception, releases its references to the class,
        the instance and the log queue without forgetting them, and releases them again when the
        instance is freed. One extra reference on each, taken here just before raising, keeps
        that second release from freeing live objects (which crashes the host later).
        """
        message = str(exc)
        if not isinstance(exc, FMUError):  # the C layer has logged its own messages already
            self.log(f"{self.instance_name}: {message}", Fmi2Status.error)
        for obj in (type(self), self, self.log_queue):
            ctypes.pythonapi.Py_IncRef(ctypes.py_object(obj))
        raise RuntimeError(message) from None

    def _call(self, fn, *args):
        """Every call of pythonfmu's wrapper passes here: any failure becomes one logged error status."""
        try:
            return fn(*args)
        except Exception as exc:  # noqa: BLE001 - the FMI boundary
            self._fail(exc)

    # -- life cycle ------------------------------------------------------------
    def setup_experiment(self, start_time: float, stop_time=None, tolerance=None) -> None:
        self._call(self.native.setup_experiment, start_time, stop_time)

    def enter_initialization_mode(self) -> None:
        self._call(self.native.enter_initialization_mode)

    def exit_initialization_mode(self) -> None:
        self._call(self.native.exit_initialization_mode)

    def do_step(self, current_time: float, step_size: float) -> bool:
        try:
            self._step(current_time, step_size)
        except Exception as exc:  # noqa: BLE001 - the FMI boundary
            self._fail(exc)
        return True

    def terminate(self) -> None:
        self._call(self.native.terminate)

    # -- values ----------------------------------------------------------------
    def _reader(self, kind: str, vrs):
        """A function returning the values of a list of value references from the C layer's array,
        made once the C layer has accepted the list (type, range): a slice for a contiguous run, an
        index list otherwise."""
        getattr(self.native, f"get_{kind}")(vrs)  # raises for a bad list
        values, first = self.native.values, vrs[0] if vrs else 0
        if list(vrs) == list(range(first, first + len(vrs))):
            window = slice(first, first + len(vrs))
            raw = lambda: values[window].tolist()  # noqa: E731
        else:
            picks = list(vrs)
            raw = lambda: values[picks].tolist()  # noqa: E731
        if kind == "integer":
            reader = lambda: [int(v) for v in raw()]  # noqa: E731
        elif kind == "boolean":
            reader = lambda: [v != 0.0 for v in raw()]  # noqa: E731
        else:
            reader = raw
        self._outputs[(kind, *vrs)] = reader
        return reader

    def _get(self, kind: str, vrs) -> list:
        reader = self._outputs.get((kind, *vrs))
        if reader is None:
            reader = self._call(self._reader, kind, vrs)
        return reader()

    def get_real(self, vrs):
        return self._get("real", vrs)

    def get_integer(self, vrs):
        return self._get("integer", vrs)

    def get_boolean(self, vrs):
        return self._get("boolean", vrs)

    def get_string(self, vrs):
        return self._call(self.native.get_string, vrs)

    def _set(self, kind: str, vrs, values) -> None:
        key = (kind, *vrs)
        setter = self._setters.get(key)
        if setter is None:
            setter = self._setters[key] = self._call(self.native.setter, kind, vrs)
        try:
            setter(values)
        except Exception as exc:  # noqa: BLE001 - the FMI boundary
            self._fail(exc)

    def set_real(self, vrs, values):
        self._set("real", vrs, values)

    def set_integer(self, vrs, values):
        self._set("integer", vrs, values)

    def set_boolean(self, vrs, values):
        self._set("boolean", vrs, values)

    def set_string(self, vrs, values):
        # the replay's C layer reads the CSV of docs/design.md §8: a syncobs MCAP measurement goes as its CSV copy
        values = [str(as_csv(v)) if vr in self._file_vrs and v else v for vr, v in zip(vrs, values)]
        self._call(self.native.set_string, vrs, values)

    # -- FMU state: the C layer's serialized state ---------------------------------
    def _get_fmu_state(self) -> bytes:
        return self._call(self.native.get_state)

    def _set_fmu_state(self, state: bytes) -> None:
        self._call(self.native.set_state, state)

    @staticmethod
    def _fmu_state_to_bytes(state: bytes) -> bytes:
        return bytes(state)

    @staticmethod
    def _fmu_state_from_bytes(state: bytes) -> bytes:
        return bytes(state)

    # -- modelDescription ------------------------------------------------------------
    def to_xml(self, model_options: dict[str, str] | None = None) -> Element:
        guid, experiment = read_binding_header(self.resources)
        return description_of(self.model_name, "pythonfmu", self.system, guid, experiment)
