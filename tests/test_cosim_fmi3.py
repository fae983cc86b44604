"""``syncobs run`` over the FMI 3.0 FMUs (a scenario's ``fmi = 3``): the scenario key, and the runs against the
same scenarios run with the FMI 2.0 FMUs. Where the interfaces coincide (the communication step is the FMUs'
internal step) the FMI 3.0 master, which hands the collisions over through the clocks in event mode, must give
the FMI 2.0 master's time-stamp path bit for bit: the observer gets each collision, with its located time, at
the communication point after it, as the FMI 2.0 observer reads its counter and stamp there."""

import math
from pathlib import Path

import numpy as np
import pytest

from syncobs.cosim import fmi3, load_scenario, run_scenario
from syncobs.cosim.fmi3 import Element
from syncobs.cosim.scenario import parse_scenario
from syncobs.exceptions import ScenarioError
from syncobs.mcaplog import read_run
from syncobs.report.table import run_summaries

ROOT = Path(__file__).resolve().parents[1]
STOP = 8.0
"""Seconds of the twin: 38 collisions of the paper's system (its excitation depends on the duration)."""


def _doc(**changes):
    doc = {"step": 1e-3, "stop": 0.01, "native": True, "instances": {"plant": {"fmu": "ImpactPlant"}}}
    doc.update(changes)
    return doc


def test_fmi_defaults_to_2_and_takes_3():
    assert parse_scenario(_doc()).fmi == 2 and parse_scenario(_doc()).fmi_version == "2.0"
    assert parse_scenario(_doc(fmi=3)).fmi_version == "3.0"
    assert parse_scenario(_doc()).with_fmi(3).fmi == 3


@pytest.mark.parametrize("value", [1, 4, "3", 3.0, True])
def test_another_fmi_value_is_refused_with_the_versions(value):
    with pytest.raises(ScenarioError, match=r"fmi: the FMI version the master runs: 2 or 3, got "):
        parse_scenario(_doc(fmi=value))


def test_fmi_3_refuses_our_fmus_of_the_pythonfmu_kind():
    with pytest.raises(ScenarioError, match=r"instances\.plant\.fmu: fmi = 3: our FMI 3\.0 FMUs are of the native"):
        parse_scenario(_doc(fmi=3, native=False))


def _in(folder: Path, scenario, name: str = "m.csv", **changes):
    """The scenario with its twin measurement, with its counter and stamps, written into ``folder`` and
    ``changes``."""
    import dataclasses

    from syncobs.cosim.scenario import Measurement

    measurement = Measurement("twin", folder / name, scenario.measurement.twin)
    return dataclasses.replace(scenario, measurement=measurement, **changes)


def _eq_nan(a: dict, b: dict) -> bool:
    """Two event or health messages equal, NaN equal to NaN."""
    return a.keys() == b.keys() and all(
        (isinstance(a[k], float) and math.isnan(a[k]) and math.isnan(b[k])) or a[k] == b[k] for k in a)


def _pair(scenario, folder):
    """The scenario run with fmi = 2 and with fmi = 3: {2: Run, 3: Run}."""
    runs = {}
    for fmi in (2, 3):
        sc = scenario.with_fmi(fmi).with_output(folder / f"{scenario.name}_{fmi}.mcap")
        result = run_scenario(sc, force=True)
        assert result.ok, result.reason
        runs[fmi] = read_run(sc.output)
    return runs


def _assert_same_run(runs):
    """Every column both logs have equal bit for bit, the same events and health messages."""
    two, three = runs[2], runs[3]
    assert two.data.keys() == three.data.keys()
    for instance, columns in two.data.items():
        assert set(columns) <= set(three.data[instance]), instance
        for name, values in columns.items():
            np.testing.assert_array_equal(three.data[instance][name], values, err_msg=f"{instance}.{name}")
    assert len(two.events) == len(three.events) > 0
    assert all(_eq_nan(a, b) for a, b in zip(two.events, three.events))
    assert len(two.health) == len(three.health)
    assert all(_eq_nan(a, b) for a, b in zip(two.health, three.health))


