"""The comparison report (`syncobs report`, `syncobs compare`): metrics by hand, the report
folder on a short paper_twin run, Markdown tables that keep their columns, legible error
distributions, the collision of the close-up, and refusal of a run without a measurement."""

import dataclasses
import json
import os
import re

import numpy as np
import pytest
import matplotlib.pyplot as plt
from matplotlib.image import imread

from syncobs.cli import main
from syncobs.exceptions import RunFileError
from syncobs.cosim import load_scenario, run_scenario
from syncobs.cosim.scenario import parse_scenario
from syncobs.mcaplog import read_run
from syncobs.report import ReportError, analyse, compare_runs, make_report
from syncobs.report.analysis import choose_collision, collision_g_pre, time_to_synchronize
from syncobs.report.build import _md_row
from syncobs.report.figures import distributions_figure

METRIC_KEYS = {"scenario", "measurement", "samples", "duration_s", "step_s", "collisions", "estimates", "window_s"}
COLLISION_KEYS = {"collision_shown_s", "collision_g_pre_m", "collision_reason"}
ESTIMATE_KEYS = {"e_q_percent", "e_u_percent", "e_E_percent", "e_pf_percent", "time_to_synchronize_s"}


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    d = tmp_path_factory.mktemp("report")
    old = os.getcwd()
    os.chdir(d)
    out = {}
    for name, stop in (("paper_twin", 2.0), ("sync_demo", 3.0)):
        sc = load_scenario(name).with_stop(stop).with_output(d / f"{name}.mcap")
        assert run_scenario(sc).ok
        out[name] = d / f"{name}.mcap"
    doc = {"name": "no_measurement", "step": 5e-5, "stop": 0.01, "output": str(d / "plain.mcap"),
           "instances": {"plant": {"fmu": "ImpactPlant"}}}
    assert run_scenario(parse_scenario(doc)).ok
    out["plain"] = d / "plain.mcap"
    yield out
    os.chdir(old)


def test_time_to_synchronize_by_hand():
    t = np.arange(4000) * 1e-3  # 4 s, windows of 0.5 s
    d = np.where(t < 1.2, 1.0, 1e-3)
    # window means: 1, 1, (0.3·1 + 0.2·1e-3)/0.5 ≈ 0.6, then 1e-3; level 1e-3 → first window ≤ 2e-3 starts at 1.5 s
    assert time_to_synchronize(t, d) == pytest.approx(1.5)
    assert time_to_synchronize(t, np.full(t.size, 0.2)) == 0.0
    assert time_to_synchronize(t[:100], d[:100]) is None


@pytest.mark.slow
def test_collision_g_pre_from_logged_outputs(runs):
    run = read_run(runs["sync_demo"])
    t_c, g_pre = collision_g_pre(run, "observer")
    edges = np.flatnonzero(np.diff(run["observer"]["chi[1]"]) > 0) + 1
    np.testing.assert_array_equal(t_c, run["observer"]["t"][edges])  # the sample of each rising edge
    assert g_pre.size == edges.size > 3
    assert abs(g_pre[0]) > 1e-4 and np.all(np.abs(g_pre[-3:]) < 1e-5)  # wrong start, then synchronized


def test_report_folder_on_a_short_paper_twin(runs, tmp_path):
    out = make_report(runs["paper_twin"], tmp_path / "rep", window="0.5:1.5")
    for name in ("states", "errors", "collision", "g_pre", "distributions"):
        png = out / f"{name}.png"
        assert png.stat().st_size > 10_000, name
        pixels = imread(png)
        assert pixels.std() > 0.02, f"{name} looks blank"
    metrics = json.loads((out / "metrics.json").read_text())
    assert METRIC_KEYS | COLLISION_KEYS <= set(metrics)
    assert set(metrics["estimates"]) == {"observer", "simulation"}
    for entry in metrics["estimates"].values():
        assert ESTIMATE_KEYS <= set(entry)
    obs = metrics["estimates"]["observer"]
    assert obs["impacts"] == metrics["collisions"] > 0
    assert obs["e_q_percent"] < metrics["estimates"]["simulation"]["e_q_percent"]
    html = (out / "report.html").read_text()
    assert html.count("data:image/png;base64,") == 5
    md = (out / "report.md").read_text()
    assert "| observer |" in md and "![states](states.png)" in md
    # the table's figures are those of the run's own comparison
    comp = analyse(read_run(runs["paper_twin"]))
    assert obs["e_q_percent"] == pytest.approx(comp.estimates["observer"].summary["e_q_percent"])


