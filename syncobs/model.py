"""The system class of docs/design.md §1: a linear time-invariant multibody system with
unilateral contacts (Newton impacts) and non-opening Coulomb friction contacts.

.. math::

    \\dot q = u, \\qquad
    M \\dot u + C u + K q = W \\lambda + W_T \\lambda_T + B F(t),

    M (u^+ - u^-) = W \\Lambda \\quad \\text{at impacts},

    g = W^T q + w, \\qquad \\gamma = W^T u, \\qquad \\gamma_T = W_T^T u.

Presets, validation and the TOML table that scenarios and FMU builds share.
"""

from __future__ import annotations

import ctypes
import dataclasses
import math
from pathlib import Path
from typing import Any

import numpy as np

from ._checks import load_toml
from .exceptions import ParameterRangeError, ShapeError
from .native import tables

__all__ = ["VibroImpactSystem", "paper_2dof", "load_system", "save_system", "STANDARD_GRAVITY", "PAPER_G0"]

STANDARD_GRAVITY = 9.81
"""Gravitational acceleration used for the known normal forces of the paper preset, m/s²."""

PAPER_G0 = 2e-3
"""Stop position of the paper preset, m (:func:`paper_2dof`; the paper does not give it)."""

_FIELDS = tables.model_fields()
"""The model's fields as the core declares them (``SO_MODEL_TABLE``): the dataclass, its table, the FMUs'."""

def _shape_text(field: tables.ModelField, dims: dict[str, int]) -> str:
    entries = [str(dims[d]) if d in dims else "·" for d in field.shape]
    return f"({entries[0]},)" if len(entries) == 1 else f"({', '.join(entries)})"


def _as_field(field: tables.ModelField, value: Any, dims: dict[str, int]) -> np.ndarray:
    """``value`` as the array of ``field``, its shape checked against the dimensions ``dims`` bound so far
    (and binding the others); a number fills a vector, a vector is a one-column matrix, an empty matrix has no
    columns."""
    a = np.array(value, dtype=float)
    if field.ndim == 1 and a.ndim == 0 and field.shape[0] in dims:
        a = np.full(dims[field.shape[0]], float(a))
    if field.ndim == 2:
        rows, cols = field.shape
        if a.ndim == 1 and dims.get(cols) == 1:
            a = a.reshape(-1, 1)
        elif a.size == 0 and a.ndim != 2 and rows in dims:
            a = np.zeros((dims[rows], 0))
        if a.ndim != 2:
            raise ShapeError(f"{field.name} must be a 2-D matrix, got an array with {a.ndim} dimension(s)")
    if a.ndim != field.ndim or any(dims.get(d, k) != k for d, k in zip(field.shape, a.shape)):
        raise ShapeError(f"{field.name} has shape {a.shape}, expected {_shape_text(field, dims)}")
    for d, k in zip(field.shape, a.shape):
        dims.setdefault(d, k)
    a.setflags(write=False)
    return a


def _size(field: str, axis: int, doc: str) -> property:
    """A size of the system (an int): the length of ``axis`` of the array ``field``."""
    return property(lambda self: getattr(self, field).shape[axis], doc=doc)


