"""Every public entry point that hands arrays to the native core checks them first (issue 20): a wrong
shape, an element type without a lossless conversion, an empty record, a NaN where one is refused, an
array written in place that is not already the core's (non-contiguous, another type) is refused with a
ValueError whose message starts with the argument's name, and the process goes on; an input that is
only laid out differently (a strided view) gives the result of its contiguous copy.

The tests that would reach the core with a bad array on unchecked code (the property tests and the
regressions) run in a child pytest (:func:`test_crash_prone_cases_survive_in_a_child_process`): a crash
there (a segfault, a heap abort) fails that test with the child's output instead of ending this process.
"""

from __future__ import annotations

import ctypes
import dataclasses
import math
import os
import re
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from syncobs import (AdaptiveSyncObserver, CompliantPlant, MoreauJean, NativeArrayError, RigidPlant, SensorModel,
                     ShapeError, SyncObserver, VibroImpactSystem, metrics, native, paper_2dof)
from syncobs._checks import as_native
from syncobs.sensors import highpass, inverse_highpass

CHILD = os.environ.get("SYNCOBS_BOUNDARY_CHILD") == "1"
crash_prone = pytest.mark.skipif(not CHILD, reason="run in a child process by "
                                                   "test_crash_prone_cases_survive_in_a_child_process")
H = 5e-5
N = 8


@pytest.mark.slow
def test_crash_prone_cases_survive_in_a_child_process(tmp_path):
    if CHILD:
        pytest.skip("this is the child")
    env = dict(os.environ, SYNCOBS_BOUNDARY_CHILD="1", HYPOTHESIS_STORAGE_DIRECTORY=str(tmp_path / "hypothesis"))
    proc = subprocess.run([sys.executable, "-X", "faulthandler", "-m", "pytest", __file__, "-q", "-p",
                           "no:cacheprovider", "-rfE", "--no-header"], env=env, capture_output=True, text=True,
                          cwd=Path(__file__).parent, timeout=1200)
    tail = proc.stdout[-6000:] + "\n--- stderr (faulthandler names the test that crashed) ---\n" + proc.stderr[:4000]
    assert proc.returncode == 0, f"the child pytest ended with status {proc.returncode}:\n{tail}"
    summary = proc.stdout.strip().splitlines()[-1]
    assert re.match(r"\d+ passed, 1 skipped in ", summary), tail   # only this test is skipped in the child


# ---------------------------------------------------------------------------- regressions

@crash_prone
def test_run_refuses_chi_shorter_than_F():
    mj = MoreauJean(paper_2dof(), H, mode="switched")
    with pytest.raises(ShapeError, match=r"^chi has 10 samples, expected 1000$"):
        mj.run(mj.new_state(), np.zeros((1000, 1)), np.zeros((10, 1)))   # read past chi's end, unchecked


@crash_prone
def test_run_refuses_a_short_state():
    mj = MoreauJean(paper_2dof(), H, mode="switched")
    size = mj.new_state().size
    with pytest.raises(ShapeError, match=rf"^state has shape \(3,\), expected \({size},\)$"):
        mj.run(mj.new_state()[:3].copy(), np.zeros((1000, 1)), np.zeros((1000, 1)))  # heap corrupted, unchecked


@crash_prone
def test_run_refuses_a_state_it_could_not_advance_in_place():
    mj = MoreauJean(paper_2dof(), H, mode="switched")
    with pytest.raises(NativeArrayError, match=r"^state is written in place: it must be a C-contiguous, writeable "
                                               r"float64 array, got a float32 array"):
        mj.run(mj.new_state().astype(np.float32), np.zeros((5, 1)), np.zeros((5, 1)))


# ---------------------------------------------------------------------------- pointer() and the helper

