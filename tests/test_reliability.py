"""Nothing lost, nothing crashed: outputs that never destroy data, logs that stay readable after
signals and kills, sweeps that stop and resume honestly, clear errors for broken input files.

Each test reproduces a failure a careless or hostile user met (issue 11) and asserts it is gone.
"""

import hashlib
import json
import os
import re
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pytest

from syncobs import Measurement, OutputError, RunFileError, ScenarioError, write_csv
from syncobs.cli import main
from syncobs.cosim import run_scenario
from syncobs.cosim.scenario import parse_scenario
from syncobs.mcaplog import read_run
from syncobs.measurement import write_measurement
from syncobs.model import load_system
from syncobs.outputs import atomic_write, partial_files
from syncobs.sweep import (SweepError, failures_path, fingerprint_path, parse_sweep, read_failures, read_results,
                           run_sweep, sample_values, summarize_results)

from helpers import replay_doc

H = 5e-5
ROOT = Path(__file__).resolve().parents[1]


def _sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _measurement(path: Path, n: int = 400) -> Path:
    t = np.arange(n) * H
    write_csv(Measurement(t=t, F=np.sin(2 * np.pi * 5 * t)[:, None], chi=np.zeros((n, 1), np.int8)), path)
    return path


def _cli(*args: str, cwd: Path, **kw) -> subprocess.Popen:
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    return subprocess.Popen([sys.executable, "-m", "syncobs", *args], cwd=cwd, env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, **kw)


# -- never destroy data ----------------------------------------------------------------------------------------

def test_an_output_that_is_an_input_is_refused_and_the_input_untouched(tmp_path):
    data = _measurement(tmp_path / "lab.csv")
    before = _sha(data)
    with pytest.raises(OutputError, match=r"lab.csv is also an input of this run"):
        run_scenario(parse_scenario(replay_doc(tmp_path, data, output=str(data))), force=True)
    assert _sha(data) == before
    scenario_file = tmp_path / "s.toml"
    scenario_file.write_text(f'name = "s"\nstep = {H!r}\nstop = 0.01\nnative = true\n'
                             f'[instances.replay]\nfmu = "MeasurementReplay"\nparameters = {{ file = "{data}" }}\n')
    text = scenario_file.read_text()
    for out in (scenario_file, data):
        assert main(["run", str(scenario_file), "--out", str(out), "--force", "--quiet"]) == 2
    assert scenario_file.read_text() == text and _sha(data) == before


def test_existing_files_are_replaced_only_when_asked(tmp_path, capsys):
    data = _measurement(tmp_path / "lab.csv")
    precious = tmp_path / "precious.txt"
    precious.write_text("my notes\n")
    doc = replay_doc(tmp_path, data, output=str(precious))
    with pytest.raises(OutputError, match=r"precious.txt exists; pass --force \(or set overwrite = true"):
        run_scenario(parse_scenario(doc))
    with pytest.raises(OutputError, match=r"precious.txt exists; pass --force to replace it"):
        run_scenario(parse_scenario({**doc, "overwrite": True}))  # overwrite replaces only files syncobs wrote
    assert precious.read_text() == "my notes\n"
    log = tmp_path / "run.mcap"
    assert run_scenario(parse_scenario(replay_doc(tmp_path, data))).ok
    with pytest.raises(OutputError, match=r"run.mcap exists"):
        run_scenario(parse_scenario(replay_doc(tmp_path, data)))
    assert run_scenario(parse_scenario(replay_doc(tmp_path, data, overwrite=True))).ok  # its own log: replaced
    assert run_scenario(parse_scenario(doc), force=True).ok
    assert read_run(precious).metadata["ended"] == "completed"
    assert not list(tmp_path.glob("*.part"))
    # the twin's measurement file
    csv_out = tmp_path / "twin.csv"
    csv_out.write_text("someone else's file\n")
    assert main(["twin", "--duration", "0.05", "--csv", str(csv_out), "--quiet"]) == 2
    assert "twin.csv exists; pass --force" in capsys.readouterr().err
    assert csv_out.read_text() == "someone else's file\n"
    assert main(["twin", "--duration", "0.05", "--csv", str(csv_out), "--quiet", "--force"]) == 0
    assert csv_out.read_text().startswith("t,F")
    assert log.is_file()


