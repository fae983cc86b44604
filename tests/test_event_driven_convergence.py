"""Convergence of the Moreau–Jean plant (docs/design.md §2) against an exact event-driven reference.

The reference (``reference_event_driven.py``) integrates the frictionless system
exactly between impacts with the matrix exponential, locates the impacts with
brentq to ~1e-15 s and applies Newton's law; it shares no code with syncobs.

Scenario: the frictionless paper preset (g0 = 2 mm, ε = 0.1), constant F = 22 N
(static q2 = 1.92 mm, just short of the stop), q0 = 0, u0 = (0, 0.3) m/s, 0.5 s:
8 impacts, |γ⁻| from 0.28 m/s down to 0.067 m/s, one per cycle of mass 2 and
no grazing (every local minimum of g in the record is an impact).

Measured (h = 1e-4, 5e-5, 2.5e-5, 1.25e-5, 6.25e-6 s; max-norm errors):

- positions, whole record:   1.61e-5, 1.18e-5, 7.42e-6, 1.76e-6, 6.79e-7 m;
  successive orders 0.44, 0.67, 2.08, 1.37; least-squares order 1.19.
- velocities, away from the impacts (both solutions on the same side of every
  impact, 2h margin): 1.45e-3, 5.4e-4, 3.4e-4, 1.45e-4, 6.16e-5 m/s;
  successive 1.42, 0.67, 1.23, 1.24; least-squares 1.10.
- positions before the first impact (t < 6.8 ms): 6.13e-9 … 2.47e-11 m,
  successive orders 1.98, 1.98, 1.99, 2.00.
- impact-free run (g0 = 1 m, F = 5 N), 0.5 s, h = 1e-4 … 1.25e-5: positions
  1.45e-7 … 2.26e-9 m, velocities 1.21e-5 … 1.89e-7 m/s, order 2.00 for both;
  with c1 = c2 = 10 N s/m also 2.00.
- the impact count equals the reference's (8) at every h; the rising edge of
  the scheme's contact signal lies within 1.2 h of the exact impact instant.
- a second scenario (F = 20 N, u0 = (0, 0.6) m/s, h down to 3.125e-6) is first
  order too (least squares 1.02 / 1.07) but its max error is not monotone in h;
  see :func:`test_first_order_with_impacts_second_scenario`.
- runtime of this module: ~3 s on an idle machine, 6–13 s on a loaded one.

The order with impacts is 1 (the impact instant is resolved to within one step),
between impacts 2 (the kernel takes the damping at (u_k + u_{k+1})/2; with C u_k
alone, as the scheme is often written (docs/design.md §2), the impact-free order drops to 1 — measured
with a separate leapfrog, 1.02 and 1.00). The per-h errors with impacts are not
a clean power law: each impact adds an error ∝ h·|γ⁻|·φ, φ the position of the
exact impact instant within its step, which varies with h, so successive ratios
scatter around 2; the order is therefore taken from a least-squares fit of
log(error) against log(h).
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from syncobs import RigidPlant, paper_2dof

try:
    from .reference_event_driven import AccumulationError, ExactEventDriven
except ImportError:
    from reference_event_driven import AccumulationError, ExactEventDriven

STEPS = (1e-4, 5e-5, 2.5e-5, 1.25e-5, 6.25e-6)
T_END = 0.5
F_CONST = 22.0
Q0 = (0.0, 0.0)
U0 = (0.0, 0.3)


def _ls_order(h, err) -> float:
    """Slope of log(err) against log(h), least squares."""
    return float(np.polyfit(np.log(h), np.log(err), 1)[0])


def _pairwise_orders(err) -> np.ndarray:
    err = np.asarray(err)
    return np.log2(err[:-1] / err[1:])


def _run_plant(system, h, n, F=F_CONST, q0=Q0, u0=U0):
    return RigidPlant(system, h).simulate(np.full(n, F), q0=q0, u0=u0)


def _scheme_impact_times(traj) -> np.ndarray:
    """Sample times of the rising edges of the plant's contact signal (the impact steps)."""
    imp = traj.impacts[:, 0]
    k = np.flatnonzero(np.diff(np.concatenate([[0], imp])) > 0)
    return traj.t[k]


