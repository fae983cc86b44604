"""The onset gate and the synchronization signal (docs/design.md §3, "Implausible onsets", "Synchronized or not"), on
twin records with false onsets added: χ set to 1 for one sample at seeded random times away from the real
contacts. Against the clean record's error, the same observer without a gate, and the record without the
false onsets."""

import re
import warnings

import numpy as np
import pytest

from syncobs import RECOMMENDED_GATE, OnsetGate, RejectedOnsetWarning, SyncObserver, TwinExperiment
from syncobs.cli import main
from syncobs.exceptions import ParameterRangeError
from syncobs.metrics import summarize_estimates


@pytest.fixture(scope="module")
def twin():
    """40 s at 20 kHz (about 140 collisions of the paper preset's one stop)."""
    exp = TwinExperiment(duration=40.0)
    real, meas = exp.measure()
    return exp, real, meas


def _chi(meas):
    return np.asarray(meas.chi).reshape(len(meas.F), -1).astype(float)


def _e_q(exp, meas, traj):
    return summarize_estimates(exp.model, {"x": (traj.q, traj.u)}, meas.q, meas.u)["x"].e_q


def _false_onsets(real, meas, share, seed, min_gap=0.0):
    """χ with round(share × the true collision count) one-sample onsets at random samples at least 40 samples
    from any closed χ sample, where the real gap is at least min_gap (m)."""
    chi = _chi(meas)
    true_count = int(np.asarray(meas.collisions)[-1].sum())
    busy = np.convolve(chi.any(axis=1).astype(float), np.ones(81), mode="same") > 0
    free = np.flatnonzero(~busy & (np.asarray(real.g)[:, 0] >= min_gap))
    ks = np.random.default_rng(seed).choice(free, size=max(1, round(share * true_count)), replace=False)
    chi[ks, 0] = 1.0
    return chi, np.sort(ks)


GATE = OnsetGate(gate=RECOMMENDED_GATE)


def _run(exp, meas, chi, gate=GATE, F=None, q0=None):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RejectedOnsetWarning)
        return SyncObserver(exp.model, exp.h, onset_gate=gate).run(meas.F if F is None else F, chi, q0=q0)


def _gate_before(traj):
    """The gate in force just before each collision of the table (m)."""
    before = np.vstack([np.full((1, traj.gate.shape[1]), np.inf), traj.gate[:-1]])
    return before[traj.collisions["k"], traj.collisions["contact"]]


@pytest.mark.parametrize("share, bound", [(0.05, 1.3), (0.10, 1.6)])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_false_onsets_cost_little_error_with_the_gate(twin, share, bound, seed):
    exp, real, meas = twin
    clean = _e_q(exp, meas, _run(exp, meas, _chi(meas)))
    chi, ks = _false_onsets(real, meas, share, seed)
    gated = _run(exp, meas, chi)
    assert _e_q(exp, meas, gated) <= bound * clean
    # the same false onsets without a gate cost more than the bound: the gate is what holds the error
    assert _e_q(exp, meas, _run(exp, meas, chi, gate=None)) > 1.3 * clean
    # no accepted collision beyond the gate in force, every rejected one beyond it
    assert np.all(np.abs(gated.collisions["g_pre"]) <= _gate_before(gated))
    assert np.all(np.abs(gated.rejections["g_pre"]) > gated.rejections["gate"])
    assert gated.rejections.size == gated.rejected.sum() > 0
    # what is rejected is false onsets only (each at one of the samples where one was added)
    assert set(gated.rejections["k"]) <= set(ks.tolist())


def test_a_rejected_onset_closes_nothing_and_jumps_nothing(twin):
    """False onsets where the real gap is above 3 mm are all rejected, and then the estimate is the clean one,
    bit for bit (no constraint closed, no jump, nothing else changed)."""
    exp, real, meas = twin
    chi, ks = _false_onsets(real, meas, 0.05, 7, min_gap=3e-3)
    ks = ks[ks > np.flatnonzero(np.diff(np.asarray(meas.collisions)[:, 0]) > 0)[20]]  # past the warm-up
    chi = _chi(meas)
    chi[ks, 0] = 1.0
    with pytest.warns(RejectedOnsetWarning, match=rf"{ks.size} onsets of contact 1 were rejected"):
        gated = SyncObserver(exp.model, exp.h, onset_gate=GATE).run(meas.F, chi)
    clean = _run(exp, meas, _chi(meas))
    assert sorted(gated.rejections["k"].tolist()) == ks.tolist()
    np.testing.assert_array_equal(gated.q, clean.q)
    np.testing.assert_array_equal(gated.u, clean.u)
    assert np.all(gated.chi[ks, 0] == 0)
    np.testing.assert_array_equal(gated.collisions, clean.collisions)