@pytest.mark.parametrize("name", ["../escape", "a/b", "..", "", "/abs"])
def test_names_stay_inside_their_output_folder(name):
    with pytest.raises(ScenarioError, match="must be letters, digits"):
        parse_scenario({"name": name, "step": H, "stop": 0.01, "instances": {"p": {"fmu": "ImpactPlant"}}})
    with pytest.raises(SweepError, match="must be letters, digits"):
        parse_sweep({"name": name, "samples": 1, "parameters": {"mismatch.mass": {"uniform": [0.9, 1.1]}}})


def test_a_write_that_fails_leaves_the_old_file_and_no_part(tmp_path):
    target = tmp_path / "out.bin"
    target.write_bytes(b"old")
    with pytest.raises(KeyboardInterrupt):
        with atomic_write(target) as fh:
            fh.write(b"new, half")
            raise KeyboardInterrupt
    assert target.read_bytes() == b"old" and not partial_files(target)


def test_an_interrupted_measurement_write_leaves_nothing_under_its_name(tmp_path, monkeypatch):
    # Ctrl-C while the twin stage writes its measurement: before, a half file that could no longer be read
    import syncobs.mcaplog.writer as writer_mod

    t = np.arange(30_000) * H
    meas = Measurement(t=t, F=np.zeros((t.size, 1)), chi=np.zeros((t.size, 1), np.int8))
    path = tmp_path / "m.mcap"
    write_measurement(meas, path)
    before = _sha(path)
    calls = []
    real = writer_mod.RunWriter.write_block

    def interrupted(self, *args, **kwargs):
        calls.append(1)
        if len(calls) == 2:
            raise KeyboardInterrupt
        return real(self, *args, **kwargs)

    monkeypatch.setattr(writer_mod.RunWriter, "write_block", interrupted)
    with pytest.raises(KeyboardInterrupt):
        write_measurement(meas, path)
    assert _sha(path) == before and not partial_files(path)


# -- a log is always readable ----------------------------------------------------------------------------------

def _long_run(tmp_path: Path, logged_bytes: int) -> tuple[subprocess.Popen, Path]:
    """A child process running a long scenario, once its log has ``logged_bytes``; and the log's path."""
    path = tmp_path / "long.toml"
    path.write_text(f'name = "long"\nstep = {H!r}\nstop = 20000.0\nnative = true\noutput = "long.mcap"\n'
                    'connections = ["plant.chi -> observer.chi"]\n'
                    '[instances.plant]\nfmu = "ImpactPlant"\nparameters = { "q0[2]" = 1.5e-3, "u0[2]" = 0.1 }\n'
                    '[instances.observer]\nfmu = "SyncObserver"\n'
                    '[compare]\nmeasurement = "plant"\nestimates = ["observer"]\n')
    child = _cli("run", str(path), "--quiet", cwd=tmp_path)
    log = tmp_path / "long.mcap"

    def logged() -> bool:
        parts = partial_files(log)
        return bool(parts) and parts[0].stat().st_size > logged_bytes

    _wait_for(logged, 120, "the run to log")
    return child, tmp_path / "long.mcap"


def _wait_for(predicate, timeout: float, what: str) -> None:
    end = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > end:
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(0.05)


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGHUP, signal.SIGINT])
def test_a_signal_stops_the_run_between_steps_and_finishes_the_log(tmp_path, signum):
    child, log = _long_run(tmp_path, 400_000)
    child.send_signal(signum)
    _, err = child.communicate(timeout=60)
    assert child.returncode == 128 + signum, err
    run = read_run(log)
    assert run.finished
    assert run.metadata["ended"] == "interrupted"
    assert run.metadata["reason"] == f"interrupted by {signal.Signals(signum).name}"
    steps = int(run.metadata["steps"])
    assert run["observer"]["t"].size == steps > 0
    assert not partial_files(log)


