"""The native observer FMU under three masters: syncobs's C loop, fmpy's own ``simulate_fmu``, OSP libcosim.

    .venv/bin/python benchmarks/bench_fmpy.py [--stop 20] [--repeat 3] [--workdir /tmp/syncobs_bench_fmpy]

The same native FMUs (built once into the work folder) on the same record: the paper preset at 20 kHz, a twin
measurement of ``--stop`` seconds (written as CSV), the observer (jump K) started from a wrong state.

- **syncobs**: ``run_scenario`` of MeasurementReplay → SyncObserver (F, F_rate, chi), native, a log of the
  observer's q only and no view topic (the ``[log]`` table): the C master loop.
- **fmpy**: ``fmpy.simulate_fmu`` on the SyncObserver FMU alone, F and chi given as its ``input`` table (one
  row per sample, with the replay's F_rate; fmpy sets them before each step), q recorded at every step (``output_interval`` = h).
- **libcosim**: libcosimpy's fixed-step execution of the same MeasurementReplay → SyncObserver pair, connected
  inside libcosim, ``simulate_until`` the stop time with no observer (a child process: see
  ``tests/libcosim_driver.py`` for why).

Each figure is the CPU time of the process (user + system; the child's for libcosim), from instantiation to the
stop, per communication step, the median over ``--repeat`` runs: on this loaded 2-core machine the CPU time
moves far less than the wall time. The three observers' q are compared at the end (syncobs and libcosim bit for
bit: the same FMUs fed the same samples; fmpy's inputs go through its own interpolation of the table).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

LIBCOSIM_CHILD = r"""
import json, resource, sys, os
spec = json.load(open(sys.argv[1]))
from libcosimpy.CosimExecution import CosimExecution
from libcosimpy.CosimSlave import CosimLocalSlave
from libcosimpy.CosimObserver import CosimObserver
from libcosimpy.CosimEnums import CosimVariableType
from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
log_output_level(CosimLogLevel.WARNING)
r0 = resource.getrusage(resource.RUSAGE_SELF)
ex = CosimExecution.from_step_size(spec["step_ns"])
idx = {n: ex.add_local_slave(CosimLocalSlave(spec[n], n)) for n in ("replay", "observer")}
var = {n: {v.name.decode(): v.reference for v in ex.slave_variables(i)} for n, i in idx.items()}
ex.string_initial_value(idx["replay"], var["replay"]["file"], spec["data"])
for name, value in spec["observer_reals"].items():
    ex.real_initial_value(idx["observer"], var["observer"][name], value)
ex.integer_initial_value(idx["observer"], var["observer"][spec["jump_alias"]], spec["jump_index"])
for a, b in (("F[1]", "F[1]"), ("F_rate[1]", "F_rate[1]")):
    ex.connect_real_variables(idx["replay"], var["replay"][a], idx["observer"], var["observer"][b])
