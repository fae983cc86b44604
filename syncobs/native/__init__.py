"""The native core (C99 in this folder, compiled with zig at install time), bound with ctypes.

Every block of numbers that crosses the boundary is declared once, in ``syncobs.h``; a
:class:`Layout` reads its fields (name, offset, length) from the library, so Python never
restates an offset, and :func:`named` reads the blocks, the integrator's modes and jump metrics
and the status codes by name. Every function is typed once, in :mod:`.declarations`. The library
is a plain C ABI (no Python C-API inside); ctypes releases the GIL around each call (but see
:func:`lib`).

Built files live in ``_build/`` (see :mod:`syncobs.native.build`); a library older than its
sources is rebuilt when zig is at hand and refused otherwise.
"""

from __future__ import annotations

import ctypes
import json
import math
import threading
from collections.abc import Mapping
from pathlib import Path
from types import MappingProxyType

import numpy as np

from .._checks import as_native, refuse_lone_onset_times
from ..exceptions import NativeArrayError, NativeNameError, ShapeError
from . import declarations
from .build import BUILD_DIR, FMU_BINARY, NativeBuildError, build_all, fmu_binary_name, host_library_name, source_hash

__all__ = ["lib", "named", "status", "Layout", "dims_array", "NativeBuildError", "solve_box_lcp",
           "csv_read", "csv_write", "csv_header", "CsvError", "first_order_filter", "column_distances",
           "theta_names", "fmu_binary", "pointer"]

_lock = threading.Lock()
_libraries: dict[bool, ctypes.CDLL] = {}
_named: dict[str, Mapping[str, int]] = {}


def _built_for_these_sources(folder: Path) -> bool:
    manifest = folder / "manifest.json"
    if not manifest.is_file():
        return False
    return json.loads(manifest.read_text(encoding="utf-8")).get("sources") == source_hash()


def _load() -> ctypes.CDLL:
    if not _built_for_these_sources(BUILD_DIR):
        # an editable install whose C sources changed since: rebuild where zig is at hand
        try:
            build_all(BUILD_DIR)
        except NativeBuildError as exc:
            raise NativeBuildError(f"the native core in {BUILD_DIR} is missing or older than its sources and "
                                   f"cannot be rebuilt here: {exc}") from None
    library = declarations.bind(ctypes.CDLL(str(BUILD_DIR / "host" / host_library_name())))
    group, value, index, groups = ctypes.c_char_p(), ctypes.c_int64(), 0, {}
    while (name := library.so_named_constant(index, ctypes.byref(group), ctypes.byref(value))) is not None:
        groups.setdefault(group.value.decode(), {})[name.decode()] = value.value
        index += 1
    _named.update((g, MappingProxyType(values)) for g, values in groups.items())
    return library


def lib(hold_gil: bool = False) -> ctypes.CDLL:
    """The host library (loaded, and rebuilt if stale, on first use), every function typed as
    :mod:`syncobs.native.declarations` declares it.

    Parameters
    ----------
    hold_gil : bool
        The library as a ``ctypes.PyDLL``: its calls keep the GIL (the FMI layer, which calls back into
        Python); otherwise ctypes releases the GIL around each call.
    """
    library = _libraries.get(hold_gil)
    if library is None:
        with _lock:
            if False not in _libraries:
                _libraries[False] = _load()
            if hold_gil and True not in _libraries:
                _libraries[True] = declarations.bind(ctypes.PyDLL(_libraries[False]._name))
            library = _libraries[hold_gil]
    return library


def named(group: str) -> Mapping[str, int]:
    """The integer constants of a group, by name, in the library's order (``so_named_constant``; read-only).

    ``"layout"`` (the blocks of :class:`Layout`), ``"mode"`` and ``"jump"`` (the integrator options),
    ``"status"`` (the return codes documented in syncobs.h), ``"limit"`` (``stamp_latency_max``), ``"default"``
    (``contact_stiffness``, N/m).

    Raises
    ------
    NativeNameError
        The library has no such group.
    """
    if not _libraries:
        lib()
    if group not in _named:
        raise NativeNameError(f"the native core has no constants {group!r} (it has {', '.join(_named)})")
    return _named[group]


def status(name: str) -> int:
    """The value of status code ``name`` (``ok``, ``failed``, ``model_refused``: ``SO_STATUSES`` of syncobs.h)."""
    return named("status")[name]