class _System:
    """The methods of :class:`VibroImpactSystem`, whose fields are the core's (``SO_MODEL_TABLE``)."""

    def __post_init__(self) -> None:
        dims: dict[str, int] = {}
        given = {f.name: _as_field(f, getattr(self, f.name), dims) for f in _FIELDS if getattr(self, f.name) is not None}
        omitted = {f.name: np.zeros(tuple(dims.setdefault(d, 0) for d in f.shape)) for f in _FIELDS
                   if f.name not in given}
        arrays = {f.name: given[f.name] if f.name in given else omitted[f.name] for f in _FIELDS}
        if dims["n"] == 0:
            raise ShapeError(f"M must be square and non-empty, got shape {arrays['M'].shape}")
        if not isinstance(self.name, str):
            raise TypeError(f"name must be a str, got {type(self.name).__name__}")
        from . import native

        block_dims = native.dims_array(dims["n"], dims["r"], dims["m"], dims["p"])
        layout = native.Layout("model", block_dims)
        block = layout.new()
        for name, view in layout.views(block).items():
            view[:] = np.ravel(arrays[name])
        tables.check_model(block_dims, block)
        for name, value in arrays.items():
            object.__setattr__(self, name, value)

    # -- sizes (each the length of an axis of a field) -----------------------
    n = _size("M", 0, "Number of generalized coordinates.")
    r = _size("B", 1, "Number of inputs F.")
    m = _size("W", 1, "Number of unilateral contacts.")
    p = _size("W_T", 1, "Number of friction contacts.")

    # -- kinematics ----------------------------------------------------------
    def gap(self, q: np.ndarray) -> np.ndarray:
        """Contact distances ``g = Wᵀ q + w``, m; q of shape (n,) or (N, n) gives (m,) or (N, m)."""
        return np.asarray(q) @ self.W + self.w

    def contact_velocity(self, u: np.ndarray) -> np.ndarray:
        """Relative contact velocities ``γ = Wᵀ u``, m/s; shapes as :meth:`gap`."""
        return np.asarray(u) @ self.W

    def eigenfrequencies(self) -> np.ndarray:
        """Undamped eigenfrequencies of the free system (no contact), Hz, ascending."""
        lam = np.linalg.eigvals(np.linalg.solve(self.M, self.K)).real
        return np.sqrt(np.clip(np.sort(lam), 0.0, None)) / (2.0 * math.pi)

    def replace(self, **changes: Any) -> VibroImpactSystem:
        """A copy with some fields changed, validated again."""
        return dataclasses.replace(self, **changes)

    def scaled_matrices(self, **theta: float) -> dict[str, np.ndarray]:
        """The matrices of this system with its physical parameters θ changed (not validated).

        ``θ`` by name (:func:`syncobs.native.tables.theta_table`; the others at their nominal value):
        ``M, λ_N → mass · (M, λ_N)`` (the friction normal forces are weights), ``C → damping · C``,
        ``K → stiffness · K`` with its off-diagonal entries also times ``coupling_stiffness`` (the mode
        shapes), ``μ → friction · μ``, ``ε → clip(restitution · ε, 0, 1)``, ``w → w + stop_offset`` (m),
        ``B → force_gain · B``; ``force_highpass`` acts on the measured force, not on the model.

        Returns
        -------
        dict
            The array fields of the system by name (``M`` … ``lambda_N``).
        """
        from . import native

        table = tables.theta_table()
        unknown = sorted(set(theta) - {p.name for p in table})
        if unknown:
            raise TypeError(f"scaled_matrices() got unknown parameter(s) {', '.join(unknown)}; "
                            f"known: {', '.join(p.name for p in table)}")
        lib = native.lib()
        dims = native.dims_array(self.n, self.r, self.m, self.p)
        layout = native.Layout("model", dims)
        model, out = layout.new(), layout.new()
        for name, view in layout.views(model).items():
            view[:] = np.ravel(getattr(self, name))
        values = np.array([float(theta.get(p.name, p.nominal)) for p in table])
        lib.so_scale_model(native.pointer(dims, ctypes.c_int32), native.pointer(model), native.pointer(values),
                           native.pointer(out))
        return {name: view.reshape(np.shape(getattr(self, name))).copy() for name, view in layout.views(out).items()}

    def scaled(self, name: str | None = None, **factors: float) -> VibroImpactSystem:
        """This system with the changes of :meth:`scaled_matrices`, validated; ``name`` (default: the same)."""
        return self.replace(**self.scaled_matrices(**factors), name=self.name if name is None else name)

    # -- TOML table ----------------------------------------------------------
    def to_table(self) -> dict[str, Any]:
        """The system as a plain dict of lists, the ``[system]`` table of a TOML file."""
        table: dict[str, Any] = {"name": self.name}
        for field in _FIELDS:
            table[field.name] = getattr(self, field.name).tolist()
        return table

    @classmethod
    def from_table(cls, table: dict[str, Any], *, source: str = "table") -> VibroImpactSystem:
        """Build a system from a ``[system]`` table (see :meth:`to_table`).

        The optional fields of the core's table may be omitted (the friction contacts' ``W_T``, ``mu``,
        ``lambda_N``: none).
        """
        if not isinstance(table, dict):
            raise ShapeError(f"{source}: must be a table of the system's arrays (M = [[…], …], …), "
                             f"got {type(table).__name__} {table!r}")
        missing = [f.name for f in _FIELDS if f.name not in table and not f.optional]
        if missing:
            raise ShapeError(f"{source}: missing key(s) {', '.join(missing)}")
        known = {f.name for f in _FIELDS} | {"name"}
        unknown = sorted(set(table) - known)
        if unknown:
            raise ShapeError(f"{source}: unknown key(s) {', '.join(unknown)}; known keys: {', '.join(sorted(known))}")
        arrays = {f.name: _table_array(table[f.name], f, source) for f in _FIELDS if f.name in table}
        try:
            return cls(name=str(table.get("name", "system")), **arrays)
        except ValueError as exc:
            raise type(exc)(f"{source}: {exc}") from None

    def to_toml(self, key: str = "system") -> str:
        """The system as TOML text under ``[key]``."""
        lines = [f"[{key}]"]
        for field, value in self.to_table().items():
            lines.append(f"{field} = {_toml_value(value)}")
        return "\n".join(lines) + "\n"


def _parameters_section() -> str:
    return "\n".join(f"    {f.name} : array_like, shape ({', '.join(f.shape)}{',' if f.ndim == 1 else ''})\n"
                     f"        {f.description[0].upper()}{f.description[1:]}, {f.unit}." for f in _FIELDS)