@pytest.fixture(scope="module")
def twin_runs(tmp_path_factory):
    folder = tmp_path_factory.mktemp("fmi3_twin")
    return _pair(_in(folder, load_scenario(ROOT / "scenarios" / "paper_twin_fmi3.toml").with_stop(STOP)), folder)


@pytest.mark.slow
def test_the_twin_through_the_clocks_is_the_time_stamp_path_bit_for_bit(twin_runs):
    assert twin_runs[3].metadata["ended"] == "completed"
    _assert_same_run(twin_runs)
    e2, e3 = run_summaries(twin_runs[2]), run_summaries(twin_runs[3])
    assert e3["observer"].e_q <= e2["observer"].e_q and e3["observer"].e_q < e3["simulation"].e_q


@pytest.mark.slow
def test_the_observer_gets_each_collision_at_its_located_time_through_the_clock(twin_runs):
    replay, observer = twin_runs[3].data["replay"], twin_runs[3].data["observer"]
    t = replay["t"]
    rises = np.flatnonzero(np.diff(replay["collisions[1]"]) > 0) + 1
    assert rises.size >= 10
    # the clocked values are those of the tick, held between ticks; the observer's clocked inputs are what was set
    np.testing.assert_array_equal(observer["collisions[1]"], replay["collisions[1]"])
    np.testing.assert_array_equal(observer["t_collision[1]"], replay["t_collision[1]"])
    stamps = replay["t_collision[1]"][rises]
    assert np.all((stamps > t[rises - 1]) & (stamps <= t[rises]))  # located inside the step that saw the onset
    changed = np.flatnonzero(np.diff(observer["t_collision[1]"]) != 0) + 1
    np.testing.assert_array_equal(changed, rises)  # set at the ticks only
    assert twin_runs[3].data["replay"]["collision_contact"][rises].tolist() == [1] * rises.size
    detected = [e for e in twin_runs[3].events if e["instance"] == "observer"]
    assert len(detected) == rises.size


def test_a_plant_as_master_hands_its_collisions_over_through_its_clock(tmp_path):
    """sync_demo with the plant's counter and stamps connected to the observer: the plant's output clock ticks
    after its own onsets (no replay); and its parameters q0[2], u0[2] set as entries of FMI 3.0 arrays."""
    from syncobs.cosim.scenario import Connection

    scenario = load_scenario("sync_demo").with_stop(1.0)
    scenario = _in(tmp_path, scenario, "force.mcap", native=True,
                   connections=scenario.connections + [Connection("plant", "collisions", "observer", "collisions"),
                                                       Connection("plant", "t_collision", "observer", "t_collision")])
    runs = _pair(scenario, tmp_path)
    _assert_same_run(runs)
    plant = runs[3].data["plant"]
    assert plant["q[2]"][0] == 1.5e-3 and plant["collisions[1]"][-1] >= 3


def test_a_clocked_output_into_an_input_without_its_clock_is_refused(tmp_path):
    from syncobs.cosim.scenario import Connection

    scenario = load_scenario("sync_demo").with_stop(0.01).with_fmi(3)
    scenario = _in(tmp_path, scenario, "force.mcap", native=True, output=tmp_path / "x.mcap",
                   connections=[c for c in scenario.connections if str(c) != "force.F_rate -> observer.F_rate"]
                   + [Connection("plant", "t_collision", "observer", "F_rate")])
    with pytest.raises(ScenarioError, match=r"t_collision\[1\] is clocked \(FMI 3\.0\), F_rate\[1\] is not"):
        run_scenario(scenario, force=True)


