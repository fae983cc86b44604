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


def _spd(rng, n):
    a = rng.normal(size=(n, n))
    return a @ a.T + n * np.eye(n)


def _records(rng, N, n, m):
    """Random records and a model whose contacts approach within the window at about half the samples."""
    W = rng.normal(size=(n, m))
    q, u = rng.normal(size=(N, n)), rng.normal(size=(N, n))
    q_hat, u_hat = q + 0.1 * rng.normal(size=(N, n)), u + 0.1 * rng.normal(size=(N, n))
    return W, q_hat, u_hat, q, u


def _call(name, *args):
    from syncobs import native

    as_arg = [native.pointer(np.ascontiguousarray(a)) if isinstance(a, np.ndarray) else a for a in args]
    return getattr(native.lib(), name)(*as_arg)


def _pad(a, rows=False):
    """a with a zero last column (a zero last row: ``rows``); square a gains 1 on the new diagonal."""
    if a.ndim == 2 and a.shape[0] == a.shape[1] and not rows:
        out = np.zeros((a.shape[0] + 1,) * 2)
        out[:-1, :-1], out[-1, -1] = a, 1.0
        return out
    return np.vstack([a, np.zeros((1, a.shape[1]))]) if rows else np.hstack([a, np.zeros((a.shape[0], 1))])


@pytest.mark.parametrize("m", [1, 2])
def test_two_dof_paths_equal_the_general_path_on_the_padded_problem(m):
    """n = 2 (m = 1) runs loops of constant length: a third, zero coordinate sends the same records through the
    loops of any n, which add only exact zeros (a sum of products is never −0: 0.0 + −0.0 is +0.0)."""
    rng = np.random.default_rng(10 + m)
    N, n = 400, 2
    M, K = _spd(rng, n), _spd(rng, n)
    W, q_hat, u_hat, q, u = _records(rng, N, n, m)
    w, eps = np.abs(rng.normal(size=m)), rng.uniform(0.2, 0.9, m)
    MinvW = np.linalg.solve(M, W)
    G = W.T @ MinvW
    window = 10.0
    small = (q_hat, u_hat, q, u)
    big = tuple(_pad(a) for a in small)
    M3, K3, W3, MinvW3 = _pad(M), _pad(K), _pad(W, rows=True), _pad(MinvW, rows=True)

    def reset(nn, W_, MinvW_, qq, uu):
        out = np.empty_like(uu)
        assert _call("so_reset_map", N, nn, m, W_, w, eps, MinvW_, G, window, qq, uu, out) == 0
        return out

    J2, J3 = reset(2, W, MinvW, q, u), reset(3, W3, MinvW3, big[2], big[3])
    Jh2, Jh3 = reset(2, W, MinvW, q_hat, u_hat), reset(3, W3, MinvW3, big[0], big[1])
    assert not np.array_equal(J2, u) and not np.array_equal(Jh2, u_hat)  # J acts at some samples
    assert np.array_equal(J2, J3[:, :2]) and np.array_equal(Jh2, Jh3[:, :2])

    for b2, b3 in ((q, big[2]), (None, None)):
        r2, r3 = np.empty(N), np.empty(N)
        _call("so_row_norms", N, 2, q_hat, b2, r2)
        _call("so_row_norms", N, 3, big[0], b3, r3)
        assert np.array_equal(r2, r3)
    e2, e3 = np.empty(N), np.empty(N)
    _call("so_energy_norms", N, 2, M, K, q_hat - q, u_hat - u, e2)
    _call("so_energy_norms", N, 3, M3, K3, big[0] - big[2], big[1] - big[3], e3)
    assert np.array_equal(e2, e3)

    d2, d3, s2, s3 = np.empty(N), np.empty(N), np.empty(4), np.empty(4)
    _call("so_error_terms", N, 2, M, K, q_hat, u_hat, Jh2, q, u, J2, d2, s2)
    _call("so_error_terms", N, 3, M3, K3, big[0], big[1], Jh3, big[2], big[3], J3, d3, s3)
    assert np.array_equal(d2, d3) and np.array_equal(s2, s3)
    f2, f3 = np.empty(4), np.empty(4)
    assert _call("so_summary_terms", N, 2, m, M, K, W, w, eps, MinvW, G, window, *small, f2) == 0
    assert _call("so_summary_terms", N, 3, m, M3, K3, W3, w, eps, MinvW3, G, window, *big, f3) == 0
    assert np.array_equal(f2, s2) and np.array_equal(f3, s2)  # and the one pass is J's records and the terms


