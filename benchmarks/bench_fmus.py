"""FMU benchmark: cost per communication step under fmpy, and start-up, for both kinds of FMU.

    .venv/bin/python benchmarks/bench_fmus.py [--steps 20000] [--repeat 5]

For each FMU at the paper preset, native and pythonfmu: set inputs, doStep, get
outputs, through the FMU's ctypes functions with preallocated arrays (what a lean
master does), and through fmpy's high-level setReal/getReal for comparison; a
trivial pythonfmu FMU of the observer's shape (a Real and a Boolean input, six
Real outputs, empty doStep) is the floor of pythonfmu itself. Start-up:
instantiate + setup + initialize, in this process (median of 20) and in a fresh
process that has not imported syncobs (median of 3, with the imports).
"""

from __future__ import annotations

import argparse
import ctypes
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

TRIVIAL = '''
from pythonfmu import Boolean, Fmi2Causality, Fmi2Slave, Fmi2Variability, Real


class Trivial(Fmi2Slave):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.x = 0.0
        self.b = False
        self.register_variable(Real("x", causality=Fmi2Causality.input))
        self.register_variable(Boolean("b", causality=Fmi2Causality.input, variability=Fmi2Variability.discrete))
        for i in range(6):
            setattr(self, f"y{i}", 0.0)
            self.register_variable(Real(f"y{i}", causality=Fmi2Causality.output))

    def do_step(self, current_time, step_size):
        return True
'''

STARTUP = r"""
import sys, time
t0 = time.perf_counter()
sys.path.insert(0, sys.argv[2])
from fmu_driver import Driver
d = Driver(sys.argv[1], "x")
kw = {"file": sys.argv[3]} if len(sys.argv) > 3 else {}
d.initialize(**kw)
print(time.perf_counter() - t0)
d.close()
"""