def test_sync_demo_report_times_the_synchronization(runs, tmp_path):
    out = make_report(runs["sync_demo"], tmp_path / "rep")
    metrics = json.loads((out / "metrics.json").read_text())
    t_sync = metrics["estimates"]["observer"]["time_to_synchronize_s"]
    assert t_sync is not None and 0.0 < t_sync < 3.0


def test_run_without_measurement_is_refused(runs, tmp_path, capsys):
    with pytest.raises(ReportError, match="no measurement to compare with"):
        make_report(runs["plain"], tmp_path / "x")
    assert main(["report", str(runs["plain"])]) == 2
    assert "no measurement to compare with" in capsys.readouterr().err


@pytest.mark.slow
def test_cli_report_and_compare(runs, tmp_path, capsys):
    assert main(["report", str(runs["paper_twin"]), "--window", "0:1", "--out", str(tmp_path / "r")]) == 0
    assert (tmp_path / "r" / "report.html").is_file()
    assert main(["compare", str(runs["paper_twin"]), str(runs["sync_demo"])]) == 0
    out = capsys.readouterr().out
    assert "| paper_twin.mcap | observer |" in out and "| sync_demo.mcap | observer |" in out
    assert main(["report", str(runs["paper_twin"]), "--window", "5:1"]) == 2


def _md_cells(line):
    """The cells of a Markdown table row, split on the ``|`` a backslash does not escape."""
    cells, cell, escaped = [], "", False
    for ch in line.strip()[1:-1]:
        if escaped:
            cell, escaped = cell + ch, False
        elif ch == "\\":
            escaped = True
        elif ch == "|":
            cells, cell = cells + [cell.strip()], ""
        else:
            cell += ch
    return cells + [cell.strip()]


def _md_tables(text):
    tables, current = [], []
    for line in text.splitlines() + [""]:
        if line.startswith("|"):
            current.append(line)
        elif current:
            tables, current = tables + [current], []
    return tables


def test_markdown_cells_with_a_pipe_stay_one_cell():
    assert _md_cells(_md_row(["a|b", "c\\", "|g_pre|"])) == ["a|b", "c\\", "|g_pre|"]


def test_markdown_tables_keep_their_columns(runs, tmp_path):
    out = make_report(runs["sync_demo"], tmp_path / "rep")
    (table,) = _md_tables((out / "report.md").read_text())
    header = _md_cells(table[0])
    assert "median |g_pre| [µm]" in header
    assert all(len(_md_cells(row)) == len(header) for row in table)
    assert all(re.fullmatch(r"-{3,}", c) for c in _md_cells(table[1]))
    (table,) = _md_tables(compare_runs([runs["paper_twin"], runs["sync_demo"]]))
    header = _md_cells(table[0])
    assert header[0] == "run" and "median |g_pre| [µm]" in header
    assert len(table) == 2 + 3 and all(len(_md_cells(row)) == len(header) for row in table)
    html = (out / "report.html").read_text()
    assert "<th>median |g_pre| [µm]</th>" in html and "\\|" not in html  # HTML cells are not backslash-escaped


def test_distribution_tick_labels_do_not_overlap(runs):
    for name in ("paper_twin", "sync_demo"):
        for width in (None, 6.0):  # as written, and narrowed to about half
            fig = distributions_figure(analyse(read_run(runs[name])))
            if width:
                fig.set_size_inches(width, fig.get_size_inches()[1])
            fig.canvas.draw()
            renderer = fig.canvas.get_renderer()
            for ax in fig.axes:
                lo, hi = sorted(ax.get_xlim())
                labels = [lab for lab in ax.get_xticklabels()
                          if lab.get_visible() and lab.get_text() and lo <= lab.get_position()[0] <= hi]
                assert len(labels) >= 2, (name, ax.get_xlabel())
                boxes = [lab.get_window_extent(renderer) for lab in labels]
                for i, a in enumerate(boxes):
                    for b in boxes[i + 1:]:
                        assert not a.overlaps(b), (name, width, ax.get_xlabel(), [lab.get_text() for lab in labels])
            plt.close(fig)