def fmu_binary(fmu_platform: str, fmi_version: str = "2.0") -> Path:
    """The native FMU binary for an FMI platform (``linux64``, ``win64``, ``darwin64``) and FMI version."""
    lib()  # rebuilds a stale build
    path = BUILD_DIR / "fmu" / fmu_platform / fmu_binary_name(fmu_platform, FMU_BINARY[fmi_version][0])
    if not path.is_file():
        raise NativeBuildError(f"no native FMU binary for {fmu_platform} in {BUILD_DIR} (built: "
                               f"{', '.join(p.name for p in (BUILD_DIR / 'fmu').iterdir())})")
    return path


_POINTER_DTYPES = {ctypes.c_double: np.dtype(np.float64), ctypes.c_int32: np.dtype(np.int32),
                   ctypes.c_int64: np.dtype(np.int64), ctypes.c_int8: np.dtype(np.int8),
                   ctypes.c_uint8: np.dtype(np.uint8)}


def pointer(a: np.ndarray, kind=ctypes.c_double, name: str = "an array"):
    """A ctypes pointer to the data of an array (kept alive by the caller).

    Raises
    ------
    NativeArrayError
        ``a`` is not an ndarray of the element type ``kind`` stands for, or not C-contiguous and aligned:
        the core would read other memory than ``a`` holds. Convert and check at the entry point
        (:func:`syncobs._checks.as_native`), where the argument's name is known.
    """
    want = _POINTER_DTYPES[kind]
    if not isinstance(a, np.ndarray):
        raise NativeArrayError(f"{name} passed to the native core is a {type(a).__name__}, not a numpy array")
    if a.dtype != want:
        raise NativeArrayError(f"{name} passed to the native core holds {a.dtype}, where it reads {want}")
    if not (a.flags.c_contiguous and a.flags.aligned):
        raise NativeArrayError(f"{name} passed to the native core (shape {a.shape}) is not C-contiguous and "
                               "aligned")
    return a.ctypes.data_as(ctypes.POINTER(kind))


def theta_names() -> tuple[str, ...]:
    """The parameters the adaptive observer can adapt, in the core's order (``SO_THETA_NAMES``)."""
    library, names = lib(), []
    while (name := library.so_theta_name(len(names))) is not None:
        names.append(name.decode())
    return tuple(names)


def dims_array(n: int, r: int, m: int, p: int) -> np.ndarray:
    """``so_dims`` (four int32: n, r, m, p) as an array to pass by pointer."""
    return np.array([n, r, m, p], dtype=np.int32)


class Layout:
    """The named fields of a block of doubles (``SO_*_FIELDS`` in syncobs.h) for given dimensions.

    Parameters
    ----------
    block : str
        The block's name in ``SO_LAYOUTS`` of syncobs.h (``named("layout")``: ``"model"``, ``"options"``,
        ``"state"``, …).
    dims : ndarray of int32, shape (4,)

    Raises
    ------
    NativeNameError
        ``block`` is not one of the library's blocks.
    """

    def __init__(self, block: str, dims: np.ndarray) -> None:
        library, layouts = lib(), named("layout")
        if block not in layouts:
            raise NativeNameError(f"the native core has no block {block!r} (it has {', '.join(layouts)})")
        which = layouts[block]
        self.dims = dims
        self.size = int(library.so_layout_size(which, pointer(dims, ctypes.c_int32)))
        self.fields: dict[str, tuple[int, int]] = {}
        name, offset, length = ctypes.c_char_p(), ctypes.c_int64(), ctypes.c_int64()
        index, ok = 0, status("ok")
        while library.so_layout_field(which, index, pointer(dims, ctypes.c_int32), ctypes.byref(name),
                                      ctypes.byref(offset), ctypes.byref(length)) == ok:
            self.fields[name.value.decode()] = (offset.value, length.value)
            index += 1

    def new(self) -> np.ndarray:
        """A zeroed block."""
        return np.zeros(self.size)

    def view(self, block: np.ndarray, name: str) -> np.ndarray:
        """The field ``name`` of a block (a view)."""
        offset, length = self.fields[name]
        return block[offset:offset + length]

    def views(self, block: np.ndarray) -> dict[str, np.ndarray]:
        """Every field of a block, by name (views)."""
        return {name: block[o:o + n] for name, (o, n) in self.fields.items()}


def first_order_filter(x: np.ndarray, b0: float, b1: float, a1: float) -> np.ndarray:
    """``y_k = b0 x_k + b1 x_{k−1} − a1 y_{k−1}`` along axis 0 from rest (``so_first_order_filter``,
    the transposed direct form of scipy's ``lfilter([b0, b1], [1, a1], x, axis=0)``)."""
    x = np.asarray(x)
    x = as_native("x", x, ("N",) + tuple(f"axis {i}" for i in range(1, max(x.ndim, 1))))
    flat = x.reshape(x.shape[0], math.prod(x.shape[1:]))
    y = np.empty_like(flat)
    lib().so_first_order_filter(flat.shape[0], flat.shape[1], float(b0), float(b1), float(a1), pointer(flat),
                                pointer(y))
    return y.reshape(x.shape)


