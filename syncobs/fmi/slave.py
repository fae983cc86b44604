"""The pythonfmu base class of the syncobs FMUs.

pythonfmu's ``Fmi2Slave`` leaves three things to us, done here once for all
three FMUs:

- the modelDescription: units and ``<UnitDefinitions>``, a description on every
  variable, ``<InitialUnknowns>`` for the outputs, Booleans and Integers with
  ``variability="discrete"``;
- the full FMU state (pythonfmu saves only registered variables): the core's
  internal state and every parameter value, JSON-serializable;
- errors: a bad parameter, a bad step or missing data is logged with
  ``fmi2Error`` and raised, which pythonfmu turns into an FMI error status for
  the call; the host process goes on.

The FMU scripts in ``fmu_src/`` subclass :class:`SyncobsSlave` (imported under
the name ``Fmi2Slave``, which pythonfmu's loader looks for) and only say which
variables and which core they have.
"""

from __future__ import annotations

import ctypes
import functools
import json
import operator
import tomllib
from pathlib import Path
from typing import Any, Callable
from xml.etree.ElementTree import Element, SubElement

import numpy as np

from pythonfmu import Boolean, DefaultExperiment, Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real, String
from pythonfmu.enums import Fmi2Status

from .. import __version__
from ..model import VibroImpactSystem, paper_2dof
from .interface import VariableSpec
from .units import unit_definitions

__all__ = ["SyncobsSlave", "MODEL_RESOURCE", "DATA_RESOURCE", "load_resource_model", "embedded_data_file"]

MODEL_RESOURCE = "model.toml"
"""File in the FMU's resources holding the ``[system]`` table it was built for."""

DATA_RESOURCE = "data"
"""Stem of the file in the replay FMU's resources holding a measurement embedded at build time
(``data.csv`` or ``data.mcap``)."""

_TYPES = {"Real": Real, "Integer": Integer, "Boolean": Boolean, "String": String}
_CAUSALITY = {"parameter": Fmi2Causality.parameter, "input": Fmi2Causality.input,
              "output": Fmi2Causality.output}
_CASTS = {"Real": float, "Integer": int, "Boolean": bool, "String": str}


def load_resource_model(resources: str | None) -> VibroImpactSystem:
    """The system in ``resources/model.toml``, or the paper preset when there is none."""
    if resources:
        path = Path(resources) / MODEL_RESOURCE
        if path.is_file():
            with path.open("rb") as fh:
                return VibroImpactSystem.from_table(tomllib.load(fh)["system"], source=str(path))
    return paper_2dof()


def embedded_data_file(resources: str | None) -> str:
    """Path of the measurement embedded in ``resources``, or ``""``."""
    for suffix in (".csv", ".mcap"):
        if resources and (Path(resources) / f"{DATA_RESOURCE}{suffix}").is_file():
            return str(Path(resources) / f"{DATA_RESOURCE}{suffix}")
    return ""


