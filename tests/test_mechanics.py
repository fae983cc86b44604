"""The Moreau–Jean kernel against closed forms: free vibration, impacts, Coulomb friction,
and its contact solver against exact enumeration."""

import re

import numpy as np
import pytest
from scipy.linalg import expm

from syncobs import CompliantPlant, ContactSolverOptions, MoreauJean, ParameterRangeError, RigidPlant, \
    VibroImpactSystem, paper_2dof
from syncobs.mechanics import OnsetGate
from syncobs.native import solve_box_lcp

from helpers import excitation_record
from reference_moreau import enumerate_box_lcp, run as reference_run


def _free_exact(system, q0, u0, t):
    """x(t) = expm(A t) x0 for q' = u, M u' = −C u − K q."""
    n = system.n
    Minv = np.linalg.inv(system.M)
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-Minv @ system.K, -Minv @ system.C]])
    x0 = np.concatenate([q0, u0])
    return np.array([expm(A * tk) @ x0 for tk in t])


def test_free_damped_vibration_matches_matrix_exponential_with_second_order():
    system = paper_2dof(g0=1.0, mu1=0.0, mu2=0.0)  # stop out of reach, no friction
    q0, u0 = np.array([1e-3, -2e-3]), np.array([0.05, 0.0])
    T = 0.5
    errors = []
    for h in (2e-4, 1e-4, 5e-5):
        N = int(round(T / h)) + 1
        traj = RigidPlant(system, h).simulate(np.zeros(N), q0=q0, u0=u0)
        idx = np.arange(0, N, int(round(1e-2 / h)))
        exact = _free_exact(system, q0, u0, traj.t[idx])
        errors.append(np.max(np.abs(traj.x[idx] - exact) / np.max(np.abs(exact), axis=0)))
    assert errors[-1] < 1e-4
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all(orders > 1.9), orders  # the midpoint scheme is second order between impacts
    assert traj.impacts[-1, 0] == 0


def _single_mass(restitution=0.1, mu=0.0, lam=0.0, k=0.0, m=0.7, g0=1e-3):
    friction = dict(W_T=[[-1.0]], mu=[mu], lambda_N=[lam]) if mu > 0 else dict(W_T=np.zeros((1, 0)), mu=[], lambda_N=[])
    return VibroImpactSystem(M=[[m]], C=[[0.0]], K=[[k]], B=[[1.0]], W=[[-1.0]], w=[g0],
                             restitution=[restitution], **friction)


@pytest.mark.parametrize("eps", [0.0, 0.1, 0.5, 1.0])
def test_impact_velocity_ratio_is_minus_restitution(eps):
    # a mass on a spring hitting a stop: every impact reverses γ by −ε
    system = _single_mass(restitution=eps, k=500.0, g0=2e-3)
    h = 5e-5
    N = 40000
    F = 2.0 * np.sin(2 * np.pi * 4.0 * np.arange(N) * h)  # near resonance (4.25 Hz): many impacts
    traj = RigidPlant(system, h).simulate(F)
    gam = system.contact_velocity(traj.u)[:, 0]
    closed = traj.chi[:, 0] == 1
    first = np.flatnonzero(closed & ~np.concatenate([[False], closed[:-1]]))
    assert first.size >= 5
    for k in first:
        pre, post = gam[k], gam[k + 1]
        assert pre < 0.0
        # the impact of step k: γ_{k+1} = −ε γ_k exactly (Newton law at the velocity level)
        np.testing.assert_allclose(post, -eps * pre, rtol=1e-9, atol=1e-12)
    # penetration stays O(h): never deeper than one step of travel at the largest speed
    assert traj.g.min() >= -h * np.max(np.abs(gam)) - 1e-15