def test_pointer_refuses_what_the_core_would_misread():
    a = np.zeros((4, 3))
    with pytest.raises(NativeArrayError, match=r"^q passed to the native core \(shape \(4, 2\)\) is not C-contiguous"):
        native.pointer(a[:, :2], name="q")
    with pytest.raises(NativeArrayError, match=r"^an array passed to the native core holds float32, where it reads "
                                               r"float64$"):
        native.pointer(a.astype(np.float32))
    with pytest.raises(NativeArrayError, match=r"holds float64, where it reads int32$"):
        native.pointer(a, ctypes.c_int32)
    with pytest.raises(NativeArrayError, match=r"is a list, not a numpy array$"):
        native.pointer([0.0, 1.0])
    p = native.pointer(a)
    p[5] = 7.0
    assert a[1, 2] == 7.0   # what it passes is the array's own memory


def test_as_native_converts_only_losslessly():
    assert as_native("x", [1, 2], ("N",)).dtype == np.float64      # int → float: exact
    assert as_native("x", np.array([True]), ("N",))[0] == 1.0
    assert as_native("k", np.array([3], np.int64), ("N",), np.int32).dtype == np.int32   # integers that fit
    with pytest.raises(NativeArrayError, match=r"^k has element type int64, which does not convert losslessly to "
                                               r"int32"):
        as_native("k", np.array([2 ** 40]), ("N",), np.int32)
    with pytest.raises(NativeArrayError, match=r"^k has element type float64"):
        as_native("k", np.array([0.5]), ("N",), np.int32)
    with pytest.raises(NativeArrayError, match=r"^x has element type complex128"):
        as_native("x", np.array([1.0 + 0.0j]), ("N",))   # was cast with a warning, the imaginary part dropped
    with pytest.raises(ShapeError, match=r"^x is not an array of numbers"):
        as_native("x", [[1.0], [1.0, 2.0]], ("N", 1))
    with pytest.raises(ShapeError, match=r"^x has shape \(2, 3\), expected \(N, 2\)$"):
        as_native("x", np.zeros((2, 3)), ("N", 2))
    with pytest.raises(ShapeError, match=r"^x is empty"):
        as_native("x", np.zeros((0, 2)), ("N", 2))
    with pytest.raises(ShapeError, match=r"^x has shape \(2, 0\): its axis 1 \(n\) is empty$"):
        as_native("x", np.zeros((2, 0)), ("N", "n"))
    with pytest.raises(ShapeError, match=r"^x has a non-finite value at sample 1$"):
        as_native("x", [[0.0, 0.0], [0.0, np.inf]], ("N", 2), finite=True)
    strided = np.arange(12.0).reshape(3, 4)[:, ::2]
    assert np.array_equal(as_native("x", strided, ("N", 2)), strided)   # a strided input is copied


def test_t_collision_without_collisions_is_refused_not_ignored():
    obs = SyncObserver(paper_2dof(), H)
    with pytest.raises(ShapeError, match=r"^t_collision was given without collisions"):
        obs.run(np.zeros(5), np.zeros(5), t_collision=np.full(5, -1.0))


# ---------------------------------------------------------------------------- the property tests

def _system() -> VibroImpactSystem:
    """Three masses, two forces, two stops: n, r and m all differ, so no width passes for another."""
    k = 2000.0
    return VibroImpactSystem(
        M=np.diag([0.5, 0.8, 0.6]), C=np.diag([0.5, 0.3, 0.4]),
        K=np.array([[2 * k, -k, 0.0], [-k, 2 * k, -k], [0.0, -k, 2 * k]]),
        B=np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]),
        W=np.array([[1.0, 0.0], [0.0, 0.0], [0.0, -1.0]]), w=[1.5e-3, 1.0e-3], restitution=[0.3, 0.6],
        W_T=-np.eye(3), mu=[0.02, 0.03, 0.02], lambda_N=[0.5 * 9.81, 0.8 * 9.81, 0.6 * 9.81], name="three")