class SyncobsSlave(Fmi2Slave):
    """Base of the syncobs FMUs: registered variables from :class:`VariableSpec` lists,
    a core made at exit-initialization, full state, honest modelDescription."""

    author = "syncobs"
    license = "MIT"
    version = __version__

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.core: Any = None
        self.start_time = 0.0
        self.values: dict[str, Any] = {}
        self.specs: dict[str, VariableSpec] = {}
        self._input_buffers: dict[str, tuple[str, int]] = {}
        self._input_slots: dict[str, tuple[np.ndarray, int]] = {}
        self._output_names: list[str] = []
        self._output_position: dict[str, int] = {}
        self._readers: dict[tuple, Any] = {}  # by (kind, *value references); emptied when the core changes
        self._out = np.zeros(1)

    # -- variables -------------------------------------------------------------
    def register_specs(self, specs: list[VariableSpec]) -> None:
        """Register every variable; parameters and inputs keep their values in :attr:`values`,
        outputs are read from the core's ``out`` array by position."""
        n_out = 0
        for spec in specs:
            self.specs[spec.name] = spec
            cast = _CASTS[spec.type]
            discrete = spec.type in ("Boolean", "Integer", "String")
            kwargs: dict[str, Any] = {"causality": _CAUSALITY[spec.causality], "description": spec.description}
            if spec.causality == "parameter":
                kwargs["variability"] = Fmi2Variability.fixed
            elif discrete:
                kwargs["variability"] = Fmi2Variability.discrete
            if spec.causality == "output":
                self._output_position[spec.name] = n_out
                self._output_names.append(spec.name)
                getter = self._output_getter(n_out)
                setter = None
                n_out += 1
            else:
                self.values[spec.name] = cast(spec.start)
                getter = self._value_getter(spec.name)
                setter = self._value_setter(spec.name, cast)
            self.register_variable(_TYPES[spec.type](spec.name, getter=getter, setter=setter, **kwargs),
                                   nested=False)
        self._out = np.zeros(max(n_out, 1))

    def _value_getter(self, name: str):
        return lambda: self.values[name]

    def _value_setter(self, name: str, cast):
        values = self.values

        def set_value(value):
            values[name] = cast(value)
            slot = self._input_slots.get(name)
            if slot is not None:
                slot[0][0, slot[1]] = value
        return set_value

    def _output_getter(self, position: int):
        return lambda: self._out.item(position)

    def _output_reader(self, kind: str, vrs) -> Callable[[], list]:
        """A function returning the values of a list of value references: straight from the core's
        output array when all are outputs of ``kind`` (a slice when contiguous), else pythonfmu's getters."""
        names = [self.vars[vr].name if vr in self.vars else None for vr in vrs]
        if not all(n in self._output_position and self.specs[n].type == kind for n in names):
            fallback = {"Real": Fmi2Slave.get_real, "Integer": Fmi2Slave.get_integer,
                        "Boolean": Fmi2Slave.get_boolean}[kind]
            return functools.partial(fallback, self, list(vrs))
        out = self._out
        positions = [self._output_position[n] for n in names]
        first = positions[0]
        if len(positions) == 1:  # the usual discrete output: no loop
            if kind == "Integer":
                return lambda: [int(out.item(first))]
            if kind == "Boolean":
                return lambda: [out.item(first) != 0.0]
            return lambda: [out.item(first)]
        if positions == list(range(first, first + len(positions))):
            window = slice(first, first + len(positions))
            values = lambda: out[window].tolist()  # noqa: E731
        else:
            pick = operator.itemgetter(*positions)
            values = lambda: list(pick(out.tolist()))  # noqa: E731
        if kind == "Integer":
            return lambda: [int(v) for v in values()]
        if kind == "Boolean":
            return lambda: [v != 0.0 for v in values()]
        return values

    def _read(self, kind: str, vrs) -> list:
        key = (kind, *vrs)
        reader = self._readers.get(key)
        if reader is None:
            reader = self._readers[key] = self._output_reader(kind, vrs)
        return reader()

    def get_real(self, vrs):
        return self._read("Real", vrs)

    def get_integer(self, vrs):
        return self._read("Integer", vrs)

    def get_boolean(self, vrs):
        return self._read("Boolean", vrs)

    def set_real(self, vrs, values):
        key = ("set", *vrs)
        writer = self._readers.get(key)
        if writer is None:
            writer = self._readers[key] = self._input_writer(vrs)
        writer(values)

    def _input_writer(self, vrs) -> Callable[[list], None]:
        """A function storing the values of a list of Real value references: into :attr:`values` and
        the core's input buffers when all are bound inputs (the core exists), else pythonfmu's setters."""
        names = [self.vars[vr].name if vr in self.vars else None for vr in vrs]
        if not all(n in self._input_slots and self.specs[n].type == "Real" for n in names):
            return functools.partial(Fmi2Slave.set_real, self, list(vrs))
        stored = self.values
        slots = [(n, *self._input_slots[n]) for n in names]
        if len(slots) == 1:
            ((name, array, index),) = slots

            def write_one(values):
                stored[name] = array[0, index] = values[0]
            return write_one

        def write(values):
            for (n, a, i), value in zip(slots, values):
                stored[n] = a[0, i] = value
        return write

    def bind_input(self, name: str, buffer: str, index: int) -> None:
        """Route input ``name`` to ``core.<buffer>[0, index]`` once the core exists."""
        self._input_buffers[name] = (buffer, index)

    # -- life cycle ------------------------------------------------------------
    def make_core(self, values: dict[str, Any], start_time: float) -> Any:  # pragma: no cover - abstract
        raise NotImplementedError

    def _fail(self, exc: BaseException) -> None:
        """Log the error with ``fmi2Error`` and raise: the call returns an error status.

        pythonfmu 0.7's C++ wrapper, on a Python exception, releases its references
        to the class, the instance and the log queue (``cleanPyObject``) without
        forgetting them, and releases them again when the instance is freed. One
        extra reference on each, taken here just before raising, keeps that second
        release from freeing live objects (which crashes the host later).
        """
        message = f"{self.instance_name}: {exc}"
        self.log(message, Fmi2Status.error)
        for obj in (type(self), self, self.log_queue):
            ctypes.pythonapi.Py_IncRef(ctypes.py_object(obj))
        raise RuntimeError(message) from None

    def setup_experiment(self, start_time: float, stop_time=None, tolerance=None) -> None:
        self.start_time = float(start_time)

    def exit_initialization_mode(self) -> None:
        try:
            self._attach(self.make_core(dict(self.values), self.start_time))
        except Exception as exc:  # noqa: BLE001 - the FMI boundary: every failure becomes an error status
            self._fail(exc)

    def _attach(self, core: Any) -> None:
        """Adopt a core: outputs by position (checked against its names), inputs into its buffers."""
        for position, name in enumerate(self._output_names):
            if core.out_index[name] != position:
                raise RuntimeError(f"output {name} sits at {core.out_index[name]} in the core, not {position}")
        self.core = core
        self._out = core.out
        self._input_slots = {}
        self._readers.clear()
        for name, (buffer, index) in self._input_buffers.items():
            array = getattr(core, buffer)
            array[0, index] = float(self.values[name])
            self._input_slots[name] = (array, index)

    def do_step(self, current_time: float, step_size: float) -> bool:
        if self.core is None:
            self._fail(RuntimeError("doStep before initialization"))
        try:
            self.core.do_step(current_time, step_size)
        except Exception as exc:  # noqa: BLE001 - the FMI boundary
            self._fail(exc)
        return True

    # -- FMU state ---------------------------------------------------------------
    def _get_fmu_state(self) -> dict[str, Any]:
        return {"values": dict(self.values), "start_time": self.start_time,
                "core": None if self.core is None else self.core.get_state()}

    def _set_fmu_state(self, state: dict[str, Any]) -> None:
        try:
            self._restore(state)
        except Exception as exc:  # noqa: BLE001 - the FMI boundary
            self._fail(exc)

    def _restore(self, state: dict[str, Any]) -> None:
        self.values.clear()
        self.values.update(state["values"])
        self.start_time = float(state["start_time"])
        if state["core"] is None:
            self.core = None
            self._out = np.zeros_like(self._out)
            self._readers.clear()
            return
        if self.core is None:
            self._attach(self.make_core(dict(self.values), self.start_time))
        self.core.set_state(state["core"])

    @staticmethod
    def _fmu_state_to_bytes(state: dict[str, Any]) -> bytes:
        return json.dumps(state).encode("utf-8")

    @staticmethod
    def _fmu_state_from_bytes(state: bytes) -> dict[str, Any]:
        return json.loads(state.decode("utf-8"))

    # -- modelDescription --------------------------------------------------------
    def default_step(self) -> float | None:
        return None

    def to_xml(self, model_options: dict[str, str] | None = None) -> Element:
        step = self.default_step()
        if step is not None and self.default_experiment is None:
            self.default_experiment = DefaultExperiment(start_time=0.0, stop_time=None, step_size=step)
        root = super().to_xml(model_options or {})
        units = set()
        variables = root.find("ModelVariables")
        outputs = []
        for index, sv in enumerate(variables.findall("ScalarVariable"), start=1):
            spec = self.specs.get(sv.get("name"))
            if spec is None:
                continue
            if spec.type == "Real":
                real = sv.find("Real")
                if spec.unit is not None:
                    real.set("unit", spec.unit)
                    units.add(spec.unit)
                if real.get("start") is not None:  # pythonfmu writes 16 digits; 17 round-trip a double
                    real.set("start", repr(float(self.values[spec.name])))
            if spec.causality == "output":
                outputs.append(index)
        if units:
            pos = list(root).index(root.find("CoSimulation")) + 1
            root.insert(pos, unit_definitions(units))
        structure = root.find("ModelStructure")
        if outputs:
            initial = SubElement(structure, "InitialUnknowns")
            for index in outputs:
                SubElement(initial, "Unknown", {"index": str(index)})
        return root