@pytest.mark.slow
def test_a_killed_run_leaves_a_log_that_is_recovered(tmp_path, capsys):
    child, log = _long_run(tmp_path, 3_000_000)
    child.kill()
    child.communicate(timeout=60)
    parts = partial_files(log)
    assert not log.exists() and len(parts) == 1
    part = parts[0]
    assert part.name.startswith(f"long.mcap.{child.pid}.")
    run = read_run(log)  # the unfinished log is found under the name the run would have given it
    assert not run.finished and run.chunks > 0
    t = run["observer"]["t"]
    assert t.size > 1000
    np.testing.assert_allclose(np.diff(t), H, rtol=1e-9)  # every recovered sample, none twice, none missing
    assert run.metadata["scenario"] == "long" and run.metadata["ended"] == "running"
    assert main(["info", str(log)]) == 0
    out = capsys.readouterr().out
    assert all(run[name]["t"].size == t.size for name in run.instances)  # cut to the samples all instances have
    assert f"unfinished: {run.chunks} complete chunks, t = 0 … {t[-1]:g} s" in out
    assert main(["report", str(log), "--out", str(tmp_path / "rep")]) == 0
    captured = capsys.readouterr()
    assert "This log is unfinished" in captured.err
    assert "This log is unfinished" in (tmp_path / "rep" / "report.md").read_text()
    # an MCAP checker we did not write: only the end is missing, and it counts the chunks we recovered
    cli = Path(sys.executable).with_name("pymcap-cli")
    if cli.is_file():
        doctor = subprocess.run([str(cli), "doctor", str(part), "--format", "jsonl"], capture_output=True, text=True)
        findings = [json.loads(line) for line in doctor.stdout.splitlines() if line.startswith("{")]
        errors = {f["code"] for f in findings if f.get("severity") == "error"}
        cut = {"TRUNCATED_RECORD_HEADER", "TRUNCATED_RECORD_BODY"}  # the kill may land inside the last record
        assert errors <= {"BAD_TRAILING_MAGIC", "MISSING_FOOTER", "MISSING_DATA_END"} | cut, findings
        assert len([f for f in findings if f.get("code") in cut]) <= 1, findings
        text = subprocess.run([str(cli), "doctor", str(part)], capture_output=True, text=True).stdout
        chunks = int(re.search(r"([\d,]+)\s+chunks", text).group(1).replace(",", ""))  # wrapped at 80 columns
        assert chunks - run.chunks in (0, 1)  # the last one may be cut


@pytest.mark.parametrize("content, message", [
    (b"", "not an MCAP file"),
    (b"t,F,chi\n0,0,0\n", "not an MCAP file"),
    (None, "no such run log"),
])
def test_info_report_and_compare_refuse_files_that_are_not_logs(tmp_path, capsys, content, message):
    path = tmp_path / "x.mcap"
    if content is not None:
        path.write_bytes(content)
    with pytest.raises(RunFileError, match=message):
        read_run(path)
    for args in (["info", str(path)], ["report", str(path), "--out", str(tmp_path / "r")], ["compare", str(path)]):
        assert main(args) == 2
        err = capsys.readouterr().err
        assert message in err and "Traceback" not in err


def test_extracted_fmus_are_removed_after_a_run(tmp_path, monkeypatch):
    scratch = tmp_path / "scratch"
    scratch.mkdir()
    monkeypatch.setenv("TMPDIR", str(scratch))
    monkeypatch.setattr(tempfile, "tempdir", None)
    data = _measurement(tmp_path / "lab.csv")
    assert run_scenario(parse_scenario(replay_doc(tmp_path, data))).ok
    doc = replay_doc(tmp_path, data, output=str(tmp_path / "bad.mcap"))
    doc["instances"]["observer"]["parameters"] = {"h": 3e-5}  # fails at its first step
    assert not run_scenario(parse_scenario(doc)).ok
    assert [p.name for p in scratch.iterdir() if p.is_dir() and "syncobs-measurements" not in p.name] == []


