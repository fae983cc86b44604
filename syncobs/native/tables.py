"""The tables the core declares once, read from the library: the model's fields (``SO_MODEL_TABLE``), the
adaptable parameters θ (``SO_THETA_TABLE``), the one model check (``so_check_model``), the one check of the settings
(``so_check_settings``) and the named constants.

Python derives from these what it used to restate: the :class:`~syncobs.model.VibroImpactSystem` dataclass
and its TOML table, the FMU parameters, the θ of the adaptive observer, its units and its display.
"""

from __future__ import annotations

import ctypes
import functools
import math
from dataclasses import dataclass

import numpy as np

from .. import exceptions
from . import dims_array, lib, named, pointer

__all__ = ["ModelField", "ThetaParameter", "model_fields", "theta_table", "check_model", "check_setting",
           "check_settings"]


@dataclass(frozen=True)
class ModelField:
    """A field of the model block.

    Attributes
    ----------
    name : str
        ``M`` … ``lambda_N``.
    shape : tuple of str
        The dimension of each index: ``("n", "n")`` for M, ``("m",)`` for w.
    unit : str
        SI unit of an entry (a key of :data:`syncobs.fmi.units.SI_UNITS`).
    optional : bool
        Whether a system may omit it: zeros, a dimension that no given field sets then 0 (the friction
        contacts' W_T, mu, lambda_N).
    description : str
        What an entry is (the FMU parameters' description).
    """

    name: str
    shape: tuple[str, ...]
    unit: str
    optional: bool
    description: str

    @property
    def ndim(self) -> int:
        return len(self.shape)


@dataclass(frozen=True)
class ThetaParameter:
    """A parameter θ the adaptive observer can adapt (one row of ``SO_THETA_TABLE``).

    Attributes
    ----------
    name : str
    index : int
        Its position in θ (the core's order; FMI arrays and the native calls only).
    nominal : float
        The value of the model as given (factors 1, the offset 0).
    unit : str
        SI unit (a key of :data:`syncobs.fmi.units.SI_UNITS`).
    display_scale, display_unit : float, str
        Shown as ``value * display_scale`` in ``display_unit`` (the offset in µm).
    prior_std : float
        The adaptive observer's default prior standard deviation, in ``unit``.
    additive : bool
        An offset added to the model (True) or a factor on it (False).
    lo, hi : float
        The bounds an update keeps it in.
    description : str
    """

    name: str
    index: int
    nominal: float
    unit: str
    display_scale: float
    display_unit: str
    prior_std: float
    additive: bool
    lo: float
    hi: float
    description: str

    def shown(self, value: float) -> float:
        """``value`` in the display unit."""
        return value * self.display_scale


@functools.cache
def model_fields() -> tuple[ModelField, ...]:
    """The fields of the model block in the core's order, with their shapes, units and descriptions."""
    library = lib()
    dims = dims_array(1, 1, 1, 1)
    fields = []
    name, offset, length = ctypes.c_char_p(), ctypes.c_int64(), ctypes.c_int64()
    shape, unit, description, optional = ctypes.c_char_p(), ctypes.c_char_p(), ctypes.c_char_p(), ctypes.c_int32()
    index, model = 0, named("layout")["model"]
    while library.so_layout_field(model, index, pointer(dims, ctypes.c_int32), ctypes.byref(name),
                                  ctypes.byref(offset), ctypes.byref(length)) == 0:
        library.so_layout_field_doc(model, index, ctypes.byref(shape), ctypes.byref(unit),
                                    ctypes.byref(optional), ctypes.byref(description))
        fields.append(ModelField(name.value.decode(), tuple(shape.value.decode().split(",")) if shape.value else (),
                                 unit.value.decode(), bool(optional.value), description.value.decode()))
        index += 1
    return tuple(fields)


@functools.cache
def theta_table() -> tuple[ThetaParameter, ...]:
    """The parameters θ in the core's order."""
    library = lib()
    table = []
    while (name := library.so_theta_name(len(table))) is not None:
        i = len(table)

        def value(key: str, i: int = i) -> float:
            v = float(library.so_theta_value(i, key.encode()))
            if math.isnan(v):
                raise KeyError(f"so_theta_value knows no {key!r}")
            return v

        def text(key: str, i: int = i) -> str:
            t = library.so_theta_text(i, key.encode())
            if t is None:
                raise KeyError(f"so_theta_text knows no {key!r}")
            return t.decode()

        table.append(ThetaParameter(name.decode(), i, value("nominal"), text("unit"), value("display_scale"),
                                    text("display_unit"), value("prior_std"), bool(value("additive")), value("lo"),
                                    value("hi"), text("description")))
    return tuple(table)


def check_model(dims: np.ndarray, model: np.ndarray) -> None:
    """docs/design.md §1 on a model block (``so_check_model``, the check the integrator and the FMUs make).

    Raises
    ------
    ModelError or ParameterRangeError
        The subclass of :mod:`syncobs.exceptions` the core names, with its message; entries are 1-based,
        as the FMU parameters name them.
    """
    err = ctypes.create_string_buffer(512)
    _raise_fault(lib().so_check_model(pointer(dims, ctypes.c_int32), pointer(model), err, len(err)), err)


def _raise_fault(fault: int, err) -> None:
    if fault < 0:
        raise exceptions.NativeNameError(err.value.decode())
    if fault:
        raise getattr(exceptions, lib().so_fault_name(fault).decode())(err.value.decode())


def check_settings(layout: str, dims: np.ndarray, block: np.ndarray) -> None:
    """Every entry of a settings block in its range (``so_check_settings``: the check the integrator, the adaptive
    observer and the FMUs make).

    Parameters
    ----------
    layout : {"options", "adaptive"}
        ``SO_OPTION_FIELDS`` (an integrator's options) or ``SO_ADAPTIVE_FIELDS`` (the adaptive observer's).
    dims : ndarray of int32, shape (4,)
    block : ndarray of float64
        The block of that layout for these dimensions.

    Raises
    ------
    ParameterRangeError
        With the core's message naming the setting and its value (entries of a longer field 1-based).
    """
    err = ctypes.create_string_buffer(512)
    _raise_fault(lib().so_check_settings(named("layout")[layout], pointer(dims, ctypes.c_int32), pointer(block),
                                         err, len(err)), err)


def check_setting(layout: str, name: str, value: float) -> None:
    """One value of the setting ``name`` of a settings layout in its range (``so_check_setting``): what a settings
    class checks when it is made, with the message the FMUs log for the same value.

    Raises
    ------
    ParameterRangeError
        With the core's message.
    NativeNameError
        A name the layout has no setting of.
    """
    err = ctypes.create_string_buffer(512)
    _raise_fault(lib().so_check_setting(named("layout")[layout], name.encode(), float(value), err, len(err)), err)

