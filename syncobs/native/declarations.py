"""The C functions Python calls, one typed declaration each.

Each declaration is a stub with the C function's name, its parameters under their names in the header
(``syncobs.h``, ``csv.h``, ``fmu.h``; the FMI functions as ``fmi2FunctionTypes.h`` names them) and one
named type per C type below (the eight FMI value accessors, alike but for their type, from one table);
:func:`bind` sets ``restype`` and ``argtypes`` from them on a loaded library.
``tests/test_declarations.py`` parses the headers and checks every stub against its prototype, and every
``so_*`` function the library exports against a header and a stub. What each call returns (its status
codes, its messages) is documented next to the prototype in the header.
"""

import ctypes
from ctypes import POINTER, c_char_p, c_double, c_int, c_int8, c_int32, c_int64, c_size_t, c_uint, c_void_p
from typing import NamedTuple, get_type_hints

__all__ = ["Declaration", "DECLARATIONS", "bind", "declare", "typed", "Measurement", "fmi2CallbackFunctions",
           "fmi2CallbackLogger"]

# ---- the C types of the core's prototypes ----
Doubles = POINTER(c_double)
"""``double *`` and ``const double *``: a float64 array (:func:`syncobs.native.pointer`)."""
Int8s, Int32s, Int64s = POINTER(c_int8), POINTER(c_int32), POINTER(c_int64)
"""``int8_t *``, ``int32_t *``, ``int64_t *`` (and const)."""
Dims = POINTER(c_int32)
"""``const so_dims *``: the four int32 n, r, m, p (:func:`syncobs.native.dims_array`)."""
Integrator = c_void_p
"""``so_integrator *``."""
Adaptive = c_void_p
"""``so_adaptive *``."""
Work = c_void_p
"""``void *``: scratch bytes of ``so_work_bytes``."""
Text = c_char_p
"""``const char *`` (in or returned), and ``char *err``: a buffer of ``errlen`` bytes for a message."""
TextOut = POINTER(c_char_p)
"""``const char **``: where a name is written."""
Status = c_int
"""``int``: a status code (``SO_STATUSES`` of syncobs.h, or the ``SO_CSV_*`` codes of csv.h)."""
Chunk = c_void_p
"""``so_chunk *``."""
Address = c_void_p
"""``const void *`` returned: an address, as an int."""


class Measurement(ctypes.Structure):
    """``so_measurement`` of csv.h."""

    _fields_ = [("rows", c_int64), ("r", c_int32), ("m", c_int32), ("n", c_int32),
                ("has_collisions", c_int32), ("has_t_collision", c_int32), ("h", c_double),
                ("t", Doubles), ("F", Doubles), ("chi", Doubles), ("collisions", Doubles),
                ("t_collision", Doubles), ("q", Doubles), ("u", Doubles)]


# ---- the FMI 2.0 types, as FMPy's fmi2.py names them ----
fmi2Component = fmi2FMUstate = fmi2ComponentEnvironment = c_void_p
fmi2String, fmi2Real, fmi2Integer, fmi2Boolean, fmi2Status, fmi2Type = c_char_p, c_double, c_int, c_int, c_int, c_int
fmi2ValueReference = c_uint
fmi2Bytes = c_char_p
"""``fmi2Byte[]``: a buffer of bytes."""
fmi2CallbackLogger = ctypes.CFUNCTYPE(None, fmi2ComponentEnvironment, fmi2String, fmi2Status, fmi2String,
                                      fmi2String)


class fmi2CallbackFunctions(ctypes.Structure):
    """``fmi2CallbackFunctions``: logger, allocateMemory, freeMemory, stepFinished, componentEnvironment."""

    _fields_ = [("logger", fmi2CallbackLogger), ("allocateMemory", c_void_p), ("freeMemory", c_void_p),
                ("stepFinished", c_void_p), ("componentEnvironment", fmi2ComponentEnvironment)]


class Declaration(NamedTuple):
    """A C function: its name, return type and named parameters (name, ctypes type), in order."""

    name: str
    restype: object
    parameters: tuple


DECLARATIONS: dict[str, Declaration] = {}
"""Every declaration, by the C function's name."""