ex.connect_boolean_variables(idx["replay"], var["replay"]["chi[1]"], idx["observer"], var["observer"]["chi[1]"])
lv = CosimObserver.create_last_value()
ex.add_observer(lv)
assert ex.simulate_until(spec["stop_ns"]), "libcosim simulate_until failed"
q = [float(x) for x in lv.last_real_values(idx["observer"], [var["observer"]["q[1]"], var["observer"]["q[2]"]])]
r1 = resource.getrusage(resource.RUSAGE_SELF)
json.dump({"cpu": (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime), "q": q}, open(sys.argv[2], "w"))
sys.stdout.flush()
os._exit(0)
"""


def _cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--stop", type=float, default=20.0)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--workdir", type=Path, default=Path("/tmp/syncobs_bench_fmpy"))
    args = ap.parse_args()
    work = args.workdir
    work.mkdir(parents=True, exist_ok=True)

    import fmpy

    import syncobs
    from syncobs.cosim import run_scenario
    from syncobs.cosim.scenario import parse_scenario
    from syncobs.fmi.build import build_fmus
    from syncobs.fmi.description import enumeration_alias
    from syncobs.measurement import write_measurement
    from syncobs.twin import TwinExperiment

    h = 5e-5
    fmus = {p.stem: p for p in build_fmus(Path(syncobs.__file__).resolve().parents[1] / "fmu_src", work / "fmus",
                                          native=True, only=("SyncObserver", "MeasurementReplay"))}
    _, meas = TwinExperiment(duration=args.stop).measure()
    data = work / "measurement.csv"
    write_measurement(meas, data)
    steps = meas.F.shape[0] - 1
    q0 = {"q0[1]": 1e-3, "q0[2]": 0.0}

    doc = {"name": "bench_fmpy", "native": True, "step": h, "stop": args.stop, "output": str(work / "run.mcap"),
           "overwrite": True,
           "instances": {"replay": {"fmu": "MeasurementReplay", "parameters": {"file": str(data)}},
                         "observer": {"fmu": "SyncObserver", "parameters": dict(q0, jump="K")}},
           "connections": ["replay.F -> observer.F", "replay.F_rate -> observer.F_rate", "replay.chi -> observer.chi"],
           "log": {"signals": ["observer.q"], "views": []}}
    scenario = parse_scenario(doc)

    table = np.zeros(steps + 1, dtype=[("time", float), ("F[1]", float), ("F_rate[1]", float), ("chi[1]", bool)])
    table["time"] = np.arange(steps + 1) * h
    table["F[1]"] = meas.F.reshape(-1)
    table["F_rate[1]"][:-1] = np.diff(meas.F.reshape(-1)) / h  # the replay's F_rate: the slope over each step
    table["chi[1]"] = meas.chi.reshape(-1) > 0.5

    from fmpy import read_model_description
    md = read_model_description(str(fmus["SyncObserver"]))
    jump_items = next(v for v in md.modelVariables if v.name == "jump").declaredType.items
    jump_index = [int(i.value) for i in jump_items if i.name == "K"][0]
    child = work / "libcosim_child.py"
    child.write_text(LIBCOSIM_CHILD)
    spec = {"replay": str(fmus["MeasurementReplay"]), "observer": str(fmus["SyncObserver"]), "data": str(data),
            "step_ns": int(round(h * 1e9)), "stop_ns": int(round(args.stop * 1e9)), "observer_reals": q0,
            "jump_index": jump_index, "jump_alias": enumeration_alias("jump")}
    (work / "spec.json").write_text(json.dumps(spec))

    cpu = {"syncobs": [], "fmpy": [], "libcosim": []}
    last = {}
    for _ in range(args.repeat):
        c0 = _cpu()
        result = run_scenario(scenario)
        cpu["syncobs"].append(_cpu() - c0)
        assert result.ok, result.reason
        from syncobs.mcaplog import read_run
        cols = read_run(work / "run.mcap").data["observer"]
        last["syncobs"] = [float(cols["q[1]"][-1]), float(cols["q[2]"][-1])]

        c0 = _cpu()
        out = fmpy.simulate_fmu(str(fmus["SyncObserver"]), stop_time=args.stop, step_size=h, output_interval=h,
                                input=table, output=["q[1]", "q[2]"], start_values=dict(q0, jump=jump_index),
                                fmi_type="CoSimulation")
        cpu["fmpy"].append(_cpu() - c0)
        last["fmpy"] = [float(out["q[1]"][-1]), float(out["q[2]"][-1])]

        proc = subprocess.run([sys.executable, str(child), str(work / "spec.json"), str(work / "libcosim.json")],
                              capture_output=True, text=True, timeout=3600)
        if proc.returncode != 0:
            raise RuntimeError(f"libcosim child failed ({proc.returncode}): {proc.stderr.strip()}")
        res = json.loads((work / "libcosim.json").read_text())
        cpu["libcosim"].append(res["cpu"])
        last["libcosim"] = res["q"]

    base = statistics.median(cpu["syncobs"])
    print(f"SyncObserver FMU (native), {steps} steps of {h:g} s ({args.stop:g} s), CPU time per step, median of "
          f"{args.repeat} (load {os.getloadavg()[0]:.1f}):")
    for name, label in (("syncobs", "syncobs C loop (replay + observer, log of q)"),
                        ("fmpy", "fmpy simulate_fmu (observer alone, input table)"),
                        ("libcosim", "libcosim simulate_until (replay + observer)")):
        med = statistics.median(cpu[name])
        print(f"  {label:48s} {med / steps * 1e6:7.2f} µs  ({med / base:5.1f}× syncobs; "
              f"{args.stop / med:6.1f}× real time)  q at the end {last[name]}")


if __name__ == "__main__":
    main()