@dataclasses.dataclass(frozen=True)
class Arg:
    """How an entry point takes one argument.

    kind: "samples" (N, w), also (N,) when w is 1; "free": (N, w) for any w ≥ 1, or (N,); "vector": any
    shape of ``size`` entries; "exact": that shape only; "rows": any shape of one or more axes, none
    empty; "work": 1-D, at least ``size`` entries. ``in_place``:
    the core writes into it; ``nan``: a NaN in it is refused; ``reference``: other arguments' shapes are
    taken from it, so a message may name one of those instead; ``any_length``: "samples" of any N ≥ 1
    (nothing else fixes N).
    """

    kind: str
    size: int = 0
    in_place: bool = False
    nan: bool = False
    reference: bool = False
    any_length: bool = False

    def accepts(self, valid: np.ndarray, shape: tuple[int, ...]) -> bool:
        if self.kind == "vector":
            return math.prod(shape) == self.size
        if self.kind == "work":
            return len(shape) == 1 and shape[0] >= self.size
        if self.kind == "rows":
            return len(shape) >= 1 and min(shape) >= 1
        if self.kind == "free":
            return shape == valid.shape[:1] or (len(shape) == 2 and shape[0] == valid.shape[0] and shape[1] >= 1)
        if self.any_length and len(shape) >= 1 and shape[0] >= 1:
            shape = valid.shape[:1] + shape[1:]
        if self.kind == "samples" and valid.shape[1] == 1 and shape == valid.shape[:1]:
            return True
        return shape == valid.shape


@dataclasses.dataclass(frozen=True)
class Entry:
    """A public entry point: fresh valid arguments, the call, and how it takes each array."""

    make: object
    call: object
    args: dict