def declare(stub) -> Declaration:
    """The declaration an annotated stub ``def name(param: ctype, ...) -> ctype: ...`` stands for (a stub of a
    function of another library than syncobs', bound with :func:`typed`)."""
    hints = stub.__annotations__
    if any(isinstance(hint, str) for hint in hints.values()):  # a module with postponed annotations
        hints = get_type_hints(stub)
    code = stub.__code__
    restype = hints["return"]
    return Declaration(stub.__name__, None if restype is type(None) else restype,
                       tuple((name, hints[name]) for name in code.co_varnames[:code.co_argcount]))


def _c(stub) -> Declaration:
    declaration = declare(stub)
    DECLARATIONS[declaration.name] = declaration
    return declaration


def typed(library: ctypes.CDLL, declaration: Declaration):
    """The function ``declaration.name`` of ``library`` with the declared ``restype`` and ``argtypes``."""
    function = getattr(library, declaration.name)
    function.restype = declaration.restype
    function.argtypes = [ctype for _, ctype in declaration.parameters]
    return function


def bind(library: ctypes.CDLL) -> ctypes.CDLL:
    """Type every function of :data:`DECLARATIONS` in ``library`` (the host library); returns it."""
    for declaration in DECLARATIONS.values():
        typed(library, declaration)
    return library


# ---- syncobs.h: layouts and named constants ----
@_c
def so_version() -> Text: ...
@_c
def so_dim(size: c_int, d: Dims) -> c_int64: ...
@_c
def so_layout_size(layout: c_int32, d: Dims) -> c_int64: ...
@_c
def so_layout_field(layout: c_int32, index: c_int32, d: Dims, name: TextOut, offset: Int64s,
                    length: Int64s) -> c_int32: ...
@_c
def so_named_constant(index: c_int32, group: TextOut, value: Int64s) -> Text: ...


# ---- syncobs.h: the integrator ----
@_c
def so_integrator_new(d: Dims, model: Doubles, options: Doubles, err: Text, errlen: c_size_t) -> Integrator: ...
@_c
def so_integrator_free(integ: Integrator) -> None: ...
@_c
def so_integrator_info(integ: Integrator, info: Doubles) -> None: ...
@_c
def so_integrator_dims(integ: Integrator) -> Dims: ...
@_c
def so_work_bytes(d: Dims) -> c_int64: ...
@_c
def so_advance(integ: Integrator, state: Doubles, F: Doubles, Fdot: Doubles, chi: Doubles, counts: Doubles,
               stamps: Doubles, nsamples: c_int64, work: Work) -> None: ...
@_c
def so_run_record(integ: Integrator, state: Doubles, F: Doubles, Fdot: Doubles, chi: Doubles, counts: Doubles,
                  t_collision: Doubles, t0: c_double, N: c_int64, q_out: Doubles, u_out: Doubles, g_out: Doubles,
                  g_pre_out: Doubles, jumped_out: Int8s, impacts_out: Int64s, closed_out: Int8s,
                  since_out: Doubles, count_out: Doubles) -> Status: ...
@_c
def so_run_record_gated(integ: Integrator, state: Doubles, F: Doubles, Fdot: Doubles, chi: Doubles,
                        counts: Doubles, t_collision: Doubles, t0: c_double, N: c_int64, q_out: Doubles,
                        u_out: Doubles, g_out: Doubles, g_pre_out: Doubles, jumped_out: Int8s, impacts_out: Int64s,
                        closed_out: Int8s, since_out: Doubles, count_out: Doubles, rejected_out: Doubles,
                        rejected_g_out: Doubles, gate_out: Doubles, sync_out: Int8s) -> Status: ...
@_c
def so_gate_of(integ: Integrator, state: Doubles, i: c_int32) -> c_double: ...
@_c
def so_active_set(integ: Integrator, state: Doubles, chi: Doubles, out: Doubles) -> None: ...
@_c
def so_gaps(integ: Integrator, q: Doubles, g: Doubles) -> None: ...
@_c
def so_project(integ: Integrator, q: Doubles, contacts: Int32s, nj: c_int32) -> Status: ...
@_c
def so_solve_box_lcp(c: c_int32, G: Doubles, y0: Doubles, lo: Doubles, hi: Doubles, P: Doubles, tol: c_double,
                     alpha: c_double, max_iter: c_int32) -> c_int32: ...


