"""The built FMUs (docs/design.md §7–§8), driven through fmpy: valid and honest modelDescriptions,
agreement with the offline engine, replay, state rollback, isolation, and errors."""

import re
import warnings
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.validation import validate_fmu

from syncobs import (AdaptiveSyncObserver, CompliantPlant, LateStampWarning, Measurement, OnsetGate,
                     ParameterRangeError, RejectedOnsetWarning, RigidPlant, SyncObserver, VibroImpactSystem, paper_2dof,
                     write_csv)
from syncobs.fmi.build import build_fmus, interface_markdown

from helpers import excitation_record, force_rates

ROOT = Path(__file__).resolve().parents[1]
H = 5e-5


def three_dof():
    """Three masses in a chain, force on the middle one, stops on masses 1 (left) and 3 (right)."""
    k = 2000.0
    return VibroImpactSystem(
        M=np.diag([0.5, 0.8, 0.6]), C=np.diag([0.5, 0.3, 0.4]),
        K=np.array([[2 * k, -k, 0.0], [-k, 2 * k, -k], [0.0, -k, 2 * k]]),
        B=np.array([[0.0], [1.0], [0.0]]),
        W=np.array([[1.0, 0.0], [0.0, 0.0], [0.0, -1.0]]), w=[1.5e-3, 1.0e-3], restitution=[0.3, 0.6],
        W_T=-np.eye(3), mu=[0.02, 0.03, 0.02], lambda_N=[0.5 * 9.81, 0.8 * 9.81, 0.6 * 9.81], name="three_dof",
    )


KINDS = ["pythonfmu", "native"]
"""The two kinds of FMU, built from one declaration: every test here runs against both (the pythonfmu kind,
about a second or two a test, in the slow lane)."""


@pytest.fixture(scope="session", params=[pytest.param(k, marks=pytest.mark.slow) if k == "pythonfmu" else k for k in KINDS])
def kind(request):
    return request.param


@pytest.fixture(scope="session")
def fmus(tmp_path_factory, kind):
    out = tmp_path_factory.mktemp(f"fmus_{kind}")
    paths = build_fmus(ROOT / "fmu_src", out, native=kind == "native")
    return {p.stem: p for p in paths}


@pytest.fixture(scope="session")
def fmus_3dof(tmp_path_factory, kind):
    out = tmp_path_factory.mktemp(f"fmus3_{kind}")
    model_file = out / "three_dof.toml"
    model_file.write_text(three_dof().to_toml())
    subprocess.run([sys.executable, str(ROOT / "build_fmu.py"), "--out", str(out), "--model", str(model_file),
                    "--only", "SyncObserver", "--only", "ImpactPlant"] + (["--native"] if kind == "native" else []),
                   check=True)
    return {"SyncObserver": out / "SyncObserver.fmu", "ImpactPlant": out / "ImpactPlant.fmu"}


# -- modelDescription ---------------------------------------------------------------

@pytest.mark.parametrize("name", ["SyncObserver", "ImpactPlant", "MeasurementReplay"])
def test_fmpy_validate_is_clean(fmus, name):
    assert validate_fmu(str(fmus[name])) == []


@pytest.mark.parametrize("name", ["SyncObserver", "ImpactPlant", "MeasurementReplay"])
def test_model_description_is_self_describing(fmus, name):
    md = read_model_description(str(fmus[name]))
    unit_names = {u.name for u in md.unitDefinitions}
    assert md.defaultExperiment is not None or name == "MeasurementReplay"
    assert md.coSimulation.canGetAndSetFMUstate and md.coSimulation.canSerializeFMUstate
    for v in md.modelVariables:
        assert v.description, v.name
        if v.type == "Real":
            assert v.unit in unit_names, v.name
        if v.causality in ("parameter", "input"):
            assert v.start is not None, v.name
        if v.type == "Boolean":
            assert v.variability in ("discrete", "fixed"), v.name
    outputs = [v for v in md.modelVariables if v.causality == "output"]
    assert len(md.initialUnknowns) == len(outputs)


def test_units_match_the_physics(fmus):
    md = read_model_description(str(fmus["SyncObserver"]))
    units = {v.name: v.unit for v in md.modelVariables}
    assert units["q[1]"] == "m" and units["u[2]"] == "m/s" and units["F[1]"] == "N"
    assert units["M[1,1]"] == "kg" and units["K[1,2]"] == "N/m" and units["C[2,2]"] == "N.s/m"
    assert units["h"] == "s" and units["g_pre[1]"] == "m"
    base = {u.name: u.baseUnit for u in md.unitDefinitions}
    assert (base["N"].kg, base["N"].m, base["N"].s) == (1, 1, -2)


