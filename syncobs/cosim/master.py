"""The fmpy-driven co-simulation master of DESIGN §7, logging into MCAP (DESIGN §9).

Each FMU is loaded and instantiated once; at every communication point
``t_k = t0 + k h`` (an integer counter) the master reads each instance's
outputs in dependency order, moves them along the connections into the inputs
of their targets, logs the row, and then steps every instance over
``[t_k, t_{k+1}]``: the replay's values at t_k reach the observer in the same step.

The hot loop makes no per-step Python objects beyond the ctypes calls: Real
outputs are written by ``fmi2GetReal`` straight into the row of a preallocated
block buffer, Real inputs are set from it, and a full block goes to the log as
one message per instance. pythonfmu FMUs are called through a ``PyDLL`` handle
of their library (the GIL stays held: they need it anyway, and it saves a GIL
hand-over per call).
"""

from __future__ import annotations

import _ctypes
import ctypes
import difflib
import json
import platform
import time
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

from .. import __version__
from ..exceptions import CosimError, ScenarioError
from ..mcaplog import RunWriter
from . import fmilog
from .fmus import resolve_fmu, resolve_model
from .scenario import MEASUREMENT_REF, Scenario

__all__ = ["run_scenario", "RunResult", "prepare_measurement"]


@dataclass
class RunResult:
    """How a run went."""

    output: Path
    ended: str
    steps: int
    planned_steps: int
    wall_time: float
    log_time: float
    reason: str = ""

    @property
    def ok(self) -> bool:
        return self.ended == "completed"


@dataclass
class _Unit:
    """One FMU instance at run time."""

    name: str
    path: Path
    md: Any
    unzipdir: str
    fmu: FMU2Slave | None = None
    variables: dict[str, Any] = field(default_factory=dict)
    logged: list[str] = field(default_factory=list)
    block: np.ndarray | None = None
    # outputs: Reals straight into the block row, Integers/Booleans through int arrays
    out_real: list[str] = field(default_factory=list)
    out_int: list[str] = field(default_factory=list)
    out_bool: list[str] = field(default_factory=list)
    in_real: list[str] = field(default_factory=list)
    in_bool: list[str] = field(default_factory=list)
    in_int: list[str] = field(default_factory=list)


def _ctype_array(kind, values):
    return (kind * max(len(values), 1))(*values)


def prepare_measurement(scenario: Scenario, log: Callable[[str], None]) -> Path | None:
    """Generate the twin experiment's measurement file if the scenario asks for it; return the file."""
    m = scenario.measurement
    if m is None:
        return None
    if not m.generate:
        return m.file
    from ..measurement import write_measurement
    from ..twin import Mismatch, SensorModel, TwinExperiment

    twin = dict(m.twin)
    allowed = {"duration", "rate", "seed", "mismatch", "sensors", "contact_stiffness"}
    bad = sorted(set(twin) - allowed)
    if bad:
        raise ScenarioError(f"{scenario.path}: measurement.twin.{bad[0]}: unknown key; known: {', '.join(sorted(allowed))}")
    try:
        exp = TwinExperiment(
            model=resolve_model(scenario.model), duration=float(twin.get("duration", scenario.stop)),
            rate=float(twin.get("rate", 1.0 / scenario.step)), seed=int(twin.get("seed", 0)),
            mismatch=Mismatch(**twin.get("mismatch", {})),
            sensors=SensorModel(**twin["sensors"]) if "sensors" in twin else TwinExperiment().sensors,
            contact_stiffness=float(twin.get("contact_stiffness", 1e8)),
        )
    except TypeError as exc:
        raise ScenarioError(f"{scenario.path}: measurement.twin: {exc}") from None
    log(f"measurement: twin experiment, {exp.duration:g} s at {exp.rate:g} Hz → {m.file}")
    _, meas = exp.measure()
    m.file.parent.mkdir(parents=True, exist_ok=True)
    write_measurement(meas, m.file)
    return m.file