def test_a_one_sample_level_at_a_real_collision_is_accepted(twin):
    """The level of each real collision cut to its first sample: its gap is plausible, so none is rejected."""
    exp, real, meas = twin
    chi = _chi(meas)
    rises = np.flatnonzero((chi[1:, 0] > 0.5) & (chi[:-1, 0] < 0.5)) + 1
    short = np.zeros_like(chi)
    short[rises, 0] = 1.0
    traj = _run(exp, meas, short)
    assert traj.rejected.sum() == 0
    assert traj.collisions.size == rises[rises < len(chi) - 1].size


def test_the_warm_up_lets_a_wrong_initial_state_synchronize(twin):
    """From 20 mm off: the first collisions are far from the stop; the warm-up accepts them (without one they are
    rejected) and the observer synchronizes."""
    exp, real, meas = twin
    start = _run(exp, meas, _chi(meas), q0=[2e-2, -2e-2])
    assert start.rejected.sum() == 0
    assert np.abs(start.collisions["g_pre"][0]) > 10 * OnsetGate().floor
    half = len(start.t) // 2
    assert start.synchronized[half:].mean() >= 0.95
    assert _run(exp, meas, _chi(meas), gate=OnsetGate(gate=RECOMMENDED_GATE, warmup=0), q0=[2e-2, -2e-2]).rejected.sum() > 0


@pytest.mark.parametrize("gate", [OnsetGate(), GATE], ids=["default, rejecting nothing", "recommended gate"])
def test_synchronized_holds_on_the_clean_record_and_not_on_another_window(twin, gate):
    exp, real, meas = twin
    N = 20 * int(exp.rate) + 1  # 20 s
    chi = _chi(meas)
    clean = _run(exp, meas, chi[:N], F=meas.F[:N], gate=gate)
    assert clean.synchronized.shape == (N,) and clean.synchronized.dtype == bool
    assert clean.synchronized[N // 2:].mean() >= 0.95
    tenth = clean.collisions["k"][OnsetGate().warmup - 1]
    assert not clean.synchronized[:tenth].any()  # warm-up: false until enough collisions
    for a, b in ((N - 1, 0), (0, N - 1)):  # the collision events of one 20 s window, F of the other
        other = _run(exp, meas, chi[a:a + N], F=meas.F[b:b + N], gate=gate)
        assert other.synchronized.mean() <= 0.20


@pytest.mark.parametrize("kwargs, match", [
    ({"gate": -1.0}, r"^gate = -1 must be >= 0 \(0 or inf: none rejected\)$"),
    ({"floor": float("nan")}, "^gate_floor = nan must be >= 0 and finite$"),
    ({"warmup": 2.5}, "^gate_warmup = 2.5 must be an integer >= 0 collisions$"),
    ({"sync_multiple": np.inf}, "^sync_multiple = inf must be >= 0 and finite$"),
    ({"sync_rejected": 1.5}, r"^sync_rejected = 1.5 must lie in \[0, 1\]$"),
])
def test_bad_gate_settings_are_refused(kwargs, match):
    with pytest.raises(ParameterRangeError, match=match):
        OnsetGate(**kwargs)


def test_the_cli_warns_when_a_twin_ends_not_synchronized(capsys):
    """A record with fewer collisions than the warm-up (5 s of the default twin: none) cannot end synchronized: a
    warning; 8 s (38 collisions): none."""
    assert main(["twin", "--duration", "5", "--quiet", "--jump", "K"]) == 0
    out, err = capsys.readouterr()
    detected = int(re.search(r"(\d+) detected collisions", out).group(1))
    assert detected < OnsetGate().warmup
    assert re.search(rf"observer \(K\) ends not synchronized \(synchronized 0 % of the record; {detected} "
                     r"collisions applied, 0 onsets rejected\)", err)
    assert main(["twin", "--duration", "8", "--quiet", "--jump", "K"]) == 0
    assert "not synchronized" not in capsys.readouterr().err
