"""The MCAP run log read by readers we did not write.

- ``pymcap-cli doctor`` checks the container against the MCAP specification;
- the TypeScript reader ``@mcap/core`` (with ``fzstd`` for the zstd chunks) and
  ``protobufjs`` decode every message of every channel from the schema's
  FileDescriptorSet alone (tests/js/read_mcap.mjs), and what they see must equal
  what :func:`syncobs.mcaplog.read_run` reports.

The JavaScript part needs ``node`` and ``npm`` on PATH (and the npm registry, or
its cache, for ``npm ci`` in tests/js); without them it is skipped.
"""

from __future__ import annotations

import dataclasses
import json
import math
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from syncobs.cosim import load_scenario, run_scenario
from syncobs.cosim.scenario import parse_scenario
from syncobs.mcaplog import read_run

from helpers import unhealthy_replay

JS_DIR = Path(__file__).parent / "js"
SCENARIOS = [("sync_demo", 0.5), ("paper_twin", 0.2)]


def _pymcap_cli() -> str | None:
    here = Path(sys.executable).with_name("pymcap-cli")
    return str(here) if here.is_file() else shutil.which("pymcap-cli")


def _view_field(variable: str) -> str:
    """The protobuf field name expected for a variable, written out here independently: q[1] → q_1."""
    return re.sub(r"[^0-9A-Za-z_]+", "_", variable).strip("_")


# ---------------------------------------------------------------- fixtures

@pytest.fixture(scope="module", params=SCENARIOS, ids=[name for name, _ in SCENARIOS])
def logged(request, tmp_path_factory):
    """``(path, run)``: a fresh MCAP log of a shipped scenario, and what read_run makes of it."""
    name, stop = request.param
    out = tmp_path_factory.mktemp(f"mcap_{name}")
    scenario = load_scenario(name).with_stop(stop).with_output(out / f"{name}.mcap")
    if scenario.measurement is not None:  # keep the twin experiment's CSV out of the work tree
        scenario = dataclasses.replace(
            scenario, measurement=dataclasses.replace(scenario.measurement, file=out / f"{name}_measurement.csv"))
    result = run_scenario(scenario)
    assert result.ended == "completed", result.reason
    return scenario.output, read_run(scenario.output)