@pytest.mark.parametrize("name", ["SyncObserver", "ImpactPlant", "MeasurementReplay", "AdaptiveSyncObserver"])
def test_the_outputs_are_the_ones_the_c_kind_declares(fmus, name, paper):
    """Every output field of the C kind's table (fmu_<kind>.c) declares its variables there, and those are the
    outputs of the FMU's modelDescription, in either kind (expanded here by the rule of so_fmu_field)."""
    from syncobs.fmi.instance import kind_fields, kind_output_fields
    from syncobs.fmi.interface import FMUS
    from syncobs.native.tables import theta_table

    kind = FMUS[name].kind
    declared = kind_output_fields(kind)
    assert [d[0] for d in declared] == [f for f, causality in kind_fields(kind).items() if causality == "output"]
    sizes = {"n": paper.n, "r": paper.r, "m": paper.m}
    expected = []
    for field, shape, type_, unit, text in declared:
        assert text and type_ in ("Real", "Integer", "Boolean"), field
        if shape == "theta":
            expected += [(f"{field}_{p.name}", type_, p.unit, text.replace("{theta}", p.name).replace(
                "{theta_description}", p.description)) for p in theta_table()]
        elif shape:
            expected += [(f"{field}[{i}]", type_, unit, text.replace("{i}", str(i))) for i in range(1, sizes[shape] + 1)]
        else:
            expected.append((field, type_, unit, text))
    md = read_model_description(str(fmus[name]))
    assert [(v.name, v.type, v.unit or "", v.description) for v in md.modelVariables if v.causality == "output"] \
        == expected


def test_interface_table_comes_from_the_model_description(fmus):
    table = interface_markdown(fmus["SyncObserver"])
    md = read_model_description(str(fmus["SyncObserver"]))
    for v in md.modelVariables:
        assert f"`{v.name}`" in table
    rows = [line for line in table.splitlines() if line.startswith("| `")]
    assert len(rows) == len(md.modelVariables)
    assert all(len(re.split(r"(?<!\\)\|", row)) == 8 for row in rows)  # a `|` in a description is escaped


def test_the_fmus_page_tables_are_the_generated_ones(fmus, kind):
    if kind != "pythonfmu":
        pytest.skip("one kind: the tables of both are the same")
    page = (ROOT / "docs" / "fmus.md").read_text(encoding="utf-8")
    for name in ("SyncObserver", "ImpactPlant", "MeasurementReplay", "AdaptiveSyncObserver"):
        assert interface_markdown(fmus[name]) in page, f"docs/fmus.md: run syncobs build-fmu --tables for {name}"


# -- agreement with the offline engine ------------------------------------------------

def _master_record(system, duration=1.0, seed=1):
    F = excitation_record(duration, H, seed)
    plant = RigidPlant(system, H).simulate(F, q0=np.r_[np.zeros(system.n - 1), 0.0], u0=None)
    return F, plant


def _run_observer_fmu(d, system, F, chi, q0, collisions=None, t_collision=None, **params):
    n, m = system.n, system.m
    rates = force_rates(F, H)
    d.initialize(**{f"q0[{i + 1}]": q0[i] for i in range(n)}, **params)
    names = [f"q[{i + 1}]" for i in range(n)] + [f"u[{i + 1}]" for i in range(n)]
    x = np.empty((F.shape[0], 2 * n))
    g_pre = np.empty((F.shape[0], m))
    impacts = np.empty((F.shape[0], m))
    for k in range(F.shape[0]):
        x[k] = d.get_many(names)
        g_pre[k] = d.get_many([f"g_pre[{i + 1}]" for i in range(m)])
        impacts[k] = d.get_many([f"impacts[{i + 1}]" for i in range(m)])
        if k == F.shape[0] - 1:
            break
        for j in range(system.r):
            d.set_value(f"F[{j + 1}]", F[k, j])
            d.set_value(f"F_rate[{j + 1}]", rates[k, j])
        for i in range(m):
            d.set_value(f"chi[{i + 1}]", chi[k, i])
            if collisions is not None:
                d.set_value(f"collisions[{i + 1}]", int(collisions[k, i]))
            if t_collision is not None:
                d.set_value(f"t_collision[{i + 1}]", t_collision[k, i])
        d.step(k * H, H)
    return x, g_pre, impacts


def test_observer_fmu_equals_offline_observer(fmus, driver, paper):
    F, plant = _master_record(paper)
    q0 = np.array([1e-3, -5e-4])
    offline = SyncObserver(paper, H).run(F, plant.chi, q0=q0)
    x, g_pre, impacts = _run_observer_fmu(driver(fmus["SyncObserver"]), paper, F.reshape(-1, 1), plant.chi, q0)
    assert offline.impacts[-1, 0] >= 3
    np.testing.assert_array_equal(x, offline.x)
    # the FMU reports a collision in the doStep that sees the rising edge: one sample after the offline record
    np.testing.assert_array_equal(impacts[1:], offline.impacts[:-1])
    np.testing.assert_array_equal(g_pre[1:], np.nan_to_num(offline.g_pre[:-1], nan=0.0))


@pytest.mark.parametrize("inputs", ["counter", "time"])
def test_observer_fmu_with_collision_inputs_equals_offline_observer(fmus, driver, paper, inputs):
    # the counter and the located impact times of a rigid plant: offline and through the FMU's inputs
    F, plant = _master_record(paper)
    q0 = np.array([1e-3, -5e-4])
    stamped = inputs == "time"
    t_collision = np.nan_to_num(plant.t_impact, nan=-1.0) if stamped else None
    offline = SyncObserver(paper, H, jump_tolerance=0.0 if stamped else None).run(
        F, plant.chi, q0=q0, collisions=plant.onsets, t_collision=t_collision)
    x, _, impacts = _run_observer_fmu(driver(fmus["SyncObserver"]), paper, F.reshape(-1, 1), plant.chi, q0,
                                      plant.onsets, t_collision, jump_tolerance_auto=not stamped)
    np.testing.assert_array_equal(x, offline.x)
    np.testing.assert_array_equal(impacts[1:], offline.impacts[:-1])
    assert offline.impacts[-1, 0] >= 3


