"""The co-simulation at the DAQ's rate (issue 20): a measurement sampled at 1–20 kHz, with its onset
counter and time stamps, replayed into the observer and the open-loop simulation FMUs gives what the
offline engine gives on the same record, bit for bit; the master hands F's slope to an FMU that
interpolates its inputs, and warns when an FMU is left holding F where its slope is there."""

import json

import numpy as np
import pytest

from syncobs import RigidPlant, SyncObserver, paper_2dof
from syncobs.cli import main
from syncobs.cosim import run_scenario
from syncobs.cosim.scenario import parse_scenario
from syncobs.mcaplog import read_run
from syncobs.measurement import read_csv, write_measurement
from syncobs.twin import TwinExperiment

DURATION = 2.6
RATES = [1e3, 2e3, 5e3, 20e3]


@pytest.fixture(scope="module")
def records(tmp_path_factory):
    """Twin records (the real compliant plant, its sensors, the DAQ's counter and stamps) at each rate."""
    folder = tmp_path_factory.mktemp("records")
    out = {}
    for rate in RATES:
        _, meas = TwinExperiment(duration=DURATION, rate=rate, seed=3).measure()
        assert meas.collisions is not None and meas.t_collision is not None and meas.collisions[-1, 0] >= 3
        path = folder / f"record_{rate:g}.csv"
        write_measurement(meas, path)
        out[rate] = path
    return out


def _doc(tmp_path, data, rate, native=True, slope=False, **changes):
    connections = ["replay.F -> observer.F", "replay.chi -> observer.chi", "replay.collisions -> observer.collisions",
                   "replay.t_collision -> observer.t_collision", "replay.F -> simulation.F"]
    if slope:
        connections += ["replay.F_rate -> observer.F_rate", "replay.F_rate -> simulation.F_rate"]
    doc = {"name": "rate", "step": 1.0 / rate, "stop": DURATION, "output": str(tmp_path / "run.mcap"),
           "native": native, "connections": connections,
           "instances": {"replay": {"fmu": "MeasurementReplay", "parameters": {"file": str(data)}},
                         "observer": {"fmu": "SyncObserver", "parameters": {"jump": "K"}},
                         "simulation": {"fmu": "ImpactPlant", "parameters": {"contact": "rigid"}}}}
    doc.update(changes)
    return doc


def _offline(data, rate, input_hold="foh"):
    meas = read_csv(data)
    h = 1.0 / rate
    obs = SyncObserver(paper_2dof(), h, input_hold=input_hold).run(
        meas.F, meas.chi, collisions=meas.collisions, t_collision=meas.t_collision)
    sim = RigidPlant(paper_2dof(), h, input_hold=input_hold).simulate(meas.F)
    return meas, obs, sim


def _assert_equal_offline(run, meas, obs, sim):
    assert run["replay"]["t"].size == len(meas)
    np.testing.assert_array_equal(run.vector("observer", "q"), obs.q)
    np.testing.assert_array_equal(run.vector("observer", "u"), obs.u)
    # the FMU's counter rises in the doStep that sees the collision: one communication point after the sample
    np.testing.assert_array_equal(run["observer"]["impacts[1]"][1:], obs.impacts[:-1, 0])
    np.testing.assert_array_equal(run.vector("simulation", "q"), sim.q)
    np.testing.assert_array_equal(run.vector("simulation", "u"), sim.u)


@pytest.mark.parametrize("slope", [False, True], ids=["F_only", "F_rate_connected"])
@pytest.mark.parametrize("rate", RATES, ids=[f"{r / 1e3:g}kHz" for r in RATES])
def test_native_fmus_equal_the_offline_engine_at_every_daq_rate(tmp_path, records, rate, slope):
    logged = []
    result = run_scenario(parse_scenario(_doc(tmp_path, records[rate], rate, slope=slope)), log=logged.append)
    assert result.ok and result.warnings == []
    meas, obs, sim = _offline(records[rate], rate)
    assert obs.impacts[-1, 0] >= 3
    _assert_equal_offline(read_run(tmp_path / "run.mcap"), meas, obs, sim)
    handed = [line for line in logged if "handed over as der(F[1])" in line]
    assert len(handed) == (0 if slope else 2)  # observer and simulation, when the scenario does not connect it
    if rate != 20e3:  # the FMUs' built-in step is 20 kHz's: the master gives them the communication step
        assert f"observer: internal step h = {1.0 / rate!r} s, the communication step" in logged


