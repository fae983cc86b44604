"""The observers' health in a co-simulation (docs/design.md §3 "Synchronized or not", §9): the log's ``/health`` topic,
the run report's health lines and the warning of ``syncobs run``, each against what the observer's logged
outputs (synchronized, rejected[i], rejected_g_pre[i], stamps_dropped[i]) say, read independently here."""

import json
import re

import numpy as np
import pytest

from syncobs.cli import main
from syncobs.cosim import run_scenario
from syncobs.cosim.scenario import parse_scenario
from syncobs.mcaplog import describe, read_run
from syncobs.report import make_report

from helpers import decoded_messages, scenario_toml, unhealthy_replay


@pytest.fixture(scope="module")
def unhealthy(tmp_path_factory):
    """(path, run, result) of the unhealthy replay: onsets rejected, synchronization lost, stamps dropped."""
    folder = tmp_path_factory.mktemp("health")
    doc = unhealthy_replay(folder)
    result = run_scenario(parse_scenario(doc))
    assert result.ok, result.reason
    return result.output, read_run(result.output), result


def _expected(run, instance="observer"):
    """The health messages the logged columns call for, as (sample, kind, contact, count, g_pre): the state at
    sample 0 and at each change of synchronized (warm-up before it was ever true, lost after), then per contact
    each rise of rejected[i] (with rejected_g_pre[i]) and of stamps_dropped[i]."""
    cols = run[instance]
    sync = cols["synchronized"] > 0.5
    out, ever = [], False
    for k in range(sync.size):
        if k == 0 or sync[k] != sync[k - 1]:
            ever = ever or bool(sync[k])
            out.append((k, "synchronized" if sync[k] else "lost" if ever else "warm-up", 0, 0, None))
    i = 1
    while f"rejected[{i}]" in cols:
        for name, kind in (("rejected", "rejected"), ("stamps_dropped", "stamp_dropped")):
            counter = cols[f"{name}[{i}]"]
            for k in range(counter.size):
                for count in range(int(counter[k - 1]) + 1 if k else 1, int(counter[k]) + 1):
                    g = float(cols[f"rejected_g_pre[{i}]"][k]) if kind == "rejected" else None
                    out.append((k, kind, i, count, g))
        i += 1
    return sorted(out, key=lambda m: (m[0], m[2], m[1] != "rejected"))


def test_health_messages_are_what_the_logged_outputs_did(unhealthy):
    path, run, _ = unhealthy
    messages = decoded_messages(path, "/health")
    expected = _expected(run)
    kinds = {kind for _, kind, *_ in expected}
    assert {"warm-up", "synchronized", "lost", "rejected", "stamp_dropped"} <= kinds  # the record meets them all
    got = sorted(((m.sample, m.kind, m.contact, m.count, m.g_pre if m.kind == "rejected" else None)
                  for _, _, m in messages), key=lambda m: (m[0], m[2], m[1] != "rejected"))
    assert got == expected
    origin = int(run.metadata["log_time_origin_ns"])
    t = run["observer"]["t"]
    sync = run["observer"]["synchronized"] > 0.5
    for log_time, publish_time, m in messages:
        assert m.instance == "observer" and m.t == t[m.sample]
        assert publish_time == round(m.t * 1e9) and log_time == origin + publish_time
        assert m.synchronized == sync[m.sample]
        assert m.reason
    rejected = [m for _, _, m in messages if m.kind == "rejected"]
    assert all(re.match(rf"\|g_pre\| = {abs(m.g_pre) * 1e3:.3g} mm beyond the onset gate: gate = 6 times", m.reason)
               for m in rejected)
    assert all("stamp_latency = 2 samples" in m.reason for _, _, m in messages if m.kind == "stamp_dropped")
    # our reader reads the same messages
    assert [(h["sample"], h["kind"], h["contact"], h["count"], h["reason"]) for h in run.health] == \
        [(m.sample, m.kind, m.contact, m.count, m.reason) for _, _, m in
         sorted(messages, key=lambda x: (x[2].sample, x[2].contact))]