def test_two_dof_error_terms_equal_a_numpy_reference_bit_for_bit():
    """so_error_terms at n = 2 against the same operations in numpy, column by column, summed in order."""
    rng = np.random.default_rng(20)
    N = 500
    M, K = _spd(rng, 2), _spd(rng, 2)
    q_hat, u_hat, q, u, u_reset, u_hat_reset = (rng.normal(size=(N, 2)) for _ in range(6))
    d, sums = np.empty(N), np.empty(4)
    _call("so_error_terms", N, 2, M, K, q_hat, u_hat, u_hat_reset, q, u, u_reset, d, sums)

    def quadratic(A, x):
        acc = np.zeros(N)
        for i in range(2):
            row = np.zeros(N)
            for j in range(2):
                row = row + A[i, j] * x[:, j]
            acc = acc + x[:, i] * row
        return acc

    dq, d1, d2, d3 = q_hat - q, u_hat - u, u_hat - u_reset, u_hat_reset - u
    nq = (0.0 + dq[:, 0] * dq[:, 0]) + dq[:, 1] * dq[:, 1]
    nu = (0.0 + d1[:, 0] * d1[:, 0]) + d1[:, 1] * d1[:, 1]
    eq, e1, e2, e3 = quadratic(K, dq), quadratic(M, d1), quadratic(M, d2), quadratic(M, d3)
    want_d = np.sqrt(np.fmax(eq + np.fmin(e1, np.fmin(e2, e3)), 0.0))
    in_order = [np.add.accumulate(np.concatenate([[0.0], v]))[-1]
                for v in (np.sqrt(nq), np.sqrt(nu), np.sqrt(np.fmax(eq + e1, 0.0)), want_d)]
    assert np.array_equal(d, want_d)
    assert np.array_equal(sums, in_order)


def test_summaries_refuse_a_negative_window(paper):
    rng = np.random.default_rng(3)
    q, u = rng.normal(size=(50, 2)) * 1e-3, rng.normal(size=(50, 2)) * 0.1
    with pytest.raises(ParameterRangeError, match="window"):
        summarize(paper, q, u, q, u, window=-1.0)
    with pytest.raises(ParameterRangeError, match="window"):
        reset_map(paper, q, u, window=-1.0)
    assert summarize(paper, q, u, q, u, window=-1.0, d=np.zeros(50)).e_pf == 0.0  # d given: J not taken


def test_without_contacts_the_peaking_free_measure_is_the_energy_norm_error():
    """m = 0: J is the identity, so d_k = ‖x̂_k − x_k‖_E sample by sample and e_pf = e_E to the bit."""
    free = VibroImpactSystem(M=[[2.0, 0.1], [0.1, 1.0]], C=np.zeros((2, 2)), K=[[8.0, -1.0], [-1.0, 3.0]],
                             B=[[1.0], [0.0]], W=np.zeros((2, 0)), w=[], restitution=[], W_T=np.zeros((2, 0)),
                             mu=[], lambda_N=[])
    rng = np.random.default_rng(4)
    q, u = rng.normal(size=(300, 2)), rng.normal(size=(300, 2))
    s = summarize(free, q + rng.normal(size=q.shape), u + rng.normal(size=u.shape), q, u)
    assert s.e_pf == s.e_E > 0.0
    np.testing.assert_array_equal(reset_map(free, q, u), u)


@pytest.mark.parametrize("n", [2, 3])
def test_reference_scales_are_the_maxima_of_the_norms(n):
    rng = np.random.default_rng(30 + n)
    N = 700
    M, K = _spd(rng, n), _spd(rng, n)
    q, u = rng.normal(size=(N, n)), rng.normal(size=(N, n))
    rq, ru, e, scales = np.empty(N), np.empty(N), np.empty(N), np.empty(3)
    _call("so_row_norms", N, n, q, None, rq)
    _call("so_row_norms", N, n, u, None, ru)
    _call("so_energy_norms", N, n, M, K, q, u, e)
    _call("so_reference_scales", N, n, M, K, q, u, scales)
    assert np.array_equal(scales, [rq.max(), ru.max(), e.max()])
    if n == 2:  # the unrolled row norm: the sum in order from +0
        assert np.array_equal(rq, np.sqrt((0.0 + q[:, 0] * q[:, 0]) + q[:, 1] * q[:, 1]))