_PAIRWISE_FROM = 8
"""Terms from which numpy sums a row's squares pairwise in places (a block of few rows), not in order."""


class _DistancePlan:
    """Column groups of :func:`column_distances` as ``so_column_distances`` takes them, made once per groups."""

    def __init__(self, groups: tuple) -> None:
        if any(len(a) != len(b) for a, b in groups):
            raise ShapeError(f"column groups {_groups_text(groups)} do not pair: their a and b differ in length")
        self.groups = groups
        self.ends = np.cumsum([len(a) for a, _ in groups], dtype=np.int64)
        self.a = np.array([j for a, _ in groups for j in a], dtype=np.int64)
        self.b = np.array([j for _, b in groups for j in b], dtype=np.int64)
        self.columns = int(max(self.a.max(), self.b.max())) + 1 if self.a.size else 0
        if self.a.size and min(self.a.min(), self.b.min()) < 0:
            raise ShapeError(f"column groups {_groups_text(groups)}: a negative column")
        self.pointers = tuple(pointer(x, ctypes.c_int64) for x in (self.ends, self.a, self.b))
        self.pairwise = [(g, list(a), list(b)) for g, (a, b) in enumerate(groups) if len(a) >= _PAIRWISE_FROM]


_distance_plans: dict[tuple, _DistancePlan] = {}


def _groups_text(groups: tuple) -> str:
    return ", ".join(f"({list(a)}, {list(b)})" for a, b in groups)


def column_distances(values: np.ndarray, n: int, groups) -> np.ndarray:
    """``np.linalg.norm(values[:n, a] - values[:n, b], axis=1)`` for each group ``(a, b)`` of column pairs, to the bit:
    ``‖v_k[a] − v_k[b]‖₂`` per row, in one call without copies and without the GIL (``so_column_distances``);
    numpy's own for a group of 8 pairs or more.

    Parameters
    ----------
    values : ndarray of float64, shape (N, C), C-contiguous
    n : int
        Rows, n ≤ N.
    groups : sequence of (sequence of int, sequence of int)
        Per group its columns a and b, of equal length.

    Returns
    -------
    ndarray, shape (len(groups), n)

    Raises
    ------
    ShapeError
        A group's a and b differ in length, or a column or n lies outside ``values``.
    """
    key = tuple((tuple(a), tuple(b)) for a, b in groups)
    plan = _distance_plans.get(key)
    if plan is None:
        plan = _distance_plans[key] = _DistancePlan(key)
    if not 0 <= n <= values.shape[0] or plan.columns > values.shape[1]:
        raise ShapeError(f"{n} rows and column groups {_groups_text(key)} of a block of shape {values.shape}")
    out = np.empty((len(key), n))
    lib().so_column_distances(pointer(values, name="values"), values.shape[1], n, len(key), *plan.pointers,
                              pointer(out))
    for g, a, b in plan.pairwise:
        out[g] = np.linalg.norm(values[:n, a] - values[:n, b], axis=1)
    return out


def solve_box_lcp(G, y0, lo, hi, P, tol: float, alpha: float, max_iter: int) -> int:
    """Projected Gauss–Seidel for the box LCP of one step (``so_solve_box_lcp`` in solver.c).

    Find ``P`` with ``lo ≤ P ≤ hi`` and, for ``y = y0 + G P``: ``P_a = lo_a ⇒ y_a ≥ 0``,
    ``P_a = hi_a ⇒ y_a ≤ 0``, otherwise ``y_a = 0``.

    Parameters
    ----------
    G : ndarray, shape (c, c)
        Delassus matrix, s/kg.
    y0, lo, hi : ndarray, shape (c,)
        Free local velocity (m/s) and impulse bounds (N s).
    P : ndarray, shape (c,), float64, contiguous
        Impulses, N s: start value in, solution out (in place).
    tol, alpha : float
        Relative tolerance ``‖ΔP‖ ≤ tol ‖P‖`` over a sweep; relaxation in ``r = α / diag G``.
    max_iter : int

    Returns
    -------
    int
        Sweeps done; ``max_iter + 1`` when not converged.
    """
    y0 = as_native("y0", y0, ("c",))
    c = y0.shape[0]
    G = as_native("G", G, (c, c))
    lo, hi = as_native("lo", lo, (c,)), as_native("hi", hi, (c,))
    P = as_native("P", P, (c,), in_place=True)
    return int(lib().so_solve_box_lcp(c, pointer(G), pointer(y0), pointer(lo), pointer(hi), pointer(P),
                                      float(tol), float(alpha), int(max_iter)))


