"""Run the plant + observer co-simulation of ``test_fmu_libcosim.py`` under OSP libcosim (libcosimpy).

Used by the test as a child process::

    python libcosim_driver.py SPEC.json OUT.json

SPEC holds the FMU paths, the step (ns), the step count, the force and, per case, the
plant's and the observer's parameters; OUT gets, per case, the record (one row per
communication step, read from a last-value observer after each ``step(1)``), two
time series from a time-series observer, and the variables as libcosim lists them.
Floats go through JSON (``repr``), so they come back bit for bit.

Why a child process: pythonfmu 0.7.0's FMU binary has a use-after-free at process
exit. The first pythonfmu binary a process loads stays mapped until exit (apparently
because it defines STB_GNU_UNIQUE symbols, which glibc makes non-unloadable; seen
with libcosim and with fmpy alike), so at exit the C++ exit handlers destroy its namespace-scope
``std::shared_ptr<PyState> pyState`` and then its ``__attribute__((destructor))
onLibraryUnload()`` assigns ``pyState = nullptr`` to the destroyed pointer
(valgrind: "Invalid read of size 4 at finalizePythonInterpreter (ImpactPlant.so)
... block of size 128 free'd in __run_exit_handlers ... alloc'd in
pythonfmu::createInstance"). With libcosimc.so loaded (probably because its many
static destructors, run in between, reuse the freed block) this intermittently aborts
the process at exit with "corrupted double-linked list" (seen after "13 passed":
exit code 134 for the whole pytest run). The child writes its results, flushes,
and leaves with ``os._exit(0)``, skipping those exit handlers.
"""

from __future__ import annotations

import gc
import json
import math
import os
import sys

OBSERVER_REALS = ["q[1]", "q[2]", "u[1]", "u[2]", "g[1]", "g_pre[1]", "F[1]"]
OBSERVER_INTEGERS = ["impacts[1]"]
OBSERVER_BOOLEANS = ["chi[1]"]  # the input, read back after the step: the value used during the step
PLANT_REALS = ["q[1]", "q[2]", "u[1]", "u[2]", "g[1]", "F[1]"]
PLANT_BOOLEANS = ["chi[1]"]

KEYS = ([("observer", n) for n in OBSERVER_REALS + OBSERVER_INTEGERS + OBSERVER_BOOLEANS]
        + [("plant", n) for n in PLANT_REALS + PLANT_BOOLEANS])
"""The recorded variables, in the column order of a record."""

SERIES = [("observer", "q[1]", "REAL"), ("observer", "impacts[1]", "INTEGER")]
"""Variables also recorded by a libcosim time-series observer."""


def force(k: int, step_ns: int, f0: float, amplitude: float, frequency: float) -> float:
    """The force held over communication step k, ``[t_k, t_k + dt]``, ``t_k = k step_ns / 1e9``."""
    return f0 + amplitude * math.sin(2.0 * math.pi * frequency * (k * step_ns / 1e9))


