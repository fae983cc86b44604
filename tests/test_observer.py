"""Synchronization with an exact model (docs/design.md §3): a rigid plant as master, the observer
started from a wrong state, every jump option, with and without friction.

Bounds tested:
- V_k / V_0 falls below 1e-9 and then below 1e-18 (round-off of V for states of
  order 1e-3 m with 1e-16 relative error is ~1e-26 V_0) with the default tolerance;
- between two collisions V never rises by more than (ω_max h)² relative (the
  scheme's energy oscillation; ω_max = 2π·14.72 Hz, h = 50 µs: 2.1e-5);
- with tolerance 0 the O(h) floor: in the last 5 s V sits between 1e-10 and 1e-5
  of V_0 (measured ~3e-7), and the default tolerance stays 9 orders below it;
- the K jump never increases V when the master lies on {g = 0}, for random SPD M, K.
"""

import warnings

import numpy as np
import pytest

from syncobs import JumpFallbackWarning, MoreauJean, RigidPlant, SyncObserver, VibroImpactSystem, lyapunov
from syncobs.exceptions import ShapeError

from helpers import H_PAPER, excitation_record

DURATION = 40.0
Q0_WRONG = np.array([1e-3, -1e-3])
U0_WRONG = np.array([0.05, 0.0])


@pytest.fixture(scope="module", params=["friction", "frictionless"])
def master(request, paper, paper_frictionless):
    system = paper if request.param == "friction" else paper_frictionless
    F = excitation_record(DURATION)
    return system, F, RigidPlant(system, H_PAPER).simulate(F)


def _segment_rises(V, collisions_k):
    """Largest relative rise of V inside each inter-collision segment (after the collision step)."""
    bounds = np.concatenate([[0], collisions_k, [V.size - 1]])
    worst = 0.0
    for a, b in zip(bounds[:-1], bounds[1:]):
        seg = V[a + 1:b + 1]
        if seg.size > 1 and seg[0] > 1e-20 * V[0]:
            worst = max(worst, float(np.max(seg) / seg[0] - 1.0))
    return worst


@pytest.mark.parametrize("jump", ["K", "M", "none"])
def test_observer_synchronizes_with_exact_model(master, jump):
    system, F, plant = master
    assert plant.impacts[-1, 0] > 100
    obs = SyncObserver(system, H_PAPER, jump=jump).run(F, plant.chi, q0=Q0_WRONG, u0=U0_WRONG)
    V = lyapunov(system, plant, obs)
    assert V[0] > 0
    below = np.flatnonzero(V < 1e-9 * V[0])
    assert below.size > 0, f"V only fell to {V.min() / V[0]:.2e} of V0"
    assert V[-1] < 1e-18 * V[0]
    omega_h = 2 * np.pi * system.eigenfrequencies().max() * H_PAPER
    assert _segment_rises(V, obs.collisions["k"]) <= omega_h**2
    assert obs.unconverged_steps == 0
    # g_pre → 0 as the observer synchronizes: the last collisions see the slave on the contact
    assert np.all(np.abs(obs.collisions["g_pre"][-10:]) <= H_PAPER * 1.0)
    assert np.abs(obs.collisions["g_pre"][0]) > 1e-5


@pytest.mark.parametrize("jump", ["K", "M"])
def test_zero_jump_tolerance_leaves_the_O_h_floor(master, jump):
    system, F, plant = master
    exact = SyncObserver(system, H_PAPER, jump=jump).run(F, plant.chi, q0=Q0_WRONG, u0=U0_WRONG)
    zero = SyncObserver(system, H_PAPER, jump=jump, jump_tolerance=0.0).run(F, plant.chi, q0=Q0_WRONG, u0=U0_WRONG)
    V_exact = lyapunov(system, plant, exact)
    V_zero = lyapunov(system, plant, zero)
    tail = slice(-int(5.0 / H_PAPER), None)
    floor = np.median(V_zero[tail]) / V_zero[0]
    assert 1e-10 < floor < 1e-5, floor
    assert np.max(V_exact[tail]) < 1e-9 * floor * V_zero[0]
    # every collision jumps with δ = 0; with the default δ the synchronized slave stops jumping
    assert zero.collisions["jumped"].all()
    assert not exact.collisions["jumped"][-20:].any()