def test_the_ssp_export_of_an_fmi3_scenario_names_the_variables_and_the_clocks(tmp_path):
    import re
    import zipfile

    import fmpy
    xmlschema = pytest.importorskip("xmlschema")
    from syncobs.cosim.ssp import FMI3_ANNOTATION, export_ssp

    out = export_ssp(_in(tmp_path, load_scenario(ROOT / "scenarios" / "paper_twin_fmi3.toml").with_stop(0.01)),
                     tmp_path / "x.ssp")
    with zipfile.ZipFile(out) as zf:
        xml = zf.read("SystemStructure.ssd").decode()
        members = zf.namelist()
    xmlschema.XMLSchema(str(Path(fmpy.__file__).parent / "ssp" / "schema" / "SystemStructureDescription.xsd")).validate(xml)
    assert "resources/SyncObserver_fmi3.fmu" in members
    links = re.findall(r'startElement="(\w+)" startConnector="([\w\[\]]+)" endElement="(\w+)" endConnector="([\w\[\]]+)"',
                       xml)
    assert ("replay", "t_collision", "observer", "t_collision") in links
    assert ("replay", "collision", "observer", "collision") in links  # the clocks, with their clocked variables
    assert ("replay", "F", "observer", "F") in links and not any("[" in name for link in links for name in link)
    clocked = re.search(r'<ssd:Connector name="t_collision" kind="input">(.*?)</ssd:Connector>', xml).group(1)
    assert f'type="{FMI3_ANNOTATION}"' in clocked and '<Clock clocks="collision" />' in clocked


def _early_doc(folder, step, fmi):
    """A plant with internal steps of 50 µs handing its collisions over to an observer of the same internal step,
    the force held over 0.5 ms (a 2 kHz replay), at the communication step ``step``; the observer takes a stamp at
    most one internal step late (stamp_latency = 1: the point after the internal step of the onset), drops a later
    one."""
    h = 5e-5
    return {
        "name": f"early_{fmi}_{int(round(step / h))}", "step": step, "stop": 0.5, "native": True, "fmi": fmi,
        "output": str(folder / f"early_{fmi}_{int(round(step / h))}.mcap"),
        "connections": ["replay.F -> plant.F", "replay.F -> observer.F", "plant.collisions -> observer.collisions",
                        "plant.t_collision -> observer.t_collision"],
        "measurement": {"source": "twin", "file": str(folder / "force.csv"),
                        "twin": {"seed": 1, "rate": 2000.0, "duration": 0.5}},
        "instances": {
            "replay": {"fmu": "MeasurementReplay", "parameters": {"file": "@measurement"}},
            "plant": {"fmu": "ImpactPlant", "parameters": {"contact": "rigid", "h": h, "q0[2]": 1.5e-3,
                                                           "u0[2]": 0.1}},
            "observer": {"fmu": "SyncObserver", "parameters": {"h": h, "jump": "K", "q0[1]": 1e-3,
                                                               "stamp_latency": 1}}},
    }


def test_an_early_return_hands_each_collision_over_at_the_internal_step_that_saw_it(tmp_path):
    """Communication steps of 10 internal steps: the FMI 3.0 plant returns early at the end of the internal step of
    each onset, the observer is stepped to there and gets the collision through the clock, and both go on. So the
    run at 0.5 ms equals, at its points, the FMI 3.0 run at 50 µs (a tick at the point after each internal step that
    saw an onset: the FMI 2.0 time-stamp path, bit for bit, as tested above), and no stamp comes late; the FMI 2.0
    run at 0.5 ms gets each stamp up to 9 internal steps late and drops it."""
    runs = {}
    for fmi, step in ((3, 5e-4), (3, 5e-5), (2, 5e-4)):
        scenario = parse_scenario(_early_doc(tmp_path, step, fmi))
        result = run_scenario(scenario, force=True)
        assert result.ok, result.reason
        runs[fmi, step] = read_run(scenario.output).data
    early, fine, coarse = runs[3, 5e-4], runs[3, 5e-5], runs[2, 5e-4]
    assert early["plant"]["collisions[1]"][-1] >= 3
    for instance, name in (("plant", "q[2]"), ("plant", "collisions[1]"), ("observer", "q[1]"), ("observer", "q[2]"),
                           ("observer", "u[2]"), ("observer", "impacts[1]")):
        np.testing.assert_array_equal(early[instance][name], fine[instance][name][::10], err_msg=name)
    assert early["observer"]["stamps_dropped[1]"][-1] == 0 < early["observer"]["impacts[1]"][-1]
    assert coarse["observer"]["stamps_dropped[1]"][-1] > 0


