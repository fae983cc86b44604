"""Late and repeated collision information (docs/design.md §3, "Real collision signals"): a counter or time stamps that
arrive L samples after the impact, made from a twin's own measurement by delaying its columns. Against the truth
of the twin (the real plant's onsets), the same stamps on time, and properties of the rollback."""

import numpy as np
import pytest

from syncobs import LateStampWarning, RigidPlant, SyncObserver, TwinExperiment
from syncobs.exceptions import ParameterRangeError
from syncobs.metrics import summarize_estimates


@pytest.fixture(scope="module")
def twin():
    """20 s at 2 kHz: contacts shorter than a sample, so the level misses about a third of the collisions."""
    exp = TwinExperiment(duration=20.0, rate=2e3, collision_input="time")
    real, meas = exp.measure()
    return exp, real, meas


def _late(a, lag):
    """The column as it arrives lag samples late (the first value held before)."""
    out = np.empty_like(a)
    out[lag:] = a[:a.shape[0] - lag]
    out[:lag] = a[0]
    return out


def _e_q(exp, meas, traj):
    return summarize_estimates(exp.model, {"x": (traj.q, traj.u)}, meas.q, meas.u)["x"].e_q


@pytest.mark.parametrize("lag", [1, 3, 10])
def test_a_counter_lagging_the_level_counts_each_collision_once(twin, lag):
    exp, real, meas = twin
    true = int(real.onsets[-1, 0])
    obs = SyncObserver(exp.model, exp.h).run(meas.F, meas.chi, collisions=_late(meas.collisions, lag))
    assert abs(len(obs.collisions) - true) <= 0.05 * true, (len(obs.collisions), true)
    level = SyncObserver(exp.model, exp.h).run(meas.F, meas.chi)
    assert len(level.collisions) < 0.8 * true  # what the counter adds: the collisions the level never shows


@pytest.mark.parametrize("lag", [1, 3, 10])
def test_late_time_stamps_are_applied_as_if_on_time(twin, lag):
    # the late stamp takes the samples since its impact again: from its arrival on, the record is the on-time one
    # (before, it is what the counter gave), and better than the open-loop simulation
    exp, real, meas = twin
    obs = SyncObserver(exp.model, exp.h)
    on_time = obs.run(meas.F, meas.chi, collisions=meas.collisions, t_collision=meas.t_collision)
    late = obs.run(meas.F, meas.chi, collisions=meas.collisions, t_collision=_late(meas.t_collision, lag))
    e_on, e_late = _e_q(exp, meas, on_time), _e_q(exp, meas, late)
    assert e_late <= 1.15 * e_on, (e_late, e_on)
    assert e_late < _e_q(exp, meas, RigidPlant(exp.model, exp.h).simulate(meas.F))
    arrived = np.flatnonzero(np.diff(meas.t_collision[:, 0]) != 0) + 1  # where each stamp comes on time
    waiting = np.zeros(len(meas.F), dtype=bool)
    for k in arrived:
        waiting[k - 1:k + lag + 1] = True
    np.testing.assert_array_equal(late.q[~waiting], on_time.q[~waiting])
    assert len(late.collisions) == len(on_time.collisions) == int(real.onsets[-1, 0])
    assert late.stamps_dropped.tolist() == [0]


def test_a_stamp_later_than_the_bound_is_counted_and_reported_not_applied(twin):
    exp, real, meas = twin
    stamps = _late(meas.t_collision, 5)
    with pytest.warns(LateStampWarning, match=r"came later than stamp_latency = 4 samples"):
        late = SyncObserver(exp.model, exp.h, stamp_latency=4).run(meas.F, meas.chi, collisions=meas.collisions,
                                                                    t_collision=stamps)
    new = np.count_nonzero(np.diff(meas.t_collision[:, 0]) > 0) + (meas.t_collision[0, 0] >= 0)
    assert late.stamps_dropped.tolist() == [new]
    counted = SyncObserver(exp.model, exp.h).run(meas.F, meas.chi, collisions=meas.collisions)
    np.testing.assert_array_equal(late.q, counted.q)  # what the counter alone gives: nothing else was done


@pytest.mark.parametrize("bad", [-1, 65, 2.5])
def test_stamp_latency_out_of_range_is_refused(twin, bad):
    exp, _, _ = twin
    with pytest.raises(ParameterRangeError, match="stamp_latency"):
        SyncObserver(exp.model, exp.h, stamp_latency=bad)


@pytest.mark.parametrize("lag", [0, 4])
def test_the_collision_table_names_the_instant_each_collision_was_applied_at(twin, lag):
    exp, real, meas = twin
    stamps = _late(meas.t_collision, lag) if lag else meas.t_collision
    stamped = SyncObserver(exp.model, exp.h).run(meas.F, meas.chi, collisions=meas.collisions, t_collision=stamps)
    rows = stamped.collisions
    truth = np.unique(meas.t_collision[meas.t_collision >= 0.0])  # the real system's onset times, as stamped
    assert rows["located"].all()
    np.testing.assert_array_equal(rows["t_c"], truth[:rows.size])
    assert np.all(rows["t_c"] <= rows["t"]) and np.all(rows["t"] - rows["t_c"] <= (lag + 2) * exp.h)
    counted = SyncObserver(exp.model, exp.h).run(meas.F, meas.chi, collisions=meas.collisions).collisions
    assert not counted["located"].any()
    np.testing.assert_array_equal(counted["t_c"], counted["t"])