@pytest.mark.parametrize("latency", [20, 3])
def test_observer_fmu_applies_late_stamps_within_its_latency_as_offline(fmus, driver, paper, latency):
    # the located plant's impact times, 5 samples late: within stamp_latency the FMU takes its samples again as the
    # offline observer does (the same causal record); beyond it both count the stamps in stamps_dropped
    F = excitation_record(1.0, H, 1)
    plant = RigidPlant(paper, H, locate_impacts=True).simulate(F, q0=[0.0, 1.5e-3], u0=[0.0, 0.1])
    stamps = np.nan_to_num(plant.t_impact, nan=-1.0)
    late = np.vstack([np.full((5, 1), -1.0), stamps[:-5]])
    q0 = np.array([1e-3, -5e-4])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", LateStampWarning)
        offline = SyncObserver(paper, H, jump_tolerance=0.0, stamp_latency=latency).run(
            F, plant.chi, q0=q0, collisions=plant.onsets, t_collision=late)
    d = driver(fmus["SyncObserver"])
    x, _, impacts = _run_observer_fmu(d, paper, F.reshape(-1, 1), plant.chi, q0, plant.onsets, late,
                                      jump_tolerance_auto=False, stamp_latency=latency)
    np.testing.assert_array_equal(x, offline.x)
    np.testing.assert_array_equal(impacts[1:], offline.impacts[:-1])
    dropped = int(d.get("stamps_dropped[1]"))
    assert dropped == offline.stamps_dropped[0] == (0 if latency == 20 else int(plant.onsets[-7, 0]))  # those taken
    assert plant.onsets[-1, 0] >= 3


def test_observer_fmu_gates_onsets_and_signals_synchronization_as_offline(fmus, driver, paper):
    # one-sample false onsets of chi where the rigid plant is more than 2 mm from its stop, past a warm-up of 2:
    # the FMU rejects the same onsets and raises synchronized at the same samples as the offline observer
    F, plant = _master_record(paper, duration=2.0)
    chi = plant.chi.astype(float)
    rises = np.flatnonzero(np.diff(chi[:, 0]) > 0) + 1
    far = np.flatnonzero((plant.g[:, 0] > 2e-3) & (np.arange(len(F)) > rises[3]))
    false = np.random.default_rng(3).choice(far, size=3, replace=False)
    chi[false, 0] = 1.0
    q0 = np.array([1e-3, -5e-4])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RejectedOnsetWarning)
        offline = SyncObserver(paper, H, onset_gate=OnsetGate(gate=6.0, warmup=2)).run(F, chi, q0=q0)
    assert offline.rejected[0] == 3 and offline.synchronized.any()
    d = driver(fmus["SyncObserver"])
    d.initialize(**{"q0[1]": q0[0], "q0[2]": q0[1]}, gate=6.0, gate_warmup=2)
    rates = force_rates(F.reshape(-1, 1), H)
    rejected, synchronized = np.empty(len(F)), np.empty(len(F))
    for k in range(len(F)):
        rejected[k], synchronized[k] = d.get_many(["rejected[1]", "synchronized"])
        if k == len(F) - 1:
            break
        d.set_value("F[1]", F[k])
        d.set_value("F_rate[1]", rates[k, 0])
        d.set_value("chi[1]", chi[k, 0])
        d.step(k * H, H)
    # the FMU reports in the doStep that sees the onset: one sample after the offline record
    counted = np.searchsorted(np.sort(offline.rejections["k"]), np.arange(len(F)), side="right")
    np.testing.assert_array_equal(rejected[1:], counted[:-1])
    np.testing.assert_array_equal(synchronized[1:], offline.synchronized[:-1])


@pytest.mark.parametrize("contact", ["rigid", "compliant"])
def test_plant_fmu_equals_offline_plant(fmus, driver, paper, contact):
    F = excitation_record(1.0, H, 2)
    q0 = [0.0, 1.5e-3]
    u0 = [0.0, 0.1]
    if contact == "rigid":
        offline = RigidPlant(paper, H).simulate(F, q0=q0, u0=u0)
        chi_ref = offline.chi
    else:
        offline = CompliantPlant(paper, H).simulate(F, q0=q0, u0=u0)
        chi_ref = (offline.g <= 0.0).astype(np.int8)
    d = driver(fmus["ImpactPlant"])
    d.initialize(**{"q0[2]": q0[1], "u0[2]": u0[1], "contact": contact})
    rates = force_rates(F, H)
    x = np.empty((F.size, 4))
    chi = np.empty((F.size, 1))
    counter, t_collision = np.empty((F.size, 1)), np.empty((F.size, 1))
    for k in range(F.size):
        x[k] = d.get_many(["q[1]", "q[2]", "u[1]", "u[2]"])
        chi[k] = d.get("chi[1]")
        counter[k], t_collision[k] = d.get("collisions[1]"), d.get("t_collision[1]")
        if k < F.size - 1:
            d.set_value("F[1]", F[k])
            d.set_value("F_rate[1]", rates[k, 0])
            d.step(k * H, H)
    assert chi_ref.sum() > 0
    np.testing.assert_array_equal(x, offline.x)
    np.testing.assert_array_equal(chi, chi_ref)
    # the collision outputs: the offline record's onsets and located impact times
    np.testing.assert_array_equal(counter, offline.onsets)
    np.testing.assert_array_equal(t_collision, np.nan_to_num(offline.t_impact, nan=-1.0))
    assert offline.onsets[-1, 0] > 0


