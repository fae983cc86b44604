"""The excitation of docs/design.md §5 and the sensor models of §4."""

from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import cumulative_trapezoid

from syncobs import CompliantPlant, ModulatedExcitation, ParameterRangeError, RigidPlant, SensorModel, VibroImpactSystem
from syncobs.sensors import highpass, inverse_highpass


def test_excitation_stays_in_range_and_is_reproducible():
    ex = ModulatedExcitation(130.0, seed=3)
    t = np.linspace(0, 130, 200001)
    a, w = ex.amplitude_at(t), ex.omega_at(t)
    assert a.min() >= 2.5 - 1e-12 and a.max() <= 5.0 + 1e-12
    assert w.min() >= 12 * np.pi - 1e-12 and w.max() <= 20 * np.pi + 1e-12
    assert a.max() - a.min() > 1.0 and w.max() - w.min() > 10.0  # it does modulate
    np.testing.assert_array_equal(ex.force(t), ModulatedExcitation(130.0, seed=3).force(t))
    assert not np.array_equal(ex.force(t), ModulatedExcitation(130.0, seed=4).force(t))


def test_phase_is_the_integral_of_omega():
    ex = ModulatedExcitation(20.0, seed=1)
    t = np.linspace(0, 20, 400001)
    phase = cumulative_trapezoid(ex.omega_at(t), t, initial=0.0)
    np.testing.assert_allclose(ex.voltage(t), ex.amplitude_at(t) * np.sin(phase), atol=1e-6)
    # and not ω(t)·t, which sweeps faster than ω
    assert np.max(np.abs(ex.voltage(t) - ex.amplitude_at(t) * np.sin(ex.omega_at(t) * t))) > 1.0


def test_excitation_errors():
    with pytest.raises(ParameterRangeError, match="duration = 0 must be positive"):
        ModulatedExcitation(0)
    with pytest.raises(ParameterRangeError, match=r"amplitude = \(5, 2\) must be a range"):
        ModulatedExcitation(1.0, amplitude=(5, 2))


def test_highpass_matches_continuous_response_and_inverts_exactly():
    h = 1e-3
    t = np.arange(20001) * h
    x = np.ones_like(t)  # a step: y = exp(−2π f_c t)
    y = highpass(x, 0.5, h)
    np.testing.assert_allclose(y, np.exp(-2 * np.pi * 0.5 * t), rtol=1e-12, atol=1e-13)
    s = np.sin(2 * np.pi * 8 * t)
    np.testing.assert_allclose(inverse_highpass(highpass(s, 0.5, h), 0.5, h), s, atol=1e-10)


def test_sensor_chi_threshold_and_delay():
    system = VibroImpactSystem(M=[[1.0]], C=[[0.0]], K=[[100.0]], B=[[1.0]], W=[[-1.0]], w=[1e-3],
                               restitution=[0.5], W_T=np.zeros((1, 0)), mu=[], lambda_N=[])
    h = 1e-4
    real = RigidPlant(system, h).simulate(np.zeros(3000), q0=[3e-3])
    chi0 = SensorModel().measure(real).chi
    np.testing.assert_array_equal(chi0, (real.g <= 0).astype(np.int8))
    chi_d = SensorModel(chi_delay=5 * h).measure(real).chi
    np.testing.assert_array_equal(chi_d[5:], chi0[:-5])
    assert not chi_d[:5].any()
    noisy = SensorModel(noise_q=1e-6, noise_u=1e-3, seed=2).measure(real)
    assert np.std(noisy.q - real.q) == pytest.approx(1e-6, rel=0.1)
    assert np.std(noisy.u - real.u) == pytest.approx(1e-3, rel=0.1)
    with pytest.raises(ParameterRangeError, match="noise_q = -1.0 must be finite and ≥ 0"):
        SensorModel(noise_q=-1.0)