class CsvError(ValueError):
    """A measurement file the C reader or writer refused; the message names file, line and column."""


def _csv_columns() -> list[tuple[str, str]]:
    """The column families of csv.c (``so_csv_column``), in the writer's order: (name, the so_measurement
    count member giving the width: "r", "m", "n", or "" for one column)."""
    library, out, count = lib(), [], ctypes.c_char_p()
    while (name := library.so_csv_column(len(out), ctypes.byref(count))) is not None:
        out.append((name.decode(), count.value.decode()))
    return out


def csv_header(r: int, m: int, n: int = 0, collisions: bool = False, t_collision: bool = False) -> list[str]:
    """The column names the writer writes for r inputs, m contacts, n coordinates (0: no q/u columns) and
    the optional collision columns (``so_csv_header``)."""
    meas = declarations.Measurement(r=r, m=m, n=n, has_collisions=int(collisions), has_t_collision=int(t_collision))
    size = lib().so_csv_header(ctypes.byref(meas), None, 0)
    if size < 0:
        raise ShapeError(f"no header for r = {r}, m = {m}, n = {n}: r >= 1, m >= 1 and n >= 0 are needed")
    out = ctypes.create_string_buffer(size + 1)
    lib().so_csv_header(ctypes.byref(meas), out, len(out))
    return out.value.decode().split(",")


def csv_read(path, n: int | None = None) -> dict[str, np.ndarray | None]:
    """Read and check the measurement CSV of docs/design.md §8 (``so_csv_read`` in csv.c).

    Returns
    -------
    dict
        ``t`` (N,), ``F`` (N, r), ``chi``, ``collisions``, ``t_collision`` (N, m; the last two None
        when absent), ``q``, ``u`` (N, n, or None).
    """
    library = lib()
    meas = declarations.Measurement()
    err = ctypes.create_string_buffer(4096)
    if library.so_csv_read(str(path).encode(), -1 if n is None else int(n), ctypes.byref(meas), err, len(err)):
        raise CsvError(err.value.decode("utf-8", "replace"))
    try:
        N = meas.rows
        out = {}
        for name, count in _csv_columns():
            pointer_, width = getattr(meas, name), getattr(meas, count) if count else 1
            if not pointer_ or width == 0:
                out[name] = None
                continue
            a = np.ctypeslib.as_array(pointer_, shape=(N * width,)).copy()
            out[name] = a.reshape(N, width) if count else a
        return out
    finally:
        library.so_measurement_free(ctypes.byref(meas))


def csv_write(path, t, F, chi, q=None, u=None, collisions=None, t_collision=None) -> None:
    """Write the measurement CSV of docs/design.md §8 (``so_csv_write``: a temporary file renamed into place)."""
    arrays = {"t": as_native("t", t, ("N",))}
    N = arrays["t"].shape[0]
    arrays["F"] = as_native("F", F, (N, "r"))
    arrays["chi"] = as_native("chi", chi, (N, "m"))
    r, m = arrays["F"].shape[1], arrays["chi"].shape[1]
    if (q is None) != (u is None):
        raise ShapeError("q and u are written together: one of them is missing")
    arrays["q"] = None if q is None else as_native("q", q, (N, "n"))
    n = 0 if q is None else arrays["q"].shape[1]
    arrays["u"] = None if u is None else as_native("u", u, (N, n))
    refuse_lone_onset_times(collisions, t_collision)
    for name, value in (("collisions", collisions), ("t_collision", t_collision)):
        arrays[name] = None if value is None else as_native(name, value, (N, m))
    meas = declarations.Measurement(rows=N, r=r, m=m, n=n, has_collisions=int(collisions is not None),
                        has_t_collision=int(t_collision is not None),
                        h=float((arrays["t"][-1] - arrays["t"][0]) / (N - 1)) if N > 1 else 0.0)
    for name, _ in _csv_columns():
        if arrays[name] is not None:
            setattr(meas, name, pointer(arrays[name]))
    err = ctypes.create_string_buffer(4096)
    if lib().so_csv_write(str(path).encode(), ctypes.byref(meas), err, len(err)):
        raise CsvError(err.value.decode("utf-8", "replace"))
