"""A time-stamped collision is applied at its instant t_c (DESIGN §3): the observer integrates to t_c, jumps onto
{g = 0} and applies Newton's law there, and goes on to the next sample. Checked against the exact event-driven
reference (``reference_event_driven.py``, no syncobs code): the observer, started on the exact state and fed the
exact impact times, is as close to the exact solution one sample after an impact wherever in its sample the
impact fell.

Measured (the scenario below, 61 impacts; |e| = ‖q_s − q_exact‖ one sample after the impact; h = 5e-5 / 1e-4 s):
before (the whole last sample taken again with the contact closed from its start): max |e| 2.44e-5 / 5.13e-5 m,
r(phase, |e|) = −0.36 / −0.37; now: max |e| 5.7e-8 / 2.3e-7 m (the scheme's error between impacts),
r = 0.17 / 0.08.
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
    the previous one, its phase in the sample, |e| one sample after it, and h |γ⁺ − γ⁻|."""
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
            if k >= N or (j > 0 and c - tc[j - 1] < 3 * h):
                continue
            phase.append(c / h - (k - 1))
            err.append(np.linalg.norm(obs.q[k] - ref.q[k]))
            scale.append(h * abs(ref.gamma_plus[j] - ref.gamma_minus[j]))
    return np.array(phase), np.array(err), np.array(scale)


@pytest.mark.parametrize("h", [1e-4, 5e-5])
def test_the_error_after_a_stamped_impact_does_not_depend_on_where_it_fell_in_the_sample(h):
    phase, err, scale = _stamped_runs(h)
    assert phase.size > 50
    assert abs(np.corrcoef(phase, err)[0, 1]) < 0.2
    # an impact applied anywhere but at t_c errs by up to h |Δγ| / 2 (the velocity jump held over the wrong part
    # of the sample); at t_c only the scheme's smooth error between impacts remains (before: 0.8 max h |Δγ|)
    assert err.max() < 0.02 * scale.max()