def test_fmus_built_for_a_3dof_system_with_two_stops(fmus_3dof, driver):
    system = three_dof()
    md = read_model_description(str(fmus_3dof["SyncObserver"]))
    names = {v.name for v in md.modelVariables}
    assert {"q[3]", "u[3]", "chi[2]", "g_pre[2]", "M[3,3]", "W_T[3,3]", "mu[3]"} <= names
    assert "q[4]" not in names and "chi[3]" not in names
    F = 3.0 * np.sin(2 * np.pi * 9.0 * np.arange(8001) * H)[:, None]
    plant = RigidPlant(system, H).simulate(F)
    assert np.all(plant.impacts[-1] > 0), "both stops must be hit"
    # the plant FMU
    d = driver(fmus_3dof["ImpactPlant"], "plant3")
    d.initialize()
    rates = force_rates(F, H)
    x = np.empty((F.shape[0], 6))
    chi = np.empty((F.shape[0], 2))
    for k in range(F.shape[0]):
        x[k] = d.get_many([f"q[{i}]" for i in (1, 2, 3)] + [f"u[{i}]" for i in (1, 2, 3)])
        chi[k] = d.get_many(["chi[1]", "chi[2]"])
        if k < F.shape[0] - 1:
            d.set_value("F[1]", F[k, 0])
            d.set_value("F_rate[1]", rates[k, 0])
            d.step(k * H, H)
    np.testing.assert_array_equal(x, plant.x)
    np.testing.assert_array_equal(chi, plant.chi)
    # the observer FMU
    q0 = np.array([5e-4, 0.0, -5e-4])
    offline = SyncObserver(system, H).run(F, plant.chi, q0=q0)
    x, _, impacts = _run_observer_fmu(driver(fmus_3dof["SyncObserver"], "obs3"), system, F, plant.chi, q0)
    np.testing.assert_array_equal(x, offline.x)
    np.testing.assert_array_equal(impacts[1:], offline.impacts[:-1])


# -- replay ---------------------------------------------------------------------------

def _measurement(path, N=400):
    rng = np.random.default_rng(3)
    t = np.arange(N) * H
    chi = np.zeros((N, 1), dtype=np.int8)
    chi[100:120] = 1
    chi[250:251] = 1
    meas = Measurement(t=t, F=rng.normal(size=(N, 1)), chi=chi, q=rng.normal(size=(N, 2)), u=rng.normal(size=(N, 2)))
    write_csv(meas, path)
    return meas


def test_replay_reproduces_samples_and_chi_edges(fmus, driver, tmp_path):
    meas = _measurement(tmp_path / "m.csv")
    d = driver(fmus["MeasurementReplay"])
    d.initialize(file=str(tmp_path / "m.csv"))
    names = ["F[1]", "q[1]", "q[2]", "u[1]", "u[2]"]
    got = np.empty((len(meas), 5))
    chi = np.empty(len(meas))
    for k in range(len(meas)):
        got[k] = d.get_many(names)
        chi[k] = d.get("chi[1]")
        if k < len(meas) - 1:
            d.step(k * H, H)
    np.testing.assert_array_equal(got, np.hstack([meas.F, meas.q, meas.u]))
    np.testing.assert_array_equal(chi, meas.chi[:, 0])
    edges = np.flatnonzero(np.diff(chi) > 0) + 1
    np.testing.assert_array_equal(edges, [100, 250])


def test_replay_reads_a_syncobs_mcap_measurement(fmus, driver, tmp_path, kind):
    # the pythonfmu replay converts an MCAP measurement to its CSV; the native one (no Python) refuses it
    from syncobs.measurement import write_measurement
    meas = _measurement(tmp_path / "m.csv")
    write_measurement(meas, tmp_path / "m.mcap")
    d = driver(fmus["MeasurementReplay"])
    if kind == "native":
        with pytest.raises(FMICallException, match="status 3"):
            d.initialize(file=str(tmp_path / "m.mcap"))
        assert "the native replay reads the CSV of docs/design.md §8, not MCAP" in d.log_text()
        return
    d.initialize(file=str(tmp_path / "m.mcap"))
    got = []
    for k in range(len(meas)):
        got.append(d.get_many(["F[1]", "q[2]", "u[1]", "chi[1]"]))
        if k < len(meas) - 1:
            d.step(k * H, H)
    np.testing.assert_array_equal(np.array(got), np.column_stack([meas.F[:, 0], meas.q[:, 1], meas.u[:, 0],
                                                                  meas.chi[:, 0]]))


def test_replay_linear_interpolation_between_samples(fmus, driver, tmp_path):
    meas = _measurement(tmp_path / "m.csv")
    d = driver(fmus["MeasurementReplay"])
    d.initialize(file=str(tmp_path / "m.csv"), interpolation="linear")
    for k in range(200):
        d.step(k * H / 2, H / 2)
        t = (k + 1) * H / 2
        np.testing.assert_allclose(d.get("F[1]"), np.interp(t, meas.t, meas.F[:, 0]), rtol=0, atol=1e-12)
        assert d.get("chi[1]") == bool(meas.chi[int(np.floor(t / H + 1e-9)), 0])  # held