def test_a_scenario_h_is_kept(tmp_path, records):
    """An internal step the scenario sets is the FMU's: 10 sub-steps of 50 µs per 2 kHz sample, not the offline
    engine at 500 µs."""
    doc = _doc(tmp_path, records[2e3], 2e3, slope=True)
    doc["instances"]["observer"]["parameters"]["h"] = 5e-5
    logged = []
    assert run_scenario(parse_scenario(doc), log=logged.append).ok
    assert not any(line.startswith("observer: internal step") for line in logged)
    _, obs, _ = _offline(records[2e3], 2e3)
    q = read_run(tmp_path / "run.mcap").vector("observer", "q")
    assert q.shape == obs.q.shape and not np.array_equal(q, obs.q)


@pytest.mark.parametrize("slope", [False, True], ids=["F_only", "F_rate_connected"])
def test_pythonfmu_fmus_equal_the_offline_engine_and_warn_when_left_on_zoh(tmp_path, records, slope):
    """The pythonfmu kind does not take input derivatives: with F_rate connected it is the offline engine
    (foh); without, it holds F (the offline engine with zoh) and the run says so."""
    rate = 2e3
    logged = []
    result = run_scenario(parse_scenario(_doc(tmp_path, records[rate], rate, native=False, slope=slope)),
                          log=logged.append)
    assert result.ok
    meas, obs, sim = _offline(records[rate], rate, input_hold="foh" if slope else "zoh")
    run = read_run(tmp_path / "run.mcap")
    _assert_equal_offline(run, meas, obs, sim)
    if slope:
        assert result.warnings == [] and json.loads(run.metadata["warnings"]) == []
    else:
        assert len(result.warnings) == 2
        for inst, warning in zip(("observer", "simulation"), result.warnings):
            assert warning.startswith(f"{inst}.F[1] is held over each step (zoh): {inst}.F_rate[1] is not connected")
            assert f"connect replay.F_rate[1] -> {inst}.F_rate[1]" in warning
            assert f"warning: {warning}" in logged
        assert json.loads(run.metadata["warnings"]) == result.warnings


def test_the_cli_prints_the_zoh_warning(tmp_path, records, capsys):
    scenario = tmp_path / "s.toml"
    scenario.write_text(f'name = "s"\nstep = 5e-4\nstop = 0.1\noutput = "{tmp_path / "cli.mcap"}"\n'
                        'connections = ["replay.F -> observer.F", "replay.chi -> observer.chi"]\n'
                        f'[instances.replay]\nfmu = "MeasurementReplay"\nparameters = {{ file = "{records[2e3]}" }}\n'
                        '[instances.observer]\nfmu = "SyncObserver"\n')
    assert main(["run", str(scenario), "--pythonfmu"]) == 0
    err = capsys.readouterr().err
    assert "warning: observer.F[1] is held over each step (zoh)" in err
    assert main(["run", str(scenario), "--native", "--force"]) == 0
    err = capsys.readouterr().err
    assert "held over each step" not in err and "observer.F[1]: its slope replay.F_rate[1] handed over as der(F[1])" in err
    assert "warning: observer never synchronized (its warm-up not over)" in err   # 0.1 s: fewer collisions than the warm-up


def test_a_run_stepping_other_than_the_data_says_so(tmp_path, records):
    doc = _doc(tmp_path, records[2e3], 1e4, slope=True, stop=0.1)
    result = run_scenario(parse_scenario(doc))
    assert result.ok
    assert result.warnings == [f"replay: {records[2e3]} is sampled every 0.0005 s, the run steps 0.0001 s: the replay "
                               "holds or interpolates between its samples (its parameter interpolation), and the FMUs "
                               "it feeds do not see the data as the offline engine does"]
