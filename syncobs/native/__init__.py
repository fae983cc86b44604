"""The native core (C99 in this folder, compiled with zig at install time), bound with ctypes.

Every block of numbers that crosses the boundary is declared once, in ``syncobs.h``; a
:class:`Layout` reads its fields (name, offset, length) from the library, so Python never
restates an offset. The library is a plain C ABI (no Python C-API inside); ctypes releases
the GIL around each call.

Built files live in ``_build/`` (see :mod:`syncobs.native.build`); a library older than its
sources is rebuilt when zig is at hand and refused otherwise.
"""

from __future__ import annotations

import ctypes
import json
import math
import threading
from pathlib import Path

import numpy as np

from .._checks import as_native, refuse_lone_onset_times
from ..exceptions import NativeArrayError, ShapeError
from .build import BUILD_DIR, NativeBuildError, build_all, fmu_binary_name, host_library_name, source_hash

__all__ = ["lib", "Layout", "dims_array", "NativeBuildError", "solve_box_lcp", "csv_read", "csv_write", "csv_header", "CsvError",
           "first_order_filter", "theta_names", "LAYOUT_MODEL", "LAYOUT_OPTIONS",
           "LAYOUT_CONSTANTS", "LAYOUT_STATE", "LAYOUT_INFO", "LAYOUT_SENSORS", "LAYOUT_ADAPTIVE", "MODE", "JUMP",
           "STAMP_LATENCY_MAX", "fmu_binary", "pointer"]

LAYOUT_MODEL, LAYOUT_OPTIONS, LAYOUT_CONSTANTS, LAYOUT_STATE, LAYOUT_INFO, LAYOUT_SENSORS, LAYOUT_ADAPTIVE = range(7)
MODE = {"geometric": 0, "switched": 1, "compliant": 2}
"""The integrator modes of syncobs.h."""
JUMP = {"K": 1, "M": 2, "none": 0}
STAMP_LATENCY_MAX = 64
"""The largest declared stamp latency, samples (SO_STAMP_LATENCY_MAX of syncobs.h: the ring's length − 1)."""
"""The position-jump options of syncobs.h."""

_lock = threading.Lock()
_lib: ctypes.CDLL | None = None

_d = ctypes.POINTER(ctypes.c_double)
_i32 = ctypes.POINTER(ctypes.c_int32)
_vp = ctypes.c_void_p
class _Measurement(ctypes.Structure):
    """``so_measurement`` of csv.h."""

    _fields_ = [("rows", ctypes.c_int64), ("r", ctypes.c_int32), ("m", ctypes.c_int32), ("n", ctypes.c_int32),
                ("has_collisions", ctypes.c_int32), ("has_t_collision", ctypes.c_int32), ("h", ctypes.c_double),
                ("t", ctypes.POINTER(ctypes.c_double)), ("F", ctypes.POINTER(ctypes.c_double)),
                ("chi", ctypes.POINTER(ctypes.c_double)), ("collisions", ctypes.POINTER(ctypes.c_double)),
                ("t_collision", ctypes.POINTER(ctypes.c_double)), ("q", ctypes.POINTER(ctypes.c_double)),
                ("u", ctypes.POINTER(ctypes.c_double))]