@pytest.fixture(scope="session")
def js_reader():
    """tests/js installed once per session; returns the node executable."""
    node, npm = shutil.which("node"), shutil.which("npm")
    if node is None or npm is None:
        pytest.skip("node and npm are not on PATH: the @mcap/core reader check needs Node.js")
    cmd = [npm, "ci"] if (JS_DIR / "package-lock.json").is_file() else [npm, "install"]
    proc = subprocess.run(cmd + ["--no-audit", "--no-fund", "--loglevel=error"], cwd=JS_DIR,
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, f"{' '.join(cmd)} in {JS_DIR} failed:\n{proc.stdout}\n{proc.stderr}"
    return node


def _js_read(node: str, path: Path) -> dict:
    proc = subprocess.run([node, str(JS_DIR / "read_mcap.mjs"), str(path)], cwd=JS_DIR,
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, f"read_mcap.mjs failed on {path}:\n{proc.stderr}"
    return json.loads(proc.stdout)


@pytest.fixture(scope="module")
def js_summary(js_reader, logged):
    path, _ = logged
    return _js_read(js_reader, path)


@pytest.fixture(scope="module")
def unhealthy(tmp_path_factory):
    """``(path, run)``: the log of a replay whose observer rejects onsets, loses synchronization and drops stamps."""
    result = run_scenario(parse_scenario(unhealthy_replay(tmp_path_factory.mktemp("mcap_unhealthy"))))
    assert result.ok, result.reason
    return result.output, read_run(result.output)


# ---------------------------------------------------------------- pymcap-cli doctor

def test_doctor_reports_no_error_or_warning(logged):
    cli = _pymcap_cli()
    if cli is None:
        pytest.skip("pymcap-cli is not installed")
    path, _ = logged
    proc = subprocess.run([cli, "doctor", str(path), "--format", "jsonl"], capture_output=True, text=True,
                          timeout=300)
    records = [json.loads(line) for line in proc.stdout.splitlines() if line.strip()]
    findings = [r for r in records if r.get("type") == "finding"]
    summaries = [r for r in records if r.get("type") == "summary"]
    bad = [f for f in findings if f["severity"] in ("error", "warning")]
    assert not bad, "doctor findings:\n" + "\n".join(
        f"{f['severity']} {f['code']} @{f['offset']} {f['record']}: {f['message']}" for f in bad[:20])
    assert proc.returncode == 0, proc.stderr
    assert len(summaries) == 1 and summaries[0]["complete"], proc.stdout[-2000:]
    assert summaries[0]["errors"] == 0 and summaries[0]["warnings"] == 0
    # info only; NON_MONOTONIC_LOG_TIME is expected: view messages interleave with the blocks
    assert summaries[0]["messages"] == sum(logged[1].channels.values())


# ---------------------------------------------------------------- @mcap/core + protobufjs

def test_js_sees_the_same_topics_and_counts(logged, js_summary):
    _, run = logged
    counts = {topic: entry["count"] for topic, entry in js_summary["topics"].items()}
    assert counts == run.channels
    # the file's statistics list the channels that have messages
    assert js_summary["statistics"]["channel_message_counts"] == {t: n for t, n in run.channels.items() if n}
    assert js_summary["statistics"]["message_count"] == sum(run.channels.values())
    assert js_summary["compression"] == ["zstd"]
    assert js_summary["header"]["library"] == "syncobs"
    for instance in run.data:
        assert f"/{instance}/block" in counts and f"/{instance}/view" in counts


def test_js_decodes_every_message_by_its_schema(js_summary):
    assert js_summary["schema_errors"] == {}
    for topic, entry in js_summary["topics"].items():
        assert entry["schema_error"] is None, (topic, entry["schema_error"])
        assert entry["schema_encoding"] == "protobuf" and entry["message_encoding"] == "protobuf", topic
        assert entry["type"] == entry["schema"], topic  # the schema name is the message's full name
        assert entry["decode_errors"] == [], (topic, entry["decode_errors"])
        assert entry["unknown_fields"] == 0, topic  # nothing on the wire that the schema does not declare
        assert entry["count"] > 0 or topic in ("/events", "/health"), topic  # a short run may see no collision


def test_js_blocks_equal_read_run(logged, js_summary):
    _, run = logged
    for instance, cols in run.data.items():
        entry = js_summary["topics"][f"/{instance}/block"]
        variables = [v for v in cols if v != "t"]
        assert entry["type"] == "syncobs.Block"
        assert entry["fields"] == ["instance", "first_step", "step", "t", "signals"]
        assert entry["field_types"]["t"] == "repeated double"
        assert entry["field_types"]["first_step"] == "uint64"
        assert entry["instances"] == [instance]
        assert entry["signals"] == variables
        assert json.loads(entry["channel_metadata"]["variables"]) == variables
        assert entry["samples"] == cols["t"].size
        assert entry["first_t"] == cols["t"][0] and entry["last_t"] == cols["t"][-1]
        assert entry["signal_lengths_ok"] and entry["first_steps_contiguous"] and entry["log_times_ok"]
        assert entry["first_step"] == 0
        assert entry["steps"] == [float(run.metadata["step"])]
        for var in variables:
            stats, values = entry["signal_stats"][var], cols[var]
            assert stats["finite"] == bool(np.isfinite(values).all()), var
            assert stats["first"] == values[0] and stats["last"] == values[-1], var
            assert math.isclose(stats["sum"], float(values.sum()), rel_tol=1e-9,
                                abs_tol=1e-9 * float(np.abs(values).sum()) + 1e-300), var


def test_js_view_and_error_fields(logged, js_summary):
    _, run = logged
    topics = js_summary["topics"]
    for instance, cols in run.data.items():
        entry = topics[f"/{instance}/view"]
        variables = [v for v in cols if v != "t"]
        assert entry["fields"] == ["t"] + [_view_field(v) for v in variables]
        assert set(entry["field_types"].values()) == {"double"}
        if "q[1]" in variables:
            assert "q_1" in entry["fields"] and "u_2" in entry["fields"]
        stride = int(entry["channel_metadata"]["stride"])
        # every stride-th sample, and both samples around each change of a discrete variable
        k = np.arange(cols["t"].size)
        keep = k % stride == 0
        for v in variables:
            if v.split("[")[0] in ("chi", "impacts", "jumped", "collisions"):
                change = np.flatnonzero(np.diff(cols[v]) != 0)
                keep[change] = keep[change + 1] = True
        assert entry["count"] == int(keep.sum())
        assert entry["first_t"] == cols["t"][0]
        assert entry["last_t"] == cols["t"][np.flatnonzero(keep)[-1]]
    errors = [t for t in topics if t.startswith("/error/")]
    assert errors, "no /error/<instance> topic"
    for topic in errors:
        entry = topics[topic]
        assert topic.removeprefix("/error/") in run.data
        assert entry["fields"] == ["t", "e_q", "e_u"]
        assert set(entry["field_types"].values()) == {"double"}


def test_js_metadata_and_attachments(logged, js_summary):
    _, run = logged
    assert js_summary["metadata"]["syncobs"] == run.metadata
    assert js_summary["metadata"]["syncobs"]["ended"] == "completed"
    assert js_summary["metadata"]["syncobs"]["steps"] == js_summary["metadata"]["syncobs"]["planned_steps"]
    names = set(js_summary["attachments"])
    assert names == set(run.attachments)
    assert "scenario.toml" in names
    for instance in run.data:
        assert f"{instance}/modelDescription.xml" in names
    for name, attachment in js_summary["attachments"].items():
        assert attachment["size"] == len(run.attachments[name]), name


def test_js_decodes_the_health_topic_as_read_run(js_reader, unhealthy):
    path, run = unhealthy
    entry = _js_read(js_reader, path)["topics"]["/health"]
    assert entry["type"] == "syncobs.Health"
    assert entry["fields"] == ["t", "instance", "kind", "contact", "sample", "synchronized", "count", "g_pre", "reason"]
    assert entry["decode_errors"] == [] and entry["unknown_fields"] == 0
    assert {m["kind"] for m in entry["messages"]} == {"warm-up", "synchronized", "lost", "rejected", "stamp_dropped"}
    keys = ("t", "instance", "kind", "contact", "sample", "synchronized", "count", "reason")
    seen = sorted((tuple(m[k] for k in keys) for m in entry["messages"]), key=lambda m: (m[4], m[3]))
    assert seen == [tuple(h[k] for k in keys) for h in run.health]
    g_pre = {(m["sample"], m["contact"]): m["g_pre"] for m in entry["messages"] if m["kind"] == "rejected"}
    assert g_pre == {(h["sample"], h["contact"]): h["g_pre"] for h in run.health if h["kind"] == "rejected"}
    assert all(g is None for m in entry["messages"] if m["kind"] != "rejected" for g in [m["g_pre"]])  # NaN: null
