"""Error measures (docs/design.md §6) against hand-computed values."""

import numpy as np
import pytest

from syncobs import ParameterRangeError, VibroImpactSystem, euclidean_errors, paper_errors, peaking_free_error
from syncobs.metrics import energy_norm, reset_map, summarize


def test_paper_measure_by_hand():
    q = np.array([[3.0, 4.0], [0.0, 0.0], [1.0, 0.0]])  # max ‖q‖ = 5
    q_hat = q + np.array([[0.0, 0.5], [0.3, 0.4], [0.0, 0.0]])  # errors 0.5, 0.5, 0
    u = np.array([[1.0, 0.0], [0.0, 2.0], [0.0, 0.0]])  # max ‖u‖ = 2
    u_hat = u + np.array([[0.1, 0.0], [0.0, 0.0], [0.0, -0.2]])  # errors 0.1, 0, 0.2
    e_q, e_u = paper_errors(q_hat, u_hat, q, u)
    assert e_q == pytest.approx(100 * (1.0 / 3) / 5)
    assert e_u == pytest.approx(100 * (0.3 / 3) / 2)
    eq_t, eu_t = euclidean_errors(q_hat, u_hat, q, u)
    np.testing.assert_allclose(eq_t, [0.5, 0.5, 0.0])
    np.testing.assert_allclose(eu_t, [0.1, 0.0, 0.2])


def test_paper_measure_refuses_zero_measurement():
    with pytest.raises(ParameterRangeError, match="never leaves zero"):
        paper_errors(np.zeros((2, 1)), np.zeros((2, 1)), np.zeros((2, 1)), np.ones((2, 1)))


def _mass_on_stop(eps=0.5):
    return VibroImpactSystem(M=[[2.0]], C=[[0.0]], K=[[8.0]], B=[[1.0]], W=[[-1.0]], w=[1.0],
                             restitution=[eps], W_T=np.zeros((1, 0)), mu=[], lambda_N=[])


def test_energy_norm_and_reset_map_by_hand():
    s = _mass_on_stop(0.5)
    # ‖(q, u)‖_E = √(2 u² + 8 q²)
    np.testing.assert_allclose(energy_norm(s, np.array([[0.5]]), np.array([[1.0]])), [np.sqrt(2 + 2)])
    # g = 1 − q, γ = −u. At q = 1 (closed) moving at u = 2 (approaching): u⁺ = −ε u = −1
    q = np.array([[1.0], [0.0], [1.0]])
    u = np.array([[2.0], [2.0], [-2.0]])
    np.testing.assert_allclose(reset_map(s, q, u, window=1e-3), [[-1.0], [2.0], [-2.0]])
    # far from the stop (g = 1, 1 m at 2 m/s is 0.5 s away) J acts only with a window ≥ 0.5 s
    np.testing.assert_allclose(reset_map(s, q, u, window=0.6)[1], [-1.0])


def test_peaking_free_equals_energy_error_away_from_impacts():
    s = _mass_on_stop()
    rng = np.random.default_rng(0)
    q = rng.uniform(-0.5, 0.5, (50, 1))  # g ≥ 0.5: far from the stop
    u = rng.uniform(-1, 1, (50, 1)) * 1e-3
    q_hat, u_hat = q + 1e-3 * rng.normal(size=q.shape), u + 1e-3 * rng.normal(size=u.shape)
    d = peaking_free_error(s, q_hat, u_hat, q, u)
    np.testing.assert_allclose(d, energy_norm(s, q_hat - q, u_hat - u), rtol=1e-14)


def test_peaking_free_removes_the_spike_of_a_late_impact():
    # measured: bounce at sample 10 (u: +1 → −0.5); estimate: same motion, bounce one sample late
    s = _mass_on_stop(0.5)
    h = 1e-4  # one sample late is well inside the default 1 ms window
    t = np.arange(21) * h
    t_c = 10 * h

    def motion(tc):
        q = np.where(t < tc, 1.0 - (tc - t), 1.0 - 0.5 * (t - tc))
        u = np.where(t < tc, 1.0, -0.5)
        return q[:, None], u[:, None]

    q, u = motion(t_c)
    q_hat, u_hat = motion(t_c + h)
    e_q, e_u = euclidean_errors(q_hat, u_hat, q, u)
    assert e_u.max() == pytest.approx(1.5)  # the Euclidean error keeps the spike
    d = peaking_free_error(s, q_hat, u_hat, q, u)
    plain = energy_norm(s, q_hat - q, u_hat - u)
    k = int(np.argmax(plain))
    assert plain[k] == pytest.approx(np.sqrt(2 * 1.5**2 + 8 * (q_hat[k, 0] - q[k, 0]) ** 2))
    assert d[k] <= np.sqrt(8) * h + 1e-12  # only the O(h) position offset remains
    assert d.max() < 0.05 * plain.max()


def test_summary_scales(paper):
    rng = np.random.default_rng(1)
    q, u = rng.normal(size=(100, 2)) * 1e-3, rng.normal(size=(100, 2)) * 0.1
    s = summarize(paper, q, u, q, u)
    assert s.e_q == s.e_u == s.e_E == s.e_pf == 0.0
    s = summarize(paper, 2 * q, 2 * u, q, u)
    scale = energy_norm(paper, q, u).max()
    assert s.e_E == pytest.approx(100 * energy_norm(paper, q, u).mean() / scale)
    assert s.e_pf <= s.e_E + 1e-12


def test_summaries_of_several_models_are_each_summarize_bit_for_bit(paper):
    from dataclasses import replace

    from syncobs.metrics import summarize_estimates, summarize_models

    rng = np.random.default_rng(2)
    N = 3000
    q = np.cumsum(rng.normal(size=(N, 2)), axis=0) * 1e-5  # wanders onto the stop (w = 2 mm) and back
    u = rng.normal(size=(N, 2)) * 0.05
    stiffer = replace(paper, K=paper.K * 1.5, restitution=paper.restitution * 0.5)
    estimates = {name: (system, q + rng.normal(size=q.shape) * 1e-4, u + rng.normal(size=u.shape) * 1e-2)
                 for name, system in (("a", paper), ("b", stiffer), ("c", paper))}
    together = summarize_models(estimates, q, u)
    assert together == {name: summarize(system, q_hat, u_hat, q, u)
                        for name, (system, q_hat, u_hat) in estimates.items()}
    assert together["a"] != together["b"]  # the models' own references: another measure
    shared = summarize_estimates(paper, {k: v[1:] for k, v in estimates.items()}, q, u)
    assert shared == {name: summarize(paper, q_hat, u_hat, q, u) for name, (_, q_hat, u_hat) in estimates.items()}
    with pytest.raises(ValueError, match="q_hat"):
        summarize_models({"bad": (paper, q[:-1], u)}, q, u)