def test_zero_restitution_gives_resting_contact():
    system = _single_mass(restitution=0.0, k=0.0, g0=1e-3)
    h = 1e-4
    N = 2000
    traj = RigidPlant(system, h).simulate(np.full(N, 2.0), u0=[0.1])  # constant push into the stop
    k_hit = int(np.flatnonzero(traj.chi[:, 0])[0])
    np.testing.assert_allclose(traj.u[k_hit + 1:, 0], 0.0, atol=1e-14)
    assert np.all(traj.chi[k_hit:-1, 0] == 1)
    assert traj.impacts[-1, 0] == 1
    assert abs(traj.g[-1, 0]) <= h * 0.1 + 1e-15  # O(h) penetration, then it stays


@pytest.mark.parametrize("force", [0.5, 1.0, -1.2])
def test_coulomb_friction_sticks_below_the_limit(force):
    m, mu, lam = 2.0, 0.3, 2.0 * 9.81  # μλ_N = 5.886 N
    system = _single_mass(mu=mu, lam=lam, m=m, g0=1.0)
    traj = RigidPlant(system, 1e-3).simulate(np.full(500, force))
    np.testing.assert_allclose(traj.u, 0.0, atol=1e-15)
    np.testing.assert_allclose(traj.q, 0.0, atol=1e-15)


