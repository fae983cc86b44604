"""The orchestrator (docs/design.md §7, §9): shipped scenarios, agreement with the offline engine,
interruption, and scenario validation."""

import dataclasses
import json
import os
from pathlib import Path

import numpy as np
import pytest

from syncobs import RigidPlant, ScenarioError, SyncObserver, paper_2dof
from syncobs.cli import main
from syncobs.cosim import load_scenario, run_scenario, shipped_scenarios
from syncobs.cosim.scenario import parse_scenario
from syncobs.mcaplog import read_run

H = 5e-5
STOP = 0.25


@pytest.fixture(scope="module")
def workdir(tmp_path_factory):
    d = tmp_path_factory.mktemp("runs")
    old = os.getcwd()
    os.chdir(d)
    yield d
    os.chdir(old)


@pytest.fixture(scope="module")
def runs(workdir):
    out = {}
    for name in shipped_scenarios():
        scenario = load_scenario(name).with_stop(STOP).with_output(workdir / f"{name}.mcap")
        out[name] = (scenario, run_scenario(scenario), read_run(workdir / f"{name}.mcap"))
    return out


def test_the_four_scenarios_ship(runs):
    assert {"sync_demo", "paper_twin", "jump_ablation", "friction_off"} <= set(runs)


@pytest.mark.parametrize("name", ["sync_demo", "paper_twin", "jump_ablation", "friction_off"])
def test_shipped_scenario_runs_and_reads_back(runs, name):
    scenario, result, run = runs[name]
    n = int(round(STOP / H))
    assert result.ok and result.steps == n
    assert run.metadata["ended"] == "completed" and int(run.metadata["steps"]) == n
    assert set(run.instances) == set(scenario.instances)
    for inst in scenario.instances:
        t = run[inst]["t"]
        assert t.size == n + 1
        np.testing.assert_array_equal(t, np.arange(n + 1) * H)  # t_k = t0 + k h from the counter
        assert run.channels[f"/{inst}/block"] == -(-(n + 1) // scenario.block_steps)
        # 20 kHz decimated to 1 kHz, plus the samples around discrete changes (test_mcap_readers)
        assert run.channels[f"/{inst}/view"] >= len(range(0, n + 1, 20))
    for est in scenario.compare.get("estimates", []):
        assert run.channels[f"/error/{est}"] == len(range(0, n + 1, 20))
    assert "scenario.toml" in run.attachments
    assert all(f"{i}/modelDescription.xml" in run.attachments for i in scenario.instances)
    assert json.loads(run.metadata["fmus"]).keys() == scenario.instances.keys()


def test_sync_demo_observer_equals_offline_engine_and_synchronizes(runs):
    _, _, run = runs["sync_demo"]
    F = run["force"]["F[1]"]
    system = paper_2dof()
    plant = RigidPlant(system, H).simulate(F, q0=[0.0, 1.5e-3], u0=[0.0, 0.1])
    np.testing.assert_array_equal(run.vector("plant", "q"), plant.q)
    np.testing.assert_array_equal(run["plant"]["chi[1]"], plant.chi[:, 0])
    np.testing.assert_array_equal(run["observer"]["chi[1]"], plant.chi[:, 0])  # the plant's chi, same step
    obs = SyncObserver(system, H).run(F, plant.chi, q0=[1e-3, -1e-3], u0=[0.05, 0.0])
    np.testing.assert_array_equal(run.vector("observer", "q"), obs.q)
    np.testing.assert_array_equal(run.vector("observer", "u"), obs.u)
    assert obs.impacts[-1, 0] > 0


def test_paper_twin_observer_and_simulation_equal_offline(runs):
    _, _, run = runs["paper_twin"]
    F, chi = run["replay"]["F[1]"], run["replay"]["chi[1]"]
    np.testing.assert_array_equal(run["observer"]["F[1]"], F)
    obs = SyncObserver(paper_2dof(), H).run(F, chi)
    sim = RigidPlant(paper_2dof(), H).simulate(F)
    np.testing.assert_array_equal(run.vector("observer", "q"), obs.q)
    np.testing.assert_array_equal(run.vector("simulation", "u"), sim.u)
    # the error topic holds ‖q̂ − q‖ of the observer against the replayed measurement
    assert run.channels["/error/observer"] > 0


def test_interrupted_run_leaves_a_readable_log(workdir):
    scenario = load_scenario("sync_demo").with_stop(1.0).with_output(workdir / "interrupted.mcap")
    k_stop = 6000

    def interrupt(k, n):
        if k >= k_stop:
            raise KeyboardInterrupt

    result = run_scenario(scenario, progress=interrupt, progress_every=2000)
    assert result.ended == "interrupted" and result.steps == k_stop
    run = read_run(workdir / "interrupted.mcap")
    assert run.metadata["ended"] == "interrupted"
    assert run.metadata["reason"] == "interrupted by SIGINT"
    assert int(run.metadata["steps"]) == k_stop
    for inst in scenario.instances:
        assert run[inst]["t"].size == k_stop  # samples t_0 … t_{k-1}: every completed step
        assert run[inst]["t"][-1] == pytest.approx((k_stop - 1) * H)


def test_fmu_error_stops_the_run_cleanly(workdir, tmp_path):
    short = tmp_path / "short.csv"
    short.write_text("t,F,chi\n" + "".join(f"{k * H!r},0.0,0\n" for k in range(101)))
    doc = {"name": "short", "step": H, "stop": 0.01, "output": str(workdir / "short.mcap"),
           "instances": {"replay": {"fmu": "MeasurementReplay", "parameters": {"file": str(short)}}}}
    # the data cover 5 ms, the run 10 ms: refused before it starts
    with pytest.raises(ScenarioError, match=r"covers t = 0 … 0.005 s, the run needs 0 … 0.01 s"):
        run_scenario(parse_scenario(doc))
    # an FMU that fails while running: the plant with a step that is not a multiple of its h
    doc = {"name": "bad_h", "step": H, "stop": 0.01, "output": str(workdir / "bad_h.mcap"),
           "instances": {"plant": {"fmu": "ImpactPlant", "parameters": {"h": 3e-5}}}}
    result = run_scenario(parse_scenario(doc))
    assert result.ended == "error" and result.steps == 0
    assert "is not a whole multiple of the internal step" in result.reason
    assert result.reason.startswith("plant: fmi2DoStep at t = 0.0 s failed: ")  # the call named from loop_state
    assert "Fatal py" not in result.reason and "unknown error" not in result.reason  # not pythonfmu's own report
    run = read_run(workdir / "bad_h.mcap")
    assert run.metadata["ended"] == "error" and "whole multiple" in run.metadata["reason"]


def _doc(**changes):
    doc = {
        "name": "t", "step": H, "stop": 0.01,
        "connections": ["plant.chi -> observer.chi"],
        "instances": {"plant": {"fmu": "ImpactPlant"}, "observer": {"fmu": "SyncObserver"}},
    }
    doc.update(changes)
    return doc


@pytest.mark.parametrize(
    "changes, message",
    [
        ({"step": 0.0}, r"step: must be > 0"),
        ({"stop": -1.0}, r"stop: stop = -1.0 is not after start = 0.0"),
        ({"stpo": 1.0}, r"stpo: unknown key \(did you mean 'stop'\?\)"),
        ({"instances": {"plant": {"fmu": "Plant"}}}, r"instances.plant.fmu: unknown FMU 'Plant'"),
        ({"connections": ["plant.chi observer.chi"]}, r"connections\[0\]: 'plant.chi observer.chi' is not of the form"),
        ({"connections": ["plant.chi -> obs.chi"]}, r"unknown instance 'obs'"),
        ({"log": ["observer.q"]}, r"log: must be a table with signals and views"),
        ({"log": {"signal": ["observer.q"]}}, r"log.signal: unknown key; the log table has signals and views"),
        ({"log": {"signals": "observer.q"}}, r"log.signals: must be a list"),
        ({"log": {"signals": ["observer"]}}, r"log.signals\[0\]: 'observer' is not of the form \"instance.variable\""),
        ({"log": {"signals": ["plant.q", "obsrver.q"]}},
         r"log.signals\[1\]: unknown instance 'obsrver' \(did you mean 'observer'\?\)"),
        ({"log": {"views": ["plnt"]}}, r"log.views\[0\]: unknown instance 'plnt' \(did you mean 'plant'\?\)"),
    ],
)
def test_scenario_file_errors(changes, message):
    with pytest.raises(ScenarioError, match=message):
        parse_scenario(_doc(**changes), Path("bad.toml"))


@pytest.mark.parametrize(
    "changes, message",
    [
        ({"connections": ["plant.chii -> observer.chi"]}, r"unknown variable plant.chii \(did you mean chi"),
        ({"connections": ["plant.g -> observer.chi"]}, r"Real plant.g\[1\] connected to Boolean observer.chi\[1\]"),
        ({"connections": ["plant.q -> observer.chi"]}, r"plant.q and observer.chi have different lengths"),
        ({"connections": ["plant.chi -> observer.chi", "plant.chi -> observer.chi"]},
         r"input observer.chi\[1\] is already connected from plant.chi\[1\]"),
        ({"connections": ["observer.chi -> plant.F"]}, r"observer.chi\[1\] is a input, not an output"),
        ({"instances": {"plant": {"fmu": "ImpactPlant", "parameters": {"mass": 1.0}}}, "connections": []},
         r"instances.plant.parameters.mass: unknown variable of ImpactPlant"),
        ({"instances": {"plant": {"fmu": "ImpactPlant", "parameters": {"contact": 3}}}, "connections": []},
         r"instances.plant.parameters.contact: 3 is not one of the items \(rigid = 1, compliant = 2\)"),
        ({"instances": {"plant": {"fmu": "ImpactPlant", "parameters": {"contact": "spring"}}}, "connections": []},
         r"instances.plant.parameters.contact: 'spring' is not one of the items \(rigid = 1, compliant = 2\)"),
        ({"log": {"signals": ["observer.qq"]}},
         r"log.signals\[0\] \(observer.qq\): unknown variable of SyncObserver \(did you mean q"),
        ({"log": {"signals": ["observer.h"]}},
         r"log.signals\[0\] \(observer.h\): a parameter; observer logs its outputs and connected inputs"),
        ({"log": {"signals": ["plant.q", "observer.F"]}},
         r"log.signals\[1\] \(observer.F\): an input that is not connected; observer logs its outputs"),
    ],
)
def test_scenario_errors_found_against_the_fmus(workdir, changes, message):
    doc = _doc(**changes, output=str(workdir / "bad_scenario.mcap"))
    with pytest.raises(ScenarioError, match=message):
        run_scenario(parse_scenario(doc, Path("bad.toml")))
    assert not (workdir / "bad_scenario.mcap").exists()


def test_log_table_keeps_the_chosen_signals_and_views(workdir):
    # the same run logged whole (the default) and through a [log] table: the kept columns equal the
    # whole log's, bit for bit; only the named instances have views; errors and events stay
    full_doc = _doc(output=str(workdir / "log_full.mcap"), stop=0.05,
                    compare={"measurement": "plant", "estimates": ["observer"]})
    part_doc = dict(full_doc, output=str(workdir / "log_part.mcap"),
                    log={"signals": ["observer.q", "observer.impacts", "plant.*"], "views": ["plant"]})
    for doc in (full_doc, part_doc):
        assert run_scenario(parse_scenario(doc), force=True).ok
    full, part = read_run(workdir / "log_full.mcap"), read_run(workdir / "log_part.mcap")
    assert set(part.data["observer"]) == {"t", "q[1]", "q[2]", "impacts[1]"}
    assert set(part.data["plant"]) == set(full.data["plant"])
    for name, columns in part.data.items():
        for column, values in columns.items():
            np.testing.assert_array_equal(values, full.data[name][column])
    from mcap.reader import make_reader

    def topics(path):
        with open(path, "rb") as fh:
            return {c.topic for c in make_reader(fh).get_summary().channels.values()}

    assert topics(workdir / "log_full.mcap") - topics(workdir / "log_part.mcap") == {"/observer/view"}


def test_cli_refuses_a_bad_log_table(workdir, capsys):
    path = workdir / "bad_log.toml"
    path.write_text('step = 5e-5\nstop = 0.01\nconnections = ["plant.chi -> observer.chi"]\n'
                    '[instances.plant]\nfmu = "ImpactPlant"\n[instances.observer]\nfmu = "SyncObserver"\n'
                    '[log]\nsignals = ["observer.qq"]\n')
    assert main(["run", str(path), "--out", str(workdir / "bad_log.mcap"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "log.signals[0] (observer.qq): unknown variable of SyncObserver" in err and "Traceback" not in err


def test_cli_run_and_info(workdir, capsys):
    assert main(["run", "sync_demo", "--stop-time", "0.05", "--out", str(workdir / "cli.mcap"), "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "sync_demo: completed after 1000 of 1000 steps" in out
    assert main(["info", str(workdir / "cli.mcap")]) == 0
    out = capsys.readouterr().out
    assert "ended: completed" in out and "observer: 1001 samples" in out
    assert main(["run", "no_such_scenario"]) == 2
    assert "no such scenario file" in capsys.readouterr().err


@pytest.mark.parametrize("model, message", [
    ({"preset": "paper_2dof", "g00": 3e-3}, r"model.g00: unknown argument of paper_2dof \(did you mean 'g0'\?\)"),
    ({"preset": "paper_2dof", "file": "m.toml"}, r"model: give exactly one of preset"),
    ({"preset": "paper_3dof"}, r"model.preset: 'paper_3dof': the preset is paper_2dof"),
    ({"preset": "paper_2dof", "g0": "3mm"}, r"model.g0: must be a number, got '3mm'"),
    ({"preset": "paper_2dof", "g0": -1.0}, r"model: .*g0"),
    ({"system": {"M": 0.76}}, r"model: .*missing key"),
    (3, r"model: 3 is neither a name, a file nor a table"),
])
def test_model_table_errors(model, message):
    with pytest.raises(ScenarioError, match=message):
        parse_scenario(_doc(model=model), Path("bad.toml"))


def test_the_model_table_sets_the_model_of_every_instance_and_is_logged(workdir):
    scenario = parse_scenario(_doc(model={"preset": "paper_2dof", "g0": 3e-3, "mu1": 0.0},
                                   output=str(workdir / "model_table.mcap")))
    assert scenario.system.to_table() == paper_2dof(g0=3e-3, mu1=0.0).to_table()
    assert scenario.model == "paper_2dof(g0=0.003, mu1=0.0)"
    scenario = dataclasses.replace(scenario, instances={
        **scenario.instances,
        "observer": dataclasses.replace(scenario.instances["observer"], parameters={"restitution[1]": 0.5})})
    assert run_scenario(scenario, force=True).ok
    run = read_run(workdir / "model_table.mcap")
    from syncobs.report import system_of_run
    assert system_of_run(run, "plant").to_table() == {**paper_2dof(g0=3e-3, mu1=0.0).to_table(), "name": "plant"}
    observer = system_of_run(run, "observer")
    assert observer.restitution.tolist() == [0.5] and observer.w.tolist() == [3e-3]  # the scenario's value on top


def test_a_twin_measurement_is_made_again_only_when_its_settings_change(tmp_path):
    # a generated measurement carries the key of its settings and code: the same scenario reuses the file
    # (which then holds what a new generation makes: compared with one made under another name), another
    # seed or a file without the key makes it again
    from syncobs.cosim.master import prepare_measurement
    from syncobs.measurement import read_measurement

    def scenario(file, **twin):
        sc = load_scenario("paper_twin").with_stop(0.05)
        return dataclasses.replace(sc, measurement=dataclasses.replace(
            sc.measurement, file=file, twin={**sc.measurement.twin, **twin}))

    said: list[str] = []
    file = tmp_path / "m.mcap"
    prepare_measurement(scenario(file), said.append)
    made, stat = file.read_bytes(), file.stat()
    prepare_measurement(scenario(file), said.append)
    assert "reused" in said[-1] and file.read_bytes() == made and file.stat().st_mtime_ns == stat.st_mtime_ns
    other = tmp_path / "other.mcap"
    prepare_measurement(scenario(other), said.append)
    assert "reused" not in said[-1]
    a, b = read_measurement(file), read_measurement(other)
    for name in ("t", "F", "chi", "q", "u"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name

    prepare_measurement(scenario(file, seed=7), said.append)
    assert "reused" not in said[-1] and not np.array_equal(read_measurement(file).F, a.F)
    file.write_bytes(b"not a measurement")
    prepare_measurement(scenario(file), said.append)
    assert "reused" not in said[-1] and np.array_equal(read_measurement(file).F, a.F)