@pytest.fixture(scope="module")
def system():
    return paper_2dof(mu1=0.0, mu2=0.0)


def _study(system, F, q0, u0, t_end, steps):
    """The exact solution on the finest grid and the plant at every step size (dyadic steps)."""
    h_min = steps[-1]
    N = int(round(t_end / h_min)) + 1
    t = np.arange(N) * h_min
    ref = ExactEventDriven(system, F).solve(q0, u0, t)
    runs = []
    for h in steps:
        stride = int(round(h / h_min))
        assert abs(stride * h_min - h) < 1e-18
        n = (N - 1) // stride + 1
        traj = _run_plant(system, h, n, F=F, q0=q0, u0=u0)
        runs.append(dict(h=h, traj=traj, q_ref=ref.q[::stride][:n], u_ref=ref.u[::stride][:n],
                         t_ref=ref.t[::stride][:n]))
    return ref, runs


@pytest.fixture(scope="module")
def study(system):
    return _study(system, F_CONST, Q0, U0, T_END, STEPS)


# -- the reference itself ------------------------------------------------------

@pytest.mark.parametrize("F", [0.0, 5.0])
def test_reference_matches_closed_form_without_contact(F):
    """With the stop out of reach the reference is the linear solution: eigen-decomposition and DOP853."""
    sysm = paper_2dof(g0=1.0, mu1=0.0, mu2=0.0)
    n = sysm.n
    q0, u0 = np.array([1e-3, -2e-3]), np.array([0.1, 0.3])
    t = np.linspace(0.0, 0.5, 2001)
    sol = ExactEventDriven(sysm, F).solve(q0, u0, t)
    assert sol.n_impacts == 0

    # closed form: x' = A x + b, x = x_eq + V exp(Λ t) V⁻¹ (x0 − x_eq)
    Minv = np.linalg.inv(sysm.M)
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-Minv @ sysm.K, -Minv @ sysm.C]])
    x_eq = np.concatenate([np.linalg.solve(sysm.K, sysm.B[:, 0] * F), np.zeros(n)])
    lam, V = np.linalg.eig(A)
    c = np.linalg.solve(V, np.concatenate([q0, u0]) - x_eq)
    x_cf = (np.exp(np.outer(t, lam)) * c) @ V.T
    x_cf = x_cf.real + x_eq
    x_ref = np.hstack([sol.q, sol.u])
    scale = np.max(np.abs(x_cf), axis=0)
    assert np.max(np.abs(x_ref - x_cf) / scale) < 1e-11

    rhs = lambda _t, x: A @ x + np.concatenate([np.zeros(n), Minv @ sysm.B[:, 0] * F])  # noqa: E731
    ivp = solve_ivp(rhs, (0.0, 0.5), np.concatenate([q0, u0]), method="DOP853", t_eval=t,
                    rtol=1e-12, atol=1e-15)
    assert np.max(np.abs(x_ref - ivp.y.T) / scale) < 1e-9


def test_reference_impacts_obey_newton_and_do_not_depend_on_the_scan_grid(system):
    """g = 0 at every impact, γ⁺ = −ε γ⁻, mass 1 untouched; a coarser scan finds the same instants."""
    t = np.linspace(0.0, T_END, 5001)
    a = ExactEventDriven(system, F_CONST, scan_dt=2e-5).solve(Q0, U0, t)
    b = ExactEventDriven(system, F_CONST, scan_dt=1.7e-4).solve(Q0, U0, t)
    assert a.n_impacts == b.n_impacts >= 3
    np.testing.assert_allclose(a.impact_times, b.impact_times, rtol=0, atol=1e-13)
    np.testing.assert_allclose(a.gamma_plus, -system.restitution[0] * a.gamma_minus, rtol=1e-13)
    assert np.all(a.gamma_minus < 0.0)
    ref = ExactEventDriven(system, F_CONST)
    z = np.concatenate([Q0, U0, [1.0]])
    t_seg = 0.0
    for k, t_imp in enumerate(a.impact_times):
        z_minus = ref.flow(z, t_imp - t_seg)
        g = system.w[0] + system.W[:, 0] @ z_minus[:2]
        assert abs(g) < 1e-15 + 1e-14 * abs(a.gamma_minus[k])   # located to ~1e-14 s
        z = ref._impact(z_minus, 0)
        assert z[2] == z_minus[2]  # u1 is not touched by the stop of mass 2
        t_seg = t_imp
    # continuity of the sampled positions across the impacts, in the sampled record
    assert np.max(np.abs(np.diff(a.q[:, 1]))) < 1e-4 * 0.5