def run_case(observer_fmu: str, plant_fmu: str, step_ns: int, n_steps: int, forcing: dict,
             plant_params: dict, observer_params: dict) -> dict:
    from libcosimpy.CosimEnums import CosimVariableCausality, CosimVariableType, CosimVariableVariability
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimManipulator import CosimManipulator
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave
    from libcosimpy._internal import get_last_error_message

    def check(ok, what):
        if not ok:
            raise RuntimeError(f"libcosim: {what} failed: {get_last_error_message()}")

    def F(k):
        return force(k, step_ns, **forcing)

    log_output_level(CosimLogLevel.WARNING)
    ex = CosimExecution.from_step_size(step_ns)  # libcosim's fixed-step algorithm
    slaves = [CosimLocalSlave(plant_fmu, "plant"), CosimLocalSlave(observer_fmu, "observer")]
    lv = ts = man = None
    try:
        index = {}
        for name, slave in zip(("plant", "observer"), slaves):
            index[name] = ex.add_local_slave(slave)
            check(index[name] >= 0, f"adding {name}")
        variables = {name: {v.name.decode(): v for v in ex.slave_variables(i)} for name, i in index.items()}

        def ref(slave, var):
            return variables[slave][var].reference

        setters = {CosimVariableType.REAL: ex.real_initial_value, CosimVariableType.INTEGER: ex.integer_initial_value,
                   CosimVariableType.BOOLEAN: ex.boolean_initial_value,
                   CosimVariableType.STRING: ex.string_initial_value}
        for slave, params in (("plant", plant_params), ("observer", observer_params)):
            for var, value in dict(params, **{"F[1]": F(0)}).items():
                v = variables[slave][var]
                check(setters[CosimVariableType(v.type)](index[slave], v.reference, value),
                      f"initial value {slave}.{var} = {value!r}")
        check(ex.connect_boolean_variables(index["plant"], ref("plant", "chi[1]"),
                                           index["observer"], ref("observer", "chi[1]")) == 0,
              "connecting plant.chi[1] -> observer.chi[1]")

        lv = CosimObserver.create_last_value()
        check(ex.add_observer(lv), "adding the last-value observer")
        ts = CosimObserver.create_time_series()
        check(ex.add_observer(ts), "adding the time-series observer")
        for slave, var, vtype in SERIES:
            check(ts.start_time_series(index[slave], ref(slave, var), CosimVariableType[vtype]),
                  f"time series of {slave}.{var}")
        man = CosimManipulator.create_override()
        check(ex.add_manipulator(man), "adding the override manipulator")

        readers = {"real": lv.last_real_values, "integer": lv.last_integer_values, "boolean": lv.last_boolean_values}
        groups = [("observer", "real", OBSERVER_REALS), ("observer", "integer", OBSERVER_INTEGERS),
                  ("observer", "boolean", OBSERVER_BOOLEANS), ("plant", "real", PLANT_REALS),
                  ("plant", "boolean", PLANT_BOOLEANS)]
        group_refs = [(index[s], readers[kind], [ref(s, n) for n in names]) for s, kind, names in groups]
        f_refs = [(index[s], [ref(s, "F[1]")]) for s in ("plant", "observer")]
        rows = []
        for k in range(n_steps):
            for i, refs in f_refs:  # the override holds from the next step on
                check(man.slave_real_values(i, refs, [F(k)]), f"override F[1] of slave {i}")
            check(ex.step(1), f"step {k}")
            row = []
            for i, read, refs in group_refs:
                row.extend(float(x) for x in read(i, refs))
            rows.append(row)
        current_time = ex.status().current_time

        series = {}
        for slave, var, vtype in SERIES:
            get = ts.time_series_real_samples if vtype == "REAL" else ts.time_series_integer_samples
            # from_step=1: libcosimpy trims its result by counting zero step numbers, which would also drop step 0
            times, steps, values = get(index[slave], ref(slave, var), from_step=1, sample_count=n_steps)
            series[f"{slave}.{var}"] = {"times": list(times), "steps": list(steps),
                                        "values": [float(x) for x in values]}

        listing = {slave: {name: [CosimVariableType(v.type).name, CosimVariableCausality(v.causality).name,
                                  CosimVariableVariability(v.variability).name] for name, v in vs.items()}
                   for slave, vs in variables.items()}
        return {"rows": rows, "series": series, "listing": listing, "current_time": current_time}
    finally:
        del ex  # execution first, then what it shares
        gc.collect()
        del lv, ts, man, slaves
        gc.collect()


def main(spec_path: str, out_path: str) -> None:
    with open(spec_path) as fh:
        spec = json.load(fh)
    results = {}
    for case, (plant_params, observer_params) in spec["cases"].items():
        results[case] = run_case(spec["observer_fmu"], spec["plant_fmu"], spec["step_ns"], spec["n_steps"],
                                 spec["forcing"], plant_params, observer_params)
    syncobs = sys.modules.get("syncobs")
    results["_syncobs_used_by_fmus"] = getattr(syncobs, "__file__", None)
    with open(out_path, "w") as fh:
        json.dump(results, fh)


if __name__ == "__main__":
    try:
        main(*sys.argv[1:3])
    except BaseException:
        import traceback

        traceback.print_exc()
        sys.stderr.flush()
        os._exit(1)
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(0)  # skip the exit handlers: see the module docstring