def _entries() -> dict[str, Entry]:
    S = _system()
    n, r, m = S.n, S.r, S.m
    rng = np.random.default_rng(1)
    F = rng.normal(size=(N, r))
    chi = (rng.uniform(size=(N, m)) > 0.5).astype(float)
    counts = np.cumsum(chi, axis=0)
    tc = np.where(counts > 0, np.arange(N)[:, None] * H - 0.3 * H, -1.0)
    q, u = 1e-3 * rng.normal(size=(N, n)), 1e-2 * rng.normal(size=(N, n))
    q_hat, u_hat = q + 1e-4 * rng.normal(size=(N, n)), u + 1e-3 * rng.normal(size=(N, n))
    q0 = np.array([1e-4, 0.0, -1e-4])
    switched, compliant = MoreauJean(S, H, mode="switched"), MoreauJean(S, H, mode="compliant", substeps=4)
    size = switched.new_state().size
    work = switched.new_work().size
    plant = RigidPlant(S, H).simulate(F, q0=q0)
    observer, adaptive = SyncObserver(S, H), AdaptiveSyncObserver(S, H)
    G = np.array([[2.0, 0.5], [0.5, 1.0]])

    def samples(w, **kw):
        return Arg("samples", w, **kw)

    def advance(state, work, F, chi, Fdot=None, counts=None, stamps=None):
        switched.advance(state, F, chi, work, 3, Fdot, counts, stamps)
        return state

    def measure(t, q, u, g, F, onsets, t_impact):
        real = dataclasses.replace(plant, t=t, q=q, u=u, g=g, F=F, onsets=onsets, t_impact=t_impact)
        return SensorModel(noise_q=1e-6, noise_F=0.1, chi_delay=2 * H, force_highpass=0.5).measure(real)

    def box_lcp(G, y0, lo, hi, P):
        sweeps = native.solve_box_lcp(G, y0, lo, hi, P, 1e-12, 1.0, 100)
        return sweeps, P

    def csv(t, F, chi, q, u, collisions, t_collision):
        with tempfile.TemporaryDirectory() as tmp:
            path = Path(tmp) / "m.csv"
            native.csv_write(path, t, F, chi, q, u, collisions, t_collision)
            return path.read_bytes()

    def estimates(q_hat, u_hat, q, u):
        return metrics.summarize_estimates(S, {"a": (q_hat, u_hat)}, q, u)

    record = dict(F=F, chi=chi, q0=q0, u0=np.zeros(n), collisions=counts, t_collision=tc)
    record_args = dict(F=samples(r, nan=True, reference=True), chi=samples(m, nan=True), q0=Arg("vector", n, nan=True),
                       u0=Arg("vector", n, nan=True), collisions=samples(m, nan=True), t_collision=samples(m))
    plant_args = dict(F=samples(r, nan=True, any_length=True), q0=Arg("vector", n, nan=True),
                      u0=Arg("vector", n, nan=True))
    pair = dict(q_hat=q_hat, u_hat=u_hat, q=q, u=u)
    pair_args = dict(q_hat=samples(n, nan=True), u_hat=samples(n, nan=True), q=samples(n, nan=True, reference=True),
                     u=samples(n, nan=True))
    state_arg = Arg("exact", size, in_place=True)
    return {
        "MoreauJean.run (switched)": Entry(
            lambda: dict(state=switched.new_state(q0), F=F, chi=chi, Fdot=0.1 * F, counts=counts, t_collision=tc),
            lambda a: (switched.run(**a), a["state"]),
            dict(state=state_arg, F=samples(r, nan=True, reference=True), chi=samples(m, nan=True),
                 Fdot=samples(r, nan=True), counts=samples(m, nan=True), t_collision=samples(m))),
        "MoreauJean.run (compliant)": Entry(
            lambda: dict(state=compliant.new_state(q0), F=F, chi=np.zeros((N, m))),
            lambda a: (compliant.run(**a), a["state"]),
            dict(state=Arg("exact", compliant.new_state().size, in_place=True),
                 F=samples(r, nan=True, reference=True), chi=samples(m, nan=True))),
        "MoreauJean.advance": Entry(
            lambda: dict(state=switched.new_state(q0), work=switched.new_work(), F=F[0], chi=chi[1],
                         Fdot=0.1 * F[0], counts=counts[1], stamps=np.full(m, np.nan)),
            lambda a: advance(**a),
            dict(state=state_arg, work=Arg("work", work, in_place=True), F=Arg("exact", nan=True),
                 chi=Arg("exact", nan=True), Fdot=Arg("exact"), counts=Arg("exact"), stamps=Arg("exact"))),
        "MoreauJean.new_state": Entry(lambda: dict(q0=q0, u0=np.ones(n)), lambda a: switched.new_state(**a),
                                      dict(q0=Arg("vector", n, nan=True), u0=Arg("vector", n, nan=True))),
        "MoreauJean.project": Entry(lambda: dict(q=q0), lambda a: switched.project(a["q"], [0, 1]),
                                    dict(q=Arg("vector", n, nan=True))),
        "MoreauJean.simulate": Entry(lambda: dict(record), lambda a: switched.simulate(**a), record_args),
        "SyncObserver.run": Entry(lambda: dict(record), lambda a: observer.run(**a), record_args),
        "AdaptiveSyncObserver.run": Entry(lambda: dict(record), lambda a: adaptive.run(**a), record_args),
        "RigidPlant.simulate": Entry(lambda: dict(F=F, q0=q0, u0=np.zeros(n)),
                                     lambda a: RigidPlant(S, H).simulate(**a), plant_args),
        "CompliantPlant.simulate": Entry(lambda: dict(F=F, q0=q0, u0=np.zeros(n)),
                                         lambda a: CompliantPlant(S, H, substeps=4).simulate(**a), plant_args),
        "paper_errors": Entry(lambda: dict(pair), lambda a: metrics.paper_errors(**a), pair_args),
        "euclidean_errors": Entry(lambda: dict(pair), lambda a: metrics.euclidean_errors(**a), pair_args),
        "peaking_free_error": Entry(lambda: dict(pair, u_reset=u), lambda a: metrics.peaking_free_error(S, **a),
                                    dict(pair_args, u_reset=Arg("exact"))),
        "summarize": Entry(lambda: dict(pair, d=np.ones(N)), lambda a: metrics.summarize(S, **a),
                           dict(pair_args, d=Arg("exact"))),
        "summarize_estimates": Entry(lambda: dict(pair), lambda a: estimates(**a), pair_args),
        "energy_norm": Entry(lambda: dict(dq=q, du=u), lambda a: metrics.energy_norm(S, **a),
                             dict(dq=samples(n, reference=True), du=samples(n))),
        "reset_map": Entry(lambda: dict(q=q, u=u), lambda a: metrics.reset_map(S, **a),
                           dict(q=samples(n, reference=True), u=samples(n))),
        "SensorModel.measure": Entry(
            lambda: dict(t=plant.t, q=plant.q, u=plant.u, g=plant.g, F=plant.F, onsets=plant.onsets,
                         t_impact=plant.t_impact),
            lambda a: measure(**a),
            {"real.t": Arg("exact", reference=True), "real.q": samples(n, reference=True), "real.u": samples(n),
             "real.g": samples(m, reference=True), "real.F": Arg("free"), "real.onsets": samples(m),
             "real.t_impact": samples(m)}),
        "highpass": Entry(lambda: dict(x=F), lambda a: highpass(a["x"], 0.5, H), dict(x=Arg("rows"))),
        "inverse_highpass": Entry(lambda: dict(x=F), lambda a: inverse_highpass(a["x"], 0.5, H),
                                  dict(x=Arg("rows"))),
        "solve_box_lcp": Entry(
            lambda: dict(G=G, y0=np.array([-1.0, 0.5]), lo=np.zeros(2), hi=np.full(2, np.inf), P=np.zeros(2)),
            lambda a: box_lcp(**a),
            dict(G=Arg("exact"), y0=Arg("exact", reference=True), lo=Arg("exact"), hi=Arg("exact"),
                 P=Arg("exact", in_place=True))),
        "csv_write": Entry(
            lambda: dict(t=np.arange(N) * H, F=F, chi=chi, q=q, u=u, collisions=counts, t_collision=tc),
            lambda a: csv(**a),
            dict(t=Arg("exact", reference=True), F=Arg("free"), chi=samples(m, reference=True),
                 q=samples(n, reference=True), u=samples(n), collisions=samples(m), t_collision=samples(m))),
    }