def _data_span(path: Path) -> tuple[float, float]:
    """First and last time of a measurement file (a CSV's first and last lines, or an MCAP's blocks)."""
    if path.suffix.lower() == ".mcap":
        from ..measurement import read_measurement
        t = read_measurement(path).t
        return float(t[0]), float(t[-1])
    with path.open("rb") as fh:
        fh.readline()
        first = fh.readline()
        fh.seek(0, 2)
        size = fh.tell()
        fh.seek(max(0, size - 4096))
        last = fh.read().splitlines()[-1]
    return float(first.split(b",")[0]), float(last.split(b",")[0])


class _Setup:
    """Everything resolved and validated before the first FMU call."""

    def __init__(self, scenario: Scenario, log: Callable[[str], None]) -> None:
        self.scenario = scenario
        path = scenario.path
        model = resolve_model(scenario.model)
        self.measurement = prepare_measurement(scenario, log)
        self.units: dict[str, _Unit] = {}
        extracted: dict[Path, str] = {}
        for inst in scenario.instances.values():
            fmu_path = resolve_fmu(inst.fmu, model, log)
            if fmu_path not in extracted:
                extracted[fmu_path] = extract(str(fmu_path))
            md = read_model_description(str(fmu_path))
            if md.coSimulation is None:
                raise ScenarioError(f"{path}: instances.{inst.name}.fmu: {fmu_path} is not a co-simulation FMU")
            unit = _Unit(inst.name, fmu_path, md, extracted[fmu_path])
            unit.variables = {v.name: v for v in md.modelVariables}
            self.units[inst.name] = unit

        # parameters
        self.parameters: dict[str, list[tuple[Any, Any]]] = {}
        for inst in scenario.instances.values():
            unit = self.units[inst.name]
            params = dict(inst.parameters)
            if unit.md.modelName == "MeasurementReplay" and "file" not in params and self.measurement is not None:
                params["file"] = MEASUREMENT_REF
            values = []
            for name, value in params.items():
                var = unit.variables.get(name)
                if var is None or var.causality not in ("parameter", "input"):
                    close = difflib.get_close_matches(name, [v for v, x in unit.variables.items()
                                                             if x.causality in ("parameter", "input")], n=3)
                    hint = f" (did you mean {', '.join(close)}?)" if close else ""
                    raise ScenarioError(f"{path}: instances.{inst.name}.parameters.{name}: unknown variable of "
                                        f"{unit.md.modelName}{hint}")
                if value == MEASUREMENT_REF:
                    if self.measurement is None:
                        raise ScenarioError(f"{path}: instances.{inst.name}.parameters.{name}: {MEASUREMENT_REF} "
                                            "but the scenario has no [measurement]")
                    value = str(Path(self.measurement).resolve())
                values.append((var, self._cast(path, inst.name, var, value)))
            self.parameters[inst.name] = values
            if unit.md.modelName == "MeasurementReplay":
                file_value = dict((v.name, x) for v, x in values).get("file")
                if file_value:
                    self._check_coverage(Path(file_value), inst.name)

        # connections, expanded to scalars, checked for type, causality and uniqueness
        self.links: list[tuple[str, Any, str, Any]] = []
        targets: dict[tuple[str, str], str] = {}
        for i, c in enumerate(scenario.connections):
            src, dst = self.units[c.source], self.units[c.target]
            pairs = self._expand(path, i, c, src, dst)
            for sv, dv in pairs:
                where = f"{path}: connections[{i}] ({c})"
                if sv.causality != "output":
                    raise ScenarioError(f"{where}: {c.source}.{sv.name} is a {sv.causality}, not an output")
                if dv.causality != "input":
                    raise ScenarioError(f"{where}: {c.target}.{dv.name} is a {dv.causality}, not an input")
                if sv.type != dv.type:
                    raise ScenarioError(f"{where}: {sv.type} {c.source}.{sv.name} connected to "
                                        f"{dv.type} {c.target}.{dv.name}")
                key = (c.target, dv.name)
                if key in targets:
                    raise ScenarioError(f"{where}: input {c.target}.{dv.name} is already connected "
                                        f"from {targets[key]}")
                targets[key] = f"{c.source}.{sv.name}"
                self.links.append((c.source, sv, c.target, dv))
        self.order = self._order()

    def _check_coverage(self, data: Path, instance: str) -> None:
        sc = self.scenario
        if not data.is_file():
            raise ScenarioError(f"{sc.path}: instances.{instance}.parameters.file: no such file {str(data)!r}")
        first, last = _data_span(data)
        tol = 1e-6 * sc.step
        if first > sc.start + tol or last < sc.stop - tol:
            raise ScenarioError(f"{sc.path}: instances.{instance}.parameters.file: {data} covers t = {first:g} … "
                                f"{last:g} s, the run needs {sc.start:g} … {sc.stop:g} s")

    @staticmethod
    def _cast(path, instance, var, value):
        try:
            if var.type == "Real":
                if isinstance(value, bool):
                    raise TypeError
                return float(value)
            if var.type == "Integer":
                if isinstance(value, bool) or int(value) != value:
                    raise TypeError
                return int(value)
            if var.type == "Boolean":
                if not isinstance(value, bool):
                    raise TypeError
                return value
            if not isinstance(value, str):
                raise TypeError
            return value
        except (TypeError, ValueError):
            raise ScenarioError(f"{path}: instances.{instance}.parameters.{var.name}: {value!r} is not a "
                                f"{var.type}") from None

    @staticmethod
    def _expand(path, i, c, src, dst):
        sv, dv = src.variables.get(c.output), dst.variables.get(c.input)
        if sv is not None and dv is not None:
            return [(sv, dv)]
        pairs = []
        k = 1
        while f"{c.output}[{k}]" in src.variables and f"{c.input}[{k}]" in dst.variables:
            pairs.append((src.variables[f"{c.output}[{k}]"], dst.variables[f"{c.input}[{k}]"]))
            k += 1
        extra_s, extra_d = f"{c.output}[{k}]" in src.variables, f"{c.input}[{k}]" in dst.variables
        if pairs and (extra_s or extra_d):
            raise ScenarioError(f"{path}: connections[{i}] ({c}): {c.source}.{c.output} and {c.target}.{c.input} "
                                "have different lengths")
        if not pairs:
            for unit, name in ((src, c.output), (dst, c.input)):
                if name not in unit.variables and f"{name}[1]" not in unit.variables:
                    close = difflib.get_close_matches(name, list(unit.variables), n=3)
                    hint = f" (did you mean {', '.join(close)}?)" if close else ""
                    raise ScenarioError(f"{path}: connections[{i}] ({c}): unknown variable {unit.name}.{name}{hint}")
            raise ScenarioError(f"{path}: connections[{i}] ({c}): a scalar and a vector cannot be connected")
        return pairs

    def _order(self) -> list[str]:
        """Instances sources-first (Kahn); with a cycle, the remaining ones in scenario order."""
        names = list(self.units)
        deps = {n: set() for n in names}
        for s, _, d, _ in self.links:
            if s != d:
                deps[d].add(s)
        order = []
        while len(order) < len(names):
            ready = [n for n in names if n not in order and deps[n] <= set(order)]
            if not ready:
                ready = [n for n in names if n not in order]
            order.append(ready[0])
        return order