def _random_spd(rng, n):
    A = rng.normal(size=(n, n))
    return A @ A.T + 0.5 * n * np.eye(n)


@pytest.mark.parametrize("seed", range(25))
def test_K_jump_never_increases_V_when_master_on_contact(seed):
    rng = np.random.default_rng(seed)
    n, m = rng.integers(2, 6), rng.integers(1, 3)
    system = VibroImpactSystem(
        M=_random_spd(rng, n), C=np.zeros((n, n)), K=_random_spd(rng, n), B=np.ones((n, 1)),
        W=rng.normal(size=(n, m)), w=rng.normal(size=m), restitution=np.full(m, 0.5),
        W_T=np.zeros((n, 0)), mu=[], lambda_N=[],
    )
    integ = MoreauJean(system, 1e-3, mode="switched", jump="K")
    contacts = np.arange(m)
    # the master on {g_J = 0}: a random point projected in the Euclidean metric
    W, w = system.W, system.w
    q_m = rng.normal(size=n)
    q_m -= W @ np.linalg.solve(W.T @ W, W.T @ q_m + w)
    np.testing.assert_allclose(system.gap(q_m), 0.0, atol=1e-12)
    for _ in range(20):
        q_s = q_m + rng.normal(size=n) * rng.uniform(0.01, 10.0)
        e_u = rng.normal(size=n)
        q_plus = integ.project(q_s, contacts)
        np.testing.assert_allclose(system.gap(q_plus), 0.0, atol=1e-10 * (1 + np.abs(q_s).max()))
        V_minus = 0.5 * (e_u @ system.M @ e_u + (q_m - q_s) @ system.K @ (q_m - q_s))
        V_plus = 0.5 * (e_u @ system.M @ e_u + (q_m - q_plus) @ system.K @ (q_m - q_plus))
        assert V_plus <= V_minus * (1 + 1e-12)
        # the K projection is the K-nearest point of the plane: any other point of it is farther
        other = q_plus + (np.eye(n) - W @ np.linalg.pinv(W)) @ rng.normal(size=n)
        d_plus = (q_plus - q_s) @ system.K @ (q_plus - q_s)
        d_other = (other - q_s) @ system.K @ (other - q_s)
        assert d_plus <= d_other * (1 + 1e-12)


def test_M_jump_of_paper_preset_moves_only_q2(paper):
    integ = MoreauJean(paper, H_PAPER, mode="switched", jump="M")
    q = integ.project([1e-3, 1.5e-3], [0])
    np.testing.assert_allclose(q, [1e-3, 2e-3], rtol=1e-14)


def test_singular_K_falls_back_to_M_jump_with_warning():
    system = VibroImpactSystem(M=np.eye(2), C=np.zeros((2, 2)), K=np.array([[1.0, -1.0], [-1.0, 1.0]]),
                               B=np.ones((2, 1)), W=[[0.0], [-1.0]], w=[1e-3], restitution=[0.5],
                               W_T=np.zeros((2, 0)), mu=[], lambda_N=[])
    with pytest.warns(JumpFallbackWarning, match="K is singular: the position jump uses the M metric"):
        obs = SyncObserver(system, 1e-3, jump="K")
    assert obs.integrator.jump_metric == "M"
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        SyncObserver(system, 1e-3, jump="M")


def test_observer_input_errors(paper):
    obs = SyncObserver(paper, H_PAPER)
    with pytest.raises(ShapeError, match=r"chi must be 0 or 1; sample 1, contact 0 holds 0.5"):
        obs.run(np.zeros(3), [0, 0.5, 1])
    with pytest.raises(ShapeError, match=r"chi has 2 samples, expected 3"):
        obs.run(np.zeros(3), [0, 1])
    with pytest.raises(ShapeError, match=r"F has a non-finite value at sample 2"):
        obs.run([0.0, 1.0, np.nan], [0, 0, 1])
    with pytest.raises(ShapeError, match=r"q0 has 3 entries, expected 2"):
        obs.run(np.zeros(3), [0, 0, 1], q0=[0, 0, 0])
