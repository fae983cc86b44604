"""The comparison table of a run that just ended, from what the master held in memory (issue 23), against the
table of the same run read back from its log."""

from pathlib import Path

import numpy as np
import pytest

from syncobs.cli import main
from syncobs.cosim import load_scenario, run_scenario
from syncobs.cosim.scenario import parse_scenario
from syncobs.mcaplog import read_run
from syncobs.report.table import TABLE_VECTORS, comparison_table, run_summaries

STOP = 0.3


@pytest.fixture(scope="module")
def workdir(tmp_path_factory):
    """The working folder of the module's runs (their twin measurement goes under its runs/)."""
    with pytest.MonkeyPatch.context() as patch:
        patch.chdir(tmp_path_factory.mktemp("table_data"))
        yield Path.cwd()


@pytest.fixture(scope="module")
def held(workdir):
    """paper_twin for STOP seconds with the table's data held, small blocks (many flushes), and its log read back."""
    scenario = load_scenario("paper_twin").with_stop(STOP).with_output(workdir / "paper_twin.mcap")
    doc = {**scenario.doc, "block_steps": 997}
    scenario = parse_scenario(doc).with_stop(STOP).with_output(workdir / "paper_twin.mcap")
    result = run_scenario(scenario, table=True, force=True)
    assert result.ok and result.table_data is not None
    return scenario, result, read_run(result.output, vectors=TABLE_VECTORS)


def test_the_held_vectors_and_models_are_those_of_the_log(held):
    scenario, result, run = held
    data = result.table_data
    names = [scenario.compare["measurement"], *scenario.compare["estimates"]]
    for name in names:
        for vector in TABLE_VECTORS:
            logged = run.vector(name, vector)
            assert logged.shape[0] == scenario.n_steps + 1 and logged.shape[0] > 3 * 997
            assert np.array_equal(data.vector(name, vector), logged)
    for name in scenario.compare["estimates"]:
        assert data.model_table(name) == run.model_table(name)
    for key in ("scenario", "compare", "steps", "step"):
        assert data.metadata[key] == run.metadata[key]


def test_the_held_table_is_the_logged_table_bit_for_bit(held):
    _, result, run = held
    assert run_summaries(result.table_data) == run_summaries(run)  # float fields compared exactly
    assert comparison_table(result.table_data) == comparison_table(run)


def test_the_command_prints_the_table_of_its_log(workdir, capsys):
    out = workdir / "cli.mcap"
    assert main(["run", "paper_twin", "--stop-time", str(STOP), "--out", str(out), "--force"]) == 0
    printed = capsys.readouterr().out
    assert printed.endswith(comparison_table(read_run(out, vectors=TABLE_VECTORS)) + "\n")


def test_a_run_whose_log_drops_a_vector_is_read_back_for_the_table(workdir):
    doc = {**load_scenario("paper_twin").doc, "log": {"signals": ["replay.*", "observer.q", "simulation.*"]}}
    scenario = parse_scenario(doc).with_stop(0.01).with_output(workdir / "no_u.mcap")
    result = run_scenario(scenario, table=True, force=True)
    assert result.ok and result.table_data is None  # the table reads the log, which names what is missing
    with pytest.raises(KeyError, match=r"observer has no variable u\[1\]"):
        comparison_table(read_run(result.output, vectors=TABLE_VECTORS))


def test_without_table_nothing_is_held(workdir):
    scenario = load_scenario("paper_twin").with_stop(0.01).with_output(workdir / "plain.mcap")
    assert run_scenario(scenario, force=True).table_data is None


def test_the_vectors_are_the_rows_added_in_order_beyond_the_planned_length_too():
    from syncobs.cosim.table_data import TableData

    rng = np.random.default_rng(0)
    blocks = [rng.normal(size=(k, 5)) for k in (3, 4, 2)]
    data = TableData("run.mcap", {"a": {"q": [1, 2], "u": [4, 0]}}, {}, rows=5)  # u's columns not in order
    for block in blocks:
        data.add({"a": block})
    data.finish({"steps": 8})
    rows = np.concatenate(blocks)
    assert np.array_equal(data.vector("a", "q"), rows[:, [1, 2]])
    assert np.array_equal(data.vector("a", "u"), rows[:, [4, 0]])
    assert data.metadata == {"steps": "8"}
    with pytest.raises(KeyError, match=r"a has no variable F\[1\]"):
        data.vector("a", "F")