def test_replay_with_an_embedded_file(tmp_path, driver, kind):
    meas = _measurement(tmp_path / "m.csv", N=50)
    out = tmp_path / "fmus"
    subprocess.run([sys.executable, str(ROOT / "build_fmu.py"), "--out", str(out), "--data", str(tmp_path / "m.csv"),
                    "--only", "MeasurementReplay"] + (["--native"] if kind == "native" else []), check=True)
    (tmp_path / "m.csv").unlink()  # the FMU carries its own copy
    d = driver(out / "MeasurementReplay.fmu")
    d.initialize()
    d.step(0.0, 10 * H)
    assert d.get("q[2]") == meas.q[10, 1]


# -- state ----------------------------------------------------------------------------

def _run(d, F, chi, k0, k1, outputs):
    rows = []
    for k in range(k0, k1):
        d.set_value("F[1]", F[k])
        if chi is not None:
            d.set_value("chi[1]", chi[k])
        d.step(k * H, H)
        rows.append(d.get_many(outputs))
    return np.array(rows)


@pytest.mark.parametrize("name", ["SyncObserver", "ImpactPlant"])
def test_state_round_trip_and_serialization(fmus, driver, paper, name):
    F, plant = _master_record(paper, 0.5)
    chi = plant.chi[:, 0] if name == "SyncObserver" else None
    outputs = ["q[1]", "q[2]", "u[1]", "u[2]", "g[1]"] + (["g_pre[1]", "impacts[1]"] if chi is not None else
                                                          ["chi[1]"])
    d = driver(fmus[name])
    params = {"q0[1]": 1e-3} if chi is not None else {"q0[2]": 1.5e-3, "u0[2]": 0.1, "noise_q": 1e-6, "seed": 7}
    d.initialize(**params)
    _run(d, F, chi, 0, 2000, outputs)
    state = d.fmu.getFMUstate()
    blob = d.fmu.serializeFMUstate(state)
    first = _run(d, F, chi, 2000, 6000, outputs)
    d.fmu.setFMUstate(state)
    again = _run(d, F, chi, 2000, 6000, outputs)
    np.testing.assert_array_equal(first, again)
    state2 = d.fmu.deSerializeFMUstate(blob)
    d.fmu.setFMUstate(state2)
    third = _run(d, F, chi, 2000, 6000, outputs)
    np.testing.assert_array_equal(first, third)
    assert np.ptp(first[:, 1]) > 0  # it moved
    d.fmu.freeFMUstate(state)
    d.fmu.freeFMUstate(state2)


def test_reset_starts_over(fmus, driver, paper):
    F, plant = _master_record(paper, 0.2)
    d = driver(fmus["SyncObserver"])
    d.initialize(**{"q0[1]": 1e-3})
    first = _run(d, F, plant.chi[:, 0], 0, 1000, ["q[1]", "u[2]"])
    d.fmu.reset()
    d.initialize(**{"q0[1]": 1e-3})
    np.testing.assert_array_equal(_run(d, F, plant.chi[:, 0], 0, 1000, ["q[1]", "u[2]"]), first)


# -- isolation --------------------------------------------------------------------------

def test_two_observers_and_all_three_fmus_in_one_process(fmus, driver, paper, tmp_path):
    F, plant = _master_record(paper, 0.5)
    N = F.size
    ref_a = SyncObserver(paper, H, jump="K").run(F, plant.chi, q0=[1e-3, 0.0])
    ref_b = SyncObserver(paper, H, jump="none").run(F, plant.chi, q0=[-1e-3, 5e-4])
    write_csv(Measurement(t=plant.t, F=F[:, None], chi=plant.chi, q=plant.q, u=plant.u), tmp_path / "m.csv")
    a, b = driver(fmus["SyncObserver"], "a"), driver(fmus["SyncObserver"], "b")
    p, r = driver(fmus["ImpactPlant"], "p"), driver(fmus["MeasurementReplay"], "r")
    a.initialize(**{"q0[1]": 1e-3})
    b.initialize(**{"q0[1]": -1e-3, "q0[2]": 5e-4, "jump": "none"})
    p.initialize()
    r.initialize(file=str(tmp_path / "m.csv"))
    qa, qb, qp = np.empty((N, 2)), np.empty((N, 2)), np.empty((N, 2))
    for k in range(N):
        qa[k], qb[k] = a.get_many(["q[1]", "q[2]"]), b.get_many(["q[1]", "q[2]"])
        qp[k] = p.get_many(["q[1]", "q[2]"])
        if k == N - 1:
            break
        chi = r.get("chi[1]")
        force, rate = r.get("F[1]"), r.get("F_rate[1]")  # the replay's slope: F at the steps' midpoints
        for d in (a, b, p):
            d.set_value("F[1]", force)
            d.set_value("F_rate[1]", rate)
        for d in (a, b):
            d.set_value("chi[1]", chi)
        for d in (a, b, p, r):
            d.step(k * H, H)
    np.testing.assert_array_equal(qa, ref_a.q)
    np.testing.assert_array_equal(qb, ref_b.q)
    np.testing.assert_array_equal(qp, plant.q)


# -- errors -----------------------------------------------------------------------------

@pytest.mark.parametrize(
    "params, message",
    [
        ({"M[1,1]": -1.0}, "M must be positive definite"),
        ({"restitution[1]": 1.5}, r"restitution\[1\] = 1.5 is outside \[0, 1\]"),
        ({"h": 0.0}, "parameter h = 0.0 must be positive"),
    ],
)
def test_bad_parameters_give_an_error_status_with_message(fmus, driver, params, message):
    d = driver(fmus["SyncObserver"])
    with pytest.raises(FMICallException, match="fmi2ExitInitializationMode failed with status [34]"):
        d.initialize(**params)
    assert any(status >= 3 for status, _ in d.messages)
    import re
    assert re.search(message, d.log_text()), d.log_text()