def test_the_run_result_and_metadata_summarize_the_health(unhealthy):
    _, run, result = unhealthy
    cols = run["observer"]
    sync = cols["synchronized"] > 0.5
    summary = {"synchronized_at_end": bool(sync[-1]), "ever_synchronized": bool(sync.any()),
               "synchronized_share": float(sync.mean()),
               "rejected": [int(cols["rejected[1]"][-1])], "stamps_dropped": [int(cols["stamps_dropped[1]"][-1])]}
    assert result.health == {"observer": summary}
    assert json.loads(run.metadata["health"]) == {"observer": summary}
    assert summary["synchronized_at_end"] is False and 0.2 < summary["synchronized_share"] < 0.8
    assert (f"health observer: not synchronized at the end, synchronized {100 * sync.mean():.1f} % of the run; "
            f"{summary['rejected'][0]} onsets rejected, {summary['stamps_dropped'][0]} time stamps dropped") \
        in describe(run)


def test_a_log_cut_short_keeps_the_health_messages_of_its_complete_chunks(unhealthy, tmp_path):
    path, run, _ = unhealthy
    cut = tmp_path / "cut.mcap"
    data = path.read_bytes()
    cut.write_bytes(data[:int(0.6 * len(data))])  # no summary, the last chunk incomplete
    partial = read_run(cut)
    assert not partial.finished
    t_end = partial["observer"]["t"][-1]
    def rows(health):  # NaN g_pre (a state, a dropped stamp) as None: comparable
        return [{**h, "g_pre": None if np.isnan(h["g_pre"]) else h["g_pre"]} for h in health]

    kept = rows([h for h in run.health if h["t"] <= t_end])
    assert rows(partial.health) == kept[:len(partial.health)] and len(partial.health) >= 2


@pytest.mark.slow
def test_the_report_states_the_share_synchronized_and_the_inputs_not_used(unhealthy, tmp_path):
    path, run, _ = unhealthy
    out = make_report(path, tmp_path / "report")
    health = json.loads((out / "metrics.json").read_text())["health"]["observer"]
    cols = run["observer"]
    sync = cols["synchronized"] > 0.5
    n = sync.size
    assert health["synchronized_share"] == pytest.approx(np.count_nonzero(sync) / n, abs=1e-12)
    assert health["synchronized_share_second_half"] == pytest.approx(np.count_nonzero(sync[n // 2:]) / (n - n // 2),
                                                                     abs=1e-12)
    assert health["synchronized_at_end"] is False
    t = cols["t"]
    for kind, name, what in (("rejected", "rejected[1]", "onset rejected by the gate"),
                             ("stamp_dropped", "stamps_dropped[1]", "time stamp later than stamp_latency")):
        counter = cols[name]
        rises = [k for k in range(1, n) if counter[k] > counter[k - 1]]
        entry, = [e for e in health["unused"] if e["kind"] == kind]
        assert entry["contact"] == 1 and entry["count"] == int(counter[-1]) > 0 and entry["what"] == what
        assert [f["t"] for f in entry["first"]] == [float(t[k]) for k in rises[:3]]
    text = (out / "report.md").read_text()
    share, second = 100 * np.count_nonzero(sync) / n, 100 * np.count_nonzero(sync[n // 2:]) / (n - n // 2)
    assert (f"- observer: synchronized {share:.1f} % of the run, {second:.1f} % of its second half; not "
            f"synchronized at the end; {int(cols['rejected[1]'][-1])} onsets rejected, "
            f"{int(cols['stamps_dropped[1]'][-1])} time stamps dropped.") in text
    assert re.search(r"\| observer \| 1 \| onset rejected by the gate \| \d+ \| \d+\.\d{4} \(\\\|g_pre\\\| ", text)
    assert "<h2>Health</h2>" in (out / "report.html").read_text()


@pytest.mark.slow
def test_syncobs_run_warns_when_the_observer_ends_not_synchronized(tmp_path, capsys):
    for clean in (False, True):
        doc = unhealthy_replay(tmp_path, duration=8.0, clean=clean)
        scenario = tmp_path / f"{doc['name']}.toml"
        scenario.write_text(scenario_toml(doc))
        assert main(["run", str(scenario), "--quiet"]) == 0
        err = capsys.readouterr().err
        run = read_run(doc["output"])
        sync = run["observer"]["synchronized"] > 0.5
        if clean:
            assert sync[-1] and "warning" not in err
            continue
        assert not sync[-1]
        cols = run["observer"]
        assert (f"syncobs run: warning: observer ends not synchronized (synchronized {100 * sync.mean():.1f} % of "
                f"the run; {int(cols['rejected[1]'][-1])} onsets rejected, {int(cols['stamps_dropped[1]'][-1])} time "
                "stamps dropped; when and why: the log's /health topic)") in err