# ---- syncobs.h: the adaptive observer ----
@_c
def so_theta_name(i: c_int32) -> Text: ...
@_c
def so_theta_text(i: c_int32, key: Text) -> Text: ...
@_c
def so_theta_value(i: c_int32, key: Text) -> c_double: ...
@_c
def so_layout_field_doc(layout: c_int32, index: c_int32, shape: TextOut, unit: TextOut, optional: Int32s,
                        description: TextOut) -> c_int32: ...
@_c
def so_check_model(d: Dims, model: Doubles, err: Text, errlen: c_size_t) -> c_int32: ...
@_c
def so_check_settings(layout: c_int32, d: Dims, block: Doubles, err: Text, errlen: c_size_t) -> c_int32: ...
@_c
def so_check_setting(layout: c_int32, name: Text, value: c_double, err: Text, errlen: c_size_t) -> c_int32: ...
@_c
def so_fault_name(fault: c_int32) -> Text: ...
@_c
def so_scale_model(d: Dims, model: Doubles, theta: Doubles, out: Doubles) -> None: ...
@_c
def so_adaptive_new(d: Dims, model: Doubles, options: Doubles, settings: Doubles, np: c_int32, params: Int32s,
                    prior: Doubles, nd: c_int32, T: Doubles, q0: Doubles, u0: Doubles, t0: c_double, err: Text,
                    errlen: c_size_t) -> Adaptive: ...
@_c
def so_adaptive_free(a: Adaptive) -> None: ...
@_c
def so_adaptive_error(a: Adaptive) -> Text: ...
@_c
def so_adaptive_advance(a: Adaptive, F: Doubles, Fdot: Doubles, chi: Doubles, counts: Doubles, stamps: Doubles,
                        nsamples: c_int64) -> c_int32: ...
@_c
def so_adaptive_gaps(a: Adaptive, q: Doubles, g: Doubles) -> None: ...
@_c
def so_adaptive_state(a: Adaptive) -> Doubles: ...
@_c
def so_adaptive_state_size(a: Adaptive) -> c_int64: ...
@_c
def so_adaptive_estimate(a: Adaptive, theta: Doubles, theta_std: Doubles, gap_noise: Doubles) -> None: ...
@_c
def so_adaptive_log_to(a: Adaptive, capacity: c_int64, t: Doubles, contact: Int32s, g: Doubles, J: Doubles,
                       theta: Doubles, theta_std: Doubles, sigma: Doubles, accepted: Int8s, count: Int64s) -> None: ...
@_c
def so_adaptive_log_misfit_to(a: Adaptive, statistic: Doubles, misfit: Int8s) -> None: ...
@_c
def so_adaptive_misfit(a: Adaptive, statistic: Doubles, band: Doubles) -> c_int32: ...
@_c
def so_chi2_upper(k: c_double, z: c_double) -> c_double: ...
@_c
def so_adaptive_snapshot_size(a: Adaptive) -> c_int64: ...
@_c
def so_adaptive_save(a: Adaptive, out: Doubles) -> None: ...
@_c
def so_adaptive_restore(a: Adaptive, snapshot: Doubles, err: Text, errlen: c_size_t) -> Status: ...
@_c
def so_adaptive_run_record(a: Adaptive, F: Doubles, Fdot: Doubles, chi: Doubles, counts: Doubles,
                           t_collision: Doubles, N: c_int64, q_out: Doubles, u_out: Doubles, g_out: Doubles,
                           g_pre_out: Doubles, jumped_out: Int8s, impacts_out: Int64s,
                           closed_out: Int8s) -> Status: ...


# ---- syncobs.h: the measurement chain, the error measures, the master's loop ----
@_c
def so_measure(d: Dims, N: c_int64, sensors: Doubles, q: Doubles, u: Doubles, g: Doubles, F: Doubles,
               q_out: Doubles, u_out: Doubles, F_out: Doubles, chi_out: Int8s) -> Status: ...
@_c
def so_first_order_filter(N: c_int64, r: c_int32, b0: c_double, b1: c_double, a1: c_double, x: Doubles,
                          y: Doubles) -> None: ...
@_c
def so_row_norms(N: c_int64, n: c_int32, a: Doubles, b: Doubles, out: Doubles) -> None: ...
@_c
def so_energy_norms(N: c_int64, n: c_int32, M: Doubles, K: Doubles, dq: Doubles, du: Doubles,
                    out: Doubles) -> None: ...