ENTRIES = _entries() if CHILD else {}
NAMES = [
    "MoreauJean.run (switched)", "MoreauJean.run (compliant)", "MoreauJean.advance", "MoreauJean.new_state",
    "MoreauJean.project", "MoreauJean.simulate", "SyncObserver.run", "AdaptiveSyncObserver.run",
    "RigidPlant.simulate", "CompliantPlant.simulate", "paper_errors", "euclidean_errors", "peaking_free_error",
    "summarize", "summarize_estimates", "energy_norm", "reset_map", "SensorModel.measure", "highpass",
    "inverse_highpass", "solve_box_lcp", "csv_write"]
"""The entry points (the keys of :func:`_entries`, built in the child only)."""


def _key(name: str) -> str:
    """The argument as an entry point's keyword (``real.q`` of measure is its ``q``)."""
    return name.split(".")[-1]


def _same(a, b) -> bool:
    """Equal results: arrays bit for bit (NaN equal to NaN), dataclasses and containers field by field."""
    if dataclasses.is_dataclass(a) and not isinstance(a, type):
        return type(a) is type(b) and all(_same(getattr(a, f.name), getattr(b, f.name))
                                          for f in dataclasses.fields(a))
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, (tuple, list)):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    if isinstance(a, np.ndarray):
        if a.dtype.names:
            return a.shape == b.shape and all(_same(a[k], b[k]) for k in a.dtype.names)
        return (a.shape == b.shape and a.dtype == b.dtype
                and np.array_equal(a, b, equal_nan=a.dtype.kind in "fc"))
    if isinstance(a, float):
        return a == b or (math.isnan(a) and math.isnan(b))
    return a == b