def _highlevel_loop(d, inputs_real, inputs_bool, outputs, steps, h, k0):
    fmu = d.fmu
    vr_r = [d.vr(n) for n in inputs_real]
    vr_b = [d.vr(n) for n in inputs_bool]
    vr_o = [d.vr(n) for n in outputs]
    t0 = time.perf_counter()
    for k in range(k0, k0 + steps):
        if vr_r:
            fmu.setReal(vr_r, [0.5])
        if vr_b:
            fmu.setBoolean(vr_b, [bool((k // 200) % 2)])
        fmu.doStep(k * h, h)
        fmu.getReal(vr_o)
    return (time.perf_counter() - t0) / steps


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=20000)
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    from fmu_driver import Driver

    from syncobs import Measurement, write_csv
    from syncobs.fmi.build import build_fmus
    from pythonfmu import FmuBuilder

    h = 5e-5
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        fmus = {p.stem: p for p in build_fmus(ROOT / "fmu_src", tmp)}
        fmus.update({f"{p.stem} (native)": p for p in build_fmus(ROOT / "fmu_src", tmp / "native", native=True)})
        (tmp / "trivial_bench_fmu.py").write_text(TRIVIAL)
        fmus["Trivial"] = Path(FmuBuilder.build_FMU(tmp / "trivial_bench_fmu.py", dest=tmp))
        N = args.steps * (args.repeat + 1) * 2 + 10
        t = np.arange(N) * h
        write_csv(Measurement(t=t, F=np.sin(t)[:, None], chi=((t * 10).astype(int) % 2)[:, None].astype(np.int8),
                              q=np.zeros((N, 2)), u=np.zeros((N, 2))), tmp / "m.csv")
        cases = {
            "SyncObserver": (["F[1]"], ["chi[1]"], ["q[1]", "q[2]", "u[1]", "u[2]", "g[1]", "g_pre[1]"], {}),
            "ImpactPlant": (["F[1]"], [], ["q[1]", "q[2]", "u[1]", "u[2]", "g[1]"], {}),
            "MeasurementReplay": ([], [], ["F[1]", "q[1]", "q[2]", "u[1]", "u[2]"], {"file": str(tmp / "m.csv")}),
            "Trivial": (["x"], ["b"], [f"y{i}" for i in range(6)], {}),
        }
        cases.update({f"{name} (native)": case for name, case in cases.items() if name != "Trivial"})
        print(f"per communication step (h = {h} s), median of {args.repeat} runs of {args.steps} steps:")
        nothing = ctypes.PyDLL(str(Path(__import__("syncobs.native", fromlist=["lib"]).lib()._name))).so_version
        t0 = time.perf_counter()
        for _ in range(args.steps):
            nothing()
        print(f"  (an empty ctypes call costs {(time.perf_counter() - t0) / args.steps * 1e9:.0f} ns here)")
        for name, (ins_r, ins_b, outs, params) in cases.items():
            d = Driver(fmus[name], name)
            d.initialize(**params)
            _lean_loop_at(d, ins_r, ins_b, outs, 200, h, 0)
            k0 = 200
            lean, high = [], []
            for _ in range(args.repeat):
                lean.append(_lean_loop_at(d, ins_r, ins_b, outs, args.steps, h, k0))
                k0 += args.steps
                high.append(_highlevel_loop(d, ins_r, ins_b, outs, args.steps, h, k0))
                k0 += args.steps
            d.close()
            print(f"  {name:<27} ctypes {statistics.median(lean) * 1e6:6.2f} µs   "
                  f"fmpy setReal/getReal {statistics.median(high) * 1e6:6.2f} µs")
        env = dict(os.environ)
        print("start-up: instantiate + setup + initialize (this process, median of 20; fresh process with its "
              "imports, median of 3):")
        for name in ("SyncObserver", "ImpactPlant", "SyncObserver (native)", "ImpactPlant (native)"):
            here = []
            d0 = Driver(fmus[name], "unzip")
            for _ in range(20):
                t0 = time.perf_counter()
                d = Driver(fmus[name], "startup", unzipdir=d0.unzipdir)
                d.initialize()
                here.append(time.perf_counter() - t0)
                d.close()
            d0.initialize()
            d0.close()
            times = [float(subprocess.run([sys.executable, "-c", STARTUP, str(fmus[name]), str(ROOT / "tests")],
                                          capture_output=True, text=True, check=True, env=env).stdout.split()[-1])
                     for _ in range(3)]
            print(f"  {name:<27} {statistics.median(here) * 1e3:7.2f} ms here, {statistics.median(times):.2f} s fresh")


def _lean_loop_at(d, ins_r, ins_b, outs, steps, h, k0):
    """The FMU's own C functions through bare ctypes: the library loaded again with PyDLL (the GIL kept), no
    argtypes, every argument a prebuilt ctypes object."""
    lib = ctypes.PyDLL(d.fmu.dll._name)
    comp = ctypes.c_void_p(d.fmu.component)
    vr_r = (ctypes.c_uint * max(len(ins_r), 1))(*[d.vr(n) for n in ins_r])
    val_r = (ctypes.c_double * max(len(ins_r), 1))(0.5)
    vr_b = (ctypes.c_uint * max(len(ins_b), 1))(*[d.vr(n) for n in ins_b])
    val_b = (ctypes.c_int * max(len(ins_b), 1))()
    vr_o = (ctypes.c_uint * len(outs))(*[d.vr(n) for n in outs])
    val_o = (ctypes.c_double * len(outs))()
    set_real, set_bool, get_real = lib.fmi2SetReal, lib.fmi2SetBoolean, lib.fmi2GetReal
    do_step = lib.fmi2DoStep
    nr, nb, no = (ctypes.c_size_t(len(x)) for x in (ins_r, ins_b, outs))
    step, true = ctypes.c_double(h), ctypes.c_int(1)
    times = [ctypes.c_double(k * h) for k in range(k0, k0 + steps)]
    t0 = time.perf_counter()
    for k in range(steps):
        if nr.value:
            set_real(comp, vr_r, nr, val_r)
        if nb.value:
            val_b[0] = ((k0 + k) // 200) % 2
            set_bool(comp, vr_b, nb, val_b)
        do_step(comp, times[k], step, true)
        get_real(comp, vr_o, no, val_o)
    return (time.perf_counter() - t0) / steps


if __name__ == "__main__":
    main()
