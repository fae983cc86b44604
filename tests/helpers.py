"""Helpers shared by the tests (importable as ``helpers``: tests/ is on sys.path under pytest)."""

import os
import shutil
import subprocess

import numpy as np

from syncobs import ModulatedExcitation

H_PAPER = 5e-5
"""20 kHz, the paper's sampling rate."""


def excitation_record(duration: float, h: float = H_PAPER, seed: int = 1) -> np.ndarray:
    """The §5 excitation sampled at t_k = k h, shape (N,)."""
    n = int(round(duration / h)) + 1
    return ModulatedExcitation(duration, seed=seed).force(np.arange(n) * h)


def run_shipped(name: str, folder, stop: float, native: bool = False):
    """Run a shipped scenario to ``folder/<name>.mcap`` with ``folder`` as the working directory
    (its measurement stage writes under runs/ there); returns the log's path."""
    import os
    from pathlib import Path

    from syncobs.cosim import load_scenario, run_scenario

    folder = Path(folder)
    old = os.getcwd()
    os.chdir(folder)
    try:
        scenario = load_scenario(name).with_stop(stop).with_output(folder / f"{name}.mcap").with_native(native)
        result = run_scenario(scenario, force=True)
    finally:
        os.chdir(old)
    assert result.ok, result.reason
    return folder / f"{name}.mcap"


def force_rates(F: np.ndarray, h: float) -> np.ndarray:
    """(F_{k+1} − F_k) / h per sample, 0 at the last: the F_rate an FMU gets for input_hold "foh"."""
    F = np.asarray(F, dtype=float).reshape(len(F), -1)
    rates = np.zeros_like(F)
    rates[:-1] = (F[1:] - F[:-1]) / h
    return rates


def replay_doc(tmp_path, data, **changes) -> dict:
    """A scenario document: the native MeasurementReplay of ``data`` feeding a SyncObserver (F, chi) for
    0.01 s at 20 kHz, its log in ``tmp_path``; ``changes`` replace top-level keys."""
    doc = {"name": "replayed", "step": H_PAPER, "stop": 0.01, "output": str(tmp_path / "run.mcap"), "native": True,
           "instances": {"replay": {"fmu": "MeasurementReplay", "parameters": {"file": str(data)}},
                         "observer": {"fmu": "SyncObserver"}},
           "connections": ["replay.F -> observer.F", "replay.chi -> observer.chi"]}
    doc.update(changes)
    return doc


def comma_locale(folder):
    """A locale whose decimal point is a comma, and the environment that makes it available: an
    installed one, or de_DE.UTF-8 compiled into folder by localedef (no root needed); None if neither."""
    installed = subprocess.run(["locale", "-a"], capture_output=True, text=True).stdout.split() if shutil.which("locale") else []
    for name in ("de_DE.utf8", "fr_FR.utf8", "de_DE.UTF-8", "fr_FR.UTF-8"):
        if name in installed:
            return name, dict(os.environ)
    if shutil.which("localedef") is None:
        return None
    subprocess.run(["localedef", "-i", "de_DE", "-f", "UTF-8", str(folder / "de_DE.UTF-8")], capture_output=True)
    if not (folder / "de_DE.UTF-8").exists():
        return None
    return "de_DE.UTF-8", dict(os.environ, LOCPATH=str(folder))
