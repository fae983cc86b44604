"""The system class of DESIGN §1: a linear time-invariant multibody system with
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
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ._checks import load_toml
from .exceptions import (
    DefinitenessError,
    DependentConstraintsError,
    NonFiniteError,
    ParameterRangeError,
    ShapeError,
    SymmetryError,
)

__all__ = ["VibroImpactSystem", "paper_2dof", "load_system", "save_system", "STANDARD_GRAVITY"]

STANDARD_GRAVITY = 9.81
"""Gravitational acceleration used for the known normal forces of the paper preset, m/s²."""

_SYM_RTOL = 1e-12


def _as_matrix(name: str, value: Any, rows: int | None, cols: int | None) -> np.ndarray:
    a = np.array(value, dtype=float)
    if a.ndim == 1 and cols == 1:
        a = a.reshape(-1, 1)
    if a.ndim != 2:
        raise ShapeError(f"{name} must be a 2-D matrix, got an array with {a.ndim} dimension(s)")
    if (rows is not None and a.shape[0] != rows) or (cols is not None and a.shape[1] != cols):
        want = f"({rows if rows is not None else '·'}, {cols if cols is not None else '·'})"
        raise ShapeError(f"{name} has shape {a.shape}, expected {want}")
    if not np.all(np.isfinite(a)):
        raise NonFiniteError(f"{name} has non-finite entries (NaN or inf)")
    a.setflags(write=False)
    return a


def _as_vector(name: str, value: Any, length: int) -> np.ndarray:
    a = np.array(value, dtype=float)
    if a.ndim == 0:
        a = np.full(length, float(a))
    if a.ndim != 1 or a.shape[0] != length:
        raise ShapeError(f"{name} has shape {a.shape}, expected ({length},)")
    if not np.all(np.isfinite(a)):
        raise NonFiniteError(f"{name} has non-finite entries (NaN or inf)")
    a.setflags(write=False)
    return a


def _check_symmetric(name: str, a: np.ndarray) -> None:
    scale = max(np.max(np.abs(a)), np.finfo(float).tiny)
    if np.max(np.abs(a - a.T)) > _SYM_RTOL * scale:
        raise SymmetryError(f"{name} must be symmetric; max |{name} - {name}ᵀ| = {np.max(np.abs(a - a.T)):.3g}")


def _min_eig(a: np.ndarray) -> float:
    return float(np.min(np.linalg.eigvalsh(0.5 * (a + a.T)))) if a.size else 0.0


@dataclass(frozen=True, eq=False)
class VibroImpactSystem:
    """A linear vibro-impact system with switched or geometric unilateral contacts.

    Parameters
    ----------
    M : array_like, shape (n, n)
        Mass matrix, kg (or kg m² for rotational coordinates). Symmetric positive definite.
    C : array_like, shape (n, n)
        Damping matrix, N s/m. Positive semidefinite (its skew part would do no work).
    K : array_like, shape (n, n)
        Stiffness matrix, N/m. Symmetric positive semidefinite.
    B : array_like, shape (n, r)
        Input matrix: generalized force ``B F`` from the r inputs F (N).
    W : array_like, shape (n, m)
        Generalized force directions of the m unilateral contacts; columns linearly independent.
    w : array_like, shape (m,)
        Offsets of the contact distances ``g = Wᵀ q + w``, m.
    restitution : array_like, shape (m,)
        Newton restitution coefficients ε ∈ [0, 1].
    W_T : array_like, shape (n, p)
        Generalized force directions of the p non-opening friction contacts (p may be 0).
    mu : array_like, shape (p,)
        Coulomb friction coefficients μ ≥ 0.
    lambda_N : array_like, shape (p,)
        Known normal forces of the friction contacts, N (≥ 0).
    name : str
        A label, carried into tables and logs.

    Raises
    ------
    ShapeError, NonFiniteError, SymmetryError, DefinitenessError,
    DependentConstraintsError, ParameterRangeError
        All subclasses of ``ValueError``; the message says which entry is wrong.
    """

    M: np.ndarray
    C: np.ndarray
    K: np.ndarray
    B: np.ndarray
    W: np.ndarray
    w: np.ndarray
    restitution: np.ndarray
    W_T: np.ndarray
    mu: np.ndarray
    lambda_N: np.ndarray
    name: str = "system"

    def __post_init__(self) -> None:
        M = _as_matrix("M", self.M, None, None)
        n = M.shape[0]
        if n == 0 or M.shape[1] != n:
            raise ShapeError(f"M must be square and non-empty, got shape {M.shape}")
        C = _as_matrix("C", self.C, n, n)
        K = _as_matrix("K", self.K, n, n)
        B = _as_matrix("B", self.B, n, None)
        W = _as_matrix("W", self.W, n, None)
        m = W.shape[1]
        w = _as_vector("w", self.w, m)
        restitution = _as_vector("restitution", self.restitution, m)
        W_T = _as_matrix("W_T", np.zeros((n, 0)) if np.size(self.W_T) == 0 else self.W_T, n, None)
        p = W_T.shape[1]
        mu = _as_vector("mu", self.mu, p)
        lambda_N = _as_vector("lambda_N", self.lambda_N, p)

        _check_symmetric("M", M)
        _check_symmetric("K", K)
        if _min_eig(M) <= 0.0 or np.linalg.cond(M) > 1e12:
            raise DefinitenessError(f"M must be positive definite; its smallest eigenvalue is {_min_eig(M):.3g}")
        scale_k = max(np.max(np.abs(K)), 1.0)
        if _min_eig(K) < -1e-12 * scale_k:
            raise DefinitenessError(f"K must be positive semidefinite; its smallest eigenvalue is {_min_eig(K):.3g}")
        scale_c = max(np.max(np.abs(C)), 1.0)
        if _min_eig(C) < -1e-12 * scale_c:
            raise DefinitenessError(
                f"C must be positive semidefinite (symmetric part); its smallest eigenvalue is {_min_eig(C):.3g}"
            )
        if m > 0 and np.linalg.matrix_rank(W) < m:
            raise DependentConstraintsError(
                f"the {m} columns of W must be linearly independent (rank {np.linalg.matrix_rank(W)})"
            )
        for j in range(p):
            if not np.any(W_T[:, j]):
                raise ShapeError(f"column {j} of W_T is zero: a friction contact needs a direction")
        bad = np.flatnonzero((restitution < 0.0) | (restitution > 1.0))
        if bad.size:
            raise ParameterRangeError(f"restitution[{bad[0]}] = {restitution[bad[0]]} is outside [0, 1]")
        bad = np.flatnonzero(mu < 0.0)
        if bad.size:
            raise ParameterRangeError(f"mu[{bad[0]}] = {mu[bad[0]]} is negative; friction coefficients must be ≥ 0")
        bad = np.flatnonzero(lambda_N < 0.0)
        if bad.size:
            raise ParameterRangeError(f"lambda_N[{bad[0]}] = {lambda_N[bad[0]]} is negative; normal forces must be ≥ 0")
        if not isinstance(self.name, str):
            raise TypeError(f"name must be a str, got {type(self.name).__name__}")

        for field, value in (("M", M), ("C", C), ("K", K), ("B", B), ("W", W), ("w", w),
                             ("restitution", restitution), ("W_T", W_T), ("mu", mu), ("lambda_N", lambda_N)):
            object.__setattr__(self, field, value)

    # -- sizes ---------------------------------------------------------------
    @property
    def n(self) -> int:
        """Number of generalized coordinates."""
        return self.M.shape[0]

    @property
    def r(self) -> int:
        """Number of inputs F."""
        return self.B.shape[1]

    @property
    def m(self) -> int:
        """Number of unilateral contacts."""
        return self.W.shape[1]

    @property
    def p(self) -> int:
        """Number of friction contacts."""
        return self.W_T.shape[1]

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

    def scaled_matrices(self, mass: float = 1.0, damping: float = 1.0, stiffness: float = 1.0,
                        coupling_stiffness: float = 1.0, friction: float = 1.0, restitution: float = 1.0,
                        stop_offset: float = 0.0, force_gain: float = 1.0) -> dict[str, np.ndarray]:
        """The matrices of this system with its physical parameters changed (not validated).

        ``M, λ_N → mass · (M, λ_N)`` (the friction normal forces are weights), ``C → damping · C``,
        ``K → stiffness · K`` with its off-diagonal entries also times ``coupling_stiffness`` (the mode
        shapes), ``μ → friction · μ``, ``ε → clip(restitution · ε, 0, 1)``, ``w → w + stop_offset`` (m),
        ``B → force_gain · B``.

        Returns
        -------
        dict
            The array fields of the system by name (``M`` … ``lambda_N``).
        """
        from . import native

        lib = native.lib()
        dims = native.dims_array(self.n, self.r, self.m, self.p)
        layout = native.Layout("model", dims)
        model, out = layout.new(), layout.new()
        for name, view in layout.views(model).items():
            view[:] = np.ravel(getattr(self, name))
        given = {"mass": mass, "damping": damping, "stiffness": stiffness, "coupling_stiffness": coupling_stiffness,
                 "friction": friction, "restitution": restitution, "stop_offset": stop_offset,
                 "force_gain": force_gain}
        theta = np.array([float(given.get(name, 1.0)) for name in native.theta_names()])  # the force chain: 1
        lib.so_scale_model(native.pointer(dims, ctypes.c_int32), native.pointer(model), native.pointer(theta),
                           native.pointer(out))
        return {name: view.reshape(np.shape(getattr(self, name))).copy() for name, view in layout.views(out).items()}

    def scaled(self, name: str | None = None, **factors: float) -> VibroImpactSystem:
        """This system with the changes of :meth:`scaled_matrices`, validated; ``name`` (default: the same)."""
        return self.replace(**self.scaled_matrices(**factors), name=self.name if name is None else name)

    # -- TOML table ----------------------------------------------------------
    _ARRAY_FIELDS = ("M", "C", "K", "B", "W", "w", "restitution", "W_T", "mu", "lambda_N")

    def to_table(self) -> dict[str, Any]:
        """The system as a plain dict of lists, the ``[system]`` table of a TOML file."""
        table: dict[str, Any] = {"name": self.name}
        for field in self._ARRAY_FIELDS:
            table[field] = getattr(self, field).tolist()
        return table

    @classmethod
    def from_table(cls, table: dict[str, Any], *, source: str = "table") -> VibroImpactSystem:
        """Build a system from a ``[system]`` table (see :meth:`to_table`).

        ``W_T``, ``mu`` and ``lambda_N`` may be omitted together (no friction).
        """
        if not isinstance(table, dict):
            raise ShapeError(f"{source}: must be a table of the system's arrays (M = [[…], …], …), "
                             f"got {type(table).__name__} {table!r}")
        required = ("M", "C", "K", "B", "W", "w", "restitution")
        missing = [key for key in required if key not in table]
        if missing:
            raise ShapeError(f"{source}: missing key(s) {', '.join(missing)}")
        known = set(cls._ARRAY_FIELDS) | {"name"}
        unknown = sorted(set(table) - known)
        if unknown:
            raise ShapeError(f"{source}: unknown key(s) {', '.join(unknown)}; known keys: {', '.join(sorted(known))}")
        arrays = {key: _table_array(table[key], key, source) for key in cls._ARRAY_FIELDS if key in table}
        n = arrays["M"].shape[0]
        kwargs = {key: arrays[key] for key in required}
        kwargs["W_T"] = arrays.get("W_T", np.zeros((n, 0)))
        p = kwargs["W_T"].reshape(n, -1).shape[1] if kwargs["W_T"].size else 0
        kwargs["mu"] = arrays.get("mu", np.zeros(p))
        kwargs["lambda_N"] = arrays.get("lambda_N", np.zeros(p))
        try:
            return cls(name=str(table.get("name", "system")), **kwargs)
        except ValueError as exc:
            raise type(exc)(f"{source}: {exc}") from None

    def to_toml(self, key: str = "system") -> str:
        """The system as TOML text under ``[key]``."""
        lines = [f"[{key}]"]
        for field, value in self.to_table().items():
            lines.append(f"{field} = {_toml_value(value)}")
        return "\n".join(lines) + "\n"


_TABLE_NDIM = {"M": 2, "C": 2, "K": 2, "B": 2, "W": 2, "W_T": 2, "w": 1, "restitution": 1, "mu": 1, "lambda_N": 1}


def _table_array(value: Any, key: str, source: str) -> np.ndarray:
    """One array of a ``[system]`` table: numbers nested as the field needs (a list of rows for a
    matrix, a list for a vector)."""
    ndim = _TABLE_NDIM[key]
    form = "a list of rows of numbers, e.g. [[1.0, 0.0], [0.0, 1.0]]" if ndim == 2 else "a list of numbers"
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ShapeError(f"{source}: {key} must be {form}, got {value!r}") from None
    if arr.ndim != ndim or (key == "M" and arr.shape[0] == 0):
        raise ShapeError(f"{source}: {key} must be {form}, got {value!r}")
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
    g0: float = 2e-3,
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