def test_reference_refuses_accumulation(system):
    """From rest with F = 22 N mass 1 drives mass 2 into the stop: a Zeno sequence the reference refuses."""
    with pytest.raises(AccumulationError):
        ExactEventDriven(system, F_CONST).solve([0.0, 0.0], [0.0, 0.0], np.linspace(0.0, 0.2, 101))


# -- the plant against the reference ----------------------------------------------

def test_scenario_has_well_separated_impacts(study, system):
    """≥ 3 impacts, far apart, none grazing, and no near miss (a local minimum of g that is not an impact)."""
    ref, _ = study
    assert ref.n_impacts >= 3
    assert np.min(np.diff(ref.impact_times)) > 1e-2
    assert np.min(np.abs(ref.gamma_minus)) > 0.05
    g = system.gap(ref.q)[:, 0]
    k = np.flatnonzero((g[1:-1] < g[:-2]) & (g[1:-1] <= g[2:])) + 1
    near_miss = g[k][ref.distance_to_impacts(ref.t[k]) > 1e-4]
    assert near_miss.size == 0 or np.min(near_miss) > 2e-4


def test_same_number_of_impacts_and_instants_within_a_step(study):
    ref, runs = study
    for run in runs:
        traj, h = run["traj"], run["h"]
        assert traj.unconverged_steps == 0
        assert int(traj.impacts[-1, 0]) == ref.n_impacts, f"h = {h}"
        t_s = _scheme_impact_times(traj)
        assert t_s.size == ref.n_impacts
        # the rising edge at t_k means g(q_k + h/2 u_k) ≤ 0 for the first time: the exact
        # crossing lies within about one step of t_k (plus the drift of the numerical solution)
        assert np.max(np.abs(t_s - ref.impact_times)) < 2.0 * h, f"h = {h}"


def _position_errors(runs):
    return np.array([np.max(np.abs(r["traj"].q - r["q_ref"])) for r in runs])


def _velocity_errors(ref, runs):
    """Max velocity error over the samples on the same side of every impact in both solutions.

    Excluded around impact j: [min(t*_j, t_j) − 2h, max(t*_j, t_j) + 2h], t*_j exact, t_j the scheme's.
    """
    out = []
    for r in runs:
        traj, h = r["traj"], r["h"]
        t = traj.t
        keep = np.ones(t.size, bool)
        for t_ex, t_sc in zip(ref.impact_times, _scheme_impact_times(traj)):
            keep &= ~((t >= min(t_ex, t_sc) - 2 * h) & (t <= max(t_ex, t_sc) + 2 * h))
        assert keep.mean() > 0.9
        out.append(np.max(np.abs(traj.u - r["u_ref"])[keep]))
    return np.array(out)


def test_first_order_with_impacts_positions(study):
    ref, runs = study
    h = np.array([r["h"] for r in runs])
    e = _position_errors(runs)
    assert np.all(np.diff(e) < 0.0), f"position errors not decreasing with h: {e}"
    order = _ls_order(h, e)
    assert order >= 0.8, f"position order {order:.3f}, errors {e}"
    assert e[0] < 0.1 * 2e-3  # sanity: below 10 % of the 2 mm gap at the coarsest step