def _versions() -> str:
    import fmpy
    import numba
    return (f"syncobs {__version__}, fmpy {fmpy.__version__}, numpy {np.__version__}, numba {numba.__version__}, "
            f"python {platform.python_version()}")


def run_scenario(scenario: Scenario, *, log: Callable[[str], None] | None = None,
                 progress: Callable[[int, int], None] | None = None, progress_every: int = 2000) -> RunResult:
    """Run a scenario to its MCAP file.

    Parameters
    ----------
    scenario : Scenario
    log : callable, optional
        Receives stage messages.
    progress : callable, optional
        ``progress(k, n)`` every ``progress_every`` steps; may raise (e.g. KeyboardInterrupt) to stop the run.

    Returns
    -------
    RunResult
        ``ended`` is "completed", "interrupted" or "error"; the MCAP holds every step done.

    Raises
    ------
    ScenarioError
        Before any step, for a scenario that cannot run.
    """
    say = log or (lambda line: None)
    setup = _Setup(scenario, say)
    units = setup.units
    h, t0, n_steps, B = scenario.step, scenario.start, scenario.n_steps, scenario.block_steps
    writer = RunWriter(scenario.output, h, t0, scenario.view_rate)
    ended, reason, k_done = "error", "", 0
    started = time.perf_counter()
    try:
        if scenario.text:
            writer.attach("scenario.toml", scenario.text.encode(), "application/toml")
        for unit in units.values():
            with zipfile.ZipFile(unit.path) as zf:
                writer.attach(f"{unit.name}/modelDescription.xml", zf.read("modelDescription.xml"),
                              "application/xml")
        _instantiate(setup, t0)
        plan = _Plan(setup, writer, B)
        say(f"running {scenario.name}: {n_steps} steps of {h:g} s, {len(units)} FMUs → {scenario.output}")
        k_done = plan.loop(n_steps, h, t0, progress, progress_every)
        ended = "completed"
    except KeyboardInterrupt:
        ended, reason = "interrupted", "interrupted by the user (KeyboardInterrupt)"
        k_done = plan.k_done if "plan" in locals() else 0
    except CosimError as exc:
        ended, reason = "error", str(exc)
        k_done = plan.k_done if "plan" in locals() else 0
    finally:
        if "plan" in locals():
            plan.flush()
        wall = time.perf_counter() - started
        for unit in units.values():
            if unit.fmu is not None:
                try:
                    unit.fmu.terminate()
                except Exception:  # noqa: BLE001 - an FMU that failed may refuse to terminate
                    pass
                try:
                    unit.fmu.freeInstance()
                except Exception:  # noqa: BLE001
                    pass
        if "plan" in locals():
            plan.release()
        writer.close({
            "scenario": scenario.name, "ended": ended, "reason": reason, "steps": k_done, "planned_steps": n_steps,
            "step": repr(h), "start_time": repr(t0), "stop_time": repr(scenario.stop),
            "end_time": repr(t0 + k_done * h), "versions": _versions(),
            "fmus": json.dumps({u.name: u.md.guid for u in units.values()}),
            "instances": json.dumps({u.name: u.md.modelName for u in units.values()}),
            "connections": json.dumps([str(c) for c in scenario.connections]),
            "compare": json.dumps(scenario.compare), "wall_time": f"{wall:.3f}",
        })
    return RunResult(scenario.output, ended, k_done, n_steps, wall, writer.seconds, reason)