_SIGNATURES = {
    "so_csv_read": (ctypes.c_int, [ctypes.c_char_p, ctypes.c_int32, ctypes.POINTER(_Measurement), ctypes.c_char_p,
                                   ctypes.c_size_t]),
    "so_csv_write": (ctypes.c_int, [ctypes.c_char_p, ctypes.POINTER(_Measurement), ctypes.c_char_p, ctypes.c_size_t]),
    "so_measurement_free": (None, [ctypes.POINTER(_Measurement)]),
    "so_csv_column": (ctypes.c_char_p, [ctypes.c_int32, ctypes.POINTER(ctypes.c_char_p)]),
    "so_csv_header": (ctypes.c_int64, [ctypes.POINTER(_Measurement), ctypes.c_char_p, ctypes.c_size_t]),
    "so_version": (ctypes.c_char_p, []),
    "so_layout_size": (ctypes.c_int64, [ctypes.c_int32, _i32]),
    "so_layout_field": (ctypes.c_int32, [ctypes.c_int32, ctypes.c_int32, _i32, ctypes.POINTER(ctypes.c_char_p),
                                         ctypes.POINTER(ctypes.c_int64), ctypes.POINTER(ctypes.c_int64)]),
    "so_integrator_new": (_vp, [_i32, _d, _d, ctypes.c_char_p, ctypes.c_size_t]),
    "so_integrator_free": (None, [_vp]),
    "so_integrator_info": (None, [_vp, _d]),
    "so_work_bytes": (ctypes.c_int64, [_i32]),
    "so_advance": (None, [_vp, _d, _d, _d, _d, _d, _d, ctypes.c_int64, _vp]),
    "so_run_record": (ctypes.c_int, [_vp, _d, _d, _d, _d, _d, _d, ctypes.c_double, ctypes.c_int64, _d, _d, _d, _d,
                                     ctypes.POINTER(ctypes.c_int8), ctypes.POINTER(ctypes.c_int64),
                                     ctypes.POINTER(ctypes.c_int8), _d, _d]),
    "so_run_record_gated": (ctypes.c_int, [_vp, _d, _d, _d, _d, _d, _d, ctypes.c_double, ctypes.c_int64, _d, _d, _d,
                                           _d, ctypes.POINTER(ctypes.c_int8), ctypes.POINTER(ctypes.c_int64),
                                           ctypes.POINTER(ctypes.c_int8), _d, _d, _d, _d, _d,
                                           ctypes.POINTER(ctypes.c_int8)]),
    "so_gate_of": (ctypes.c_double, [_vp, _d, ctypes.c_int32]),
    "so_active_set": (None, [_vp, _d, _d, _d]),
    "so_project": (ctypes.c_int, [_vp, _d, _i32, ctypes.c_int32]),
    "so_solve_box_lcp": (ctypes.c_int32, [ctypes.c_int32, _d, _d, _d, _d, _d, ctypes.c_double, ctypes.c_double,
                                          ctypes.c_int32]),
    "so_measure": (ctypes.c_int, [_i32, ctypes.c_int64, _d, _d, _d, _d, _d, _d, _d, _d, ctypes.POINTER(ctypes.c_int8)]),
    "so_first_order_filter": (None, [ctypes.c_int64, ctypes.c_int32, ctypes.c_double, ctypes.c_double,
                                      ctypes.c_double, _d, _d]),
    "so_reset_map": (ctypes.c_int, [ctypes.c_int64, ctypes.c_int32, ctypes.c_int32, _d, _d, _d, _d, _d,
                                    ctypes.c_double, _d, _d, _d]),
    "so_row_norms": (None, [ctypes.c_int64, ctypes.c_int32, _d, _d, _d]),
    "so_energy_norms": (None, [ctypes.c_int64, ctypes.c_int32, _d, _d, _d, _d, _d]),
    "so_theta_name": (ctypes.c_char_p, [ctypes.c_int32]),
    "so_theta_text": (ctypes.c_char_p, [ctypes.c_int32, ctypes.c_char_p]),
    "so_theta_value": (ctypes.c_double, [ctypes.c_int32, ctypes.c_char_p]),
    "so_layout_field_doc": (ctypes.c_int32, [ctypes.c_int32, ctypes.c_int32, ctypes.POINTER(ctypes.c_char_p),
                                             ctypes.POINTER(ctypes.c_char_p), _i32, ctypes.POINTER(ctypes.c_char_p)]),
    "so_check_model": (ctypes.c_int32, [_i32, _d, ctypes.c_char_p, ctypes.c_size_t]),
    "so_check_options": (ctypes.c_int32, [_i32, _d, ctypes.c_char_p, ctypes.c_size_t]),
    "so_fault_name": (ctypes.c_char_p, [ctypes.c_int32]),
    "so_constant": (ctypes.c_double, [ctypes.c_char_p]),
    "so_scale_model": (None, [_i32, _d, _d, _d]),
    "so_adaptive_new": (_vp, [_i32, _d, _d, _d, ctypes.c_int32, _i32, _d, ctypes.c_int32, _d, _d, _d, ctypes.c_double,
                              ctypes.c_char_p, ctypes.c_size_t]),
    "so_adaptive_free": (None, [_vp]),
    "so_adaptive_state": (_d, [_vp]),
    "so_adaptive_state_size": (ctypes.c_int64, [_vp]),
    "so_adaptive_estimate": (None, [_vp, _d, _d, _d]),
    "so_adaptive_log_to": (None, [_vp, ctypes.c_int64, _d, _i32, _d, _d, _d, _d, _d, ctypes.POINTER(ctypes.c_int8),
                                  ctypes.POINTER(ctypes.c_int64)]),
    "so_adaptive_run_record": (ctypes.c_int, [_vp, _d, _d, _d, _d, _d, ctypes.c_int64, _d, _d, _d, _d,
                                              ctypes.POINTER(ctypes.c_int8), ctypes.POINTER(ctypes.c_int64),
                                              ctypes.POINTER(ctypes.c_int8)]),
    "so_adaptive_log_misfit_to": (None, [_vp, _d, ctypes.POINTER(ctypes.c_int8)]),
    "so_adaptive_misfit": (ctypes.c_int32, [_vp, _d, _d]),
    "so_chi2_upper": (ctypes.c_double, [ctypes.c_double, ctypes.c_double]),
    "so_error_terms": (None, [ctypes.c_int64, ctypes.c_int32, _d, _d, _d, _d, _d, _d, _d, _d, _d, _d]),
}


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
    library = ctypes.CDLL(str(BUILD_DIR / "host" / host_library_name()))
    for name, (restype, argtypes) in _SIGNATURES.items():
        fn = getattr(library, name)
        fn.restype = restype
        fn.argtypes = argtypes
    return library