def test_first_order_with_impacts_velocities(study):
    ref, runs = study
    h = np.array([r["h"] for r in runs])
    e = _velocity_errors(ref, runs)
    assert np.all(np.diff(e) < 0.0), f"velocity errors not decreasing with h: {e}"
    order = _ls_order(h, e)
    assert order >= 0.8, f"velocity order {order:.3f}, errors {e}"


def test_second_order_before_the_first_impact(study):
    ref, runs = study
    h = np.array([r["h"] for r in runs])
    e = []
    for r in runs:
        pre = r["t_ref"] < ref.impact_times[0] - r["h"]
        assert pre.sum() > 20
        e.append(np.max(np.abs(r["traj"].q[pre] - r["q_ref"][pre])))
    e = np.array(e)
    assert np.all(np.diff(e) < 0.0), e
    assert _ls_order(h, e) >= 1.8, f"orders {_pairwise_orders(e)}, errors {e}"
    assert np.min(_pairwise_orders(e)) >= 1.8, f"orders {_pairwise_orders(e)}, errors {e}"


@pytest.mark.parametrize("c", [None, 10.0])
def test_second_order_without_impacts(c):
    """0.5 s impact-free (g0 = 1 m), with the preset's damping and with c1 = c2 = 10 N s/m.

    A damping force taken at u_k alone (the scheme as often written, docs/design.md §2) would make this order 1.
    """
    kw = {} if c is None else dict(c1=c, c2=c)
    sysm = paper_2dof(g0=1.0, mu1=0.0, mu2=0.0, **kw)
    steps = STEPS[:4]
    h_min = steps[-1]
    N = int(round(T_END / h_min)) + 1
    F, q0, u0 = 5.0, (0.0, 0.0), (0.0, 0.3)
    ref = ExactEventDriven(sysm, F).solve(q0, u0, np.arange(N) * h_min)
    assert ref.n_impacts == 0
    eq, eu = [], []
    for h in steps:
        stride = int(round(h / h_min))
        n = (N - 1) // stride + 1
        traj = _run_plant(sysm, h, n, F=F, q0=q0, u0=u0)
        assert int(traj.impacts[-1, 0]) == 0
        eq.append(np.max(np.abs(traj.q - ref.q[::stride])))
        eu.append(np.max(np.abs(traj.u - ref.u[::stride])))
    for e in (np.array(eq), np.array(eu)):
        assert np.min(_pairwise_orders(e)) >= 1.8, f"orders {_pairwise_orders(e)}, errors {e}"


@pytest.mark.slow
def test_first_order_with_impacts_second_scenario(system):
    """F = 20 N, u0 = (0, 0.6) m/s, 0.5 s, 8 impacts (|γ⁻| = 0.59 … 0.052 m/s), h = 1e-4 … 3.125e-6.

    Here the max error is NOT monotone in h (measured positions 6.0e-5, 1.05e-5, 2.99e-6,
    5.89e-6, 3.78e-6, 6.82e-7 m; velocities 2.8e-3, 5.9e-4, 2.65e-4, 2.74e-4, 1.76e-4,
    3.1e-5 m/s): the error after the strong first impact is ∝ h·φ(h), φ the phase of the
    exact instant within its step, and the second impact (|γ⁻| = 0.11 m/s) lands up to
    3.3 h late. The least-squares orders are 1.02 (positions) and 1.07 (velocities).
    """
    steps = STEPS + (3.125e-6,)
    ref, runs = _study(system, 20.0, (0.0, 0.0), (0.0, 0.6), 0.5, steps)
    assert ref.n_impacts >= 3
    for run in runs:
        assert int(run["traj"].impacts[-1, 0]) == ref.n_impacts, f"h = {run['h']}"
    h = np.array(steps)
    eq, eu = _position_errors(runs), _velocity_errors(ref, runs)
    for name, e in (("position", eq), ("velocity", eu)):
        assert _ls_order(h, e) >= 0.8, f"{name} order {_ls_order(h, e):.3f}, errors {e}"
        assert e[-1] < e[0] / 2 ** (0.8 * (len(h) - 1)), f"{name} errors {e}"