# -- the measurement coverage check before a run --------------------------------------------------------------

@pytest.mark.parametrize("text, message", [
    ("", r"lab.csv, line 1: empty file, expected the header t,F,chi"),
    ("t,F,chi\n", "lab.csv: no data lines after the header"),
    ("t,F,chi\n# a comment\n\n", "lab.csv: no data lines after the header"),
    ("t,F,chi\nzero,0,0\n5e-5,0,0\n", r"lab.csv, line 2, column 1 \(t\): 'zero' is not a number"),
    ("time,F,chi\n0,0,0\n", r"lab.csv, line 1: missing column 't'"),
])
def test_the_coverage_check_names_the_file_and_the_fault(tmp_path, text, message):
    data = tmp_path / "lab.csv"
    data.write_text(text)
    with pytest.raises(ScenarioError, match=message):
        run_scenario(parse_scenario(replay_doc(tmp_path, data)))


def test_the_coverage_check_reads_reordered_columns_comments_and_blank_lines(tmp_path):
    rows = "".join(f"{k},{k * H!r},0\n" + ("\n# note\n" if k == 3 else "") for k in range(201))
    data = tmp_path / "lab.csv"
    data.write_text("F,t,chi\n" + rows + "\n")
    with pytest.raises(ScenarioError, match=r"covers t = 0 … 0.01 s, the run needs 0 … 0.02 s"):
        run_scenario(parse_scenario(replay_doc(tmp_path, data, stop=0.02)))


def _rows(n: int = 400, header: str = "t,F,chi,q1,q2,u1,u2", row=None) -> str:
    """A measurement CSV of n samples at H with one row changed by ``row(k)`` (None: unchanged)."""
    lines = [header]
    for k in range(n):
        lines.append((row(k) if row is not None else None) or f"{k * H!r},0.0,0,0.0,0.0,0.0,0.0")
    return "\n".join(lines) + "\n"


BAD_DATA = {  # a measurement file each layer could find fault with: (content, its line, column and fault)
    "inf_position": (_rows(row=lambda k: f"{k * H!r},0.0,0,inf,0.0,0.0,0.0" if k == 50 else None),
                     r"line 52, column 4 \(q1\): inf is not finite"),
    "text_in_number": (_rows(row=lambda k: f"{k * H!r},abc,0,0.0,0.0,0.0,0.0" if k == 50 else None),
                       r"line 52, column 2 \(F\): 'abc' is not a number"),
    "time_not_increasing": (_rows(row=lambda k: f"{49 * H!r},0.0,0,0.0,0.0,0.0,0.0" if k == 50 else None),
                            r"line 52, column 1 \(t\): time 0.00245 does not increase \(previous 0.00245\)"),
    "missing_chi_column": (_rows(header="t,F,q1,q2,u1,u2", row=lambda k: f"{k * H!r},0.0,0.0,0.0,0.0,0.0"),
                           r"line 1: missing column 'chi'"),
    "nonuniform_sampling": (_rows(row=lambda k: f"{k * H + H / 3 if k >= 50 else k * H!r},0.0,0,0.0,0.0,0.0,0.0"),
                            r"line 3, column 1 \(t\): not uniformly sampled"),
    "chi_not_0_or_1": (_rows(row=lambda k: f"{k * H!r},0.0,2,0.0,0.0,0.0,0.0" if k == 7 else None),
                       r"line 9, column 3 \(chi\): chi must be 0 or 1, got 2.0"),
    "few_values": (_rows(row=lambda k: f"{k * H!r},0.0,0" if k == 3 else None),
                   r"line 5: 3 values, the header has 7 columns"),
    "wrong_coordinates": (_rows(header="t,F,chi,q1,u1", row=lambda k: f"{k * H!r},0.0,0,0.0,0.0"),
                          r"line 1: expected columns q1…q2, found \['q1'\]"),
}


