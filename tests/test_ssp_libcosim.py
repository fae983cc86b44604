"""`syncobs export-ssp`: the exported SSP is valid against the SSP 1.0 schema, carries
everything it needs, and runs in libcosim (libcosimpy) — with no step given, from another
folder, after the run's own files are gone — giving the same observer outputs as our fmpy
orchestrator.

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
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("libcosimpy")

from syncobs.cosim import load_scenario, run_scenario  # noqa: E402
from syncobs.cosim.ssp import export_ssp  # noqa: E402
from syncobs.mcaplog import read_run  # noqa: E402
from syncobs.shipped import scenarios_dir as shipped_dir  # noqa: E402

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
    ex = CosimExecution.from_ssp_file(ssd)  # the step from the SSD's OSP annotation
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
    # another jump than the default: the Enumeration parameter must reach libcosim (through its alias)
    text = (shipped_dir() / "sync_demo.toml").read_text().replace('jump = "K"', 'jump = "M"')
    assert 'jump = "M"' in text
    (d / "sync_demo.toml").write_text(text)
    scenario = load_scenario(d / "sync_demo.toml").with_stop(STOP).with_output(d / "runs" / "sync_demo.mcap")
    ssp = export_ssp(scenario, d / "sync_demo.ssp")
    result = run_scenario(scenario)
    assert result.ok
    return scenario, ssp, read_run(d / "runs" / "sync_demo.mcap")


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
        with zipfile.ZipFile(zf.open("resources/force.fmu")) as replay:
            assert "resources/data.csv" in replay.namelist()  # the measurement travels inside
    assert "SystemStructure.ssd" in names
    assert {"resources/SyncObserver.fmu", "resources/ImpactPlant.fmu", "resources/force.fmu"} <= set(names)
    for inst in scenario.instances:
        assert f'name="{inst}"' in ssd
    assert 'startElement="plant" startConnector="chi[1]" endElement="observer" endConnector="chi[1]"' in ssd
    assert 'name="q0[1]"' in ssd and 'baseStepSize="5e-05"' in ssd
    assert '<ssv:Parameter name="jump_value"><ssv:Integer value="2"' in ssd  # M, through the Integer alias
    assert 'name="file"><ssv:String' not in ssd and str(Path.cwd()) not in ssd  # no path of this machine
    assert '<ssc:Real unit="m" />' in ssd or '<ssc:Real unit="m"/>' in ssd


def test_ssd_is_valid_against_the_ssp_schema(exported):
    xmlschema = pytest.importorskip("xmlschema")
    import fmpy

    _, ssp, _ = exported
    schema = xmlschema.XMLSchema(str(Path(fmpy.__file__).parent / "ssp" / "schema" / "SystemStructureDescription.xsd"))
    with zipfile.ZipFile(ssp) as zf:
        ssd = zf.read("SystemStructure.ssd").decode()
    errors = list(schema.iter_errors(ssd))
    assert not errors, "\n".join(str(e)[:500] for e in errors[:3])


def test_exported_ssp_runs_in_libcosim_like_our_orchestrator(exported, tmp_path):
    scenario, ssp, run = exported
    # another folder, and the run's own files (the measurement, the scenario) gone
    moved = tmp_path / "elsewhere" / "system.ssp"
    moved.parent.mkdir()
    moved.write_bytes(ssp.read_bytes())
    measurement = scenario.measurement.file
    assert measurement.is_file()
    measurement.unlink()
    scenario.path.unlink()
    with zipfile.ZipFile(moved) as zf:
        zf.extractall(tmp_path / "unpacked")
    n = scenario.n_steps
    out = tmp_path / "libcosim.json"
    proc = subprocess.run([sys.executable, "-c", CHILD, str(tmp_path / "unpacked" / "SystemStructure.ssd"), str(n),
                           json.dumps(OUTPUTS), str(out)], capture_output=True, text=True, timeout=300,
                          cwd=tmp_path / "elsewhere")
    assert proc.returncode == 0, proc.stderr[-3000:]
    res = json.loads(out.read_text())
    assert res["slaves"] == sorted(scenario.instances)
    libcosim = np.array(res["rows"])
    ours = np.column_stack([run["observer"][name] for name in OUTPUTS])[1:n + 1]
    assert libcosim.shape == ours.shape
    np.testing.assert_array_equal(libcosim, ours)
    assert run["observer"]["impacts[1]"][-1] > 0  # the comparison covers collisions


def test_fmpy_reads_the_ssd_and_runs_the_system(exported, tmp_path):
    # fmpy.ssp 0.3.32 validates the SSD against its schemas and runs the system; it ignores inline
    # parameter bindings (docs/cosim.md), so only what needs none is compared: the replayed force, from the
    # measurement embedded in the archive
    from fmpy.ssp.simulation import simulate_ssp
    from fmpy.ssp.ssd import read_ssd

    scenario, ssp, run = exported
    system = read_ssd(str(ssp)).system
    assert sorted(e.name for e in system.elements) == sorted(scenario.instances)
    code = ("import json, os, sys\nfrom fmpy.ssp.simulation import simulate_ssp\n"
            "r = simulate_ssp(sys.argv[1], stop_time=float(sys.argv[2]), step_size=5e-5)\n"
            "json.dump([float(x) for x in r['force.F[1]']], open(sys.argv[3], 'w'))\nos._exit(0)\n")
    out = tmp_path / "fmpy.json"
    # fmpy adds up its time (t += h): a stop half a step early keeps its last step inside the data
    proc = subprocess.run([sys.executable, "-c", code, str(ssp), repr(STOP - 2.5e-5), str(out)], capture_output=True,
                          text=True, timeout=300, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-3000:]
    force = np.array(json.loads(out.read_text()))
    np.testing.assert_array_equal(force, run["force"]["F[1]"][1:force.size + 1])  # fmpy records after each step
    assert simulate_ssp  # imported in this process too: the module loads without FMUs
