"""An instance of the C FMI layer (fmi2.c) in the host library, driven from Python.

The pythonfmu FMUs are this class behind pythonfmu's wrapper, so that both kinds of FMU run
the same code for every call: the same checks, statuses, messages, numerics and FMU state.
A failed call raises :class:`FMUError` with the messages the layer logged.
"""

from __future__ import annotations

import ctypes
from pathlib import Path
from typing import Callable

import numpy as np

from .. import native
from ..native.declarations import fmi2CallbackFunctions, fmi2CallbackLogger
from .description import read_binding_header

__all__ = ["NativeInstance", "FMUError", "kind_fields", "kind_output_fields"]

_c = ctypes


_functions: dict[str, object] = {}


def _fn(name: str):
    """The FMI layer's function ``name``; its calls keep the GIL (the layer logs through Python)."""
    function = _functions.get(name)
    if function is None:
        function = _functions[name] = getattr(native.lib(hold_gil=True), name)
    return function


def kind_fields(kind: str) -> dict[str, str]:
    """The field table of a kind of the C FMI layer (fmu_<kind>.c): field name → causality (``"parameter"``,
    ``"input"``, ``"output"``), in the table's order. ``ValueError`` for a kind the layer does not have."""
    fields: dict[str, str] = {}
    name, causality = _c.c_char_p(), _c.c_char_p()
    while (found := _fn("so_fmu_kind_field")(kind.encode(), len(fields), _c.byref(name), _c.byref(causality))) == 1:
        fields[name.value.decode()] = causality.value.decode()
    if found < 0:
        raise ValueError(f"the C FMI layer has no kind {kind!r}")
    return fields


def kind_output_fields(kind: str) -> list[tuple[str, str, str, str, str]]:
    """The output fields of a kind of the C FMI layer as it declares them (``so_fmu_kind_output``), in its table's
    order: (name, shape ``""``/``"n"``/``"m"``/``"r"``/``"theta"``, type, unit ``""`` for none, description with
    ``{i}``, ``{theta}``, ``{theta_description}``). ``ValueError`` for a kind the layer does not have."""
    texts = [_c.c_char_p() for _ in range(4)]
    return [(field, *(t.value.decode() for t in texts)) for index, field in enumerate(kind_fields(kind))
            if _fn("so_fmu_kind_output")(kind.encode(), index, *(_c.byref(t) for t in texts)) == 1]


class FMUError(RuntimeError):
    """A call the FMU refused (fmi2Error); the message is what it logged."""