def _bad_run(tmp_path: Path, name: str) -> tuple[Path, str]:
    """A scenario replaying the bad file ``name`` into an observer; the fault's expected text."""
    text, fault = BAD_DATA[name]
    (tmp_path / "data.csv").write_text(text)
    scenario = tmp_path / "s.toml"
    scenario.write_text(f'name = "s"\nstep = {H!r}\nstop = 0.01\noutput = "{tmp_path / "run.mcap"}"\n'
                        'connections = ["replay.F -> observer.F", "replay.chi -> observer.chi"]\n'
                        '[measurement]\nsource = "data.csv"\n[instances.replay]\nfmu = "MeasurementReplay"\n'
                        '[instances.observer]\nfmu = "SyncObserver"\n')
    return scenario, rf"^syncobs: error: {re.escape(str(scenario))}: instances\.replay(\.parameters\.file)?: " \
                     rf"{re.escape(str(tmp_path / 'data.csv'))}, {fault}"


def _assert_one_clean_line(err: str, expected: str) -> None:
    assert len(err.splitlines()) == 1, err
    assert re.match(expected, err), err
    assert not re.search(r"Fatal py|unknown error|Traceback|failed with status", err), err


@pytest.mark.parametrize("kind", ["native", "pythonfmu"])
@pytest.mark.parametrize("name", list(BAD_DATA))
def test_a_bad_measurement_file_is_one_clean_line_and_exit_2(tmp_path, capsys, name, kind):
    scenario, expected = _bad_run(tmp_path, name)
    assert main(["run", str(scenario), f"--{kind}", "--quiet"]) == 2
    _assert_one_clean_line(capsys.readouterr().err, expected)
    assert not (tmp_path / "run.mcap").exists()  # refused before the run began


@pytest.mark.parametrize("kind", ["native", "pythonfmu"])
@pytest.mark.parametrize("name", ["inf_position", "text_in_number", "time_not_increasing", "missing_chi_column",
                                  "nonuniform_sampling"])
def test_a_bad_file_the_fmu_finds_is_the_same_clean_line_and_exit_2(tmp_path, capsys, monkeypatch, name, kind):
    """Without the master's check of the file, the replay FMU finds the fault when it initializes: the same
    message, no wrapper noise, exit 2 (the run's log records it)."""
    from syncobs.cosim import master
    monkeypatch.setattr(master._Setup, "_check_data", lambda self, data, instance: None)
    scenario, expected = _bad_run(tmp_path, name)
    assert main(["run", str(scenario), f"--{kind}", "--quiet"]) == 2
    _assert_one_clean_line(capsys.readouterr().err, expected)
    run = read_run(tmp_path / "run.mcap")
    assert run.metadata["ended"] == "error" and re.search(BAD_DATA[name][1], run.metadata["reason"])


def test_parameters_an_fmu_refuses_at_initialization_are_exit_2(tmp_path, capsys):
    scenario = tmp_path / "s.toml"
    scenario.write_text(f'name = "s"\nstep = {H!r}\nstop = 0.01\nnative = true\noutput = "{tmp_path / "run.mcap"}"\n'
                        '[instances.observer]\nfmu = "SyncObserver"\nparameters = { h = -1.0 }\n')
    assert main(["run", str(scenario), "--quiet"]) == 2
    _assert_one_clean_line(capsys.readouterr().err, rf"^syncobs: error: {re.escape(str(scenario))}: instances\.observer: "
                                                     r"parameter h = -1.0 must be positive and finite$")


# -- model files -----------------------------------------------------------------------------------------------

