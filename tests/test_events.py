"""The run log's events and views (docs/design.md §9): one ``/events`` message per collision, views that
keep every χ edge of the full-rate data, log times at the run's wall-clock start. The messages are
decoded with the protobuf runtime from the schemas in the file, not with our decoders."""

import time

import numpy as np
import pytest

from syncobs.mcaplog import read_run

from helpers import decoded_messages as _messages
from helpers import run_shipped

H = 5e-5


@pytest.fixture(scope="module")
def logged(tmp_path_factory):
    before = time.time_ns()
    path = run_shipped("sync_demo", tmp_path_factory.mktemp("events"), 1.0, native=True)
    after = time.time_ns()
    return path, read_run(path), (before, after)


def test_one_event_per_collision_equal_to_the_impact_counters(logged):
    path, run, _ = logged
    events = [m for _, _, m in _messages(path, "/events")]
    assert events, "no collision in the run"
    for instance, kind, name in (("observer", "collision", "impacts[1]"), ("plant", "impact", "collisions[1]")):
        counter = run[instance][name]
        mine = [e for e in events if e.instance == instance]
        assert len(mine) == int(counter[-1]) > 0
        assert {e.kind for e in mine} == {kind}
        rises = np.flatnonzero(np.diff(counter) > 0) + 1  # samples at which the counter went up
        assert [e.sample for e in mine] == rises.tolist()
        for e in mine:
            assert e.t == pytest.approx(e.sample * H, abs=1e-12) and e.contact == 1
            if kind == "collision":
                assert e.g_pre == run[instance]["g_pre[1]"][e.sample]
                assert e.jumped == bool(run[instance]["jumped[1]"][e.sample])
    assert run.events == sorted(run.events, key=lambda e: (e["sample"], e["instance"], e["contact"]))
    assert len(run.events) == len(events)  # our reader reads the same


def test_views_keep_every_chi_edge_of_the_full_rate_data(logged):
    path, run, _ = logged
    for instance in ("plant", "observer"):
        t, chi = run[instance]["t"], run[instance]["chi[1]"]
        edges = np.flatnonzero(np.diff(chi) != 0) + 1
        assert edges.size > 4
        view = {m.t: m.chi_1 for _, _, m in _messages(path, f"/{instance}/view")}
        for k in edges:  # the samples on both sides of each edge, with their values
            assert view[t[k]] == chi[k] and view[t[k - 1]] == chi[k - 1], (instance, k)
        ticks = len(range(0, t.size, 20))  # the 1 kHz view of a 20 kHz run
        counter = run[instance]["impacts[1]" if instance == "observer" else "collisions[1]"]
        assert ticks < len(view) <= ticks + 2 * edges.size + 4 * int(counter[-1]) + 4


def test_log_times_start_at_the_runs_wall_clock_and_messages_keep_simulated_time(logged):
    path, run, (before, after) = logged
    origin = int(run.metadata["log_time_origin_ns"])
    assert before <= origin <= after
    for topic in ("/observer/block", "/observer/view", "/events", "/error/observer", "/health"):
        messages = _messages(path, topic)
        assert messages
        for log_time, publish_time, m in messages:
            t = m.t[0] if topic.endswith("/block") else m.t
            assert publish_time == round(t * 1e9)
            assert log_time == origin + publish_time