@pytest.mark.slow
def test_the_csv_export_of_an_fmi3_log_declares_its_columns_as_that_of_the_fmi2_log(twin_runs, tmp_path):
    """Units, types and whole-number columns of each column from the FMI 3.0 modelDescriptions (an array's entries
    by their FMI 2.0 names), as from the FMI 2.0 ones; only the descriptions name the array, not the entry."""
    import json

    from syncobs.mcaplog.export import export_run, units_path

    columns = {}
    for fmi, run in twin_runs.items():
        out = tmp_path / f"run{fmi}.csv"
        export_run(run.path, out)
        columns[fmi] = {c["name"]: c for c in json.loads(units_path(out).read_text())["columns"]}
    assert set(columns[3]) - set(columns[2]) == {"replay.collision_contact", "simulation.collision_contact"}
    for name, declared in columns[2].items():
        assert {k: v for k, v in columns[3][name].items() if k != "description"} == \
            {k: v for k, v in declared.items() if k != "description"}, name
    assert columns[3]["observer.impacts[1]"]["dtype"] == "int64" and columns[3]["observer.q[1]"]["unit"] == "m"


def _var(name, fmi3_type, causality, vr, clocks=()):
    return Element(name, fmi3.TYPE_NAMES.get(fmi3_type, fmi3_type), fmi3_type, causality, "discrete", vr, None,
                   None, tuple(clocks), 0, 1)


def test_the_clocks_of_our_fmus_pass_the_clock_checks():
    plant_out = [_var("collision", "Clock", "output", 10), _var("collisions", "Int32", "output", 3, [10]),
                 _var("t_collision", "Float64", "output", 4, [10]), _var("q", "Float64", "output", 1)]
    observer_in = [_var("collisions", "Int32", "input", 5, [20]), _var("t_collision", "Float64", "input", 6, [20])]
    fmi3.check_clocks("s", "plant", plant_out, [], {"collisions", "t_collision"})
    fmi3.check_clocks("s", "observer", [_var("q_hat", "Float64", "output", 1)], observer_in, set())


def test_an_instance_with_an_output_clock_and_connected_clocked_inputs_is_refused():
    outs = [_var("tick", "Clock", "output", 10), _var("n", "Int32", "output", 3, [10])]
    ins = [_var("u", "Float64", "input", 5, [20])]
    with pytest.raises(fmi3.ClockError, match=r"s: both has an output clock and the connected clocked input u "):
        fmi3.check_clocks("s", "both", outs, ins, {"n"})
    fmi3.check_clocks("s", "both", outs, [], {"n"})


@pytest.mark.parametrize("side", ["input", "output"])
def test_a_connected_clocked_boolean_is_refused(side):
    flag = _var("flag", "Boolean", side, 7, [10])
    outs = [_var("tick", "Clock", "output", 10)] + ([flag] if side == "output" else [])
    ins = [flag] if side == "input" else []
    with pytest.raises(fmi3.ClockError, match=r"s: u\.flag is a clocked Boolean \(FMI 3\.0\): the loop exchanges "
                                              r"clocked Float64 and Int32"):
        fmi3.check_clocks("s", "u", outs if side == "output" else [], ins, {"flag"})
    assert issubclass(fmi3.ClockError, ScenarioError)


def test_clocked_values_of_another_clock_than_the_instances_are_refused():
    two = [_var("a", "Clock", "output", 10), _var("b", "Clock", "output", 11),
           _var("x", "Float64", "output", 3, [10])]
    with pytest.raises(fmi3.ClockError, match=r"the clocked outputs of u \(x\) are of the clocks 10 \(value "
                                              r"references\), its output clocks 10, 11: the loop runs one clock"):
        fmi3.check_clocks("s", "u", two, [], set())
    by_input_clock = [_var("x", "Float64", "output", 3, [20])]
    with pytest.raises(fmi3.ClockError, match=r"its output clocks none"):
        fmi3.check_clocks("s", "u", by_input_clock, [], set())
    ins = [_var("u1", "Float64", "input", 5, [20]), _var("u2", "Int32", "input", 6, [21])]
    with pytest.raises(fmi3.ClockError, match=r"the clocked inputs of u \(u1, u2\) are of the clocks 20, 21"):
        fmi3.check_clocks("s", "u", [], ins, set())