@pytest.mark.parametrize("text, message", [
    ("system = 3\n", r"must be a table of the system's arrays .* got int 3"),
    ("[system]\nM = 0.76\n", "missing key"),
    ('[system]\nM = 0.76\nC = [[1.0]]\nK = [[1.0]]\nB = [[1.0]]\nW = [[1.0]]\nw = [0.0]\nrestitution = [0.5]\n',
     r"M must be a list of rows of numbers, e.g. \[\[1.0, 0.0\], \[0.0, 1.0\]\], got 0.76"),
    ('[system]\nM = [["a"]]\nC = [[1.0]]\nK = [[1.0]]\nB = [[1.0]]\nW = [[1.0]]\nw = [0.0]\nrestitution = [0.5]\n',
     r"M must be a list of rows of numbers"),
    ('[system]\nM = [[1.0]]\nC = [[1.0]]\nK = [[1.0]]\nB = [[1.0]]\nW = [[1.0]]\nw = 0.0\nrestitution = [0.5]\n',
     r"w must be a list of numbers, got 0.0"),
    ("x = \n", "not valid TOML"),
])
def test_broken_model_files_are_refused_with_the_key(tmp_path, capsys, text, message):
    path = tmp_path / "model.toml"
    path.write_text(text)
    with pytest.raises(ValueError, match=message):
        load_system(path)
    assert main(["twin", "--duration", "0.05", "--model", str(path), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and "model.toml" in err


# -- sweeps ----------------------------------------------------------------------------------------------------

SWEEP = {"name": "rel", "samples": 4, "seed": 5, "base": {"duration": 0.3, "jumps": ["K"]},
         "parameters": {"mismatch.stiffness": {"uniform": [0.9, 1.1]}}}


def test_resume_of_a_changed_sweep_is_refused_saying_what_changed(tmp_path):
    results = tmp_path / "results.csv"
    run_sweep(parse_sweep({**SWEEP, "samples": 2}), results, workers=1)
    changed = {**SWEEP, "samples": 2, "base": {"duration": 0.4, "jumps": ["K"]},
               "parameters": {"mismatch.stiffness": {"uniform": [0.8, 1.1]}}}
    before = results.read_bytes()
    with pytest.raises(SweepError, match=r"made by another sweep; resuming would mix experiments. What changed: "
                                         r"base: .*0.3.* → .*0.4.*; parameters: .*0.9.* → .*0.8"):
        run_sweep(parse_sweep(changed), results, workers=1, resume=True)
    with pytest.raises(SweepError, match=r"What changed: seed: 5 → 6"):
        run_sweep(parse_sweep({**SWEEP, "samples": 2, "seed": 6}), results, workers=1, resume=True)
    with pytest.raises(SweepError, match=r"What changed: samples: 2 → 4"):
        run_sweep(parse_sweep(SWEEP), results, workers=1, resume=True)
    assert results.read_bytes() == before
    assert json.loads(fingerprint_path(results).read_text())["samples"] == 2
    with pytest.raises(SweepError, match=r"exists with 2 samples and 0 failed; pass resume \(--resume\)"):
        run_sweep(parse_sweep(SWEEP), results, workers=1)
    rows = run_sweep(parse_sweep(SWEEP), results, workers=1, force=True)  # start over
    assert [r["sample"] for r in rows] == [0, 1, 2, 3]


def test_a_cut_last_row_is_dropped_and_its_sample_runs_again(tmp_path):
    results = tmp_path / "results.csv"
    full = run_sweep(parse_sweep(SWEEP), results, workers=1)
    text = results.read_text()
    results.write_text(text[: text.rindex("\n", 0, len(text) - 1) + 12])  # the last row cut after 11 characters
    assert [r["sample"] for r in read_results(results)] == [0, 1, 2]
    rows = run_sweep(parse_sweep(SWEEP), results, workers=1, resume=True)
    assert rows == full
    assert results.read_text() == text
    assert run_sweep(parse_sweep(SWEEP), results, workers=1, resume=True) == full  # and once more: nothing to do


def test_an_invalid_draw_fails_its_sample_only(tmp_path):
    # a normal distribution gives negative mass factors now and then: those samples fail, named, the rest run
    doc = {**SWEEP, "samples": 12, "parameters": {"mismatch.mass": {"normal": [1.0, 1.0]}}}
    results = tmp_path / "results.csv"
    rows = run_sweep(parse_sweep(doc), results, workers=1)
    failed = read_failures(failures_path(results))
    values = {i: sample_values(parse_sweep(doc).as_dict(), i)["mismatch.mass"] for i in range(12)}
    bad = sorted(i for i, m in values.items() if m <= 0)
    assert bad, "the seed must draw at least one negative factor"
    assert sorted(f["sample"] for f in failed) == bad
    assert sorted(r["sample"] for r in rows) == sorted(set(range(12)) - set(bad))
    for f in failed:
        assert float(f["mismatch.mass"]) == values[f["sample"]]
        assert "mass" in f["error"]
    out = tmp_path / "rep"
    summarize_results(parse_sweep(doc), rows, out, failed)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["failed"] == len(bad) and summary["failed_samples"] == bad and summary["samples"] == len(rows)
    assert f"{len(bad)} samples failed" in (out / "sweep_report.md").read_text()


@pytest.mark.parametrize("value", ["no", 1, "false"])
def test_sweep_booleans_are_booleans(value):
    with pytest.raises(SweepError, match="fmu: must be true or false"):
        parse_sweep({**SWEEP, "fmu": value})


def test_a_sweep_through_the_fmus_equals_the_offline_sweep(tmp_path):
    doc = {**SWEEP, "samples": 2, "base": {"duration": 0.6, "jumps": ["K", "none"]}}
    offline = run_sweep(parse_sweep(doc), tmp_path / "offline.csv", workers=1)
    fmu = run_sweep(parse_sweep({**doc, "fmu": True}), tmp_path / "fmu.csv", workers=1)
    assert [r["sample"] for r in fmu] == [0, 1]
    for a, b in zip(offline, fmu):
        assert a.keys() == b.keys()
        np.testing.assert_allclose([b[k] for k in a], [a[k] for k in a], rtol=1e-9)


def _descendants(pid: int) -> set[int]:
    children: dict[int, list[int]] = {}
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                ppid = int((entry / "stat").read_text().rsplit(")", 1)[1].split()[1])
            except (OSError, IndexError, ValueError):
                continue
            children.setdefault(ppid, []).append(int(entry.name))
    found, todo = set(), [pid]
    while todo:
        for c in children.get(todo.pop(), []):
            found.add(c)
            todo.append(c)
    return found


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


@pytest.mark.skipif(not Path("/proc").is_dir(), reason="reads the process table from /proc")
@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_stopping_a_sweep_of_ten_thousand_samples_is_quick_and_keeps_the_rows(tmp_path, signum):
    sweep_file = tmp_path / "big.toml"
    sweep_file.write_text('name = "big"\nsamples = 10000\nseed = 1\n[base]\nduration = 0.05\njumps = ["K"]\n'
                          '[parameters]\n"mismatch.stiffness" = { uniform = [0.9, 1.1] }\n')
    out = tmp_path / "out"
    # its own session, so that SIGINT goes to the whole process group as a terminal's Ctrl-C does
    child = _cli("sweep", str(sweep_file), "--workers", "2", "--out", str(out), cwd=tmp_path, start_new_session=True)
    results = out / "results.csv"
    _wait_for(lambda: len(read_results(results)) >= 3, 180, "three rows")
    workers = _descendants(child.pid)
    assert len(workers) >= 2
    kept_before = len(read_results(results))
    sent = time.monotonic()
    if signum == signal.SIGINT:
        os.killpg(child.pid, signum)
    else:
        child.send_signal(signum)
    _, err = child.communicate(timeout=30)
    took = time.monotonic() - sent
    assert took < 5.0, f"stopped {took:.1f} s after the signal"
    assert child.returncode == 128 + signum, err
    assert "rows kept" in err
    time.sleep(0.5)
    assert [p for p in workers if _alive(p)] == []
    rows = read_results(results)
    assert kept_before <= len(rows) < 10000
    assert len({r["sample"] for r in rows}) == len(rows)
    text = results.read_text()
    assert text.endswith("\n") and len(text.splitlines()) == len(rows) + 1  # whole rows only
