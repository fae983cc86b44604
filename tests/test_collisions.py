"""Collision time information beyond a sampled level (docs/design.md §3), F between samples (docs/design.md §2) and
the unilateral compliant stop (docs/design.md §4): each against a closed form, an exact solution or a
property of the mechanics."""

import numpy as np
import pytest
from scipy.linalg import expm

from syncobs import CompliantPlant, RigidPlant, SyncObserver, TwinExperiment, VibroImpactSystem, lyapunov, paper_2dof
from syncobs.mechanics import MoreauJean

from helpers import excitation_record

H = 5e-5


# -- the observer's collision inputs ---------------------------------------------------------------------------

@pytest.fixture(scope="module")
def twins():
    """30 s twin experiments at 2 and 20 kHz with each kind of collision input."""
    return {(rate, ci): TwinExperiment(duration=30.0, rate=rate, collision_input=ci).run()
            for rate in (2e3, 20e3) for ci in ("level", "counter", "time")}


def test_a_sampled_level_misses_collisions_at_2khz_a_counter_does_not(twins):
    level, counter = twins[2e3, "level"], twins[2e3, "counter"]
    real = int(counter.real.onsets[-1, 0])
    assert len(level.estimates["observer (K)"].collisions) < 0.8 * real  # contacts shorter than a sample
    assert len(counter.estimates["observer (K)"].collisions) == real
    s = counter.summaries
    assert s["observer (K)"].e_q < s["simulation"].e_q
    assert level.summaries["observer (K)"].e_q > level.summaries["simulation"].e_q  # the level alone: worse


def test_time_stamps_at_2khz_are_within_ten_per_cent_of_the_20khz_observer(twins):
    slow, fast = twins[2e3, "time"].summaries["observer (K)"], twins[20e3, "time"].summaries["observer (K)"]
    assert slow.e_q <= 1.10 * fast.e_q, (slow.e_q, fast.e_q)


@pytest.fixture(scope="module")
def rigid_master():
    system = paper_2dof()
    F = excitation_record(20.0, H, 1)
    plant = RigidPlant(system, H).simulate(F, q0=[0.0, 1.5e-3], u0=[0.0, 0.1])
    return system, F, plant, np.where(np.isnan(plant.t_impact), -1.0, plant.t_impact)


@pytest.fixture(scope="module")
def located_master():
    """The rigid plant that applies its impacts where its partial step reaches the stop, as the observer applies a
    time-stamped one: the exact model of an observer fed time stamps."""
    system = paper_2dof()
    F = excitation_record(20.0, H, 1)
    plant = RigidPlant(system, H, locate_impacts=True).simulate(F, q0=[0.0, 1.5e-3], u0=[0.0, 0.1])
    return system, F, plant, np.where(np.isnan(plant.t_impact), -1.0, plant.t_impact)


def test_the_located_plant_reaches_the_stop_at_its_impact_times(located_master):
    # g = 0 at each located t_c: the gap at the sample after the impact is the flight since t_c,
    # (t_k - t_c) gamma, to within the change of gamma over that time (≤ 10 %)
    system, F, plant, t_impact = located_master
    rows = np.flatnonzero(np.diff(plant.onsets[:, 0]) > 0) + 1   # the samples that report a new onset
    tc = t_impact[rows, 0]
    lag = plant.t[rows] - tc
    assert np.all((lag >= 0.0) & (lag <= H))
    gamma_plus = plant.u[rows] @ system.W[:, 0]
    assert np.all(gamma_plus > 0.0)
    np.testing.assert_allclose(plant.g[rows, 0], lag * gamma_plus, rtol=0.1, atol=1e-12)


def test_exact_time_stamps_take_V_to_round_off_with_no_jump_tolerance(located_master):
    # exact model (the located plant), its own impact times, delta = 0: V/V0 <= 1e-20 at every sample after
    # 15 s that holds every impact before it (the record is causal: at the sample that brings a stamp the
    # estimate is still the one before it); with the counter alone the same delta = 0 leaves the O(h |gamma|)
    # timing floor
    system, F, plant, t_impact = located_master
    start = dict(q0=[1e-3, -1e-3], u0=[0.05, 0.0])
    k15 = int(15.0 / H)
    stamped = SyncObserver(system, H, jump_tolerance=0.0).run(F, plant.chi, collisions=plant.onsets,
                                                             t_collision=t_impact, **start)
    V = lyapunov(system, plant, stamped)
    holds = np.r_[True, np.diff(plant.onsets[:, 0]) == 0]  # no stamp arrives at this sample
    assert np.count_nonzero(~holds[k15:]) > 10
    assert V[k15:][holds[k15:]].max() / V[0] <= 1e-20
    assert V[k15:][~holds[k15:]].min() / V[0] > 1e-12  # the impact not yet known there
    sampled = SyncObserver(system, H, jump_tolerance=0.0).run(F, plant.chi, collisions=plant.onsets, **start)
    assert lyapunov(system, plant, sampled)[k15:][holds[k15:]].max() / V[0] > 1e-12
    assert len(stamped.collisions) == int(plant.onsets[-1, 0]) > 50


