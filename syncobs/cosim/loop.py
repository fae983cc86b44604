"""The master's step loop: ``so_run_steps`` of the native core (loop.c), which calls the FMUs'
FMI 2.0 functions through plain C function pointers.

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

__all__ = ["run_steps", "columns", "failed_call", "CALL_NAMES"]

CALL_NAMES = ("fmi2GetReal", "fmi2SetReal", "fmi2GetInteger", "fmi2SetInteger", "fmi2GetBoolean",
              "fmi2SetBoolean", "fmi2DoStep", "fmi2SetRealInputDerivatives")
"""The FMI functions the loop calls: each has a plan column of that name, its address."""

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