def lib() -> ctypes.CDLL:
    """The host library (loaded, and rebuilt if stale, on first use)."""
    global _lib
    if _lib is None:
        with _lock:
            if _lib is None:
                _lib = _load()
    return _lib


def fmu_binary(fmu_platform: str) -> Path:
    """The native FMU binary for an FMI platform (``linux64``, ``win64``, ``darwin64``)."""
    lib()  # rebuilds a stale build
    path = BUILD_DIR / "fmu" / fmu_platform / fmu_binary_name(fmu_platform, "syncobs_fmu")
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
    which : int
        ``LAYOUT_MODEL``, ``LAYOUT_OPTIONS``, ``LAYOUT_CONSTANTS``, ``LAYOUT_STATE`` or ``LAYOUT_INFO``.
    dims : ndarray of int32, shape (4,)
    """

    def __init__(self, which: int, dims: np.ndarray) -> None:
        library = lib()
        self.dims = dims
        self.size = int(library.so_layout_size(which, pointer(dims, ctypes.c_int32)))
        self.fields: dict[str, tuple[int, int]] = {}
        name, offset, length = ctypes.c_char_p(), ctypes.c_int64(), ctypes.c_int64()
        index = 0
        while library.so_layout_field(which, index, pointer(dims, ctypes.c_int32), ctypes.byref(name),
                                      ctypes.byref(offset), ctypes.byref(length)) == 0:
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
    meas = _Measurement(r=r, m=m, n=n, has_collisions=int(collisions), has_t_collision=int(t_collision))
    size = lib().so_csv_header(ctypes.byref(meas), None, 0)
    if size < 0:
        raise ShapeError(f"no header for r = {r}, m = {m}, n = {n}: r >= 1, m >= 1 and n >= 0 are needed")
    out = ctypes.create_string_buffer(size + 1)
    lib().so_csv_header(ctypes.byref(meas), out, len(out))
    return out.value.decode().split(",")


def csv_read(path, n: int | None = None) -> dict[str, np.ndarray | None]:
    """Read and check the measurement CSV of DESIGN §8 (``so_csv_read`` in csv.c).

    Returns
    -------
    dict
        ``t`` (N,), ``F`` (N, r), ``chi``, ``collisions``, ``t_collision`` (N, m; the last two None
        when absent), ``q``, ``u`` (N, n, or None).
    """
    library = lib()
    meas = _Measurement()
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
    """Write the measurement CSV of DESIGN §8 (``so_csv_write``: a temporary file renamed into place)."""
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
    meas = _Measurement(rows=N, r=r, m=m, n=n, has_collisions=int(collisions is not None),
                        has_t_collision=int(t_collision is not None),
                        h=float((arrays["t"][-1] - arrays["t"][0]) / (N - 1)) if N > 1 else 0.0)
    for name, _ in _csv_columns():
        if arrays[name] is not None:
            setattr(meas, name, pointer(arrays[name]))
    err = ctypes.create_string_buffer(4096)
    if lib().so_csv_write(str(path).encode(), ctypes.byref(meas), err, len(err)):
        raise CsvError(err.value.decode("utf-8", "replace"))