@pytest.mark.parametrize("name", ["SyncObserver", "AdaptiveSyncObserver"])
def test_a_stamp_latency_beyond_its_bound_is_refused(fmus, driver, name):
    d = driver(fmus[name])
    with pytest.raises(FMICallException, match="fmi2ExitInitializationMode failed with status [34]"):
        d.initialize(stamp_latency=65)
    assert re.search(r"stamp_latency = 65 must be an integer in 0 \.\.\. 64 samples", d.log_text()), d.log_text()


@pytest.mark.parametrize("name, setting, value, offline, message", [
    ("SyncObserver", "gate_floor", -1.0, lambda: OnsetGate(floor=-1.0), "gate_floor = -1 must be >= 0 and finite"),
    ("SyncObserver", "gate_warmup", -3, lambda: OnsetGate(warmup=-3),
     "gate_warmup = -3 must be an integer >= 0 collisions"),
    ("SyncObserver", "sync_rejected", 1.5, lambda: OnsetGate(sync_rejected=1.5),
     r"sync_rejected = 1.5 must lie in \[0, 1\]"),
    ("AdaptiveSyncObserver", "forgetting", 1.5, lambda: AdaptiveSyncObserver(paper_2dof(), H, forgetting=1.5),
     r"forgetting = 1.5 must lie in \(0, 1\]"),
    ("AdaptiveSyncObserver", "misfit_window", 0, lambda: AdaptiveSyncObserver(paper_2dof(), H, misfit_window=0),
     r"misfit_window = 0 must be a whole number of collisions in \[1, 1e6\]"),
    ("AdaptiveSyncObserver", "gate", 0.0, lambda: AdaptiveSyncObserver(paper_2dof(), H, gate=0.0),
     r"gate = 0 must be positive \(inf: none rejected\)"),
])
def test_a_bad_setting_is_refused_with_the_cores_message_offline_and_by_the_fmus(fmus, driver, name, setting, value,
                                                                                 offline, message):
    """One check of the settings (so_check_settings): the Python class raises its message, the FMU (either kind)
    logs it with fmi2Error."""
    with pytest.raises(ParameterRangeError, match=f"^{message}$") as refused:
        offline()
    d = driver(fmus[name])
    with pytest.raises(FMICallException, match="fmi2ExitInitializationMode failed with status [34]"):
        d.initialize(**{setting: value})
    assert any(status >= 3 and str(refused.value) in text for status, text in d.messages), d.log_text()


@pytest.mark.parametrize("name, variable, value, message", [
    ("SyncObserver", "jump", 4, r"jump = 4 is not an item of its Enumeration: 1 \(K\), 2 \(M\), 3 \(none\)"),
    ("ImpactPlant", "contact", 0, r"contact = 0 is not an item of its Enumeration: 1 \(rigid\), 2 \(compliant\)"),
    ("MeasurementReplay", "interpolation", 3,
     r"interpolation = 3 is not an item of its Enumeration: 1 \(hold\), 2 \(linear\)"),
])
def test_an_enumeration_outside_its_items_is_refused_when_set(fmus, driver, name, variable, value, message):
    d = driver(fmus[name])
    d.fmu.setupExperiment(startTime=0.0)
    d.fmu.enterInitializationMode()
    with pytest.raises(FMICallException, match="fmi2SetInteger failed"):
        d.set_value(variable, value)
    import re
    assert re.search(message, d.log_text()), d.log_text()


@pytest.mark.parametrize("name", ["SyncObserver", "ImpactPlant", "MeasurementReplay"])
def test_variants_are_enumerations_with_their_items(fmus, name):
    md = read_model_description(str(fmus[name]))
    enums = [v for v in md.modelVariables if v.type == "Enumeration"]
    assert len(enums) == 1 and enums[0].causality == "parameter"
    names = [item.name for item in enums[0].declaredType.items]
    assert {"SyncObserver": ["K", "M", "none"], "ImpactPlant": ["rigid", "compliant"],
            "MeasurementReplay": ["hold", "linear"]}[name] == names
    assert [int(item.value) for item in enums[0].declaredType.items] == list(range(1, len(names) + 1))
    assert int(enums[0].start) == 1


def test_step_not_a_multiple_of_h(fmus, driver):
    d = driver(fmus["SyncObserver"])
    d.initialize()
    with pytest.raises(FMICallException, match="fmi2DoStep failed"):
        d.step(0.0, 3e-5)
    assert "is not a whole multiple of the internal step h = 5e-05 s" in d.log_text()


@pytest.mark.parametrize(
    "content, message",
    [
        (None, "no such file"),
        ("t,F,chi\n0,0,0\n5e-5,x,0\n", r"line 3, column 2 \(F\): 'x' is not a number"),
        ("t,F\n0,0\n", "line 1: missing column 'chi'"),
    ],
)
def test_replay_refuses_bad_files(fmus, driver, tmp_path, content, message):
    path = tmp_path / "data.csv"
    if content is not None:
        path.write_text(content)
    d = driver(fmus["MeasurementReplay"])
    with pytest.raises(FMICallException):
        d.initialize(file=str(path))
    import re
    assert re.search(message, d.log_text()), d.log_text()