@pytest.mark.parametrize("force", [7.0, -9.0, 20.0])
def test_coulomb_friction_slides_above_the_limit(force):
    m, mu, lam = 2.0, 0.3, 2.0 * 9.81
    system = _single_mass(mu=mu, lam=lam, m=m, g0=10.0)
    h = 1e-3
    traj = RigidPlant(system, h).simulate(np.full(500, force))
    accel = np.sign(force) * (abs(force) - mu * lam) / m
    np.testing.assert_allclose(traj.u[:, 0], accel * traj.t, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(traj.q[:, 0], 0.5 * accel * traj.t**2, rtol=1e-12, atol=1e-14)


def test_sliding_block_comes_to_rest_at_the_right_time():
    # initial speed v0, no force: decelerates at μ g and sticks at t = v0 / (μ g)
    m, mu, g = 1.0, 0.2, 9.81
    system = _single_mass(mu=mu, lam=m * g, m=m, g0=10.0)
    h = 1e-4
    traj = RigidPlant(system, h).simulate(np.zeros(5000), u0=[0.5])
    t_stop = 0.5 / (mu * g)
    moving = traj.t < t_stop - h
    np.testing.assert_allclose(traj.u[moving, 0], 0.5 - mu * g * traj.t[moving], atol=1e-12)
    np.testing.assert_allclose(traj.u[traj.t > t_stop + h, 0], 0.0, atol=1e-15)


@pytest.mark.parametrize("alpha", [0.5, 1.0, 1.5])
@pytest.mark.parametrize("coupled", [True, False])
@pytest.mark.parametrize("seed", range(10))
def test_contact_solver_matches_enumeration(seed, coupled, alpha):
    # coupled: a dense Delassus matrix; uncoupled: a diagonal one (the closed-form branch for alpha = 1,
    # sweeps for every other relaxation factor); the answer must not depend on alpha
    rng = np.random.default_rng(seed)
    n, m, p = 4, 2, 2
    A = rng.normal(size=(n, n))
    Minv = np.linalg.inv(A @ A.T + n * np.eye(n))
    H = rng.normal(size=(n, m + p))
    G = H.T @ Minv @ H if coupled else np.diag(rng.uniform(0.2, 3.0, m + p))
    y0 = rng.normal(size=m + p)
    lo = np.concatenate([np.zeros(m), -rng.uniform(0.05, 1.0, p)])
    hi = np.concatenate([np.full(m, np.inf), -lo[m:]])
    P = np.zeros(m + p)
    sweeps = solve_box_lcp(G, y0, lo, hi, P, 1e-12, alpha, 100000)
    assert sweeps <= 100000
    if not coupled and alpha == 1.0:
        assert sweeps == 1  # exact in one sweep
    ref = enumerate_box_lcp(G, y0, lo, hi)
    np.testing.assert_allclose(P, ref, rtol=1e-9, atol=1e-10)
    # the natural-map residual of the BLCP at the returned P
    y = y0 + G @ P
    resid = P - np.clip(P - y / np.diag(G), lo, hi)
    assert np.linalg.norm(resid) <= 1e-10 * max(np.linalg.norm(P), 1.0)


def test_contact_problem_solved_to_tolerance_on_paper_record(paper):
    F = excitation_record(5.0)
    traj = RigidPlant(paper, 5e-5).simulate(F)
    assert traj.impacts[-1, 0] > 5
    assert traj.unconverged_steps == 0


def test_one_step_path_equals_offline_record(paper):
    # the FMU path (advance one sample at a time) and the offline path share the kernel: identical. 1200
    # steps from mass 2 moving towards its stop: impacts and rests in geometric mode, four rising edges of
    # chi (K jumps) in switched mode
    h = 5e-5
    F = excitation_record(0.06)
    q0, u0 = [0.0, 1.5e-3], [0.0, 0.2]
    for hold in ("foh", "zoh"):
        for mode, chi in (("geometric", None), ("switched", (np.arange(F.size) // 150) % 2)):
            integ = MoreauJean(paper, h, mode=mode, input_hold=hold)
            chi2 = np.zeros((F.size, 1)) if chi is None else chi.reshape(-1, 1).astype(float)
            offline = integ.simulate(F, chi=None if chi is None else chi, q0=q0, u0=u0)
            assert offline.impacts[-1, 0] >= 1 if chi is None else offline.collisions["jumped"].sum() >= 4
            rates = integ.force_rates(F.reshape(-1, 1))
            state = integ.new_state(q0, u0)
            work = integ.new_work()
            q = np.empty((F.size, 2))
            for k in range(F.size):
                q[k] = integ.split_state(state)["q"]
                integ.advance(state, F[k].copy(), chi2[k].copy(), work, Fdot=None if rates is None else rates[k])
            np.testing.assert_array_equal(q, offline.q)


def test_compliant_stop_restitution_converges_to_epsilon():
    # isolated mass on a Kelvin–Voigt stop: post/pre velocity ratio → −ε as the sub-step shrinks
    system = _single_mass(restitution=0.5, k=0.0, g0=1e-3)
    h = 5e-5
    ratios = []
    for sub in (5, 20, 80):
        traj = CompliantPlant(system, h, contact_stiffness=1e8, substeps=sub).simulate(np.zeros(600), u0=[0.2])
        ratios.append(traj.u[-1, 0] / 0.2)
    errs = np.abs(np.array(ratios) + 0.5)
    assert errs[-1] < 2e-3
    assert errs[0] > errs[1] > errs[2]
    # overdamped (ε = 0.1, ζ > 1: the damper dominates): second order in the sub-step, and within 0.1 % at the
    # twin's 10 sub-steps (the spring at the midpoint position, the damper at the mean velocity of the step)
    overdamped = _single_mass(restitution=0.1, k=0.0, g0=1e-3)
    errs = []
    for sub in (10, 20, 40):
        traj = CompliantPlant(overdamped, h, contact_stiffness=1e8, substeps=sub).simulate(np.zeros(600), u0=[0.2])
        errs.append(abs(traj.u[-1, 0] / 0.2 + 0.1))
    orders = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert np.all(orders >= 1.8), orders
    assert errs[0] < 1e-3 * 0.1
    # finite contact duration: π / ω_d with ω_d = ω_n √(1 − ζ²)
    traj = CompliantPlant(system, h, contact_stiffness=1e8, substeps=80).simulate(np.zeros(600), u0=[0.2])
    zeta = -np.log(0.5) / np.sqrt(np.pi**2 + np.log(0.5) ** 2)
    t_c = np.pi / (np.sqrt(1e8 / 0.7) * np.sqrt(1 - zeta**2))
    assert abs(traj.chi[:, 0].sum() * h - t_c) <= 2 * h


def test_two_stops_in_contact_at_once_each_rebound_as_alone():
    # two uncoupled masses, each on its own stop, in contact over the same steps: the stops' joint solve
    # (several compressed at once) gives each the rebound of its mass alone
    h, N = 5e-5, 600
    pair = VibroImpactSystem(M=np.diag([0.7, 0.4]), C=np.zeros((2, 2)), K=np.zeros((2, 2)), B=[[1.0], [0.0]],
                             W=[[-1.0, 0.0], [0.0, -1.0]], w=[1e-3, 1e-3], restitution=[0.1, 0.5],
                             W_T=np.zeros((2, 0)), mu=[], lambda_N=[])
    q0 = 1e-3 - np.array([0.2, 0.3]) * 2e-3  # both reach their stops after 2 ms
    both = CompliantPlant(pair, h, contact_stiffness=1e8).simulate(np.zeros(N), q0=q0, u0=[0.2, 0.3])
    assert np.any(np.all(both.chi > 0, axis=1))  # both compressed in the same samples
    for j, (m, eps, u0) in enumerate(((0.7, 0.1, 0.2), (0.4, 0.5, 0.3))):
        alone = CompliantPlant(_single_mass(restitution=eps, m=m), h, contact_stiffness=1e8).simulate(
            np.zeros(N), q0=[q0[j]], u0=[u0])
        np.testing.assert_allclose(both.u[:, j], alone.u[:, 0], rtol=1e-12, atol=1e-15)
        assert both.u[-1, j] == pytest.approx(-eps * u0, rel=2e-3)


def test_adaptive_substepping_takes_one_step_of_h_while_the_stops_stay_open():
    # no friction, stop out of reach: every sample is one step of h, exactly the 1-sub-step plant
    system = paper_2dof(g0=1.0, mu1=0.0, mu2=0.0)
    F = excitation_record(0.5, 5e-5)
    adaptive = CompliantPlant(system, 5e-5).simulate(F)
    np.testing.assert_array_equal(adaptive.x, CompliantPlant(system, 5e-5, substeps=1).simulate(F).x)
    assert not np.array_equal(adaptive.x, CompliantPlant(system, 5e-5, adaptive=False).simulate(F).x)


@pytest.mark.parametrize("g0, seeds", [pytest.param(2e-3, (1, 2, 4, 6), marks=pytest.mark.slow), (1.0, (3,))],
                         ids=["impacts", "stick-slip only"])
def test_adaptive_substepping_is_as_accurate_as_fixed_substepping(g0, seeds):
    # against a 100-sub-step reference the adaptive plant errs no more than fixed sub-steps: near the
    # stop and at friction's stick–slip transitions (first order in the step) it sub-steps too. With
    # impacts the error of one record is a matter of luck (a shifted impact time is amplified), so the
    # errors are summed over several excitations
    h = 5e-5
    system = paper_2dof(g0=g0)
    e_fixed = e_adaptive = 0.0
    for seed in seeds:
        F = excitation_record(2.0, h, seed=seed)
        ref = CompliantPlant(system, h, substeps=100, adaptive=False).simulate(F)
        fixed = CompliantPlant(system, h, adaptive=False).simulate(F)
        adaptive = CompliantPlant(system, h).simulate(F)
        np.testing.assert_array_equal(adaptive.impacts[-1], ref.impacts[-1])
        assert (ref.impacts[-1, 0] >= 5) == (g0 < 1.0)
        e_fixed += np.abs(fixed.q - ref.q).max()
        e_adaptive += np.abs(adaptive.q - ref.q).max()
        assert np.abs(adaptive.q - ref.q).max() < 1e-2 * np.abs(ref.q).max()
    assert e_adaptive <= 1.5 * e_fixed


def test_bad_integrator_settings_are_refused(paper):
    with pytest.raises(ParameterRangeError, match="step size h = 0 must be positive"):
        RigidPlant(paper, 0.0).simulate(np.zeros(3))
    with pytest.raises(ParameterRangeError, match="jump 'X' is not one of none, K, M"):
        MoreauJean(paper, 1e-3, mode="switched", jump="X")
    with pytest.raises(ParameterRangeError, match=r"^solver tol = 0 must lie in \(0, 1\)$"):
        ContactSolverOptions(tol=0.0)
    with pytest.raises(ParameterRangeError, match="solver alpha = 2.5"):
        ContactSolverOptions(alpha=2.5)


def test_native_stepper_equals_a_second_implementation_with_an_exact_contact_solver(paper):
    # the plain numpy stepper of reference_moreau.py (enumerated LCP) against the native core: rigid plant
    # with impacts and stick-slip, then the observer (switched constraints, K jumps) on its contact signal.
    # 850 steps of the paper record from the state at step 6850 (no contact closed there) hold a stick of
    # mass 1 under friction, its slip again, and an impact of mass 2: what the whole record holds, 24× shorter.
    h, k0, n = 5e-5, 6850, 850
    record = excitation_record(0.4, h)
    lead = RigidPlant(paper, h).simulate(record[:k0 + 1], q0=[0, 1.5e-3], u0=[0, 0.2])
    assert not lead.chi[-1].any()
    F, q0, u0 = record[k0:k0 + n], lead.q[-1], lead.u[-1]
    plant = RigidPlant(paper, h).simulate(F, q0=q0, u0=u0)
    q_ref, u_ref = reference_run(paper, h, F, q0=q0, u0=u0)
    assert plant.impacts[-1, 0] >= 1
    stuck = u_ref[:, 0] == 0.0
    assert stuck.sum() > 100 and (~stuck[np.argmax(stuck):]).any()  # a stick of mass 1, then a slip
    scale_q, scale_u = np.abs(q_ref).max(), np.abs(u_ref).max()
    np.testing.assert_allclose(plant.q, q_ref, rtol=0, atol=1e-10 * scale_q)
    np.testing.assert_allclose(plant.u, u_ref, rtol=0, atol=1e-10 * scale_u)
    obs = MoreauJean(paper, h, mode="switched").simulate(F, chi=plant.chi, q0=[1e-3, 0.0])
    q_ref, u_ref = reference_run(paper, h, F, chi=plant.chi, q0=[1e-3, 0.0])
    assert obs.collisions["jumped"].any()
    np.testing.assert_allclose(obs.q, q_ref, rtol=0, atol=1e-10 * scale_q)
    np.testing.assert_allclose(obs.u, u_ref, rtol=0, atol=1e-10 * scale_u)


@pytest.mark.parametrize("setting, text", [
    (dict(h=0.0), "step size h = 0 must be positive and finite"),
    (dict(substeps=0.5), "substeps = 0.5 must be a positive integer"),
    (dict(stamp_latency=65), "stamp_latency = 65 must be an integer in 0 ... 64 samples"),
    (dict(contact_stiffness=-1.0), "contact_stiffness = -1 must be positive and finite"),
    (dict(jump_tolerance=np.inf), "jump_tolerance = inf must be >= 0 and finite"),
])
def test_the_settings_are_refused_by_the_cores_check(paper, setting, text):
    # one check of the settings, the core's so_check_settings (the FMUs' too): its text, named by the system
    from syncobs import ParameterRangeError

    with pytest.raises(ParameterRangeError, match=re.escape(f"paper_2dof: {text}")):
        MoreauJean(paper, **{"h": 1e-4, **setting})


def _glitched_record():
    """The paper preset under a stronger §5 excitation (10 s, impacts from the start) and its plant's chi with
    false onsets in the second half, for the onset gate to reject."""
    system, h = paper_2dof(), 5e-5
    F = excitation_record(10.0, h, seed=0) * 3.0
    chi = RigidPlant(system, h).simulate(F).chi.astype(float)
    chi[np.arange(F.size // 2, F.size, 3331)] = 1.0
    return system, h, F, chi


def test_run_records_the_outputs_asked_for_and_the_same_values():
    """A record of some outputs holds, bit for bit, what the record of all holds; q and u always come."""
    from syncobs.mechanics import RUN_OUTPUTS

    system, h, F, chi = _glitched_record()
    integ = MoreauJean(system, h, mode="switched", onset_gate=OnsetGate(gate=6.0, warmup=2))
    full = integ.run(integ.new_state([1e-3, 0.0]), F.reshape(-1, 1), chi)
    assert set(full) == set(RUN_OUTPUTS)
    for names in (("g",), ("rejected", "gate"), ("count", "synchronized", "impacts"), ()):
        part = integ.run(integ.new_state([1e-3, 0.0]), F.reshape(-1, 1), chi, outputs=names)
        assert set(part) == {"q", "u", *names}
        for name, values in part.items():
            assert values.dtype == full[name].dtype and values.tobytes() == full[name].tobytes(), name
    with pytest.raises(ParameterRangeError, match="outputs 'chi', 'x': not among q, u, g"):
        integ.run(integ.new_state(), F.reshape(-1, 1), chi, outputs=("x", "g", "chi"))


@pytest.mark.parametrize("gate", [OnsetGate(gate=6.0, warmup=2), OnsetGate(), None])
def test_simulate_rejections_and_collisions_as_the_whole_record_gives_them(gate):
    """The observer's rows of rejected onsets and of collisions, from a record of what simulate() needs, are
    those computed here from the record of every output (the rises of the counts against the sample before)."""
    system, h, F, chi = _glitched_record()
    integ = MoreauJean(system, h, mode="switched", onset_gate=gate)
    traj = integ.simulate(F, chi, q0=[1e-3, 0.0])
    full = integ.run(integ.new_state([1e-3, 0.0]), F.reshape(-1, 1), chi, Fdot=integ.force_rates(F.reshape(-1, 1)))
    before = np.vstack([np.zeros((1, 1)), full["rejected"][:-1]])
    ks, contacts = np.nonzero(full["rejected"] > before)
    gate_before = np.vstack([np.full((1, 1), np.inf), full["gate"][:-1]])
    assert traj.rejections.size == ks.size == int(traj.rejected.sum())
    assert (gate is not None and gate.gate > 0) == (ks.size > 0)
    np.testing.assert_array_equal(traj.rejections["k"], ks)
    np.testing.assert_array_equal(traj.rejections["g_pre"], full["rejected_g"][ks, contacts])
    np.testing.assert_array_equal(traj.rejections["gate"], gate_before[ks, contacts])
    rose = np.nonzero(full["impacts"] > np.vstack([np.zeros((1, 1), dtype=np.int64), full["impacts"][:-1]]))[0]
    np.testing.assert_array_equal(traj.collisions["k"], rose[rose < F.size - 1])
    np.testing.assert_array_equal(traj.synchronized, full["synchronized"] != 0)
    assert traj.synchronized.dtype == bool


def test_simulate_takes_the_record_again_when_an_onset_is_rejected_without_a_gate():
    """Without a gate (gate 0) simulate() does not record the rejections' columns; where the state shows a
    rejection all the same (here one carried in the initial state), the record is taken again with them and the
    rows are those of the full record."""
    system, h, F, chi = _glitched_record()
    integ = MoreauJean(system, h, mode="switched", onset_gate=OnsetGate())
    plain_state = integ.new_state

    def carried(q0=None, u0=None):
        state = plain_state(q0, u0)
        integ.split_state(state)["rejected"][:] = 1.0
        return state

    object.__setattr__(integ, "new_state", carried)
    traj = integ.simulate(F, chi, q0=[1e-3, 0.0])
    full = integ.run(carried([1e-3, 0.0]), F.reshape(-1, 1), chi, Fdot=integ.force_rates(F.reshape(-1, 1)))
    assert traj.rejections.size == 1 and traj.rejections["k"][0] == 0
    assert traj.rejections["g_pre"].tobytes() == full["rejected_g"][:1, 0].tobytes()
    assert np.isinf(traj.rejections["gate"][0])
