"""The command line: version, build-fmu, the Foxglove layout, the progress bar, the run's table."""

import dataclasses
import io
import json
import re
import zipfile

import numpy as np
import pytest
from google.protobuf import descriptor_pb2
from mcap.reader import make_reader

from syncobs import __version__
from syncobs.cli import _Progress, main
from syncobs.mcaplog import read_run
from syncobs.mcaplog.layout import SHIPPED_KINDS, foxglove_layout, layout_text, shipped_layout
from syncobs.report.table import TABLE_VECTORS, comparison_table, run_summaries

from helpers import run_shipped


def test_version(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0
    assert capsys.readouterr().out.strip() == f"syncobs {__version__}"


def test_build_fmu_builds_the_three_fmus(tmp_path, capsys):
    assert main(["build-fmu", "--native", "--out", str(tmp_path), "--only", "SyncObserver"]) == 0
    assert capsys.readouterr().out.split() == [str(tmp_path / "SyncObserver.fmu")]
    with zipfile.ZipFile(tmp_path / "SyncObserver.fmu") as zf:
        assert "binaries/linux64/SyncObserver.so" in zf.namelist()


class _Terminal(io.StringIO):
    def isatty(self):
        return True


def test_the_progress_bar_draws_its_last_line_once():
    out = _Terminal()
    bar = _Progress(out)
    for k in (0, 500, 1000, 1000):  # the loop reports the end, then the run once more
        bar(k, 1000)
    bar.finish()
    text = out.getvalue()
    assert text.count("1000/1000 steps") == 1 and text.endswith("\n") and text.count("\n") == 1


def test_an_interrupted_bar_ends_its_line():
    out = _Terminal()
    bar = _Progress(out)
    bar(10, 1000)
    bar.finish()
    bar.finish()
    assert out.getvalue().count("\n") == 1


@pytest.fixture(scope="module")
def paper_twin_log(tmp_path_factory):
    return run_shipped("paper_twin", tmp_path_factory.mktemp("layout"), 0.5, native=True)


def _fields(schema) -> set[str]:
    fds = descriptor_pb2.FileDescriptorSet.FromString(schema.data)
    return {f.name for file in fds.file for m in file.message_type for f in m.field}


def test_the_shipped_layout_is_the_paper_twin_layout_and_its_paths_exist(paper_twin_log, tmp_path, capsys):
    shipped = shipped_layout().read_text(encoding="utf-8")
    assert shipped == layout_text(foxglove_layout("replay", ["observer", "simulation"], kinds=SHIPPED_KINDS))
    assert main(["layout", str(paper_twin_log), "--out", str(tmp_path / "l.json")]) == 0
    assert (tmp_path / "l.json").read_text(encoding="utf-8") == shipped  # the command makes the same for the run
    with open(paper_twin_log, "rb") as fh:
        summary = make_reader(fh).get_summary()
    fields = {ch.topic: _fields(summary.schemas[ch.schema_id]) for ch in summary.channels.values()}
    layout = json.loads(shipped)
    paths = [p["value"] for panel in layout["configById"].values() for p in panel.get("paths", [])]
    assert len(paths) >= 8
    for path in paths:  # topic, optional filters {…}, then .field
        m = re.fullmatch(r"(/[^.{]+)((?:\{[^}]*\})*)\.(\w+)", path)
        assert m, path
        assert m.group(1) in fields, path
        assert m.group(3) in fields[m.group(1)], path
    assert layout["configById"]["RawMessages!events"]["topicPath"] in fields


def test_the_run_table_reads_q_and_u_only_and_equals_the_table_of_the_whole_log(tmp_path, monkeypatch, capsys):
    """``syncobs run`` prints its table from q, u and t of the log alone: the same numbers as the measures of the
    whole log read back (``read_run`` of every variable, then :func:`run_summaries`)."""
    monkeypatch.chdir(tmp_path)
    log = tmp_path / "paper_twin.mcap"
    assert main(["run", "paper_twin", "--native", "--stop-time", "0.5", "--out", str(log)]) == 0
    printed = capsys.readouterr().out
    whole = read_run(log)
    assert printed.endswith(comparison_table(whole) + "\n")
    part = read_run(log, vectors=TABLE_VECTORS)
    assert {name: set(cols) for name, cols in part.data.items()} == \
        {name: {"t", "q[1]", "q[2]", "u[1]", "u[2]"} for name in ("replay", "observer", "simulation")}
    assert set(whole.data["observer"]) > set(part.data["observer"])
    ours, theirs = run_summaries(part), run_summaries(whole)
    assert list(ours) == list(theirs) == ["observer", "simulation"]
    for name in ours:
        assert dataclasses.astuple(ours[name]) == dataclasses.astuple(theirs[name])
        assert all(np.isfinite(dataclasses.astuple(ours[name])))
