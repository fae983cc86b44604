"""The native FMUs' checks of a whole call vector and what a doStep keeps from one call to the next.

fmi2.c checks the usual call, which passes, in one pass over its vector, and a failing one value by value: a bad
entry anywhere in a vector is named as before and nothing of the call is set. fmi2DoStep reuses the step count of
the communication step it checked last, and input derivatives hold for one step only. Each is checked against an
independent path: a second instance driven another way, or the FMI rules the messages state."""

from pathlib import Path

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException

from syncobs.fmi.build import build_fmus

ROOT = Path(__file__).resolve().parents[1]
H = 5e-5
STATE = ["q[1]", "q[2]", "u[1]", "u[2]"]


@pytest.fixture(scope="module")
def native(tmp_path_factory):
    out = tmp_path_factory.mktemp("native_calls")
    return {p.stem: p for p in build_fmus(ROOT / "fmu_src", out, native=True)}


def test_a_bad_entry_anywhere_in_a_set_vector_is_named_and_nothing_is_set(native, driver):
    d = driver(native["ImpactPlant"])
    d.initialize()
    F, q, K = d.vr("F[1]"), d.vr("q[1]"), d.vr("K[1,1]")
    d.fmu.setReal([F], [2.0])
    bad_calls = [
        ([F, q], [3.0, 1.0], "fmi2SetReal: q[1] is an output and cannot be set"),
        ([F, K], [3.0, 1.0], "fmi2SetReal: K[1,1] is a fixed parameter: it can only be set before "
                             "fmi2ExitInitializationMode"),
        ([F, F], [3.0, float("inf")], "fmi2SetReal: F[1] = inf is not finite"),
    ]
    for refs, values, message in bad_calls:
        with pytest.raises(FMICallException, match="fmi2SetReal failed"):
            d.fmu.setReal(refs, values)
        assert message in d.log_text(), d.log_text()
        assert d.fmu.getReal([F]) == [2.0]


def test_a_get_vector_names_its_bad_entry(native, driver):
    d = driver(native["SyncObserver"])
    d.initialize()
    q, chi, unknown = d.vr("q[1]"), d.vr("chi[1]"), len(d.md.modelVariables) + 5
    with pytest.raises(FMICallException, match="fmi2GetReal failed"):
        d.fmu.getReal([q, unknown])
    assert f"fmi2GetReal: unknown value reference {unknown}" in d.log_text()
    with pytest.raises(FMICallException, match="fmi2GetReal failed"):
        d.fmu.getReal([q, chi])
    assert f"fmi2GetReal: chi[1] (value reference {chi}) is a Boolean, not a Real" in d.log_text()
    assert d.fmu.getBoolean([chi]) == [False]


def test_a_terminated_instance_takes_only_an_empty_vector(native, driver):
    d = driver(native["ImpactPlant"])
    d.initialize()
    d.fmu.terminate()
    d.fmu.setReal([], [])
    with pytest.raises(FMICallException, match="fmi2SetReal failed"):
        d.fmu.setReal([d.vr("F[1]")], [1.0])
    assert "fmi2SetReal: the instance is terminated" in d.log_text()


def test_a_step_of_another_length_after_a_checked_one_is_checked_again(native, driver):
    a, b = driver(native["SyncObserver"]), driver(native["SyncObserver"])
    for d in (a, b):
        d.initialize()
        d.set_value("F[1]", 50.0)
    a.step(0.0, 10 * H)
    with pytest.raises(FMICallException, match="fmi2DoStep failed"):
        a.step(10 * H, 3e-5)
    assert "is not a whole multiple of the internal step h = 5e-05 s" in a.log_text()
    a.step(10 * H, 2 * H)
    for k in range(12):
        b.step(k * H, H)
    assert np.array_equal(a.get_many(STATE), b.get_many(STATE))
    assert a.fmu.getRealStatus(2) == b.fmu.getRealStatus(2) == pytest.approx(12 * H)


@pytest.mark.parametrize("name", ["SyncObserver", "ImpactPlant"])
def test_input_derivatives_hold_for_one_step_as_the_rate_input_would(native, driver, name):
    derived, rated = driver(native[name]), driver(native[name])
    for d in (derived, rated):
        d.initialize()
        d.set_value("F[1]", 80.0)
    refs = [derived.vr("F[1]")] + ([derived.vr("t_collision[1]")] if name == "SyncObserver" else [])
    derived.fmu.setRealInputDerivatives(refs, [1] * len(refs), [4e5] + [1.0] * (len(refs) - 1))
    rated.set_value("F_rate[1]", 4e5)
    derived.step(0.0, 4 * H)
    rated.step(0.0, 4 * H)
    rated.set_value("F_rate[1]", 0.0)
    derived.step(4 * H, 4 * H)
    rated.step(4 * H, 4 * H)
    assert np.array_equal(derived.get_many(STATE), rated.get_many(STATE))
    assert not np.array_equal(derived.get_many(STATE)[2:], [0.0, 0.0])