def _instantiate(setup: _Setup, t0: float) -> None:
    for unit in setup.units.values():
        name = f"{unit.name}"
        fmilog.forget(name)
        unit.fmu = FMU2Slave(guid=unit.md.guid, unzipDirectory=unit.unzipdir,
                             modelIdentifier=unit.md.coSimulation.modelIdentifier, instanceName=name)
        _call(unit, unit.fmu.instantiate, callbacks=fmilog.CALLBACKS, loggingOn=True)
        _call(unit, unit.fmu.setupExperiment, startTime=t0)
        _call(unit, unit.fmu.enterInitializationMode)
        for var, value in setup.parameters[unit.name]:
            setter = {"Real": unit.fmu.setReal, "Integer": unit.fmu.setInteger, "Boolean": unit.fmu.setBoolean,
                      "String": unit.fmu.setString}[var.type]
            _call(unit, setter, [var.valueReference], [value])
        _call(unit, unit.fmu.exitInitializationMode)


def _call(unit: _Unit, fn, *args, **kwargs):
    try:
        return fn(*args, **kwargs)
    except Exception as exc:  # noqa: BLE001 - fmpy raises plain Exception / FMICallException
        messages = "; ".join(m for s, m in fmilog.messages_of(unit.name) if s >= 2)
        raise CosimError(f"{unit.name}: {exc}{': ' + messages if messages else ''}") from None


