"""The twin experiment (docs/design.md §4–§6): a compliant plant with a few per cent mismatch,
60 s at 20 kHz; the observer must beat the open-loop simulation, and jumps must help."""

import numpy as np
import pytest

from syncobs import Mismatch, TwinExperiment
from syncobs.twin import IDENTIFICATION_UNCERTAINTY, drawn_system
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


def test_the_default_real_system_is_a_draw_of_the_declared_uncertainty(paper):
    exact = Mismatch().apply(paper)  # no factors: the exact model
    np.testing.assert_array_equal(exact.K, paper.K)
    drawn, gain = drawn_system(0)
    assert TwinExperiment().real[0] == drawn and TwinExperiment(draw=3).real[0] == drawn_system(3)[0]
    assert TwinExperiment().real[1].force_gain_error == gain != 0.0
    # every drawn factor within 4 standard deviations (normal) or inside its interval (uniform)
    values = {f: [getattr(drawn_system(i)[0], f) for i in range(200)] for f in ("stiffness", "damping", "friction")}
    for name, spec in IDENTIFICATION_UNCERTAINTY.items():
        field = name.split(".", 1)[1]
        if field not in values:
            continue
        kind, (a, b) = next(iter(spec.items()))
        v = np.array(values[field])
        if kind == "uniform":
            assert a <= v.min() and v.max() <= b
        else:
            assert abs(v.mean() - a) < 4 * b / np.sqrt(v.size) and 0.8 * b < v.std() < 1.2 * b
    real = TwinExperiment().real[0].apply(paper)
    assert not np.allclose(real.K, paper.K) and not np.allclose(real.C, paper.C)


def test_cli_prints_the_table(capsys):
    assert main(["twin", "--duration", "2", "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "observer (K)" in out and "simulation" in out and "e_q [%]" in out


def test_cli_reports_bad_input(capsys):
    assert main(["twin", "--duration", "-1", "--quiet"]) == 2
    assert "duration = -1.0 must be positive" in capsys.readouterr().err


def test_draws_report_the_distribution_over_real_systems(tmp_path, capsys):
    out = tmp_path / "draws"
    assert main(["twin", "--draws", "4", "--duration", "2", "--workers", "1", "--quiet", "--out", str(out)]) == 0
    table = capsys.readouterr().out
    assert "| observer (K) |" in table and "| simulation |" in table and "% of draws |" in table
    from syncobs.sweep import draw_statistics, read_results
    rows = read_results(out / "results.csv")
    assert [r["sample"] for r in rows] == [0, 1, 2, 3]
    # draw i of the table is TwinExperiment(draw=i): the same real system and the same numbers
    one = TwinExperiment(duration=2.0, draw=2).real[0]
    assert rows[2]["mismatch.stiffness"] == one.stiffness and rows[2]["mismatch.damping"] == one.damping
    stats = draw_statistics(rows)
    e_q = sorted(r["observer_K.e_q"] for r in rows)
    assert stats["observer_K"]["e_q"]["median"] == pytest.approx(0.5 * (e_q[1] + e_q[2]))
    share = np.mean([r["observer_K.e_q"] < r["simulation.e_q"] for r in rows])
    assert stats["observer_K"]["beats_simulation"] == share
    assert (out / "draws.md").read_text().strip() == table.strip()
    ratio = [r["simulation.e_q"] / r["observer_K.e_q"] for r in rows]
    assert stats["observer_K"]["ratio"] == {"median": pytest.approx(np.median(ratio)), "min": min(ratio)}
    assert f"{100 * (1 - share):.0f} % of draws" in table.splitlines()[2]


def test_draws_vary_the_excitation_unless_told_to_keep_one_record():
    """Draw i runs under the excitation of seed + i (its own record), or all under seed's with
    ``excitation="fixed"`` (the old single record); the records really differ."""
    from syncobs.sweep import _experiment, sample_values, twin_draws

    for excitation, seeds in (("per_sample", [5, 6, 7]), ("fixed", [5, 5, 5])):
        sweep = twin_draws(3, duration=1.0, seed=5, excitation=excitation).as_dict()
        exps = [_experiment(sweep, i, sample_values(sweep, i)) for i in range(3)]
        assert [e.seed for e in exps] == seeds
    F = [TwinExperiment(duration=1.0, seed=s).measure()[1].F for s in (5, 6)]
    assert not np.allclose(F[0], F[1])
