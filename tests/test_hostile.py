"""Hostile input to the command line: every case ends in one line naming the fault and exit status 2,
never a traceback, a hang or exit 0 with nonsense. The command runs in a child process with a
timeout where the old code blocked or could block."""

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from syncobs import paper_2dof
from syncobs.cli import main
from syncobs.plant import RigidPlant
from syncobs.twin import TwinExperiment

ROOT = Path(__file__).resolve().parents[1]
TIMEOUT = 120.0
"""Seconds a refused command may take in a child process (imports on a loaded machine), far beyond
what a refusal needs: a command still running then is blocked."""


def _cli(*args, cwd) -> subprocess.CompletedProcess:
    try:
        return subprocess.run([sys.executable, "-m", "syncobs", *map(str, args)], cwd=cwd, capture_output=True,
                              text=True, timeout=TIMEOUT, stdin=subprocess.DEVNULL)
    except subprocess.TimeoutExpired:
        pytest.fail(f"syncobs {' '.join(map(str, args))} still running after {TIMEOUT:g} s (blocked)")


def _refused(proc: subprocess.CompletedProcess, *words: str) -> str:
    """The command's error line: exit status 2, no traceback, and after nothing but argparse's usage lines
    (or the stage lines of a command that began), one line ``syncobs…: error: …`` holding ``words``."""
    err = proc.stderr.strip()
    assert proc.returncode == 2, (proc.returncode, proc.stdout[-2000:], err[-2000:])
    assert "Traceback" not in err, err
    line = err.splitlines()[-1]
    assert line.startswith("syncobs") and ": error: " in line, err
    for word in words:
        assert word in line, err
    return line


# -- 1. the twin's sampling rate ----------------------------------------------------------------------

def _free_motion_peak(rate: float) -> float:
    """max |q| of the undamped, frictionless paper system far from its stop, started on its top mode
    (unit amplitude), after 400 steps of the midpoint scheme at ``rate``."""
    model = paper_2dof(g0=1.0, c1=0.0, c2=0.0, mu1=0.0, mu2=0.0)
    lam, modes = np.linalg.eig(np.linalg.solve(model.M, model.K))
    top = modes[:, np.argmax(lam.real)].real
    with np.errstate(all="ignore"):
        q = RigidPlant(model, 1.0 / rate).simulate(np.zeros(401), q0=top / np.max(np.abs(top)) * 1e-3).q
    return float(np.max(np.abs(q))) / 1e-3 if np.all(np.isfinite(q)) else np.inf


def test_the_twin_rate_bound_is_where_the_scheme_turns_unstable():
    bound = TwinExperiment().lowest_rate
    # the bound is the scheme's (ω h = 2), above the excitation's Nyquist rate (2 × 10 Hz)
    assert bound > 20.0
    assert _free_motion_peak(1.01 * bound) < 20.0
    assert _free_motion_peak(0.99 * bound) > 1e6


@pytest.mark.parametrize("rate", ["1", "46", "0.5e-3"])
def test_twin_refuses_a_rate_below_the_bound(rate, capsys):
    assert main(["twin", "--rate", rate, "--duration", "2", "--quiet"]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    err = captured.err.strip()
    assert len(err.splitlines()) == 1 and f"rate = {float(rate):g} Hz is too low" in err
    assert f"{TwinExperiment().lowest_rate:.4g} Hz" in err


# -- 2. inputs that are not regular files --------------------------------------------------------------

_FIFO_COMMANDS = [
    ("adapt", "{fifo}.csv"),
    ("adapt", "{fifo}.mcap"),
    ("identify", "{fifo}.csv"),
    ("build-fmu", "--native", "--only", "MeasurementReplay", "--out", "fmus", "--data", "{fifo}.csv"),
    ("info", "{fifo}.mcap"),
    ("report", "{fifo}.mcap"),
    ("export", "{fifo}.mcap", "--out", "x.csv"),
    ("layout", "{fifo}.mcap"),
    ("compare", "{fifo}.mcap"),
    ("run", "{fifo}.toml"),
    ("export-ssp", "{fifo}.toml"),
    ("sweep", "{fifo}.toml"),
    ("twin", "--model", "{fifo}.toml"),
    ("adapt", "/dev/null"),
]


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="named pipes")
@pytest.mark.parametrize("command", _FIFO_COMMANDS, ids=lambda c: " ".join(c).replace("{fifo}", "pipe"))
def test_a_named_pipe_as_input_is_refused_without_blocking(tmp_path, command):
    for suffix in (".csv", ".mcap", ".toml"):
        os.mkfifo(tmp_path / f"pipe{suffix}")
    args = [a.format(fifo=tmp_path / "pipe") for a in command]
    kind = "a device" if "/dev/null" in args else "a named pipe"
    _refused(_cli(*args, cwd=tmp_path), f"is {kind}, not a regular")


@pytest.mark.parametrize("command", [("adapt", "{d}"), ("info", "{d}"), ("run", "{d}"), ("sweep", "{d}"),
                                     ("twin", "--model", "{d}")], ids=lambda c: c[0])