def test_collision_close_up_is_representative_after_synchronization(runs, tmp_path):
    out = make_report(runs["sync_demo"], tmp_path / "rep")
    metrics = json.loads((out / "metrics.json").read_text())
    t_sync = metrics["estimates"]["observer"]["time_to_synchronize_s"]
    t_c, g_pre = collision_g_pre(read_run(runs["sync_demo"]), "observer")
    assert t_c[0] < t_sync  # the first collision is the synchronizing jump from the wrong start
    assert metrics["collision_reason"] == "representative"
    assert metrics["collision_shown_s"] > t_sync
    k = int(np.argmin(np.abs(t_c - metrics["collision_shown_s"])))
    assert metrics["collision_g_pre_m"] == pytest.approx(g_pre[k])
    after = np.abs(g_pre[t_c > t_sync])
    assert abs(abs(g_pre[k]) - np.median(after)) == pytest.approx(np.min(np.abs(after - np.median(after))))
    md = (out / "report.md").read_text()
    assert f"t = {t_c[k]:.4f} s" in md and "representative" in md


@pytest.mark.slow
def test_collision_close_up_at_an_asked_time(runs, tmp_path):
    t_c, g_pre = collision_g_pre(read_run(runs["sync_demo"]), "observer")
    asked = 0.5 * (t_c[2] + t_c[3]) - 1e-3  # nearer the third collision than the fourth
    out = make_report(runs["sync_demo"], tmp_path / "rep", collision=asked)
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["collision_shown_s"] == pytest.approx(t_c[2])
    assert metrics["collision_g_pre_m"] == pytest.approx(g_pre[2])
    assert metrics["collision_reason"] == "asked"
    assert "the nearest to the asked t" in (out / "report.md").read_text()
    with pytest.raises(ValueError, match="outside the run"):
        make_report(runs["sync_demo"], tmp_path / "x", collision=99.0)


def test_collision_falls_back_to_the_first(runs):
    comp = analyse(read_run(runs["sync_demo"]))
    obs = comp.estimates["observer"]
    early = obs.t_collisions <= time_to_synchronize(comp.t, obs.d / comp.scale)
    obs.t_collisions, obs.g_pre = obs.t_collisions[early], obs.g_pre[early]  # none after synchronization
    choice = choose_collision(comp)
    assert (choice.reason, choice.index, choice.t) == ("first", 0, obs.t_collisions[0])
    assert "the first one (no collision after synchronization" in choice.describe()


def test_the_report_reads_the_logged_model_and_an_old_log_through_the_reader(runs):
    # a log with <instance>/model.toml: the report's model is that table; a log from before it (the attachment
    # removed): the reader rebuilds it from the logged modelDescription and scenario, the same system
    from syncobs.report import system_of_run

    run = read_run(runs["paper_twin"])
    estimate = json.loads(run.metadata["compare"])["estimates"][0]
    logged = system_of_run(run, estimate)
    old = dataclasses.replace(run, attachments={k: v for k, v in run.attachments.items()
                                                if not k.endswith("/model.toml")})
    assert system_of_run(old, estimate).to_table() == logged.to_table()
    import tomllib
    assert logged.to_table() == tomllib.loads(run.attachments[f"{estimate}/model.toml"].decode())["system"]
    with pytest.raises(RunFileError, match="logged no model"):
        dataclasses.replace(run, attachments={}).model_table(estimate)


def test_an_old_log_names_theta_from_its_own_model_description():
    # before the FMUs named θ, a log held theta[i]: the reader names those channels from the descriptions the
    # log's modelDescription gave them, whatever the order of the build that reads it
    from syncobs.mcaplog.reader import _theta_by_name

    md = ('<fmiModelDescription><ModelVariables>'
          '<ScalarVariable name="theta[1]" description="adapted friction (factor on the model)"><Real/></ScalarVariable>'
          '<ScalarVariable name="theta[2]" description="adapted stop_offset (offset, m)"><Real/></ScalarVariable>'
          '</ModelVariables></fmiModelDescription>').encode()
    t = np.arange(3.0)
    data = {"adaptive": {"t": t, "theta[1]": t + 1, "theta[2]": t + 2, "theta_std[1]": t + 3, "theta_std[2]": t + 4}}
    named = _theta_by_name(data, {"adaptive/modelDescription.xml": md})["adaptive"]
    assert sorted(named) == ["t", "theta_friction", "theta_std_friction", "theta_std_stop_offset", "theta_stop_offset"]
    np.testing.assert_array_equal(named["theta_stop_offset"], t + 2)
    np.testing.assert_array_equal(named["theta_std_friction"], t + 3)
