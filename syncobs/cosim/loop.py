"""The master's step loop: ``so_run_steps`` of the native core (loop.c), which calls the FMUs'
FMI 2.0 functions through plain C function pointers, and ``so_run_steps3``, the same over FMI 3.0 FMUs with
their events (:func:`run_steps3`).

:func:`run_steps` does, for a range of communication points, what docs/design.md §7 asks of the master
at each ``t_k = t0 + k h``: every instance's outputs in dependency order (straight into the row
of the block buffer), the moves along the connections, the inputs (the discrete ones only when
they changed: the FMU holds the last value set), the slopes of inputs handed to an FMU that
interpolates them (``fmi2SetRealInputDerivatives``) and ``fmi2DoStep`` of every instance. A step
makes no Python objects and no ctypes conversions.

``plan`` (int64, shape (U, PLAN_COLUMNS)) has one row per instance in stepping order; its
columns are named by the C code (:data:`COLUMNS`, ``SO_PLAN_FIELDS`` in loop.c).
``loop_state`` (int64, shape (4,)): the next communication point k, the rows filled in the
block, the steps done, and the failed call (0: none; otherwise ``1 + len(columns()) · instance +
the plan column of the failed function``, :func:`failed_call`). It is updated in place as the loop goes.
"""

from __future__ import annotations

import ctypes

import numpy as np

from .. import native

__all__ = ["run_steps", "run_steps3", "columns", "failed_call", "CALL_NAMES", "CALL_NAMES3"]

CALL_NAMES = ("fmi2GetReal", "fmi2SetReal", "fmi2GetInteger", "fmi2SetInteger", "fmi2GetBoolean",
              "fmi2SetBoolean", "fmi2DoStep", "fmi2SetRealInputDerivatives")
"""The FMI 2.0 functions the loop calls: each has a plan column of that name, its address."""

CALL_NAMES3 = ("fmi3GetFloat64", "fmi3SetFloat64", "fmi3GetInt32", "fmi3SetInt32", "fmi3GetBoolean",
               "fmi3SetBoolean", "fmi3DoStep", "fmi3EnterEventMode", "fmi3GetClock", "fmi3SetClock",
               "fmi3UpdateDiscreteStates", "fmi3EnterStepMode")
"""The FMI 3.0 functions :func:`run_steps3` calls, as :data:`CALL_NAMES`."""

_columns: dict[str, int] = {}


def columns() -> dict[str, int]:
    """Plan column by name (``component``, ``n_out_real``, …, ``fmi2DoStep``), as loop.c declares them."""
    if not _columns:
        library = native.lib()
        for i in range(library.so_plan_columns()):
            _columns[library.so_plan_column_name(i).decode()] = i
    return _columns


def failed_call(loop_state: np.ndarray) -> tuple[int, str]:
    """The instance (its row in the plan) and the FMI function of the failed call ``loop_state[3]``."""
    names = {column: name for name, column in columns().items()}
    unit, column = divmod(int(loop_state[3]) - 1, len(names))
    return unit, names[column]


def run_steps(plan: np.ndarray, block: np.ndarray, ibuf: np.ndarray, moves: np.ndarray, loop_state: np.ndarray,
              n_steps: int, t0: float, h: float, every: int, hold_gil: bool = True) -> int:
    """Advance from communication point ``loop_state[0]`` until the block is full, a multiple of
    ``every`` steps is done (the caller reports progress) or the run is over.

    Parameters
    ----------
    plan : ndarray of int64, shape (U, len(columns()))
    block : ndarray of float64, shape (B, columns)
        The rows since the last flush; row ``loop_state[1]`` is the next one.
    ibuf : ndarray of int32
        Discrete outputs as read, discrete inputs as last set.
    moves : ndarray of int64, shape (n_moves, 2)
        Block columns: source, target.
    loop_state : ndarray of int64, shape (4,)
    hold_gil : bool
        Keep the GIL during the loop (FMUs that call into Python take it anyway; native FMUs
        leave it to other threads, such as the log's writer).

    Returns
    -------
    int
        1 when the run is over, 0 when paused, −1 when an FMI call failed.
    """
    moves = np.ascontiguousarray(moves, dtype=np.int64)
    return int(native.lib(hold_gil).so_run_steps(
        native.pointer(plan, ctypes.c_int64), plan.shape[0], native.pointer(block), block.shape[0], block.shape[1],
        native.pointer(ibuf, ctypes.c_int32), native.pointer(moves, ctypes.c_int64),
        native.pointer(loop_state, ctypes.c_int64), int(n_steps), float(t0), float(h), int(every)))


def run_steps3(plan: np.ndarray, block: np.ndarray, ibuf: np.ndarray, moves: np.ndarray, loop_state: np.ndarray,
               n_steps: int, t0: float, h: float, every: int, cbuf: np.ndarray, cmoves: np.ndarray,
               targets: np.ndarray, flags: np.ndarray, times: np.ndarray) -> int:
    """:func:`run_steps` over FMI 3.0 FMUs (the plan's ``fmi3*`` columns and FMI 3.0 counts), with their events.

    After the steps to a point, an instance whose ``fmi3DoStep`` asked for event handling enters event mode; if its
    output clock ticked (``fmi3GetClock``), its clocked outputs are read into ``cbuf`` and set, with the input
    clock, on the instances it reaches; then every instance in event mode updates its discrete states and enters
    step mode. Between ticks ``cbuf`` holds the clocked outputs, and each row gets them.

    Parameters
    ----------
    cbuf : ndarray of float64
        The clocked values: per instance its clocked outputs (Float64, then Int32) from plan column ``cbuf_out``
        (−1: no output clock), its clocked inputs from ``cbuf_in``.
    cmoves : ndarray of int64, shape (n_cmoves, 2)
        The clocked connections: source slot, target slot in ``cbuf``, grouped by source (``cmoves_first``,
        ``cmoves_end``).
    targets : ndarray of int64
        The instances (plan rows) each output clock reaches (``targets_first``, ``targets_end``).
    flags : ndarray of int32, shape (U,)
        Zero between calls.
    times : ndarray of float64, shape (U,)
        Where each instance is within a step: an instance that returns early from ``fmi3DoStep`` (its
        ``lastSuccessfulTime`` t') ends the step at t' for the instances after it, the events are handled there,
        and all go on to t_{k+1}.
    The other parameters and the result are those of :func:`run_steps`; the FMUs are native (no GIL held).
    """
    moves = np.ascontiguousarray(moves, dtype=np.int64)
    cmoves = np.ascontiguousarray(cmoves, dtype=np.int64)
    return int(native.lib(False).so_run_steps3(
        native.pointer(plan, ctypes.c_int64), plan.shape[0], native.pointer(block), block.shape[0], block.shape[1],
        native.pointer(ibuf, ctypes.c_int32), native.pointer(moves, ctypes.c_int64),
        native.pointer(loop_state, ctypes.c_int64), int(n_steps), float(t0), float(h), int(every),
        native.pointer(cbuf), native.pointer(cmoves, ctypes.c_int64), native.pointer(targets, ctypes.c_int64),
        native.pointer(flags, ctypes.c_int32), native.pointer(times)))