def test_a_directory_as_input_is_refused(tmp_path, command, capsys):
    assert main([a.format(d=tmp_path) for a in command]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and f"{tmp_path}: is a directory" in err, err


# -- 3. TOML nested deeper than the parser recurses -----------------------------------------------------

@pytest.mark.parametrize("nesting", ["x = " + "[" * 5000 + "]" * 5000, "x = " + "{a = " * 5000 + "1" + "}" * 5000],
                         ids=["arrays", "inline-tables"])
@pytest.mark.parametrize("command", [("run", "{f}"), ("export-ssp", "{f}"), ("sweep", "{f}"),
                                     ("twin", "--model", "{f}"), ("identify", "m.csv", "--model", "{f}")],
                         ids=lambda c: c[0])
def test_deeply_nested_toml_is_refused_naming_the_file(tmp_path, command, nesting, capsys):
    path = tmp_path / "deep.toml"
    path.write_text(nesting + "\n", encoding="utf-8")
    (tmp_path / "m.csv").write_text("t,F,chi\n0,0,0\n0.001,0,0\n0.002,0,0\n", encoding="utf-8")
    assert main([a.format(f=path) if a != "m.csv" else str(tmp_path / a) for a in command]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and f"{path}: arrays or inline tables nested too deeply" in err, err


# -- 7. the hostile-input pass: what it found, fixed -----------------------------------------------------

_HOSTILE = [
    (("twin", "--duration", "1e-9"), "duration × rate = 2e-05 steps: a record needs at least one"),
    (("twin", "--duration", "1e300"), "duration × rate = 2e+304 steps"),
    (("twin", "--rate", "1e300"), "duration × rate = 1.3e+302 steps"),
    (("twin", "--rate", "1e12", "--duration", "130"), "not enough memory for what was asked"),
    (("twin", "--rate", "nan"), "argument --rate: nan is not a finite number"),
    (("twin", "--seed", "-1"), "argument --seed: -1 is not a whole number ≥ 0"),
    (("twin", "--draw", "-1"), "argument --draw: -1 is not a whole number ≥ 0"),
    (("twin", "--draws", "0"), "argument --draws: 0 is not a whole number ≥ 1"),
    (("twin", "--draws", "1", "--workers", "0"), "argument --workers: 0 is not a whole number ≥ 1"),
    (("sweep", "stiffness_mismatch", "--workers", "-2"), "argument --workers: -2 is not a whole number ≥ 1"),
    (("sweep", "stiffness_mismatch", "--samples", "0"), "argument --samples: 0 is not a whole number ≥ 1"),
    (("sweep", "stiffness_mismatch", "--samples", "99999999999999999999", "--out", "s"),
     "--samples 99999999999999999999: at most 10_000_000"),
    (("run", "fifo_source.toml"), "measurement.source: "),
    (("run", "sync_demo", "--stop-time", "nan"), "argument --stop-time: nan is not a finite number"),
    (("run", "sync_demo", "--live-wait", "inf"), "argument --live-wait: inf is not a finite number"),
    (("identify", "m.csv", "--threshold", "nan"), "argument --threshold: nan is not a positive finite number"),
    (("identify", "m.csv", "--threshold", "-1"), "argument --threshold: -1 is not a positive finite number"),
    (("adapt", "m.csv", "--warmup", "inf"), "argument --warmup: inf is not a finite number"),
    (("adapt", "m.csv", "--forgetting", "nan"), "argument --forgetting: nan is not a finite number"),
    (("report", "r.mcap", "--collision", "nan"), "argument --collision: nan is not a finite number"),
    (("twin", "--model", "garbage.toml"), "garbage.toml: not UTF-8 text (byte 128)"),
    (("sweep", "garbage.toml"), "garbage.toml: not UTF-8 text (byte 128)"),
    (("build-fmu", "--native", "--only", "SyncObserver", "--out", "taken"), "--out taken: exists and is not a folder"),
    (("adapt", "m.csv", "--out", "taken"), "--out taken: exists and is not a folder"),
    (("sweep", "stiffness_mismatch", "--out", "taken"), "--out taken: exists and is not a folder"),
    (("twin", "--draws", "1", "--out", "taken"), "--out taken: exists and is not a folder"),
]


@pytest.mark.parametrize("args, message", _HOSTILE, ids=[" ".join(a) for a, _ in _HOSTILE])
def test_hostile_input_is_one_line_and_exit_2(tmp_path, args, message):
    (tmp_path / "garbage.toml").write_bytes(bytes(range(256)) * 8)
    (tmp_path / "m.csv").write_text("t,F,chi\n0,0,0\n0.001,0,0\n0.002,0,0\n", encoding="utf-8")
    (tmp_path / "taken").write_text("a file the user has\n", encoding="utf-8")
    (tmp_path / "fifo_source.toml").write_text((ROOT / "scenarios" / "sync_demo.toml").read_text(encoding="utf-8")
                                               .replace('source = "twin"', 'source = "taken_dir"'), encoding="utf-8")
    (tmp_path / "taken_dir").mkdir()
    line = _refused(_cli(*args, cwd=tmp_path), message)
    if "fifo_source.toml" in args:
        assert "taken_dir: is a directory, not a measurement file" in line
    assert (tmp_path / "taken").read_text(encoding="utf-8") == "a file the user has\n"
