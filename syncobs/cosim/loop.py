"""The master's compiled step loop: FMI 2.0 calls by function address from numba.

:func:`run_steps` does, for a range of communication points, what DESIGN §7 asks
of the master at each ``t_k = t0 + k h``: every instance's outputs in dependency
order (``fmi2GetReal``, ``fmi2GetInteger``, ``fmi2GetBoolean`` straight into the
row of the block buffer), the moves along the connections, the inputs
(``fmi2SetReal`` from the row, the discrete ones only when they changed: the FMU
holds the last value set) and ``fmi2DoStep`` of every instance. The FMI
functions are called through their addresses with the GIL held, so a step makes
no Python objects and no ctypes conversions.

``plan`` (int64, shape (U, PLAN_COLUMNS)), one row per instance in stepping order:

====  ==========================================================================
0–1   ``fmi2Component``; number of Real outputs
2–3   their value references (address of a uint32 array); first block column
4–7   Integer outputs: number, value references; Boolean outputs: number, value references
8–9   first ``ibuf`` slot of the discrete outputs; their first block column
10–12 Real inputs: number, value references, first block column
13–16 Integer inputs: number, value references; Boolean inputs: number, value references
17–18 first ``ibuf`` slot of the discrete inputs (the last values set); their first block column
19–20 the instance's connections: ``moves[19 : 20]`` (rows of source column, target column)
21–27 addresses of fmi2GetReal, fmi2SetReal, fmi2GetInteger, fmi2SetInteger,
      fmi2GetBoolean, fmi2SetBoolean, fmi2DoStep
====  ==========================================================================

``loop_state`` (int64, shape (4,)): the next communication point k, the rows filled
in the block, the steps done, and the failed call (0: none; otherwise
``1 + 16 · instance + call`` with call 0–6 as in columns 21–27). It is updated in
place as the loop goes, so it is right whatever interrupts the caller.
"""

from __future__ import annotations

import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.extending import intrinsic

__all__ = ["run_steps", "load_run_steps", "PLAN_COLUMNS", "CALL_NAMES"]

PLAN_COLUMNS = 28
CALL_NAMES = ("fmi2GetReal", "fmi2SetReal", "fmi2GetInteger", "fmi2SetInteger", "fmi2GetBoolean",
              "fmi2SetBoolean", "fmi2DoStep")
_FN = 21


@intrinsic
def _fmi_values(typingctx, fn, comp, vr, nvr, values):
    """``fn(comp, vr, nvr, values)``: an fmi2Get/Set{Real,Integer,Boolean} by address; the status."""
    sig = types.int32(types.int64, types.int64, types.int64, types.int64, types.int64)

    def codegen(context, builder, signature, args):
        f, c, v, n, x = args
        voidp = ir.IntType(8).as_pointer()
        fnty = ir.FunctionType(ir.IntType(32), [voidp, voidp, ir.IntType(64), voidp])
        fptr = builder.inttoptr(f, fnty.as_pointer())
        return builder.call(fptr, [builder.inttoptr(c, voidp), builder.inttoptr(v, voidp), n,
                                   builder.inttoptr(x, voidp)])

    return sig, codegen


@intrinsic
def _fmi_do_step(typingctx, fn, comp, t, h):
    """``fmi2DoStep(comp, t, h, fmi2True)`` by address; the status."""
    sig = types.int32(types.int64, types.int64, types.float64, types.float64)

    def codegen(context, builder, signature, args):
        f, c, tt, hh = args
        voidp = ir.IntType(8).as_pointer()
        fnty = ir.FunctionType(ir.IntType(32), [voidp, ir.DoubleType(), ir.DoubleType(), ir.IntType(32)])
        fptr = builder.inttoptr(f, fnty.as_pointer())
        return builder.call(fptr, [builder.inttoptr(c, voidp), tt, hh, ir.Constant(ir.IntType(32), 1)])

    return sig, codegen


@njit(cache=True)
def _fail(loop_state, u, call):
    loop_state[3] = 1 + 16 * u + call
    return False


