"""The twin experiment (DESIGN §4–§6): a compliant plant with a few per cent mismatch,
60 s at 20 kHz; the observer must beat the open-loop simulation, and jumps must help."""

import numpy as np
import pytest

from syncobs import Mismatch, TwinExperiment
from syncobs.cli import main


@pytest.fixture(scope="module")
def twin():
    return TwinExperiment(duration=60.0, rate=20e3, jumps=("K", "none")).run()


def test_observer_beats_simulation_and_jumps_help(twin):
    s = twin.summaries
    assert twin.measurement.chi.shape == (1_200_001, 1)
    impacts = int(np.sum(np.diff(twin.measurement.chi[:, 0].astype(int)) == 1))
    assert impacts > 100
    for key in ("e_q", "e_u", "e_pf"):
        assert getattr(s["observer (K)"], key) < getattr(s["simulation"], key), key
        assert getattr(s["observer (K)"], key) < getattr(s["observer (none)"], key), key
    # the observer counted every detected collision
    assert twin.estimates["observer (K)"].collisions.size == impacts
    for est in twin.estimates.values():
        assert est.unconverged_steps == 0


def test_mismatch_changes_the_real_plant(paper):
    real = Mismatch().apply(paper)
    assert not np.allclose(real.K, paper.K) and not np.allclose(real.C, paper.C)
    exact = Mismatch(mass=1, damping=1, stiffness=1, coupling_stiffness=1, friction=1, restitution=1).apply(paper)
    np.testing.assert_array_equal(exact.K, paper.K)


def test_cli_prints_the_table(capsys):
    assert main(["twin", "--duration", "2", "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "observer (K)" in out and "simulation" in out and "e_q [%]" in out


def test_cli_reports_bad_input(capsys):
    assert main(["twin", "--duration", "-1", "--quiet"]) == 2
    assert "duration = -1.0 must be positive" in capsys.readouterr().err