def _strided(valid: np.ndarray) -> np.ndarray:
    """The same values in a non-contiguous view (every other element of a larger array)."""
    big = np.zeros(tuple(2 * s for s in valid.shape), dtype=valid.dtype)
    view = big[tuple(slice(None, None, 2) for _ in valid.shape)]
    view[...] = valid
    assert not view.flags.c_contiguous or valid.size <= 1
    return view


def _refused_shape(arg: Arg, valid: np.ndarray) -> tuple[int, ...]:
    """A shape the argument refuses."""
    if arg.kind == "vector":
        return (arg.size + 1,)
    if arg.kind == "rows":
        return ()
    return valid.shape + (1,)


@st.composite
def _spoiled(draw, entry: Entry):
    """(argument, its spoiled value, "refused" or "same") for one argument of an entry point."""
    name = draw(st.sampled_from(sorted(entry.args)))
    arg = entry.args[name]
    valid = np.asarray(entry.make()[_key(name)])
    how = draw(st.sampled_from(["short", "long", "shape", "empty", "dtype", "strided"] + (["nan"] if arg.nan else [])))
    if how in ("short", "long", "shape", "empty"):
        if how == "empty":
            shape = (0,) + valid.shape[1:]
        elif how in ("short", "long"):   # one axis shorter or longer
            axis = draw(st.integers(0, valid.ndim - 1))
            dim = valid.shape[axis]
            new = draw(st.integers(0, dim - 1) if how == "short" else st.integers(dim + 1, dim + 3))
            shape = valid.shape[:axis] + (new,) + valid.shape[axis + 1:]
        else:
            ndim = draw(st.integers(0, 3))
            top = max(valid.shape + (2,)) + 3
            shape = tuple(draw(st.lists(st.integers(0, top), min_size=ndim, max_size=ndim)))
            if math.prod(shape) > 4 * valid.size + 64:   # bounded memory: only the first axis long
                shape = shape[:1] + tuple(min(s, 3) for s in shape[1:])
        if arg.accepts(valid, shape):
            shape = _refused_shape(arg, valid)
        return name, np.resize(valid, shape), "refused"
    if how == "dtype":
        lossy = [np.complex128, np.str_, object]
        if arg.in_place or valid.dtype.kind in "iu":
            lossy += [np.float32 if valid.dtype.kind == "f" else np.float64]
        return name, valid.astype(draw(st.sampled_from(lossy))), "refused"
    if how == "nan":
        bad = valid.astype(float).copy()
        bad.flat[draw(st.integers(0, bad.size - 1))] = draw(st.sampled_from([np.nan, np.inf, -np.inf]))
        return name, bad, "refused"
    if valid.size <= 1:
        return name, np.resize(valid, _refused_shape(arg, valid)), "refused"
    return name, _strided(valid), "refused" if arg.in_place else "same"


_BASELINES: dict[str, object] = {}


@crash_prone
@pytest.mark.parametrize("entry_name", NAMES)
@settings(max_examples=60, deadline=None, database=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.data())
def test_spoiled_arrays_are_refused_by_name_or_change_nothing(entry_name, data):
    entry = ENTRIES[entry_name]
    name, value, expect = data.draw(_spoiled(entry))
    args = entry.make()
    args[_key(name)] = value
    if expect == "same":
        if entry_name not in _BASELINES:
            _BASELINES[entry_name] = entry.call(entry.make())
        assert _same(entry.call(args), _BASELINES[entry_name])
        return
    with pytest.raises(ValueError) as info:
        entry.call(args)
    message = str(info.value)
    allowed = set(entry.args) if entry.args[name].reference else {name}
    first = re.match(r"[\w.]+", message)
    assert first and first.group(0).rstrip(".") in allowed, (name, message)


@crash_prone
def test_every_entry_point_runs_with_its_valid_arguments():
    assert sorted(ENTRIES) == sorted(NAMES)
    for entry in ENTRIES.values():
        entry.call(entry.make())