class NativeInstance:
    """One instance of the C FMI layer.

    Parameters
    ----------
    resources : path-like
        The FMU's resources folder (with the binding file).
    instance_name : str
    guid : str, optional
        Checked against the binding file (default: the binding file's own).
    log : callable, optional
        ``log(status, category, message)`` for every message (errors are also raised).
    """

    def __init__(self, resources: str | Path, instance_name: str, guid: str | None = None,
                 log: Callable[[int, str, str], None] | None = None, logging_on: bool = False) -> None:
        self.messages: list[str] = []
        messages = self.messages  # the logger refers to these, not to self: no reference cycle

        def logger(env, name, status, category, message):
            text = (message or b"").decode("utf-8", "replace").replace("%%", "%")
            if status >= 3:
                messages.append(text)
            if log is not None:
                log(status, (category or b"").decode(), text)

        self._logger = fmi2CallbackLogger(logger)
        self._callbacks = fmi2CallbackFunctions(self._logger, None, None, None, None)
        uri = Path(resources).resolve().as_uri()
        guid = read_binding_header(resources)[0] if guid is None else guid
        handle = _fn("fmi2Instantiate")(instance_name.encode(), 1, guid.encode(), uri.encode(),
                                        _c.byref(self._callbacks), 0, int(logging_on))
        if not handle:
            raise FMUError(self._errors("fmi2Instantiate failed"))
        self.component = _c.c_void_p(handle)
        n = _c.c_int32()
        pointer = _fn("so_fmu_values")(self.component, _c.byref(n))
        self.values = np.ctypeslib.as_array(pointer, shape=(n.value,))
        """The instance's values by value reference (a read-only view of the C array)."""
        self.values.flags.writeable = False
        self._arrays: dict[tuple, tuple] = {}

    def _errors(self, what: str) -> str:
        text = "; ".join(self.messages) if self.messages else what
        self.messages.clear()
        return text

    def _check(self, status: int, what: str) -> None:
        if status > 1:
            raise FMUError(self._errors(f"{what} returned status {status}"))

    # -- life cycle ------------------------------------------------------------
    def setup_experiment(self, start_time: float = 0.0, stop_time: float | None = None) -> None:
        self._check(_fn("fmi2SetupExperiment")(self.component, 0, 0.0, float(start_time), int(stop_time is not None),
                                               0.0 if stop_time is None else float(stop_time)), "fmi2SetupExperiment")

    def enter_initialization_mode(self) -> None:
        self._check(_fn("fmi2EnterInitializationMode")(self.component), "fmi2EnterInitializationMode")

    def exit_initialization_mode(self) -> None:
        self._check(_fn("fmi2ExitInitializationMode")(self.component), "fmi2ExitInitializationMode")

    def terminate(self) -> None:
        self._check(_fn("fmi2Terminate")(self.component), "fmi2Terminate")

    def reset(self) -> None:
        self._check(_fn("fmi2Reset")(self.component), "fmi2Reset")

    def free(self) -> None:
        if self.component:
            _fn("fmi2FreeInstance")(self.component)
            self.component = _c.c_void_p()
            self.values = np.zeros(0)

    def set_debug_logging(self, on: bool) -> None:
        self._check(_fn("fmi2SetDebugLogging")(self.component, int(on), 0, None), "fmi2SetDebugLogging")

    def do_step(self, current_time: float, step: float) -> None:
        self._check(_fn("fmi2DoStep")(self.component, current_time, step, 1), "fmi2DoStep")

    def step_function(self) -> Callable[[float, float], None]:
        """:meth:`do_step` with everything but the times bound once (for a host's hot loop)."""
        call, comp, check = _fn("fmi2DoStep"), self.component, self._check

        def step(current_time: float, step_size: float) -> None:
            status = call(comp, current_time, step_size, 1)
            if status > 1:
                check(status, "fmi2DoStep")
        return step

    def setter(self, kind: str, vrs) -> Callable[[list], None]:
        """``set_<kind>(vrs, values)`` with the value references and the arrays bound once."""
        fmi, ctype, cast = {"real": ("fmi2SetReal", _c.c_double, float), "integer": ("fmi2SetInteger", _c.c_int, int),
                            "boolean": ("fmi2SetBoolean", _c.c_int, lambda v: int(bool(v)))}[kind]
        call, comp, check = _fn(fmi), self.component, self._check
        refs, n = self._vrs(vrs)
        buffer_type = ctype * n

        def write(values) -> None:
            if len(values) != n:
                raise FMUError(f"{fmi}: {n} value references and {len(values)} values")
            status = call(comp, refs, n, buffer_type(*map(cast, values)))
            if status > 1:
                check(status, fmi)
        return write

    # -- values ----------------------------------------------------------------
    def _vrs(self, vrs) -> tuple:
        key = tuple(vrs)
        arrays = self._arrays.get(key)
        if arrays is None:
            arrays = self._arrays[key] = ((_c.c_uint32 * len(key))(*key), len(key))
        return arrays

    def _get(self, fmi: str, ctype, vrs) -> list:
        refs, n = self._vrs(vrs)
        out = (ctype * n)()
        self._check(_fn(fmi)(self.component, refs, n, out), fmi)
        return list(out)

    def _set(self, fmi: str, ctype, vrs, values) -> None:
        refs, n = self._vrs(vrs)
        if len(values) != n:
            raise FMUError(f"{fmi}: {n} value references and {len(values)} values")
        self._check(_fn(fmi)(self.component, refs, n, (ctype * n)(*values)), fmi)

    def get_real(self, vrs) -> list[float]:
        return self._get("fmi2GetReal", _c.c_double, vrs)

    def get_integer(self, vrs) -> list[int]:
        return self._get("fmi2GetInteger", _c.c_int, vrs)

    def get_boolean(self, vrs) -> list[bool]:
        return [bool(v) for v in self._get("fmi2GetBoolean", _c.c_int, vrs)]

    def get_string(self, vrs) -> list[str]:
        return [v.decode() for v in self._get("fmi2GetString", _c.c_char_p, vrs)]

    def set_real(self, vrs, values) -> None:
        self._set("fmi2SetReal", _c.c_double, vrs, [float(v) for v in values])

    def set_integer(self, vrs, values) -> None:
        self._set("fmi2SetInteger", _c.c_int, vrs, [int(v) for v in values])

    def set_boolean(self, vrs, values) -> None:
        self._set("fmi2SetBoolean", _c.c_int, vrs, [int(bool(v)) for v in values])

    def set_string(self, vrs, values) -> None:
        self._set("fmi2SetString", _c.c_char_p, vrs, [str(v).encode() for v in values])

    # -- FMU state -------------------------------------------------------------
    def get_state(self) -> bytes:
        """The serialized FMU state (fmi2GetFMUstate + fmi2SerializeFMUstate)."""
        state = _c.c_void_p()
        self._check(_fn("fmi2GetFMUstate")(self.component, _c.byref(state)), "fmi2GetFMUstate")
        try:
            size = _c.c_size_t()
            self._check(_fn("fmi2SerializedFMUstateSize")(self.component, state, _c.byref(size)),
                        "fmi2SerializedFMUstateSize")
            buf = _c.create_string_buffer(size.value)
            self._check(_fn("fmi2SerializeFMUstate")(self.component, state, buf, size.value), "fmi2SerializeFMUstate")
            return buf.raw
        finally:
            _fn("fmi2FreeFMUstate")(self.component, _c.byref(state))

    def set_state(self, data: bytes) -> None:
        """Restore a state of :meth:`get_state` (fmi2DeSerializeFMUstate + fmi2SetFMUstate)."""
        state = _c.c_void_p()
        self._check(_fn("fmi2DeSerializeFMUstate")(self.component, bytes(data), len(data), _c.byref(state)),
                    "fmi2DeSerializeFMUstate")
        try:
            self._check(_fn("fmi2SetFMUstate")(self.component, state), "fmi2SetFMUstate")
        finally:
            _fn("fmi2FreeFMUstate")(self.component, _c.byref(state))

    def __del__(self) -> None:
        try:
            self.free()
        except Exception:  # noqa: BLE001 - interpreter shutdown
            pass