def test_daq_highpass_and_its_inverse_equal_scipys_lfilter():
    # an independent implementation of the same recursions (the transposed direct form)
    from scipy.signal import lfilter

    h = 5e-5
    x = np.random.default_rng(4).normal(size=(5000, 2))
    a = np.exp(-2 * np.pi * 0.5 * h)
    y = highpass(x, 0.5, h)
    np.testing.assert_array_equal(y, lfilter([1.0, -1.0], [1.0, -a], x, axis=0))
    b = np.exp(-2 * np.pi * 0.34 * h)
    np.testing.assert_array_equal(inverse_highpass(y, 0.34, h), lfilter([1.0, -b], [1.0, -1.0], y, axis=0))


def test_chi_jitter_delays_each_collision_within_its_contact():
    system = VibroImpactSystem(M=[[1.0]], C=[[0.0]], K=[[2500.0]], B=[[1.0]], W=[[-1.0]], w=[1e-3],
                               restitution=[0.9], W_T=np.zeros((1, 0)), mu=[], lambda_N=[])
    h = 1e-4
    real = CompliantPlant(system, h, contact_stiffness=1e5).simulate(np.zeros(20000), u0=[0.3])
    exact = SensorModel().measure(real).chi[:, 0]
    jittered = SensorModel(chi_jitter=10 * h, seed=5).measure(real).chi[:, 0]
    onsets = np.flatnonzero(np.diff(exact) > 0) + 1
    ends = np.flatnonzero(np.diff(exact) < 0) + 1
    assert onsets.size >= 10 and np.all(exact[:onsets[0]] == 0)
    assert np.all(jittered <= exact)  # never seen closed where it is open
    shifts = []
    for k0, k1 in zip(onsets, ends):
        seen = np.flatnonzero(jittered[k0:k1])
        shift = seen[0] if seen.size else k1 - k0
        assert np.all(jittered[k0 + shift:k1] == 1)  # one later onset, then closed to the end of the contact
        shifts.append(shift)
    assert 0 <= min(shifts) and max(shifts) <= 10 and len(set(shifts)) > 3


@pytest.mark.parametrize("kind", ["pythonfmu", "native"])
def test_one_sensor_chain_the_plant_fmu_measures_as_the_offline_sensor_model(tmp_path, kind):
    # same seed, same delay, same threshold: the plant FMU's noisy q, u and delayed chi are the offline ones
    from fmu_driver import Driver
    from helpers import force_rates
    from syncobs import paper_2dof
    from syncobs.fmi.build import build_fmus

    root = Path(__file__).resolve().parents[1]
    fmu = build_fmus(root / "fmu_src", tmp_path, only=("ImpactPlant",), native=kind == "native")[0]
    system, h = paper_2dof(), 5e-5
    F = np.sin(2 * np.pi * 8 * np.arange(4001) * h)
    real = CompliantPlant(system, h).simulate(F, q0=[0.0, 1.5e-3], u0=[0.0, 0.1])
    sensors = SensorModel(noise_q=1e-6, noise_u=1e-3, chi_delay=3 * h, chi_threshold=1e-5, seed=11)
    meas = sensors.measure(real)
    d = Driver(fmu, "plant")
    d.initialize(**{"q0[2]": 1.5e-3, "u0[2]": 0.1, "contact": "compliant", "noise_q": 1e-6, "noise_u": 1e-3,
                    "chi_delay": 3 * h, "chi_threshold": 1e-5, "seed": 11})
    got = np.empty((F.size, 5))
    rates = force_rates(F, h)
    for k in range(F.size):
        got[k] = d.get_many(["q[1]", "q[2]", "u[1]", "u[2]", "chi[1]"])
        if k < F.size - 1:
            d.set_value("F[1]", F[k])
            d.set_value("F_rate[1]", rates[k, 0])
            d.step(k * h, h)
    d.close()
    assert meas.chi.sum() > 0
    np.testing.assert_array_equal(got, np.column_stack([meas.q, meas.u, meas.chi]))