def test_replay_refuses_to_step_past_the_data(fmus, driver, tmp_path):
    _measurement(tmp_path / "m.csv", N=20)
    d = driver(fmus["MeasurementReplay"])
    d.initialize(file=str(tmp_path / "m.csv"))
    d.step(0.0, 19 * H)
    with pytest.raises(FMICallException):
        d.step(19 * H, H)
    assert "goes past the end of the data (last sample at 0.00095 s)" in d.log_text()


def test_host_survives_errors_and_teardown(fmus, tmp_path):
    # in a child process: many FMU errors (bad parameters, bad files, a step past the data), each
    # instance freed, a garbage collection, then working FMUs — exit code 0 means no crash
    (tmp_path / "short.csv").write_text("t,F,chi\n0,0,0\n5e-5,0,0\n")
    code = (
        "import gc, sys; sys.path.insert(0, %r)\n"
        "from fmu_driver import Driver\n"
        "from fmpy.fmi1 import FMICallException\n"
        "obs, rep, short = %r, %r, %r\n"
        "for i in range(10):\n"
        "    for path, params in ((obs, {'M[1,1]': -1.0}), (rep, {'file': '/nonexistent.csv'})):\n"
        "        d = Driver(path, 'bad')\n"
        "        try:\n            d.initialize(**params)\n        except FMICallException:\n            pass\n"
        "        try:\n            d.close()\n        except FMICallException:\n            pass\n"
        "    d = Driver(rep, 'past'); d.initialize(file=short)\n"
        "    try:\n        d.step(0.0, 1e-3)\n    except FMICallException:\n        pass\n"
        "    d.close()\n"
        "    gc.collect()\n"
        "ok = Driver(obs, 'ok'); ok.initialize(); ok.step(0.0, 5e-5); ok.close()\n"
        "gc.collect()\n"
        "print('survived')\n"
    ) % (str(ROOT / "tests"), str(fmus["SyncObserver"]), str(fmus["MeasurementReplay"]), str(tmp_path / "short.csv"))
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    assert "survived" in out.stdout


@pytest.mark.parametrize("name", ["SyncObserver", "ImpactPlant"])
def test_a_hundred_failing_calls_of_each_kind_then_good_calls(fmus, kind, name):
    # in a child process (tests/bad_calls.py): NaN and inf inputs, a step of the wrong size or at the wrong
    # time, a fixed parameter after initialization, an output set, an unknown value reference, malformed
    # state bytes — a hundred times each — then a good step; exit code 0 means no crash
    out = subprocess.run([sys.executable, str(ROOT / "tests" / "bad_calls.py"), str(fmus[name])],
                         capture_output=True, text=True, timeout=600, cwd=ROOT / "tests")
    assert out.returncode == 0, out.stderr[-3000:]
    lines = dict(line.rsplit(": ", 1) for line in out.stdout.splitlines() if not line.startswith("after"))
    failing = {k: v for k, v in lines.items() if v.startswith("status")}
    assert len(failing) == 11
    # the native FMU: fmi2Error; pythonfmu's wrapper turns every exception into fmi2Fatal (docs/fmus.md)
    expected = "status 3" if kind == "native" else "status 4"
    for call, result in failing.items():
        assert result.startswith(expected), (call, result)
    after = [line for line in out.stdout.splitlines() if line.startswith("after: q[1] = ")]
    assert after and float(after[0].rsplit("= ", 1)[1]) != 0.0
    assert all(lines[f"logged: {m}"] == "True" for m in ("F[1] = nan is not finite", "M[1,1] is a fixed parameter",
                                                         "q[1] is an output and cannot be set"))


def test_building_after_running_a_pythonfmu_fmu_still_packs_the_wrapper_binaries(fmus, tmp_path, kind):
    # a pythonfmu FMU run first puts its own copy of pythonfmu (without binaries) first on sys.path
    if kind != "pythonfmu":
        pytest.skip("a pythonfmu matter")
    code = (
        "import sys, zipfile; sys.path.insert(0, %r)\n"
        "from fmu_driver import Driver\n"
        "d = Driver(%r, 'first'); d.initialize(); d.close()\n"
        "import pythonfmu\n"
        "assert 'resources' in pythonfmu.__file__, pythonfmu.__file__  # the FMU's copy was imported\n"
        "from pathlib import Path\n"
        "from syncobs.fmi.build import build_fmus\n"
        "fmu, = build_fmus(Path(%r), Path(%r), only=('SyncObserver',))\n"
        "names = zipfile.ZipFile(fmu).namelist()\n"
        "assert 'binaries/linux64/SyncObserver.so' in names, names\n"
        "d = Driver(fmu, 'second'); d.initialize(); d.step(0.0, 5e-5); d.close()\n"
        "print('ok')\n"
    ) % (str(ROOT / "tests"), str(fmus["ImpactPlant"]), str(ROOT / "fmu_src"), str(tmp_path))
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert done.returncode == 0 and "ok" in done.stdout, done.stderr[-3000:]


