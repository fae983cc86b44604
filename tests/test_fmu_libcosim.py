"""The FMUs run unchanged in a second, independent importer: the Open Simulation
Platform's libcosim (through libcosimpy), with results equal to fmpy's.

The co-simulation: an ImpactPlant instance "plant" and a SyncObserver instance
"observer", both driven by the same force ``F(t) = F0 + A sin(2 pi f t)``, with
``plant.chi[1] -> observer.chi[1]`` connected, 4000 communication steps of
50 us (= h, the FMUs' internal step) from a wrong initial observer state.

libcosim side (``tests/libcosim_driver.py``, run in a child process -- see its
docstring for the pythonfmu exit-time bug that makes that necessary)
    ``CosimExecution.from_step_size`` (libcosim's fixed-step algorithm), two
    ``CosimLocalSlave``; parameters as initial values (``*_initial_value``,
    String ones included); ``connect_boolean_variables``; the force through an
    override manipulator (set before each ``step()``); the outputs through a
    last-value observer read after every ``step(1)``, and a time-series
    observer for two variables (cross-check of times and step numbers).

Transfer order (libcosim's fixed-step algorithm, checked below)
    Initialization transfers the initial outputs to the connected inputs, so
    step 0 of the observer sees ``plant.chi(t0)``. At every communication point
    t_k *both* slaves step over ``[t_k, t_k + dt]`` with inputs equal to the
    connected outputs at t_k (the outputs after the previous step): a Jacobi
    scheme; the outputs of step k are transferred only after all slaves have
    done step k, and reach the FMU at the start of step k + 1. The values the
    last-value observer reports after step k are read from the FMUs right after
    their doStep and before that transfer, so for an input they are the value
    the FMU used during step k. A manipulator value set before ``step()`` is
    the input during that step.

fmpy side (in this process)
    The same FMUs with ``tests/fmu_driver.Driver`` and a master loop written to
    follow exactly that order: initialize both, transfer chi, then per step:
    set F(t_k), doStep both, record, transfer chi. A Gauss-Seidel master
    (plant step, transfer, observer step) gives different results: the check
    is sharp on the ordering.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description

pytest.importorskip("fmpy")
pytest.importorskip("libcosimpy")

pytestmark = [pytest.mark.integration, pytest.mark.slow]  # libcosim runs the FMUs in its own process

from fmu_driver import Driver  # noqa: E402
from libcosim_driver import (KEYS, OBSERVER_BOOLEANS, OBSERVER_INTEGERS, OBSERVER_REALS, PLANT_BOOLEANS,  # noqa: E402
                             PLANT_REALS, SERIES)
from libcosim_driver import force as _force  # noqa: E402

STEP_NS = 50_000
"""Communication step in libcosim's unit (ns): 5e-5 s, the FMUs' default h."""
DT = STEP_NS / 1e9
N_STEPS = 4000  # 0.2 s
FORCING = {"f0": 2.0, "amplitude": 40.0, "frequency": 8.0}  # N, N, Hz: a few impacts and contact phases in 0.2 s

_WRONG_START = {"q0[1]": 1e-3}  # the observer's initial state; the plant's q0[1] is 0
_APPROACH = {"q0[2]": 1.5e-3, "u0[2]": 0.1}  # the plant hits the stop at q2 = 2e-3 m after ~6 ms
CASES = {
    "K-rigid": ({"contact": "rigid", **_APPROACH}, {"jump": "K", **_WRONG_START}),
    # Enumeration parameters must reach the FMUs: another jump, another contact model
    "M-rigid": ({"contact": "rigid", **_APPROACH}, {"jump": "M", **_WRONG_START}),
    "K-compliant": ({"contact": "compliant", **_APPROACH}, {"jump": "K", **_WRONG_START}),
    # the plant starts closed (g = 0, chi = true at t0): pins down the initial transfer
    "start-in-contact": ({"contact": "rigid", "q0[2]": 2e-3, "u0[2]": 0.0}, {"jump": "K"}),
}


def force(k: int) -> float:
    """The force held over communication step k (the same function as the libcosim child's)."""
    return _force(k, STEP_NS, **FORCING)


def _as_record(rows) -> dict:
    table = np.array(rows, dtype=float)
    assert table.shape == (N_STEPS, len(KEYS))
    return {key: table[:, j] for j, key in enumerate(KEYS)}


# -- fmpy -----------------------------------------------------------------------------------------------------------
def run_fmpy(fmus, case: str, order: str = "jacobi") -> dict:
    """The co-simulation with fmpy; ``order="jacobi"`` is libcosim's ordering (module docstring),
    ``"gauss-seidel"`` transfers plant.chi after the plant's step and before the observer's."""
    plant_params, observer_params = CASES[case]
    plant = Driver(fmus[1], "plant")
    observer = Driver(fmus[0], "observer")
    try:
        plant.initialize(**plant_params, **{"F[1]": force(0)})
        observer.initialize(**observer_params, **{"F[1]": force(0)})
        observer.set_value("chi[1]", plant.get("chi[1]"))  # libcosim's initial transfer
        observer_names = OBSERVER_REALS + OBSERVER_INTEGERS + OBSERVER_BOOLEANS
        plant_names = PLANT_REALS + PLANT_BOOLEANS
        rows = []
        for k in range(N_STEPS):
            t = k * STEP_NS / 1e9  # libcosim's time point, ns converted to s
            plant.set_value("F[1]", force(k))
            observer.set_value("F[1]", force(k))
            if order == "jacobi":
                plant.step(t, DT)
                observer.step(t, DT)
                rows.append([observer.get(n) for n in observer_names] + [plant.get(n) for n in plant_names])
                observer.set_value("chi[1]", plant.get("chi[1]"))
            else:
                plant.step(t, DT)
                observer.set_value("chi[1]", plant.get("chi[1]"))
                observer.step(t, DT)
                rows.append([observer.get(n) for n in observer_names] + [plant.get(n) for n in plant_names])
        return _as_record(rows)
    finally:
        observer.close()
        plant.close()


# -- fixtures -------------------------------------------------------------------------------------------------------
@pytest.fixture(scope="module", params=["pythonfmu", "native"])
def fmus(tmp_path_factory, request):
    """Both kinds of our FMUs: the pythonfmu ones and the native ones (no Python inside)."""
    from syncobs.fmi.build import build_fmus

    root = Path(__file__).resolve().parents[1]
    return build_fmus(root / "fmu_src", tmp_path_factory.mktemp(f"fmus_libcosim_{request.param}"),
                      native=request.param == "native")


def _for_libcosim(params: dict, fmu) -> dict:
    """libcosim 0.x ignores Enumeration variables: an item's name goes to the Integer alias as its value."""
    from syncobs.fmi.description import enumeration_alias

    md = {v.name: v for v in read_model_description(str(fmu)).modelVariables}
    out = {}
    for name, value in params.items():
        if md[name].type == "Enumeration":
            items = {item.name: int(item.value) for item in md[name].declaredType.items}
            name, value = enumeration_alias(name), items[value]
        out[name] = value
    return out


@pytest.fixture(scope="module")
def libcosim(fmus, tmp_path_factory):
    """All cases under libcosim, in one child process: case -> (record, series, listing)."""
    work = tmp_path_factory.mktemp("libcosim_run")
    cases = {case: (_for_libcosim(plant, fmus[1]), _for_libcosim(observer, fmus[0]))
             for case, (plant, observer) in CASES.items()}
    spec = {"observer_fmu": str(fmus[0]), "plant_fmu": str(fmus[1]), "step_ns": STEP_NS, "n_steps": N_STEPS,
            "forcing": FORCING, "cases": cases}
    (work / "spec.json").write_text(json.dumps(spec))
    driver = Path(__file__).with_name("libcosim_driver.py")
    proc = subprocess.run([sys.executable, str(driver), str(work / "spec.json"), str(work / "out.json")],
                          capture_output=True, text=True, timeout=300, cwd=work)
    assert proc.returncode == 0, f"libcosim child failed ({proc.returncode}):\n{proc.stdout}\n{proc.stderr}"
    out = json.loads((work / "out.json").read_text())
    results = {}
    for case in CASES:
        r = out[case]
        assert r["current_time"] == N_STEPS * STEP_NS
        series = {key: {k: np.array(v) for k, v in s.items()} for key, s in r["series"].items()}
        results[case] = (_as_record(r["rows"]), series, r["listing"])
    return results


@pytest.fixture(scope="module")
def fmpy_runs(fmus):
    cache = {}

    def get(case, order="jacobi"):
        if (case, order) not in cache:
            cache[case, order] = run_fmpy(fmus, case, order)
        return cache[case, order]

    return get


# -- tests ----------------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("case", list(CASES))
def test_libcosim_equals_fmpy(libcosim, fmpy_runs, case):
    cosim, fmpy = libcosim[case][0], fmpy_runs(case)
    for key in KEYS:
        np.testing.assert_array_equal(cosim[key], fmpy[key], err_msg=f"{case}: {key[0]}.{key[1]}")


@pytest.mark.parametrize("case", list(CASES))
def test_libcosim_transfer_order(libcosim, fmpy_runs, case):
    cosim = libcosim[case][0]
    plant_chi, observer_chi = cosim[("plant", "chi[1]")], cosim[("observer", "chi[1]")]
    assert plant_chi.any() and not plant_chi.all(), "chi never switches: the ordering is not exercised"
    # during step k+1 the observer uses plant.chi after step k (at t_{k+1}): Jacobi
    np.testing.assert_array_equal(observer_chi[1:], plant_chi[:-1])
    # the override manipulator's value set before step k is the input of step k, for both slaves
    expected_force = np.array([force(k) for k in range(N_STEPS)])
    np.testing.assert_array_equal(cosim[("plant", "F[1]")], expected_force)
    np.testing.assert_array_equal(cosim[("observer", "F[1]")], expected_force)
    # and the ordering matters: a Gauss-Seidel master gives another observer trajectory
    gauss_seidel = fmpy_runs(case, "gauss-seidel")
    np.testing.assert_array_equal(gauss_seidel[("observer", "chi[1]")], plant_chi)
    assert not np.array_equal(gauss_seidel[("observer", "q[2]")], cosim[("observer", "q[2]")])


def test_libcosim_initial_transfer(libcosim, fmus):
    """The plant starts closed: libcosim hands chi(t0) = true to the observer for its first step."""
    plant = Driver(fmus[1], "plant")
    try:
        plant.initialize(**CASES["start-in-contact"][0])
        assert plant.get("chi[1]")  # g(t0) = 0: closed
    finally:
        plant.close()
    cosim = libcosim["start-in-contact"][0]
    assert cosim[("observer", "chi[1]")][0] == 1.0  # used during step 0
    assert cosim[("observer", "impacts[1]")][0] == 1.0  # the rising edge is seen in step 0


def test_observer_synchronizes(libcosim):
    cosim = libcosim["K-rigid"][0]
    impacts = cosim[("observer", "impacts[1]")]
    chi_in = cosim[("observer", "chi[1]")]
    rising = np.count_nonzero(np.diff(np.concatenate([[0.0], chi_in])) > 0)
    assert impacts[-1] >= 3
    assert impacts[-1] == rising  # one detected collision per rising edge of the chi it was fed
    # at the first detected collision the observer's gap jumps to the plant's (the stop): an error of
    # 1.5 mm in g at t0 (2 mm vs 0.5 mm) goes down to micrometres
    g_obs, g_plant = cosim[("observer", "g[1]")], cosim[("plant", "g[1]")]
    first = int(np.argmax(impacts > 0))
    assert abs(g_obs[0] - g_plant[0]) > 1e-3
    assert abs(g_obs[first] - g_plant[first]) < 1e-5
    assert cosim[("observer", "g_pre[1]")][first] != 0.0


def test_string_parameters_reach_the_fmus(libcosim):
    k_rigid, m_rigid, k_compliant = (libcosim[c][0] for c in ("K-rigid", "M-rigid", "K-compliant"))
    np.testing.assert_array_equal(k_rigid[("plant", "q[2]")], m_rigid[("plant", "q[2]")])
    assert not np.array_equal(k_rigid[("observer", "q[1]")], m_rigid[("observer", "q[1]")]), "jump ignored"
    assert not np.array_equal(k_rigid[("plant", "q[2]")], k_compliant[("plant", "q[2]")]), "contact ignored"


def test_libcosim_time_series_observer(libcosim):
    cosim, series, _ = libcosim["K-rigid"]
    for slave, var, _ in SERIES:
        s = series[f"{slave}.{var}"]
        np.testing.assert_array_equal(s["steps"], np.arange(1, N_STEPS + 1))
        np.testing.assert_array_equal(s["times"], np.arange(1, N_STEPS + 1) * STEP_NS)
        np.testing.assert_array_equal(s["values"], cosim[(slave, var)])


def test_libcosim_sees_the_model_description(libcosim, fmus):
    """Every variable of the modelDescription, with its type, causality and variability, as libcosim lists it."""
    listing = libcosim["K-rigid"][2]
    for slave, fmu in (("observer", fmus[0]), ("plant", fmus[1])):
        md = read_model_description(str(fmu))
        # libcosim 0.x ignores Enumerations (it warns): their Integer aliases carry the value
        expected = {v.name: [v.type.upper(), v.causality.upper(), v.variability.upper()] for v in md.modelVariables
                    if v.type != "Enumeration"}
        assert listing[slave] == expected