@_c
def so_reference_scales(N: c_int64, n: c_int32, M: Doubles, K: Doubles, q: Doubles, u: Doubles,
                        out: Doubles) -> None: ...
@_c
def so_error_terms(N: c_int64, n: c_int32, M: Doubles, K: Doubles, q_hat: Doubles, u_hat: Doubles,
                   u_hat_reset: Doubles, q: Doubles, u: Doubles, u_reset: Doubles, d_out: Doubles,
                   sums: Doubles) -> None: ...
@_c
def so_reset_map(N: c_int64, n: c_int32, m: c_int32, W: Doubles, w: Doubles, eps: Doubles, MinvW: Doubles,
                 G: Doubles, window: c_double, q: Doubles, u: Doubles, u_out: Doubles) -> Status: ...
@_c
def so_summary_terms(N: c_int64, n: c_int32, m: c_int32, M: Doubles, K: Doubles, W: Doubles, w: Doubles,
                     eps: Doubles, MinvW: Doubles, G: Doubles, window: c_double, q_hat: Doubles, u_hat: Doubles,
                     q: Doubles, u: Doubles, sums: Doubles) -> Status: ...
@_c
def so_plan_columns() -> c_int32: ...
@_c
def so_plan_column_name(i: c_int32) -> Text: ...
@_c
def so_run_steps(plan: Int64s, U: c_int64, block: Doubles, B: c_int64, C: c_int64, ibuf: Int32s, moves: Int64s,
                 loop_state: Int64s, n_steps: c_int64, t0: c_double, h: c_double, every: c_int64) -> c_int32: ...
@_c
def so_run_steps3(plan: Int64s, U: c_int64, block: Doubles, B: c_int64, C: c_int64, ibuf: Int32s, moves: Int64s,
                  loop_state: Int64s, n_steps: c_int64, t0: c_double, h: c_double, every: c_int64, cbuf: Doubles,
                  cmoves: Int64s, targets: Int64s, flags: Int32s, times: Doubles) -> c_int32: ...


# ---- syncobs.h: the run log's Message records ----
@_c
def so_chunk_new() -> Chunk: ...
@_c
def so_chunk_free(c: Chunk) -> None: ...
@_c
def so_chunk_clear(c: Chunk) -> None: ...
@_c
def so_chunk_data(c: Chunk, size: Int64s) -> Address: ...
@_c
def so_chunk_index(c: Chunk, count: Int64s) -> Int64s: ...
@_c
def so_chunk_message(c: Chunk, channel: c_int32, log_time: c_int64, publish_time: c_int64, data: Text,
                     length: c_int64) -> c_int64: ...
@_c
def so_block_record(c: Chunk, channel: c_int32, log_origin: c_int64, instance: Text, instance_length: c_int64,
                    names: Text, name_lengths: Int64s, n_signals: c_int32, t0: c_double, step: c_double,
                    first_step: c_int64, n: c_int64, values: Doubles, row_stride: c_int64,
                    col_stride: c_int64) -> c_int64: ...
@_c
def so_view_rows(values: Doubles, row_stride: c_int64, col_stride: c_int64, n: c_int64, first_step: c_int64,
                 stride: c_int64, discrete: Int64s, n_discrete: c_int32, last: Doubles, has_last: Int32s,
                 rows: Int64s) -> c_int64: ...
@_c
def so_sample_size(n_values: c_int32) -> c_int64: ...
@_c
def so_sample_records(c: Chunk, channel: c_int32, log_origin: c_int64, t0: c_double, step: c_double,
                      first_step: c_int64, rows: Int64s, count: c_int64, n_values: c_int32, values: Doubles,
                      row_stride: c_int64, col_stride: c_int64) -> c_int64: ...
@_c
def so_column_distances(values: Doubles, row_stride: c_int64, n: c_int64, groups: c_int32, ends: Int64s, a: Int64s,
                        b: Int64s, out: Doubles) -> None: ...
@_c
def so_crc32(data: c_void_p, length: c_int64, crc: c_int64) -> c_int64: ...