@njit(cache=True)
def _exchange(plan, block, ibuf, moves, row, first, loop_state):
    """Outputs, moves and inputs of every instance at one communication point; False on a failed call."""
    U = plan.shape[0]
    C = block.shape[1]
    row_addr = block.ctypes.data + 8 * row * C
    ib_addr = ibuf.ctypes.data
    for u in range(U):
        p = plan[u]
        if p[1] > 0 and _fmi_values(p[_FN], p[0], p[2], p[1], row_addr + 8 * p[3]) > 1:
            return _fail(loop_state, u, 0)
        n_oi, n_ob = p[4], p[6]
        if n_oi > 0 and _fmi_values(p[_FN + 2], p[0], p[5], n_oi, ib_addr + 4 * p[8]) > 1:
            return _fail(loop_state, u, 2)
        if n_ob > 0 and _fmi_values(p[_FN + 4], p[0], p[7], n_ob, ib_addr + 4 * (p[8] + n_oi)) > 1:
            return _fail(loop_state, u, 4)
        for j in range(n_oi + n_ob):
            block[row, p[9] + j] = ibuf[p[8] + j]
        for j in range(p[19], p[20]):
            block[row, moves[j, 1]] = block[row, moves[j, 0]]
    for u in range(U):
        p = plan[u]
        if p[10] > 0 and _fmi_values(p[_FN + 1], p[0], p[11], p[10], row_addr + 8 * p[12]) > 1:
            return _fail(loop_state, u, 1)
        n_ii, n_ib = p[13], p[15]
        if n_ii + n_ib > 0:
            changed = first
            for j in range(n_ii + n_ib):
                value = np.int32(block[row, p[18] + j])
                if ibuf[p[17] + j] != value:
                    ibuf[p[17] + j] = value
                    changed = True
            if changed:
                if n_ii > 0 and _fmi_values(p[_FN + 3], p[0], p[14], n_ii, ib_addr + 4 * p[17]) > 1:
                    return _fail(loop_state, u, 3)
                if n_ib > 0 and _fmi_values(p[_FN + 5], p[0], p[16], n_ib, ib_addr + 4 * (p[17] + n_ii)) > 1:
                    return _fail(loop_state, u, 5)
    return True


@njit(cache=True)
def run_steps(plan, block, ibuf, moves, loop_state, n_steps, t0, h, every):
    """Advance from communication point ``loop_state[0]`` until the block is full, ``every``
    steps are done (a multiple of it: the caller reports progress) or the run is over.

    Each point k exchanges the values (a row of ``block``), then, unless ``k = n_steps``,
    steps every instance over ``[t_k, t_k + h]`` with ``t_k = t0 + k h``.

    Parameters
    ----------
    plan : ndarray of int64, shape (U, PLAN_COLUMNS)
    block : ndarray of float64, shape (B, columns)
        The rows since the last flush; row ``loop_state[1]`` is the next one.
    ibuf : ndarray of int32
        Discrete outputs as read, discrete inputs as last set.
    moves : ndarray of int64, shape (n_moves, 2)
        Block columns: source, target.
    loop_state : ndarray of int64, shape (4,)
    n_steps, every : int
    t0, h : float

    Returns
    -------
    int
        1 when the run is over, 0 when paused (block full or progress due), −1 when
        an FMI call failed (``loop_state[3]`` says which).
    """
    B = block.shape[0]
    U = plan.shape[0]
    while True:
        k = loop_state[0]
        row = loop_state[1]
        if not _exchange(plan, block, ibuf, moves, row, k == 0, loop_state):
            return -1
        loop_state[1] = row + 1
        if k == n_steps:
            return 1
        t = t0 + k * h
        for u in range(U):
            if _fmi_do_step(plan[u, _FN + 6], plan[u, 0], t, h) > 1:
                _fail(loop_state, u, 6)
                return -1
        loop_state[0] = k + 1
        loop_state[2] = k + 1
        if loop_state[1] == B or (k + 1) % every == 0:
            return 0


def load_run_steps() -> None:
    """Compile :func:`run_steps` (or load it from numba's cache) on an empty plan: no FMI call."""
    run_steps(np.zeros((0, PLAN_COLUMNS), dtype=np.int64), np.zeros((1, 1)), np.zeros(1, dtype=np.int32),
              np.zeros((0, 2), dtype=np.int64), np.zeros(4, dtype=np.int64), 0, 0.0, 1.0, 1)
