"""A time-stamped collision is applied at its instant t_c (docs/design.md §3): the observer integrates to t_c, jumps onto
{g = 0} and applies Newton's law there, and goes on to the next sample. Checked against the exact event-driven
reference (``reference_event_driven.py``, no syncobs code): the observer, started on the exact state and fed the
exact impact times, is as close to the exact solution one sample after an impact wherever in its sample the
impact fell.

The stamp of an impact in [t_{k−1}, t_k] comes at t_k (a DAQ's edge capture), so the first estimate that holds it
is the one at t_{k+1}: |e| = ‖q_s − q_exact‖ there. Measured (the scenario below, 61 impacts; h = 1e-4 / 5e-5 s):
before (the last sample taken again with the contact closed from its start and the jump at t_{k−1}): max |e|
7.9e-5 / 3.8e-5 m, median 5.7e-6 / 2.7e-6 m, r(phase, |e|) = −0.23 / −0.10; now: max |e| 2.3e-7 / 5.8e-8 m, median
1.2e-7 / 3.1e-8 m (the scheme's smooth error between impacts), r = 0.08 / 0.17.
"""

from __future__ import annotations

import numpy as np
import pytest

from syncobs import SyncObserver, paper_2dof

try:
    from .reference_event_driven import ExactEventDriven
except ImportError:
    from reference_event_driven import ExactEventDriven

F = 22.0


def _stamped_runs(h):
    """Twelve starts of the frictionless preset under F = 22 N (0.3 s each): per impact at least 3 samples after
    the previous one, its phase in the sample, |e| at the first sample whose estimate holds its stamp, and
    h |γ⁺ − γ⁻|."""
    system = paper_2dof(mu1=0.0, mu2=0.0)
    rng = np.random.default_rng(1)
    solver = ExactEventDriven(system, F)
    phase, err, scale = [], [], []
    for _ in range(12):
        q0 = np.array([rng.uniform(-2e-4, 2e-4), rng.uniform(0.0, 1e-3)])
        u0 = np.array([rng.uniform(-0.05, 0.05), rng.uniform(0.2, 0.6)])
        N = int(round(0.3 / h)) + 1
        t = np.arange(N) * h
        ref = solver.solve(q0, u0, t)
        tc = ref.impact_times
        counts = np.searchsorted(tc, t, side="right").astype(float)
        latest = np.where(counts > 0, tc[np.maximum(counts.astype(int) - 1, 0)], -1.0)
        obs = SyncObserver(system, h).run(np.full(N, F), np.zeros(N), q0=q0, u0=u0, collisions=counts[:, None],
                                          t_collision=latest[:, None])
        for j, c in enumerate(tc):
            k = int(np.ceil(c / h + 1e-12))
            if k + 1 >= N or (j > 0 and c - tc[j - 1] < 3 * h):
                continue
            phase.append(c / h - (k - 1))
            err.append(np.linalg.norm(obs.q[k + 1] - ref.q[k + 1]))
            scale.append(h * abs(ref.gamma_plus[j] - ref.gamma_minus[j]))
    return np.array(phase), np.array(err), np.array(scale)


@pytest.mark.parametrize("h", [1e-4, 5e-5])
def test_the_error_after_a_stamped_impact_does_not_depend_on_where_it_fell_in_the_sample(h):
    phase, err, scale = _stamped_runs(h)
    assert phase.size > 50
    assert abs(np.corrcoef(phase, err)[0, 1]) < 0.2
    # an impact applied anywhere but at t_c errs by up to h |Δγ| / 2 (the velocity jump held over the wrong part
    # of the sample); at t_c only the scheme's smooth error between impacts remains (before: 1.2 max h |Δγ|)
    assert err.max() < 0.02 * scale.max()