def test_adaptive_fmu_reports_why_the_model_at_the_adapted_theta_was_refused(fmus, driver):
    """θ̂ driven to a coupling that makes K indefinite (as in test_adaptive.py): doStep fails and the FMU logs
    the reason so_integrator_new gave (so_adaptive_error), not only that θ̂ was refused."""
    from syncobs.adaptive import PARAMETERS

    d = driver(fmus["AdaptiveSyncObserver"])
    prior = {f"prior_std_{name}": 3.0 if name == "coupling_stiffness" else 0.0 for name in PARAMETERS}
    d.initialize(warmup=0.0, gate=1e300, gap_noise=1e-9, noise_floor=1e-12, **prior)
    with pytest.raises(FMICallException):
        for k in range(4000):
            d.fmu.setReal([d.vr("F[1]")], [20.0 * np.sin(2.0 * np.pi * 30.0 * H * k)])
            d.fmu.setBoolean([d.vr("chi[1]")], [k % 200 == 0])
            d.step(k * H, H)
    assert re.search(r"the model at the adapted parameters was refused: K must be positive semidefinite; its "
                     r"smallest eigenvalue is -", d.log_text()), d.log_text()


def test_adaptive_fmu_equals_the_offline_adaptive_observer(fmus, driver, paper):
    """The AdaptiveSyncObserver FMU (the core's so_adaptive stepped per doStep) and the offline run of the
    same record (so_adaptive_run_record) agree bit for bit: the state, θ̂ and its σ; FMU state get/set
    takes the whole bank, P and σ_g back."""
    from syncobs.adaptive import PARAMETERS, AdaptiveSyncObserver

    F = excitation_record(3.0, H, 1)
    real = RigidPlant(paper.scaled(stiffness=1.03, stop_offset=1e-5), H).simulate(F)
    offline = AdaptiveSyncObserver(paper, H, warmup=0.5, misfit_window=2).run(F, real.chi)
    assert offline.g_pre.size >= 10 and np.any(offline.theta[-1] != offline.theta[0])
    d = driver(fmus["AdaptiveSyncObserver"])
    d.initialize(warmup=0.5, misfit_window=2)
    fmu = d.fmu
    vq = [d.vr(n) for n in ("q[1]", "q[2]", "u[1]", "u[2]")]
    vth = [d.vr(f"theta_{name}") for name in PARAMETERS]
    vsd = [d.vr(f"theta_std_{name}") for name in PARAMETERS]
    rates = force_rates(F.reshape(-1, 1), H)[:, 0]
    x = np.empty((F.shape[0], 4))
    saved = None
    for k in range(F.shape[0]):
        x[k] = fmu.getReal(vq)
        if k == F.shape[0] - 1:
            break
        if k == F.shape[0] // 2:
            saved = fmu.getFMUstate(), fmu.getReal(vth)
        fmu.setReal([d.vr("F[1]"), d.vr("F_rate[1]")], [F[k], rates[k]])
        fmu.setBoolean([d.vr("chi[1]")], [bool(real.chi[k, 0])])
        fmu.doStep(k * H, H)
    np.testing.assert_array_equal(x, offline.trajectory.x)
    adapted = [PARAMETERS.index(p) for p in offline.parameters]
    np.testing.assert_array_equal(np.array(fmu.getReal(vth))[adapted], offline.theta[-1])
    np.testing.assert_array_equal(np.array(fmu.getReal(vsd))[adapted], offline.theta_std[-1])
    assert fmu.getReal([vth[PARAMETERS.index("mass")], vsd[PARAMETERS.index("mass")]]) == [1.0, 0.0]  # held
    assert fmu.getReal([d.vr("misfit_statistic")]) == [offline.misfit_statistic[-1]] and offline.misfit_statistic[-1] > 0
    assert fmu.getBoolean([d.vr("model_misfit")]) == [offline.model_misfit]
    state, theta_half = saved
    fmu.setFMUstate(state)
    assert fmu.getReal(vth) == theta_half
    fmu.freeFMUstate(state)


@pytest.mark.parametrize("latency", [20, 3])
def test_adaptive_fmu_applies_late_stamps_within_its_latency_as_offline(fmus, driver, paper, latency):
    """The AdaptiveSyncObserver FMU's stamp_latency, as the SyncObserver's: the located plant's impact times 5
    samples late are applied within the bound (none dropped, the same record as the offline adaptive observer
    with that bound) and counted in stamps_dropped beyond it (every stamp)."""
    from syncobs.adaptive import AdaptiveSyncObserver

    F = excitation_record(1.0, H, 1)
    plant = RigidPlant(paper, H, locate_impacts=True).simulate(F, q0=[0.0, 1.5e-3], u0=[0.0, 0.1])
    stamps = np.nan_to_num(plant.t_impact, nan=-1.0)
    late = np.vstack([np.full((5, 1), -1.0), stamps[:-5]])
    settings = {"warmup": 0.2, "misfit_window": 2, "stamp_latency": latency}
    offline = AdaptiveSyncObserver(paper, H, **settings).run(F, plant.chi, collisions=plant.onsets, t_collision=late)
    unstamped = AdaptiveSyncObserver(paper, H, **settings).run(F, plant.chi, collisions=plant.onsets)
    d = driver(fmus["AdaptiveSyncObserver"])
    x, _, impacts = _run_observer_fmu(d, paper, F.reshape(-1, 1), plant.chi, np.zeros(2), plant.onsets, late,
                                      **settings)
    np.testing.assert_array_equal(x, offline.trajectory.x)
    np.testing.assert_array_equal(impacts[1:], offline.trajectory.impacts[:-1])
    dropped = int(d.get("stamps_dropped[1]"))
    stamped = int(plant.onsets[-7, 0])  # the stamps that reached the observer before its last step
    assert stamped >= 3
    if latency == 20:
        assert dropped == 0
        assert not np.array_equal(offline.trajectory.x, unstamped.trajectory.x)  # the stamps moved the impacts
    else:
        assert dropped == stamped
