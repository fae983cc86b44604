"""The master's compiled step loop (syncobs.cosim.loop) against scripted fake FMUs: ctypes
callbacks that record every FMI call, so the call order, the moves, the discrete inputs set
only on change and the failure report are checked call by call."""

import ctypes

import numpy as np

from syncobs.cosim import loop

VALUES = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.POINTER(ctypes.c_uint), ctypes.c_size_t,
                          ctypes.c_void_p)
DO_STEP = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.c_double, ctypes.c_double, ctypes.c_int)
DERIVATIVES = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.POINTER(ctypes.c_uint), ctypes.c_size_t,
                               ctypes.POINTER(ctypes.c_int), ctypes.POINTER(ctypes.c_double))
H = 0.5


class FakeFMU:
    """Component ``comp``: Real outputs ``k·10 + vr`` (its own step count k), Boolean output
    ``(k // 3) % 2``; Real input and Boolean input stored; doStep fails at step ``fail_at``."""

    def __init__(self, comp, calls, fail_at=None):
        self.comp, self.calls, self.fail_at = comp, calls, fail_at
        self.k = 0
        self.real_in, self.bool_in = None, None
        self.fns = [VALUES(self.get_real), VALUES(self.set_real), VALUES(self.unused), VALUES(self.unused),
                    VALUES(self.get_boolean), VALUES(self.set_boolean), DO_STEP(self.do_step),
                    DERIVATIVES(self.set_derivatives)]

    def get_real(self, c, vr, n, values):
        out = ctypes.cast(values, ctypes.POINTER(ctypes.c_double))
        for i in range(n):
            out[i] = self.k * 10 + vr[i]
        self.calls.append((self.comp, "getReal", [vr[i] for i in range(n)]))
        return 0

    def get_boolean(self, c, vr, n, values):
        out = ctypes.cast(values, ctypes.POINTER(ctypes.c_int))
        for i in range(n):
            out[i] = (self.k // 3) % 2
        self.calls.append((self.comp, "getBoolean", n))
        return 0

    def set_real(self, c, vr, n, values):
        self.real_in = [ctypes.cast(values, ctypes.POINTER(ctypes.c_double))[i] for i in range(n)]
        self.calls.append((self.comp, "setReal", self.real_in))
        return 0

    def set_boolean(self, c, vr, n, values):
        self.bool_in = [ctypes.cast(values, ctypes.POINTER(ctypes.c_int))[i] for i in range(n)]
        self.calls.append((self.comp, "setBoolean", self.bool_in))
        return 0

    def set_derivatives(self, c, vr, n, order, values):
        self.calls.append((self.comp, "setRealInputDerivatives", [(vr[i], order[i], values[i]) for i in range(n)]))
        return 0

    def unused(self, c, vr, n, values):
        raise AssertionError("an FMI function of a type the plan does not have was called")

    def do_step(self, c, t, h, no_prior):
        self.calls.append((self.comp, "doStep", t))
        if self.fail_at is not None and self.k == self.fail_at:
            return 3  # fmi2Error
        self.k += 1
        return 0

    def addresses(self):
        return [ctypes.cast(f, ctypes.c_void_p).value for f in self.fns]


def _plan(source, sink, vr_keep, slope=False):
    """source: Real outputs vr 1, 2 (cols 0, 1), Boolean output vr 3 (col 2);
    sink: Real output vr 7 (col 3), Real input vr 8 (col 4), Boolean input vr 9 (col 5).
    Connections source.vr1 → sink.vr8 and source.vr3 → sink.vr9; with ``slope``, source.vr2 handed
    to the sink as the derivative of vr 8."""
    def vr(*refs, dtype=np.uint32):
        a = np.array(refs, dtype=dtype)
        vr_keep.append(a)
        return a.ctypes.data

    cols = loop.columns()
    names = ["component", "n_out_real", "vr_out_real", "col_out_real", "n_out_int", "vr_out_int", "n_out_bool",
             "vr_out_bool", "ibuf_out", "col_out_discrete", "n_in_real", "vr_in_real", "col_in_real", "n_in_int",
             "vr_in_int", "n_in_bool", "vr_in_bool", "ibuf_in", "col_in_discrete", "moves_first", "moves_end"]
    rows = [[source.comp, 2, vr(1, 2), 0, 0, vr(0), 1, vr(3), 0, 2, 0, vr(0), 0, 0, vr(0), 0, vr(0), 1, 3, 0, 2],
            [sink.comp, 1, vr(7), 3, 0, vr(0), 0, vr(0), 1, 5, 1, vr(8), 4, 0, vr(0), 1, vr(9), 1, 5, 2, 2]]
    names += ["n_in_der", "vr_in_der", "col_in_der", "order_in_der", "buf_in_der"]
    rows[0] += [0, vr(0), vr(0, dtype=np.int64), vr(0, dtype=np.int32), vr(0.0, dtype=float)]
    rows[1] += [1 if slope else 0, vr(8), vr(1, dtype=np.int64), vr(1, dtype=np.int32), vr(0.0, dtype=float)]
    fmi2 = names + list(loop.CALL_NAMES)
    assert list(cols)[:len(fmi2)] == fmi2  # the FMI 3.0 columns come after the FMI 2.0 loop's
    assert set(loop.CALL_NAMES3) <= set(cols)
    plan = np.zeros((2, len(cols)), dtype=np.int64)
    for i, (row, fmu) in enumerate(zip(rows, (source, sink))):
        for name, value in zip(fmi2, row + fmu.addresses()):
            plan[i, cols[name]] = value
    moves = np.array([[0, 4], [2, 5]], dtype=np.int64)
    return plan, moves


def test_loop_exchanges_in_order_and_sets_discrete_inputs_only_on_change():
    calls = []
    source, sink = FakeFMU(1, calls), FakeFMU(2, calls)
    keep = []
    plan, moves = _plan(source, sink, keep)
    block = np.full((4, 6), np.nan)
    ibuf = np.zeros(2, dtype=np.int32)
    state = np.zeros(4, dtype=np.int64)
    n_steps = 7
    rows = []
    while True:
        status = loop.run_steps(plan, block, ibuf, moves, state, n_steps, 10.0, H, 1000)
        assert status >= 0
        rows.append(block[:state[1]].copy())
        state[1] = 0  # the caller's flush
        if status == 1:
            break
    rows = np.vstack(rows)
    assert rows.shape == (n_steps + 1, 6) and state[2] == n_steps and state[3] == 0
    k = np.arange(n_steps + 1)
    np.testing.assert_array_equal(rows[:, 0], 10 * k + 1)  # source's outputs at t_k
    np.testing.assert_array_equal(rows[:, 1], 10 * k + 2)
    np.testing.assert_array_equal(rows[:, 2], (k // 3) % 2)
    np.testing.assert_array_equal(rows[:, 3], 10 * k + 7)  # sink's output
    np.testing.assert_array_equal(rows[:, 4], rows[:, 0])  # moved in the same step
    np.testing.assert_array_equal(rows[:, 5], rows[:, 2])
    # per step: outputs in plan order, then inputs, then every doStep at t0 + k h
    step0 = [(1, "getReal", [1, 2]), (1, "getBoolean", 1), (2, "getReal", [7]), (2, "setReal", [1.0]),
             (2, "setBoolean", [0]), (1, "doStep", 10.0), (2, "doStep", 10.0)]
    assert calls[:7] == step0
    do_steps = [c for c in calls if c[1] == "doStep"]
    assert [c[2] for c in do_steps] == [10.0 + j * H for j in range(n_steps) for _ in (1, 2)]
    # the Boolean input is set at k = 0 and where the flag changes (k = 3, 6), nowhere else
    bool_sets = [i for i, c in enumerate(calls) if c[1] == "setBoolean"]
    assert len(bool_sets) == 3
    assert [c[2] for c in calls if c[1] == "setBoolean"] == [[0], [1], [0]]
    assert calls[-1] == (2, "setReal", [10.0 * n_steps + 1])  # the last point: exchange, no step


def test_loop_reports_the_failed_call_and_keeps_the_steps_done():
    calls = []
    source, sink = FakeFMU(1, calls), FakeFMU(2, calls, fail_at=5)
    keep = []
    plan, moves = _plan(source, sink, keep)
    block = np.zeros((100, 6))
    ibuf = np.zeros(2, dtype=np.int32)
    state = np.zeros(4, dtype=np.int64)
    assert loop.run_steps(plan, block, ibuf, moves, state, 50, 0.0, H, 1000) == -1
    assert loop.failed_call(state) == (1, "fmi2DoStep")
    assert state[2] == 5 and state[0] == 5  # five steps done; the sixth failed
    assert state[1] == 6  # rows t_0 … t_5 were exchanged
    assert calls[-1] == (2, "doStep", 5 * H)


def test_loop_hands_the_slopes_over_after_the_inputs_before_the_steps():
    calls = []
    source, sink = FakeFMU(1, calls), FakeFMU(2, calls)
    keep = []
    plan, moves = _plan(source, sink, keep, slope=True)
    block = np.zeros((100, 6))
    state = np.zeros(4, dtype=np.int64)
    n_steps = 5
    assert loop.run_steps(plan, block, np.zeros(2, dtype=np.int32), moves, state, n_steps, 0.0, H, 1000) == 1
    handed = [c for c in calls if c[1] == "setRealInputDerivatives"]
    assert [c[0] for c in handed] == [2] * (n_steps + 1)  # the sink only, at every point
    assert [c[2] for c in handed] == [[(8, 1, 10.0 * k + 2)] for k in range(n_steps + 1)]  # source's vr 2 at t_k
    step0 = [c[1] for c in calls[:8]]
    assert step0 == ["getReal", "getBoolean", "getReal", "setReal", "setRealInputDerivatives", "setBoolean",
                     "doStep", "doStep"]