VibroImpactSystem = dataclasses.make_dataclass(
    "VibroImpactSystem", [(f.name, np.ndarray, dataclasses.field(default=None, kw_only=True)) if f.optional else
                          (f.name, np.ndarray) for f in _FIELDS] + [("name", str, dataclasses.field(default="system"))],
    bases=(_System,), frozen=True, eq=False)
VibroImpactSystem.__module__ = __name__
VibroImpactSystem.__doc__ = f"""A linear vibro-impact system with switched or geometric unilateral contacts.

    Its fields are the core's model block (``SO_MODEL_TABLE`` of syncobs.h), checked by the core's
    ``so_check_model`` (docs/design.md §1: M symmetric positive definite, C and K positive semidefinite, the columns
    of W independent, ε ∈ [0, 1], μ ≥ 0, λ_N ≥ 0); matrices are row-major, n coordinates, r inputs, m
    unilateral and p friction contacts (p may be 0). The optional fields (keyword-only) may be omitted: zeros,
    a dimension no given field sets 0 (``W_T``, ``mu``, ``lambda_N`` omitted: no friction).

    Parameters
    ----------
{_parameters_section()}
    name : str
        A label, carried into tables and logs.

    Raises
    ------
    ShapeError, NonFiniteError, SymmetryError, DefinitenessError,
    DependentConstraintsError, ParameterRangeError
        All subclasses of ``ValueError``; the message names the entry that is wrong (1-based, ``K[1,2]``).
    """


def _table_array(value: Any, field: tables.ModelField, source: str) -> np.ndarray:
    """One array of a ``[system]`` table: numbers nested as the field needs (a list of rows for a
    matrix, a list for a vector)."""
    form = "a list of rows of numbers, e.g. [[1.0, 0.0], [0.0, 1.0]]" if field.ndim == 2 else "a list of numbers"
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ShapeError(f"{source}: {field.name} must be {form}, got {value!r}") from None
    if arr.ndim != field.ndim:
        raise ShapeError(f"{source}: {field.name} must be {form}, got {value!r}")
    return arr


def _toml_value(value: Any) -> str:
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, list):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    return repr(float(value))


def load_system(path: str | Path, key: str = "system") -> VibroImpactSystem:
    """Read a system from the ``[key]`` table of a TOML file."""
    path = Path(path)
    doc, _ = load_toml(path, "model file", ShapeError)
    if key not in doc:
        raise ShapeError(f"{path}: no [{key}] table")
    return VibroImpactSystem.from_table(doc[key], source=f"{path} [{key}]")


def save_system(system: VibroImpactSystem, path: str | Path, key: str = "system") -> None:
    """Write a system as the ``[key]`` table of a new TOML file."""
    Path(path).write_text(system.to_toml(key), encoding="utf-8")


def paper_2dof(
    g0: float = PAPER_G0,
    *,
    m1: float = 0.76,
    m2: float = 0.696,
    k1: float = 5283.0,
    k2: float = 981.0,
    k3: float = 970.0,
    c1: float = 1.0,
    c2: float = 1.15,
    mu1: float = 0.04,
    mu2: float = 0.035,
    restitution: float = 0.1,
    gravity: float = STANDARD_GRAVITY,
) -> VibroImpactSystem:
    """The paper's 2-DOF oscillator, eq. (15), with the stop of mass 2 at ``q2 = g0``.

    Parameters
    ----------
    g0 : float
        Stop position, m (> 0; the paper does not give it). ``g = g0 - q2``.
    m1, m2 : float
        Masses, kg.
    k1, k2, k3 : float
        Spring stiffnesses (ground–1, 1–2, 2–ground), N/m.
    c1, c2 : float
        Dampers to ground, N s/m.
    mu1, mu2 : float
        Friction coefficients of the two carts; the normal forces are ``m_i · gravity``.
    restitution : float
        Newton restitution ε of the stop.
    gravity : float
        m/s².

    Returns
    -------
    VibroImpactSystem
        n = 2, r = 1, m = 1, p = 2.
    """
    if not g0 > 0.0:
        raise ParameterRangeError(f"g0 = {g0} must be > 0 (the stop sits at q2 = g0)")
    return VibroImpactSystem(
        M=np.diag([m1, m2]),
        C=np.diag([c1, c2]),
        K=np.array([[k1 + k2, -k2], [-k2, k2 + k3]]),
        B=np.array([[1.0], [0.0]]),
        W=np.array([[0.0], [-1.0]]),
        w=np.array([g0]),
        restitution=np.array([restitution]),
        W_T=-np.eye(2),
        mu=np.array([mu1, mu2]),
        lambda_N=np.array([m1 * gravity, m2 * gravity]),
        name="paper_2dof",
    )