# ---- csv.h ----
@_c
def so_csv_read(path: Text, expect_n: c_int32, out: POINTER(Measurement), err: Text, errlen: c_size_t) -> Status: ...
@_c
def so_measurement_free(meas: POINTER(Measurement)) -> None: ...
@_c
def so_csv_write(path: Text, meas: POINTER(Measurement), err: Text, errlen: c_size_t) -> Status: ...
@_c
def so_csv_column(i: c_int32, count: TextOut) -> Text: ...
@_c
def so_csv_header(meas: POINTER(Measurement), out: Text, outlen: c_size_t) -> c_int64: ...


# ---- fmu.h ----
@_c
def so_fmu_values(c: fmi2Component, nvars: Int32s) -> Doubles: ...
@_c
def so_fmu_kind_field(kind: Text, index: c_int32, name: TextOut, causality: TextOut) -> c_int32: ...
@_c
def so_fmu_kind_output(kind: Text, index: c_int32, shape: TextOut, vartype: TextOut, unit: TextOut,
                       description: TextOut) -> c_int32: ...


# ---- fmi2FunctionTypes.h: the FMI functions of the host library's FMI layer (fmi2.c) ----
_vr = POINTER(fmi2ValueReference)


@_c
def fmi2Instantiate(instanceName: fmi2String, fmuType: fmi2Type, fmuGUID: fmi2String,
                    fmuResourceLocation: fmi2String, functions: POINTER(fmi2CallbackFunctions), visible: fmi2Boolean,
                    loggingOn: fmi2Boolean) -> fmi2Component: ...
@_c
def fmi2FreeInstance(c: fmi2Component) -> None: ...
@_c
def fmi2SetupExperiment(c: fmi2Component, toleranceDefined: fmi2Boolean, tolerance: fmi2Real, startTime: fmi2Real,
                        stopTimeDefined: fmi2Boolean, stopTime: fmi2Real) -> fmi2Status: ...
@_c
def fmi2EnterInitializationMode(c: fmi2Component) -> fmi2Status: ...
@_c
def fmi2ExitInitializationMode(c: fmi2Component) -> fmi2Status: ...
@_c
def fmi2Terminate(c: fmi2Component) -> fmi2Status: ...
@_c
def fmi2Reset(c: fmi2Component) -> fmi2Status: ...
@_c
def fmi2SetDebugLogging(c: fmi2Component, loggingOn: fmi2Boolean, nCategories: c_size_t,
                        categories: POINTER(fmi2String)) -> fmi2Status: ...


def _value_accessors(type_name: str, value_type) -> None:
    """``fmi2Get<type_name>`` and ``fmi2Set<type_name>``: ``(c, vr, nvr, value) -> fmi2Status``, ``value`` an
    array of ``nvr`` values of ``value_type``."""
    for access in ("Get", "Set"):
        name = f"fmi2{access}{type_name}"
        DECLARATIONS[name] = Declaration(name, fmi2Status, (("c", fmi2Component), ("vr", _vr), ("nvr", c_size_t),
                                                            ("value", POINTER(value_type))))


for _type_name, _value_type in (("Real", fmi2Real), ("Integer", fmi2Integer), ("Boolean", fmi2Boolean),
                                ("String", fmi2String)):
    _value_accessors(_type_name, _value_type)


@_c
def fmi2DoStep(c: fmi2Component, currentCommunicationPoint: fmi2Real, communicationStepSize: fmi2Real,
               noSetFMUStatePriorToCurrentPoint: fmi2Boolean) -> fmi2Status: ...
@_c
def fmi2GetFMUstate(c: fmi2Component, FMUstate: POINTER(fmi2FMUstate)) -> fmi2Status: ...
@_c
def fmi2SetFMUstate(c: fmi2Component, FMUstate: fmi2FMUstate) -> fmi2Status: ...
@_c
def fmi2FreeFMUstate(c: fmi2Component, FMUstate: POINTER(fmi2FMUstate)) -> fmi2Status: ...
@_c
def fmi2SerializedFMUstateSize(c: fmi2Component, FMUstate: fmi2FMUstate, size: POINTER(c_size_t)) -> fmi2Status: ...
@_c
def fmi2SerializeFMUstate(c: fmi2Component, FMUstate: fmi2FMUstate, serializedState: fmi2Bytes,
                          size: c_size_t) -> fmi2Status: ...
@_c
def fmi2DeSerializeFMUstate(c: fmi2Component, serializedState: fmi2Bytes, size: c_size_t,
                            FMUstate: POINTER(fmi2FMUstate)) -> fmi2Status: ...