def test_a_counter_does_not_count_a_sampled_edge_twice(rigid_master):
    # the rigid plant's chi announces the step of an impact; its counter rises one sample later: one collision
    system, F, plant, _ = rigid_master
    level = SyncObserver(system, H).run(F, plant.chi, q0=[1e-3, 0.0])
    both = SyncObserver(system, H).run(F, plant.chi, q0=[1e-3, 0.0], collisions=plant.onsets)
    np.testing.assert_array_equal(both.q, level.q)
    np.testing.assert_array_equal(both.impacts, level.impacts)


def test_a_counter_alone_finds_collisions_the_level_never_shows(rigid_master):
    system, F, plant, _ = rigid_master
    blind = np.zeros_like(plant.chi)  # a contact sensor that sees nothing
    counted = SyncObserver(system, H).run(F, blind, q0=[1e-3, 0.0], collisions=plant.onsets)
    assert len(counted.collisions) == int(plant.onsets[-1, 0])
    assert np.abs(counted.q - plant.q)[-20000:].max() < 0.1 * np.abs(plant.q).max()  # it synchronizes


# -- F between samples -------------------------------------------------------------------------------------------

def _free_system():
    s = paper_2dof(g0=1.0)  # the stop out of reach: no contact
    return s.replace(mu=np.zeros(2))


def _exact_forced(system, q0, u0, t_end, omegas, amps):
    """M q'' + C q' + K q = B Σ a sin(ω t): the linear ODE with the harmonic force generators appended,
    integrated exactly with the matrix exponential."""
    n = system.n
    Minv = np.linalg.inv(system.M)
    k = len(omegas)
    A = np.zeros((2 * n + 2 * k, 2 * n + 2 * k))
    A[:n, n:2 * n] = np.eye(n)
    A[n:2 * n, :n] = -Minv @ system.K
    A[n:2 * n, n:2 * n] = -Minv @ system.C
    for j, (w, a) in enumerate(zip(omegas, amps)):
        s, c = 2 * n + 2 * j, 2 * n + 2 * j + 1  # s = sin(w t), c = cos(w t)
        A[s, c], A[c, s] = w, -w
        A[n:2 * n, s] = a * (Minv @ system.B[:, 0])
    x0 = np.concatenate([q0, u0, np.tile([0.0, 1.0], k)])
    return (expm(A * t_end) @ x0)[:n]


@pytest.mark.parametrize("hold, lo, hi", [("foh", 1.9, 2.2), ("zoh", 0.8, 1.2)])
def test_between_impacts_foh_is_second_order_and_zoh_first_with_a_varying_force(hold, lo, hi):
    system = _free_system()
    omegas, amps = (2 * np.pi * 5.0, 2 * np.pi * 13.0), (3.0, 1.0)
    T = 0.4
    exact = _exact_forced(system, np.array([1e-3, 0.0]), np.zeros(2), T, omegas, amps)
    errors = []
    for h in (4e-4, 2e-4, 1e-4):
        t = np.arange(int(round(T / h)) + 1) * h
        F = sum(a * np.sin(w * t) for w, a in zip(omegas, amps))
        traj = MoreauJean(system, h, mode="geometric", input_hold=hold).simulate(F, q0=[1e-3, 0.0])
        errors.append(np.linalg.norm(traj.q[-1] - exact))
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all((orders >= lo) & (orders <= hi)), orders


# -- the unilateral compliant stop -------------------------------------------------------------------------------

def test_the_compliant_stop_pushes_and_never_pulls():
    # a mass against the stop, no spring, no force: the stop may only push it back (dγ/dt ≥ 0 at every
    # sub-step), it never pulls it in; the contact ends with the force at zero, still a little compressed
    system = VibroImpactSystem(M=[[0.7]], C=[[0.0]], K=[[0.0]], B=[[1.0]], W=[[-1.0]], w=[1e-3],
                               restitution=[0.5], W_T=np.zeros((1, 0)), mu=[], lambda_N=[])
    h = 2e-7  # one kernel step a sample: every sub-step is seen
    traj = CompliantPlant(system, h, contact_stiffness=1e8, substeps=1, adaptive=False).simulate(
        np.zeros(20000), q0=[0.99e-3], u0=[0.2])
    gamma = traj.u[:, 0] * -1.0  # γ = Wᵀ u
    assert np.all(np.diff(gamma) >= -1e-15)
    assert gamma[-1] == pytest.approx(0.5 * 0.2, rel=2e-3)  # and the rebound is still ε
    assert int(traj.onsets[-1, 0]) == 1