class _Plan:
    """Preallocated buffers and bound ctypes functions for the hot loop."""

    def __init__(self, setup: _Setup, writer: RunWriter, block_steps: int) -> None:
        self.setup = setup
        self.writer = writer
        self.B = block_steps
        self.units = [setup.units[n] for n in setup.order]
        connected_inputs = {(d, dv.name) for _, _, d, dv in setup.links}
        for unit in self.units:
            outs = [v for v in unit.md.modelVariables if v.causality == "output"]
            ins = [v for v in unit.md.modelVariables if v.causality == "input" and (unit.name, v.name) in connected_inputs]
            unit.out_real = [v.name for v in outs if v.type == "Real"]
            unit.out_int = [v.name for v in outs if v.type in ("Integer", "Enumeration")]
            unit.out_bool = [v.name for v in outs if v.type == "Boolean"]
            unit.in_real = [v.name for v in ins if v.type == "Real"]
            unit.in_int = [v.name for v in ins if v.type in ("Integer", "Enumeration")]
            unit.in_bool = [v.name for v in ins if v.type == "Boolean"]
            unit.logged = unit.out_real + unit.in_real + unit.out_int + unit.out_bool + unit.in_int + unit.in_bool
            unit.block = np.zeros((block_steps, max(len(unit.logged), 1)))
            writer.add_instance(unit.name, unit.logged)
        self.compare = []
        cmp = setup.scenario.compare
        if cmp:
            ref = setup.units[cmp["measurement"]]
            for est_name in cmp.get("estimates", []):
                est = setup.units[est_name]
                q_ref, u_ref, q_est, u_est = [], [], [], []
                i = 1
                while f"q[{i}]" in ref.logged and f"q[{i}]" in est.logged:
                    q_ref.append(ref.logged.index(f"q[{i}]"))
                    q_est.append(est.logged.index(f"q[{i}]"))
                    u_ref.append(ref.logged.index(f"u[{i}]"))
                    u_est.append(est.logged.index(f"u[{i}]"))
                    i += 1
                if q_ref:
                    writer.add_error_topic(est_name)
                    self.compare.append((est_name, ref, est, q_ref, u_ref, q_est, u_est))
        self.block_start = 0
        self.rows = 0
        self.k_done = 0
        self._bind()

    def _bind(self) -> None:
        c_uint_p = ctypes.POINTER(ctypes.c_uint)
        self.handles: list[int] = []
        self.steps = []
        self.fetch = []
        self.push = []
        for unit in self.units:
            fmu = unit.fmu
            if unit.md.generationTool.startswith("PythonFMU"):
                lib = ctypes.PyDLL(fmu.dll._name)
                self.handles.append(lib._handle)
            else:
                lib = fmu.dll
            comp = fmu.component
            fns = {}
            for fname, argtypes in (("fmi2GetReal", [ctypes.c_void_p, c_uint_p, ctypes.c_size_t, ctypes.c_void_p]),
                                    ("fmi2SetReal", [ctypes.c_void_p, c_uint_p, ctypes.c_size_t, ctypes.c_void_p]),
                                    ("fmi2GetInteger", [ctypes.c_void_p, c_uint_p, ctypes.c_size_t, ctypes.c_void_p]),
                                    ("fmi2SetInteger", [ctypes.c_void_p, c_uint_p, ctypes.c_size_t, ctypes.c_void_p]),
                                    ("fmi2GetBoolean", [ctypes.c_void_p, c_uint_p, ctypes.c_size_t, ctypes.c_void_p]),
                                    ("fmi2SetBoolean", [ctypes.c_void_p, c_uint_p, ctypes.c_size_t, ctypes.c_void_p]),
                                    ("fmi2DoStep", [ctypes.c_void_p, ctypes.c_double, ctypes.c_double, ctypes.c_int])):
                f = getattr(lib, fname)
                f.argtypes = argtypes
                f.restype = ctypes.c_int
                fns[fname] = f
            def vr(names, unit=unit):
                return _ctype_array(ctypes.c_uint, [unit.variables[n].valueReference for n in names])

            block = unit.block
            row_bytes = block.strides[0]
            base = block.ctypes.data
            col = {n: j for j, n in enumerate(unit.logged)}
            # Reals in the block are contiguous: out_real at 0…, in_real right after
            n_or, n_ir = len(unit.out_real), len(unit.in_real)
            ints_out = np.zeros(max(len(unit.out_int) + len(unit.out_bool), 1), dtype=np.intc)
            ints_in = np.zeros(max(len(unit.in_int) + len(unit.in_bool), 1), dtype=np.intc)
            fetch = {
                "unit": unit, "comp": comp, "base": base, "row_bytes": row_bytes,
                "get_real": fns["fmi2GetReal"], "vr_or": vr(unit.out_real), "n_or": n_or,
                "get_int": fns["fmi2GetInteger"], "vr_oi": vr(unit.out_int), "n_oi": len(unit.out_int),
                "get_bool": fns["fmi2GetBoolean"], "vr_ob": vr(unit.out_bool), "n_ob": len(unit.out_bool),
                "ints_out": ints_out, "ints_out_ptr": ints_out.ctypes.data,
                "bool_ptr": ints_out.ctypes.data + 4 * len(unit.out_int),
                "int_cols": slice(n_or + n_ir, n_or + n_ir + len(unit.out_int) + len(unit.out_bool)),
                "set_real": fns["fmi2SetReal"], "vr_ir": vr(unit.in_real), "n_ir": n_ir, "in_off": 8 * n_or,
                "set_int": fns["fmi2SetInteger"], "vr_ii": vr(unit.in_int), "n_ii": len(unit.in_int),
                "set_bool": fns["fmi2SetBoolean"], "vr_ib": vr(unit.in_bool), "n_ib": len(unit.in_bool),
                "ints_in": ints_in, "ints_in_ptr": ints_in.ctypes.data,
                "in_bool_ptr": ints_in.ctypes.data + 4 * len(unit.in_int),
                "in_int_cols": np.array([col[n] for n in unit.in_int + unit.in_bool], dtype=np.intp),
            }
            self.fetch.append(fetch)
            self.steps.append((unit, fns["fmi2DoStep"], comp))
        # transfers: per (source, target) pair, block columns to block columns
        by_pair: dict[tuple[str, str], list[tuple[int, int]]] = {}
        for s, sv, d, dv in self.setup.links:
            src, dst = self.setup.units[s], self.setup.units[d]
            by_pair.setdefault((s, d), []).append((src.logged.index(sv.name), dst.logged.index(dv.name)))
        order = {u.name: i for i, u in enumerate(self.units)}
        self.transfers = []
        for (s, d), cols in sorted(by_pair.items(), key=lambda item: order[item[0][0]]):
            self.transfers.append((order[s], self.setup.units[s].block, np.array([c[0] for c in cols]),
                                   self.setup.units[d].block, np.array([c[1] for c in cols])))

    def loop(self, n_steps: int, h: float, t0: float, progress, progress_every: int) -> int:
        """Step the co-simulation; the per-step work is a handful of ctypes calls and scalar copies."""
        B = self.B
        sources = []
        for i, f in enumerate(self.fetch):
            discrete = [(f["unit"].block, f["int_cols"].start + j, f["ints_out"], j)
                        for j in range(f["n_oi"] + f["n_ob"])]
            moves = [(sb, int(sc), db, int(dc)) for src, sb, scols, db, dcols in self.transfers if src == i
                     for sc, dc in zip(scols, dcols)]
            sources.append((f["unit"], f["comp"], f["base"], f["row_bytes"], f["get_real"], f["vr_or"], f["n_or"],
                            f["get_int"], f["vr_oi"], f["n_oi"], f["ints_out_ptr"], f["get_bool"], f["vr_ob"],
                            f["n_ob"], f["bool_ptr"], discrete, moves))
        sinks = []
        for f in self.fetch:
            if f["n_ir"] or f["n_ii"] or f["n_ib"]:
                ins = [(f["ints_in"], j, f["unit"].block, int(c)) for j, c in enumerate(f["in_int_cols"])]
                sinks.append((f["unit"], f["comp"], f["base"] + f["in_off"], f["row_bytes"], f["set_real"], f["vr_ir"],
                              f["n_ir"], ins, f["set_int"], f["vr_ii"], f["n_ii"], f["ints_in_ptr"], f["set_bool"],
                              f["vr_ib"], f["n_ib"], f["in_bool_ptr"]))
        steps = self.steps
        for k in range(n_steps + 1):
            row = k - self.block_start
            for (unit, comp, base, rb, get_real, vr_or, n_or, get_int, vr_oi, n_oi, p_oi, get_bool, vr_ob, n_ob,
                 p_ob, discrete, moves) in sources:
                if n_or and get_real(comp, vr_or, n_or, base + row * rb) > 1:
                    self._failed(unit, "fmi2GetReal")
                if n_oi and get_int(comp, vr_oi, n_oi, p_oi) > 1:
                    self._failed(unit, "fmi2GetInteger")
                if n_ob and get_bool(comp, vr_ob, n_ob, p_ob) > 1:
                    self._failed(unit, "fmi2GetBoolean")
                for block, col, ints, j in discrete:
                    block[row, col] = ints[j]
                for sblock, sc, dblock, dc in moves:
                    dblock[row, dc] = sblock[row, sc]
            for (unit, comp, base, rb, set_real, vr_ir, n_ir, ins, set_int, vr_ii, n_ii, p_ii, set_bool, vr_ib, n_ib,
                 p_ib) in sinks:
                if n_ir and set_real(comp, vr_ir, n_ir, base + row * rb) > 1:
                    self._failed(unit, "fmi2SetReal")
                if ins:  # discrete inputs: set only when one changed (the FMU holds the last value set)
                    changed = k == 0
                    for ints, j, block, col in ins:
                        value = int(block[row, col])
                        if ints[j] != value:
                            ints[j] = value
                            changed = True
                    if changed:
                        if n_ii and set_int(comp, vr_ii, n_ii, p_ii) > 1:
                            self._failed(unit, "fmi2SetInteger")
                        if n_ib and set_bool(comp, vr_ib, n_ib, p_ib) > 1:
                            self._failed(unit, "fmi2SetBoolean")
            self.rows = row + 1
            if self.rows == B:
                self.flush()
            if k == n_steps:
                break
            t = t0 + k * h
            for unit, do_step, comp in steps:
                if do_step(comp, t, h, 1) > 1:
                    self._failed(unit, f"fmi2DoStep at t = {t!r} s")
            self.k_done = k + 1
            if progress is not None and self.k_done % progress_every == 0:
                progress(self.k_done, n_steps)
        if progress is not None:
            progress(self.k_done, n_steps)
        return self.k_done

    def release(self) -> None:
        """Close our handles of the FMU libraries (after fmi2FreeInstance): a library that
        stays loaded until the interpreter exits runs pythonfmu's teardown too late."""
        for handle in self.handles:
            _ctypes.dlclose(handle)
        self.handles = []

    def _failed(self, unit: _Unit, what: str) -> None:
        messages = "; ".join(m for s, m in fmilog.messages_of(unit.name) if s >= 2)
        raise CosimError(f"{unit.name}: {what} failed{': ' + messages if messages else ''}")

    def flush(self) -> None:
        """Log the rows gathered since the last flush."""
        if self.rows == 0:
            return
        n = self.rows
        for unit in self.units:
            self.writer.write_block(unit.name, self.block_start, unit.block[:n, :len(unit.logged)])
        for est_name, ref, est, q_ref, u_ref, q_est, u_est in self.compare:
            e_q = np.linalg.norm(est.block[:n, q_est] - ref.block[:n, q_ref], axis=1)
            e_u = np.linalg.norm(est.block[:n, u_est] - ref.block[:n, u_ref], axis=1)
            self.writer.write_errors(est_name, self.block_start, e_q, e_u)
        self.block_start += n
        self.rows = 0

