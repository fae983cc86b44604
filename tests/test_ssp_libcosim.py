"""`syncobs export-ssp`: the exported SSP runs in libcosim (libcosimpy) and gives the same
observer outputs as our fmpy orchestrator.

libcosim loads the SystemStructure.ssd (components, connections, parameter values,
the OSP fixed-step annotation) and runs it with its fixed-step (Jacobi) algorithm:
initialization transfers the outputs at t0, and after each step the outputs at
t_{k+1} reach the inputs for step k+1 — the order of our master, whose FMUs have
no direct feedthrough. So after libcosim's step k the observer's outputs equal
our logged sample k + 1. libcosim runs in a child process that leaves with
``os._exit`` (pythonfmu 0.7's exit-time teardown bug, see libcosim_driver.py).
"""

import json
import subprocess
import sys
import zipfile

import numpy as np
import pytest

pytest.importorskip("libcosimpy")

from syncobs.cosim import load_scenario, run_scenario  # noqa: E402
from syncobs.cosim.ssp import export_ssp  # noqa: E402
from syncobs.mcaplog import read_run  # noqa: E402

STOP = 0.1
OUTPUTS = ["q[1]", "q[2]", "u[1]", "u[2]", "g[1]"]

CHILD = r"""
import gc, json, os, sys
try:
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy._internal import get_last_error_message
    ssd, n_steps, names, out = sys.argv[1], int(sys.argv[2]), json.loads(sys.argv[3]), sys.argv[4]
    log_output_level(CosimLogLevel.WARNING)
    ex = CosimExecution.from_ssp_file(ssd, 50_000)
    if ex is None:
        raise RuntimeError(get_last_error_message())
    infos = {s.name.decode(): s.index for s in ex.slave_infos()}
    i = infos["observer"]
    refs = {v.name.decode(): v.reference for v in ex.slave_variables(i)}
    lv = CosimObserver.create_last_value()
    ex.add_observer(lv)
    rows = []
    for k in range(n_steps):
        if not ex.step(1):
            raise RuntimeError(f"step {k}: {get_last_error_message()}")
        rows.append([float(x) for x in lv.last_real_values(i, [refs[n] for n in names])])
    with open(out, "w") as fh:
        json.dump({"rows": rows, "slaves": sorted(infos)}, fh)
    del ex
    gc.collect()
except BaseException:
    import traceback
    traceback.print_exc()
    sys.stderr.flush()
    os._exit(1)
sys.stdout.flush()
os._exit(0)
"""


@pytest.fixture(scope="module")
def exported(tmp_path_factory, monkeypatch_module):
    d = tmp_path_factory.mktemp("ssp")
    monkeypatch_module.chdir(d)
    scenario = load_scenario("sync_demo").with_stop(STOP).with_output(d / "sync_demo.mcap")
    ssp = export_ssp(scenario, d / "sync_demo.ssp")
    result = run_scenario(scenario)
    assert result.ok
    return scenario, ssp, read_run(d / "sync_demo.mcap")


@pytest.fixture(scope="module")
def monkeypatch_module():
    mp = pytest.MonkeyPatch()
    yield mp
    mp.undo()


def test_ssp_holds_the_system_and_the_fmus(exported):
    scenario, ssp, _ = exported
    with zipfile.ZipFile(ssp) as zf:
        names = zf.namelist()
        ssd = zf.read("SystemStructure.ssd").decode()
    assert "SystemStructure.ssd" in names
    assert {"resources/SyncObserver.fmu", "resources/ImpactPlant.fmu", "resources/MeasurementReplay.fmu"} <= set(names)
    for inst in scenario.instances:
        assert f'name="{inst}"' in ssd
    assert 'startElement="plant" startConnector="chi[1]" endElement="observer" endConnector="chi[1]"' in ssd
    assert 'name="q0[1]"' in ssd and 'stepSize="5e-05"' in ssd


def test_exported_ssp_runs_in_libcosim_like_our_orchestrator(exported, tmp_path):
    scenario, ssp, run = exported
    with zipfile.ZipFile(ssp) as zf:
        zf.extractall(tmp_path / "unpacked")
    n = scenario.n_steps
    out = tmp_path / "libcosim.json"
    proc = subprocess.run([sys.executable, "-c", CHILD, str(tmp_path / "unpacked" / "SystemStructure.ssd"), str(n),
                           json.dumps(OUTPUTS), str(out)], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    res = json.loads(out.read_text())
    assert res["slaves"] == sorted(scenario.instances)
    libcosim = np.array(res["rows"])
    ours = np.column_stack([run["observer"][name] for name in OUTPUTS])[1:n + 1]
    assert libcosim.shape == ours.shape
    np.testing.assert_array_equal(libcosim, ours)
    assert run["observer"]["impacts[1]"][-1] > 0  # the comparison covers collisions
