"""The fmpy-driven co-simulation master of docs/design.md §7, logging into MCAP (docs/design.md §9).

Each FMU is loaded and instantiated once; at every communication point
``t_k = t0 + k h`` (an integer counter) the master reads each instance's
outputs in dependency order, moves them along the connections into the inputs
of their targets, logs the row, and then steps every instance over
``[t_k, t_{k+1}]``: the replay's values at t_k reach the observer in the same step.

The hot loop is compiled (:mod:`.loop`): it calls the FMI functions by address,
Real outputs are written by ``fmi2GetReal`` straight into the row of a
preallocated block buffer, Real inputs are set from it, and a full block goes to
the log as one message per instance.
"""

from __future__ import annotations

import _ctypes
import ctypes
import difflib
import hashlib
import json
import platform
import queue
import re
import shutil
import signal
import sys
import time
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

from .. import __version__, native
from .._checks import input_file
from ..exceptions import CosimError, OutputError, ScenarioError
from ..interrupts import Interrupted, StopRequest, deferred_signals, signals_interrupt, signum_of
from ..mcaplog import RunWriter
from ..mcaplog.writer import METADATA_NAME
from ..outputs import check_output, output_lock
from ..measurement import as_csv
from . import fmi3, fmilog, loop
from .fmus import resolve_fmu
from ..fmi.interface import FMUS
from .scenario import MEASUREMENT_REF, Scenario

__all__ = ["run_scenario", "RunResult", "prepare_measurement", "check_scenario_outputs", "scenario_inputs",
           "Interrupted"]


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
    step_time: float = 0.0
    """Seconds in the compiled step loop (the FMI calls and the moves along the connections)."""
    loop_time: float = 0.0
    """Seconds from the first step to the last (the step loop, the flushes into the log, progress)."""
    loop_log_time: float = 0.0
    """The part of :attr:`log_time` spent within :attr:`loop_time`."""
    close_time: float = 0.0
    """Seconds to finish the log after the last step (the view topics, the summary)."""
    signal: int = 0
    """The signal that interrupted the run (0: none)."""
    warnings: list[str] = field(default_factory=list)
    """What the run did that the scenario may not expect (also logged, and in the run's metadata)."""
    health: dict[str, dict] = field(default_factory=dict)
    """Per observer instance (one with ``synchronized``, ``rejected[i]`` or ``stamps_dropped[i]`` outputs):
    ``synchronized_at_end``, ``ever_synchronized`` and ``synchronized_share`` (of the samples logged; None without a ``synchronized``
    output), ``rejected`` and ``stamps_dropped`` (per contact). Also the run metadata's ``health``; the
    events behind it are the log's ``/health`` topic."""
    table_data: Any = None
    """For a completed run asked with ``table``: the comparison table's inputs, held in memory as the log has
    them (:class:`~syncobs.cosim.table_data.TableData`, for :func:`~syncobs.report.table.comparison_table`);
    None: read the log back for the table."""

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
    """The block's columns of the instance: its outputs and connected inputs."""
    log_columns: list[int] = field(default_factory=list)
    """Those of :attr:`logged` the log keeps (the scenario's ``[log]`` table)."""
    block: np.ndarray | None = None
    col0: int = 0
    # outputs: Reals straight into the block row, Integers/Booleans through int arrays
    out_real: list[str] = field(default_factory=list)
    out_int: list[str] = field(default_factory=list)
    out_bool: list[str] = field(default_factory=list)
    in_real: list[str] = field(default_factory=list)
    in_bool: list[str] = field(default_factory=list)
    in_int: list[str] = field(default_factory=list)
    out_clk_real: list[str] = field(default_factory=list)
    """FMI 3.0: the clocked outputs (read when their clock ticks) and connected clocked inputs (set then)."""
    out_clk_int: list[str] = field(default_factory=list)
    in_clk_real: list[str] = field(default_factory=list)
    in_clk_int: list[str] = field(default_factory=list)
    clocked_start: dict[str, float] = field(default_factory=dict)
    """FMI 3.0: the clocked outputs' values after initialization, by name."""
    system: Any = None
    """The model the instance runs (an FMU with the parameters M[1,1] … of docs/design.md §1), or None."""


def _system_of(unit: _Unit, values: list[tuple[Any, Any]]):
    """The exact model of an instance: its parameters' start values with the scenario's values; None
    for an FMU without the model parameters, or values the FMU itself will refuse (with its message)."""
    from ..fmi.interface import system_from_named_values

    named = {v.name: v.start for v in unit.md.modelVariables if v.causality == "parameter" and v.start is not None}
    if "M[1,1]" not in named:
        return None
    named.update((var.name, value) for var, value in values)
    try:
        return system_from_named_values(named, name=unit.name)
    except (ValueError, KeyError, TypeError):
        return None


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
    from ..mechanics import CONTACT_STIFFNESS
    from ..twin import Mismatch, SensorModel, TwinExperiment

    twin = dict(m.twin)
    allowed = {"duration", "rate", "seed", "mismatch", "sensors", "contact_stiffness", "draw"}
    bad = sorted(set(twin) - allowed)
    if bad:
        raise ScenarioError(f"{scenario.path}: measurement.twin.{bad[0]}: unknown key; known: {', '.join(sorted(allowed))}")
    try:
        exp = TwinExperiment(
            model=scenario.system, duration=float(twin.get("duration", scenario.stop)),
            rate=float(twin.get("rate", 1.0 / scenario.step)), seed=int(twin.get("seed", 0)),
            mismatch=Mismatch(**twin["mismatch"]) if "mismatch" in twin else None, draw=int(twin.get("draw", 0)),
            sensors=SensorModel(**twin["sensors"]) if "sensors" in twin else TwinExperiment().sensors,
            contact_stiffness=float(twin.get("contact_stiffness", CONTACT_STIFFNESS)),
        )
    except TypeError as exc:
        raise ScenarioError(f"{scenario.path}: measurement.twin: {exc}") from None
    key = _twin_key(exp)
    if _made_with(m.file, key):
        log(f"measurement: twin experiment as when {m.file} was made (same settings and code): reused")
        return m.file
    log(f"measurement: twin experiment, {exp.duration:g} s at {exp.rate:g} Hz → {m.file}")
    _, meas = exp.measure()
    m.file.parent.mkdir(parents=True, exist_ok=True)
    write_measurement(meas, m.file, metadata={_TWIN_KEY: key})
    return m.file


_TWIN_KEY = "twin_key"
"""The metadata entry of a generated measurement (MCAP) naming what made it (:func:`_twin_key`)."""


def _twin_key(exp) -> str:
    """SHA-256 of a twin experiment's settings (every field, floats as their shortest exact repr) and of the
    syncobs sources (its Python and C files): the same key, the same measurement."""
    digest = hashlib.sha256()
    with np.printoptions(floatmode="unique", threshold=sys.maxsize):
        digest.update(repr(exp).encode())
    package = Path(__file__).resolve().parents[1]
    for source in sorted(p for p in package.rglob("*") if p.suffix in (".py", ".c", ".h") and "_build" not in p.parts):
        digest.update(str(source.relative_to(package)).encode() + b"\0" + source.read_bytes())
    return digest.hexdigest()


def _made_with(path: Path, key: str) -> bool:
    """Whether ``path`` is a finished syncobs MCAP measurement whose metadata names ``key``."""
    if path.suffix.lower() != ".mcap" or not path.is_file():
        return False
    from mcap.reader import make_reader

    try:
        with path.open("rb") as fh:
            records = {r.name: r.metadata for r in make_reader(fh).iter_metadata()}
    except Exception:  # noqa: BLE001 - unreadable, unfinished: made again
        return False
    made = records.get(METADATA_NAME, {})
    return made.get(_TWIN_KEY) == key and made.get("ended") == "completed"


def _read_data(path: Path, n: int | None) -> Any:
    """A replay's measurement file read and checked whole by the replays' own reader (the native CSV
    reader of docs/design.md §8; an MCAP's blocks), as its :class:`~syncobs.measurement.MeasurementSpan` (for
    an MCAP file read whole before under the same identity, the span recorded then:
    :func:`~syncobs.measurement.measurement_span`): ScenarioError with its message (file, line, column, fault)."""
    from ..measurement import measurement_span
    try:
        return measurement_span(path, n=n)
    except OutputError:  # the measurement cache's folder, refused as for the CSV copy
        raise
    except (ValueError, OSError) as exc:
        raise ScenarioError(str(exc)) from None


def _name_of(scenario: Scenario) -> str:
    """How messages name a scenario: its file, or "scenario" for one made from a table."""
    return str(scenario.path) if scenario.path is not None else "scenario"


def _rate_name(name: str) -> str:
    """The name of a variable's slope: ``F[1]`` → ``F_rate[1]``, ``F`` → ``F_rate``."""
    return re.sub(r"^([^\[]+)", r"\1_rate", name, count=1)


_WRAPPER_NOISE = ("Fatal py exception encountered",)
"""How pythonfmu's wrapper reports an exception it caught (the FMU logged the reason before)."""


def _fmu_messages(unit_name: str) -> list[str]:
    """The errors an instance logged, without its wrapper's own reports of them."""
    return [m.strip() for s, m in fmilog.messages_of(unit_name) if s >= 2 and not m.startswith(_WRAPPER_NOISE)]


class _Setup:
    """Everything resolved and validated before the first FMU call."""

    def __init__(self, scenario: Scenario, log: Callable[[str], None]) -> None:
        self.scenario = scenario
        self.log = log
        self.warnings: list[str] = []
        """What the run does other than the scenario may expect (logged, printed, in the run's metadata)."""
        model = scenario.system
        self.measurement = prepare_measurement(scenario, log)
        self.units: dict[str, _Unit] = {}
        self.extracted: dict[Path, str] = {}
        try:
            self._find_fmus(scenario, model, log)
            self._check(scenario)
        except BaseException:
            self.cleanup()
            raise

    def cleanup(self) -> None:
        """Remove the FMUs' unpacked folders."""
        for folder in self.extracted.values():
            shutil.rmtree(folder, ignore_errors=True)
        self.extracted = {}

    def _find_fmus(self, scenario: Scenario, model, log) -> None:
        path = scenario.path
        extracted = self.extracted
        for inst in scenario.instances.values():
            native = scenario.is_native(inst.name)
            if scenario.fmi == 3 and inst.fmu in FMUS and not native:
                raise ScenarioError(f"{path}: instances.{inst.name}.fmu: fmi = 3: our FMI 3.0 FMUs are of the native "
                                    "kind only (not --pythonfmu)")
            fmu_path = resolve_fmu(inst.fmu, model, log, native=native, fmi_version=scenario.fmi_version)
            md = read_model_description(str(fmu_path))
            if md.fmiVersion != scenario.fmi_version:
                raise ScenarioError(f"{path}: instances.{inst.name}.fmu: {fmu_path} is an FMI {md.fmiVersion} FMU; "
                                    f"the scenario runs FMI {scenario.fmi_version} (its key fmi = {scenario.fmi})")
            if md.coSimulation is None:
                raise ScenarioError(f"{path}: instances.{inst.name}.fmu: {fmu_path} is not a co-simulation FMU")
            if fmu_path not in extracted:
                extracted[fmu_path] = extract(str(fmu_path))
            if scenario.fmi == 3:
                md.modelVariables = fmi3.scalar_variables(md)
            unit = _Unit(inst.name, fmu_path, md, extracted[fmu_path])
            unit.variables = {v.name: v for v in md.modelVariables}
            self.units[inst.name] = unit

    def _check(self, scenario: Scenario) -> None:
        """Parameters cast and resolved, connections expanded and checked, the stepping order."""
        path = scenario.path
        self.parameters: dict[str, list[tuple[Any, Any]]] = {}
        for inst in scenario.instances.values():
            unit = self.units[inst.name]
            params = dict(inst.parameters)
            if unit.md.modelName == "MeasurementReplay" and "file" not in params and self.measurement is not None:
                params["file"] = MEASUREMENT_REF
            step_var = unit.variables.get("h")
            if inst.fmu in FMUS and "h" not in params and step_var is not None and step_var.causality == "parameter":
                # our FMUs' internal step is the sample period, as offline: one step per communication step
                params["h"] = scenario.step
                if step_var.start is not None and float(step_var.start) != scenario.step:
                    self.log(f"{inst.name}: internal step h = {scenario.step!r} s, the communication step")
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
            unit.system = _system_of(unit, values)
            if unit.md.modelName == "MeasurementReplay":
                file_value = dict((v.name, x) for v, x in values).get("file")
                if file_value:
                    self._check_data(Path(file_value), inst.name)
                    # our replays read the CSV of docs/design.md §8: an MCAP measurement goes as its CSV copy
                    values = [(v, str(as_csv(x)) if v.name == "file" else x) for v, x in values]
                    self.parameters[inst.name] = values

        # connections, expanded to scalars, checked for type, causality and uniqueness
        self.links: list[tuple[str, Any, str, Any]] = []
        self.clock_sources: dict[tuple[str, str], tuple[str, Any]] = {}
        """FMI 3.0: the clocked output connected to each clocked input, by (target, input)."""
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
                if getattr(sv, "clocks", ()) or getattr(dv, "clocks", ()):
                    if not (sv.clocks and dv.clocks):
                        clocked, other = (sv, dv) if sv.clocks else (dv, sv)
                        raise ScenarioError(f"{where}: {clocked.name} is clocked (FMI 3.0), {other.name} is not: a "
                                            "clocked variable is connected to a clocked one")
                    self.clock_sources[key] = (c.source, sv)
                self.links.append((c.source, sv, c.target, dv))
        self.slopes = self._slopes(targets)
        self.order = self._order()
        self.log_signals = self._log_signals(targets)

    def _log_signals(self, targets: dict[tuple[str, str], str]) -> dict[str, set[str]] | None:
        """The variables the ``[log]`` table keeps, per instance (None: every signal): each entry
        checked against the instance's outputs and connected inputs, which are what an instance logs."""
        selection = self.scenario.log.signals
        if selection is None:
            return None
        path = _name_of(self.scenario)
        kept: dict[str, set[str]] = {name: set() for name in self.units}
        for i, (name, variable) in enumerate(selection):
            unit = self.units[name]
            loggable = [v.name for v in unit.md.modelVariables
                        if v.causality == "output" or (name, v.name) in targets]
            if variable == "*":
                chosen = loggable
            elif variable in loggable:
                chosen = [variable]
            else:
                chosen = [v for v in loggable if v.startswith(f"{variable}[")]
            if not chosen:
                where = f"{path}: log.signals[{i}] ({name}.{variable})"
                var = unit.variables.get(variable) or unit.variables.get(f"{variable}[1]")
                if var is not None:
                    what = "an input that is not connected" if var.causality == "input" else f"a {var.causality}"
                    raise ScenarioError(f"{where}: {what}; {name} logs its outputs and connected inputs")
                close = difflib.get_close_matches(variable, sorted({re.sub(r"\[.*", "", v) for v in loggable}), n=3)
                hint = f" (did you mean {', '.join(close)}?)" if close else ""
                raise ScenarioError(f"{where}: unknown variable of {unit.md.modelName}{hint}")
            kept[name].update(chosen)
        return kept

    def _slopes(self, targets: dict[tuple[str, str], str]) -> list[tuple[str, Any, str, Any]]:
        """The input slopes the master hands over: for a connection ``a.F[j] -> b.F[j]`` whose source
        has the slope ``a.F_rate[j]`` and whose target does not get its ``F_rate[j]`` connected, the slope
        as the derivative of ``b.F[j]`` (fmi2SetRealInputDerivatives) if ``b`` interpolates its inputs;
        otherwise a warning: ``b`` holds ``F[j]`` over each step (zoh) where its slope (foh) is there."""
        slopes = []
        for s, sv, d, dv in self.links:
            src, dst = self.units[s], self.units[d]
            rate_out, rate_in = src.variables.get(_rate_name(sv.name)), dst.variables.get(_rate_name(dv.name))
            if dv.type != "Real" or rate_out is None or rate_out.causality != "output":
                continue
            if rate_in is not None and (d, rate_in.name) in targets:
                continue
            if dst.md.coSimulation.canInterpolateInputs:
                slopes.append((s, rate_out, d, dv))
                self.log(f"{d}.{dv.name}: its slope {s}.{rate_out.name} handed over as der({dv.name}) "
                         "(F at the steps' midpoints)")
            elif rate_in is not None and rate_in.causality == "input":
                self._warn(
                    f"{d}.{dv.name} is held over each step (zoh): {d}.{rate_in.name} is not connected and "
                    f"{dst.md.modelName} does not interpolate its inputs; connect {s}.{rate_out.name} -> "
                    f"{d}.{rate_in.name} for F at the steps' midpoints (foh, as offline)")
        return slopes

    def _check_data(self, data: Path, instance: str) -> None:
        """The whole file read as the replay will read it (its faults named before any FMU starts), and
        its span against the run's; for our replay, its columns against the model's."""
        sc = self.scenario
        where = f"{_name_of(sc)}: instances.{instance}.parameters.file"
        try:
            input_file(data, "measurement file", ScenarioError)
        except ScenarioError as exc:
            raise ScenarioError(f"{where}: {exc}") from None
        ours = sc.instances[instance].fmu in FMUS
        try:
            meas = _read_data(data, sc.system.n if ours else None)
        except ScenarioError as exc:
            raise ScenarioError(f"{where}: {exc}") from None
        r, m = meas.r, meas.m
        if ours and (r, m) != (sc.system.r, sc.system.m):
            raise ScenarioError(f"{where}: {data} has {r} force and {m} chi columns, the model "
                                f"{sc.system.r} and {sc.system.m}")
        first, last = meas.t_first, meas.t_last
        tol = 1e-6 * sc.step
        if first > sc.start + tol or last < sc.stop - tol:
            raise ScenarioError(f"{where}: {data} covers t = {first:g} … {last:g} s, the run needs "
                                f"{sc.start:g} … {sc.stop:g} s")
        if abs(meas.h - sc.step) > 1e-9 * sc.step:
            self._warn(f"{instance}: {data} is sampled every {meas.h:g} s, the run steps {sc.step:g} s: the replay "
                       "holds or interpolates between its samples (its parameter interpolation), and the FMUs "
                       "it feeds do not see the data as the offline engine does")

    def _warn(self, text: str) -> None:
        self.warnings.append(text)
        self.log(f"warning: {text}")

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
            if var.type == "Enumeration":
                return _enumeration_value(var, value)
            if not isinstance(value, str):
                raise TypeError
            return value
        except (TypeError, ValueError):
            kind = (f"one of the items {_enumeration_items(var)}" if var.type == "Enumeration"
                    else f"{'an' if var.type == 'Integer' else 'a'} {var.type}")
            raise ScenarioError(f"{path}: instances.{instance}.parameters.{var.name}: {value!r} is not "
                                f"{kind}") from None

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
    return (f"syncobs {__version__}, fmpy {fmpy.__version__}, numpy {np.__version__}, "
            f"python {platform.python_version()}")


MODEL_ATTACHMENT = "model.toml"
"""Attachment ``<instance>/model.toml`` of a run log: the ``[system]`` table the instance ran with."""


def scenario_inputs(scenario: Scenario) -> list[Path]:
    """The files a run reads: the scenario, the model, the measurement, the FMUs, any file parameter."""
    items = [scenario.path] if scenario.path is not None else []
    if Path(scenario.model).is_file():
        items.append(Path(scenario.model))
    if scenario.measurement is not None and not scenario.measurement.generate:
        items.append(scenario.measurement.file)
    for inst in scenario.instances.values():
        if inst.fmu.endswith(".fmu"):
            items.append(Path(inst.fmu))
        value = inst.parameters.get("file")
        if isinstance(value, str) and value and value != MEASUREMENT_REF:
            items.append(Path(value))
    return items


def check_scenario_outputs(scenario: Scenario, force: bool = False) -> None:
    """Refuse a run that would destroy data: its log or the twin's measurement file an input of the run, or
    an existing file without ``force`` (or the scenario's ``overwrite = true`` for a file of ours)."""
    inputs = scenario_inputs(scenario)
    twin = scenario.measurement.file if scenario.measurement is not None and scenario.measurement.generate else None
    check_output(scenario.output, inputs=inputs + ([twin] if twin else []), force=force,
                 overwrite=scenario.overwrite, what="the run's log")
    if twin is not None:
        check_output(twin, inputs=inputs, force=force, overwrite=scenario.overwrite,
                     what="the twin experiment's measurement file")


def run_scenario(scenario: Scenario, *, log: Callable[[str], None] | None = None,
                 progress: Callable[[int, int], None] | None = None, progress_every: int = 2000,
                 force: bool = False, live=None, table: bool = False) -> RunResult:
    """Run a scenario to its MCAP file, in stages: check the outputs → prepare the measurement → find or
    build the FMUs → instantiate → step → finish the log.

    Parameters
    ----------
    scenario : Scenario
    log : callable, optional
        Receives stage messages.
    progress : callable, optional
        ``progress(k, n)`` every ``progress_every`` steps; may raise (e.g. KeyboardInterrupt) to stop the run.
    force : bool
        Replace existing outputs (the log, the twin's measurement file).
    live : LiveView, optional
        Also serve the views, errors and events to Foxglove while the run goes
        (:class:`syncobs.cosim.live.LiveView`; the run waits for a client first if it was made with ``wait``).
    table : bool
        Keep what the comparison table reads of the log (the ``[compare]`` instances' q and u, the estimates'
        models, the metadata) in memory as the run goes: :attr:`RunResult.table_data`.

    Returns
    -------
    RunResult
        ``ended`` is "completed", "interrupted" (Ctrl-C, SIGTERM, SIGHUP: :attr:`RunResult.signal`) or
        "error"; the MCAP holds every step done.

    Raises
    ------
    ScenarioError, OutputError
        Before any step, for a scenario that cannot run or would destroy data.
    OutputBusyError
        Another process is writing the log or the twin's measurement file (the message names its pid).
    """
    say = log or (lambda line: None)
    twin = scenario.measurement.file if scenario.measurement is not None and scenario.measurement.generate else None
    with output_lock([scenario.output, twin], what="the run's output"), signals_interrupt():
        check_scenario_outputs(scenario, force)
        setup = _Setup(scenario, say)
        try:
            return _Run(setup, say, live, table).go(progress, progress_every)
        finally:
            setup.cleanup()


class _Run:
    """One run of a set-up scenario: the log, the instances, the loop; each stage cleans up after itself."""

    def __init__(self, setup: _Setup, say: Callable[[str], None], live=None, table: bool = False) -> None:
        self.setup, self.say, self.live, self.table = setup, say, live, table
        self.plan: _Plan | None = None
        self.ended, self.reason, self.signum = "error", "", 0

    def go(self, progress, progress_every: int) -> RunResult:
        """The run, with signals acted on between blocks of steps (the log gets whole blocks only)."""
        sc = self.setup.scenario
        writer = RunWriter(sc.output, sc.step, sc.start, sc.view_rate, taps=(self.live,) if self.live else ())
        started = time.perf_counter()
        with deferred_signals() as stop:
            return self._go(writer, started, stop, progress, progress_every)

    def _go(self, writer: RunWriter, started: float, stop: StopRequest, progress, progress_every: int) -> RunResult:
        sc = self.setup.scenario
        h, t0, n_steps = sc.step, sc.start, sc.n_steps
        try:
            writer.write_start(self._metadata("running", 0))
            if sc.text:
                writer.attach("scenario.toml", sc.text.encode(), "application/toml")
            else:
                writer.attach("scenario.json", json.dumps(sc.doc, default=str).encode(), "application/json")
            for unit in self.setup.units.values():
                with zipfile.ZipFile(unit.path) as zf:
                    writer.attach(f"{unit.name}/modelDescription.xml", zf.read("modelDescription.xml"),
                                  "application/xml")
                if unit.system is not None:
                    writer.attach(f"{unit.name}/{MODEL_ATTACHMENT}", unit.system.to_toml().encode(),
                                  "application/toml")
            _instantiate(self.setup, t0)
            stop.check()
            self.plan = _Plan(self.setup, writer, sc.block_steps)
            if self.table:
                from .table_data import TableData

                self.plan.table_data = TableData.of_plan(sc.output, self.plan.units, sc.compare, n_steps + 1)
            if self.live is not None:
                self.say(f"live view: {self.live.url} (Foxglove: Open connection → Foxglove WebSocket)")
                if self.live.wait > 0 and not self.live.wait_for_client():
                    self.say(f"live view: no client after {self.live.wait:g} s; running on")
                stop.check()
            self.say(f"running {sc.name}: {n_steps} steps of {h:g} s, {len(self.setup.units)} FMUs → {sc.output}")
            self.plan.loop(n_steps, h, t0, progress, progress_every, stop.check)
            self.ended = "completed"
        except KeyboardInterrupt as exc:
            self.signum = signum_of(exc)
            self.ended = "interrupted"
            self.reason = f"interrupted by {signal.Signals(self.signum).name}"
        except CosimError as exc:
            self.reason = str(exc)
        except ScenarioError as exc:  # an FMU refused the scenario's inputs: logged, then the caller's error
            self.reason = str(exc)
            raise
        finally:
            k_done = self.plan.k_done if self.plan is not None else 0
            if self.plan is not None:
                self.plan.flush()
            wall = time.perf_counter() - started
            self._free()
            closing = time.perf_counter()
            closed = dict(self._metadata(self.ended, k_done), wall_time=f"{wall:.3f}")
            writer.close(closed)
            close_time = time.perf_counter() - closing
        plan = self.plan
        table_data = plan.table_data if plan is not None and self.ended == "completed" else None
        if table_data is not None:
            table_data.finish(closed)
        timings = (plan.step_time, plan.loop_time, plan.loop_log_time) if plan is not None else (0.0, 0.0, 0.0)
        return RunResult(sc.output, self.ended, k_done, n_steps, wall, writer.seconds, self.reason, *timings,
                         close_time, self.signum, list(self.setup.warnings), self._health(), table_data)

    def _health(self) -> dict[str, dict]:
        return {h.unit.name: h.summary() for h in self.plan.health_sources} if self.plan is not None else {}

    def _metadata(self, ended: str, k_done: int) -> dict[str, str]:
        sc, units = self.setup.scenario, self.setup.units
        return {
            "scenario": sc.name, "ended": ended, "reason": self.reason, "steps": k_done, "planned_steps": sc.n_steps,
            "step": repr(sc.step), "start_time": repr(sc.start), "stop_time": repr(sc.stop),
            "end_time": repr(sc.start + k_done * sc.step), "versions": _versions(),
            "fmus": json.dumps({u.name: u.md.guid for u in units.values()}),
            "instances": json.dumps({u.name: u.md.modelName for u in units.values()}),
            "connections": json.dumps([str(c) for c in sc.connections]),
            "compare": json.dumps(sc.compare), "warnings": json.dumps(self.setup.warnings),
            "health": json.dumps(self._health()),
        }

    def _free(self) -> None:
        """Terminate and free every instance (an FMU that failed may refuse), then our library handles."""
        for unit in self.setup.units.values():
            if unit.fmu is None:
                continue
            for call in (unit.fmu.terminate, unit.fmu.freeInstance):
                try:
                    call()
                except Exception:  # noqa: BLE001 - fmpy raises plain Exception / FMICallException
                    pass
            unit.fmu = None
        if self.plan is not None:
            self.plan.release()


def _enumeration_items(var) -> str:
    """The items of an Enumeration variable of fmpy's modelDescription, as ``(K = 1, M = 2, …)``."""
    return "(" + ", ".join(f"{item.name} = {item.value}" for item in var.declaredType.items) + ")"


def _enumeration_value(var, value) -> int:
    """An Enumeration parameter given by an item's name (``"K"``) or value: the value."""
    items = {item.name: int(item.value) for item in var.declaredType.items}
    if isinstance(value, str) and value in items:
        return items[value]
    if isinstance(value, int) and not isinstance(value, bool) and value in items.values():
        return value
    raise ValueError(value)


def _instantiate(setup: _Setup, t0: float) -> None:
    """Instantiate and initialize every instance with the scenario's parameters. An FMU that refuses
    them (its parameters, its data files: the scenario's inputs) is a ScenarioError with its message."""
    for unit in setup.units.values():
        name = f"{unit.name}"
        fmilog.forget(name)
        if setup.scenario.fmi == 3:
            unit.clocked_start = fmi3.instantiate(unit, setup.parameters[unit.name], t0,
                                                  lambda fn, *a, unit=unit, **k: _init_call(setup, unit, fn, *a, **k))
            continue
        unit.fmu = FMU2Slave(guid=unit.md.guid, unzipDirectory=unit.unzipdir,
                             modelIdentifier=unit.md.coSimulation.modelIdentifier, instanceName=name)
        _init_call(setup, unit, unit.fmu.instantiate, callbacks=fmilog.CALLBACKS, loggingOn=True)
        _init_call(setup, unit, unit.fmu.setupExperiment, startTime=t0)
        _init_call(setup, unit, unit.fmu.enterInitializationMode)
        for var, value in setup.parameters[unit.name]:
            setter = {"Real": unit.fmu.setReal, "Integer": unit.fmu.setInteger, "Enumeration": unit.fmu.setInteger,
                      "Boolean": unit.fmu.setBoolean, "String": unit.fmu.setString}[var.type]
            _init_call(setup, unit, setter, [var.valueReference], [value])
        _init_call(setup, unit, unit.fmu.exitInitializationMode)


def _init_call(setup: _Setup, unit: _Unit, fn, *args, **kwargs):
    try:
        return fn(*args, **kwargs)
    except Exception as exc:  # noqa: BLE001 - fmpy raises plain Exception / FMICallException
        messages = _fmu_messages(unit.name)
        what = "; ".join(messages) if messages else str(exc)
        raise ScenarioError(f"{_name_of(setup.scenario)}: instances.{unit.name}: {' '.join(what.split())}") from None


@dataclass
class _EventSource:
    """The collisions of one contact of one instance, from its ``impacts[i]`` counter: a collision an
    observer detected (an instance with ``g_pre[i]``) or a plant's impact."""

    unit: _Unit
    contact: int
    kind: str
    impacts: int
    g_pre: int | None
    jumped: int | None
    count: float = 0.0

    def events(self, block: np.ndarray):
        """(row, g_pre, jumped) of each collision in ``block``, the instance's rows since the last call (a
        row whose counter rose by two holds two)."""
        counter = block[:, self.impacts]
        rises = np.diff(counter, prepend=self.count)
        if counter.size:
            self.count = counter[-1]
        for row in np.flatnonzero(rises > 0):
            g_pre = float(block[row, self.g_pre]) if self.g_pre is not None else float("nan")
            jumped = bool(block[row, self.jumped]) if self.jumped is not None else False
            for _ in range(int(rises[row])):
                yield int(row), g_pre, jumped


def _event_sources(units: list[_Unit]) -> list[_EventSource]:
    """The counters of collisions among the instances' outputs: an observer's ``impacts[i]`` (detected
    collisions, with ``g_pre[i]`` and ``jumped[i]``), else a plant's or a replay's ``collisions[i]``."""
    sources = []
    for unit in units:
        outputs = set(unit.out_int + unit.out_clk_int)
        i = 1
        while f"impacts[{i}]" in outputs or f"collisions[{i}]" in outputs:
            counter = f"impacts[{i}]" if f"impacts[{i}]" in outputs else f"collisions[{i}]"
            col = {name: unit.logged.index(f"{name}[{i}]") if f"{name}[{i}]" in unit.logged else None
                   for name in ("g_pre", "jumped")}
            sources.append(_EventSource(unit, i, "collision" if counter.startswith("impacts") else "impact",
                                        unit.logged.index(counter), **col))
            i += 1
    return sources


def _parameter_value(unit: _Unit, values: list[tuple[Any, Any]], name: str) -> float | None:
    """A numeric parameter of an instance as the run set it (the scenario's value, else its start); None
    without one."""
    given = {var.name: value for var, value in values}
    var = unit.variables.get(name)
    value = given.get(name, var.start if var is not None and var.causality == "parameter" else None)
    try:
        return float(value)
    except (TypeError, ValueError):
        return None


def _length_text(value: float) -> str:
    """A length in µm below 1 mm, in mm from there."""
    return f"{value * 1e6:.3g} µm" if abs(value) < 1e-3 else f"{value * 1e3:.3g} mm"


@dataclass
class _HealthSource:
    """The health outputs of one observer instance (``synchronized``, ``rejected[i]`` with ``rejected_g_pre[i]``,
    ``stamps_dropped[i]``), turned block by block into the messages of ``/health`` and a summary."""

    unit: _Unit
    synchronized: int | None
    rejected: list[tuple[int, int, int | None]]
    """(contact, column of rejected[i], column of rejected_g_pre[i] or None)."""
    dropped: list[tuple[int, int]]
    """(contact, column of stamps_dropped[i])."""
    texts: dict[str, str]
    state: bool | None = None
    """synchronized at the last row logged (None: no row yet)."""
    was_synchronized: bool = False
    counts: dict[int, float] = field(default_factory=dict)
    """The last value logged of each counter, by column."""
    samples: int = 0
    samples_synchronized: int = 0

    def messages(self, block: np.ndarray) -> list[tuple[int, str, int, bool, int, float, str]]:
        """(row, kind, contact, synchronized, count, g_pre, reason) of the health messages in ``block``, the
        instance's rows since the last call, by row and contact (a state, contact 0, first)."""
        n = block.shape[0]
        sync = block[:n, self.synchronized] > 0.5 if self.synchronized is not None else None
        out = []
        if sync is not None and n:
            self.samples += n
            on = int(np.count_nonzero(sync))
            self.samples_synchronized += on
            if on not in (0, n) or self.state is not (on == n):  # else the state held over the block
                before = np.concatenate([[not sync[0] if self.state is None else self.state], sync[:-1]])
                for row in np.flatnonzero(sync != before):
                    self.was_synchronized |= bool(sync[row])
                    kind = "synchronized" if sync[row] else "lost" if self.was_synchronized else "warm-up"
                    out.append((int(row), kind, 0, bool(sync[row]), 0, float("nan"), self.texts[kind]))
            self.state = bool(sync[-1])
        for kind, columns in (("rejected", self.rejected), ("stamp_dropped", [(i, c, None) for i, c in self.dropped])):
            for contact, col, g_col in columns:
                counter = block[:n, col]
                last = self.counts.get(col, 0.0)
                if not n or counter[-1] == last:  # the counters only rise: none in the block
                    continue
                rises = np.diff(counter, prepend=last)
                self.counts[col] = float(counter[-1])
                for row in np.flatnonzero(rises > 0):
                    g_pre = float(block[row, g_col]) if g_col is not None else float("nan")
                    reason = self.texts[kind]
                    if kind == "rejected":
                        reason = f"|g_pre|{f' = {_length_text(abs(g_pre))}' if g_col is not None else ''} {reason}"
                    synced = bool(sync[row]) if sync is not None else False
                    out += [(int(row), kind, contact, synced, int(counter[row]) - j, g_pre, reason)
                            for j in range(int(rises[row]) - 1, -1, -1)]
        return sorted(out, key=lambda m: (m[0], m[2]))

    def summary(self) -> dict:
        """What the run's metadata and :attr:`RunResult.health` say of the instance."""
        return {"synchronized_at_end": self.state, "ever_synchronized": self.was_synchronized,
                "synchronized_share": self.samples_synchronized / self.samples if self.samples else None,
                "rejected": [int(self.counts.get(c, 0)) for _, c, _ in self.rejected],
                "stamps_dropped": [int(self.counts.get(c, 0)) for _, c in self.dropped]}


def _health_texts(unit: _Unit, values: list[tuple[Any, Any]]) -> dict[str, str]:
    """The reason of each kind of health message, with the instance's bounds."""
    def value(name, fmt):
        v = _parameter_value(unit, values, name)
        return "?" if v is None else fmt(v)

    floor = _parameter_value(unit, values, "gate_floor")
    multiple = _parameter_value(unit, values, "sync_multiple")
    scale = "?" if floor is None or multiple is None else _length_text(float(multiple) * float(floor))
    return {
        "warm-up": (f"not synchronized yet: no collision, a contact within its warm-up (fewer than gate_warmup = "
                    f"{value('gate_warmup', int)} accepted collisions) or its robust |g_pre| scale above "
                    f"sync_multiple * gate_floor = {scale}"),
        "synchronized": (f"synchronized: every contact with onsets past its warm-up, its robust |g_pre| scale within "
                         f"sync_multiple * gate_floor = {scale}, at most sync_rejected = "
                         f"{value('sync_rejected', lambda v: f'{v:g}')} of its onsets rejected"),
        "lost": (f"synchronization lost: a contact's robust |g_pre| scale above sync_multiple * gate_floor = {scale}, "
                 f"its rejected share above sync_rejected = {value('sync_rejected', lambda v: f'{v:g}')}, or its "
                 "warm-up started again after rejections in a row"),
        "rejected": (f"beyond the onset gate: gate = {value('gate', lambda v: f'{v:g}')} times the contact's robust "
                     f"|g_pre| scale, at least gate_floor = {value('gate_floor', _length_text)}; no constraint "
                     "closed, no jump"),
        "stamp_dropped": (f"a time stamp came later than stamp_latency = {value('stamp_latency', int)} samples: "
                          "counted, not applied"),
    }


def _health_sources(units: list[_Unit], parameters: dict[str, list[tuple[Any, Any]]]) -> list[_HealthSource]:
    """The instances with health outputs among their logged variables (observers)."""
    sources = []
    for unit in units:
        logged = {name: j for j, name in enumerate(unit.logged)}
        rejected, dropped = [], []
        i = 1
        while f"rejected[{i}]" in logged or f"stamps_dropped[{i}]" in logged:
            if f"rejected[{i}]" in logged:
                rejected.append((i, logged[f"rejected[{i}]"], logged.get(f"rejected_g_pre[{i}]")))
            if f"stamps_dropped[{i}]" in logged:
                dropped.append((i, logged[f"stamps_dropped[{i}]"]))
            i += 1
        if "synchronized" in logged or rejected or dropped:
            sources.append(_HealthSource(unit, logged.get("synchronized"), rejected, dropped,
                                         _health_texts(unit, parameters.get(unit.name, []))))
    return sources


class _Plan:
    """The block buffer and the plan of the compiled loop (:mod:`.loop`)."""

    def __init__(self, setup: _Setup, writer: RunWriter, block_steps: int) -> None:
        self.setup = setup
        self.writer = writer
        self.B = block_steps
        self.units = [setup.units[n] for n in setup.order]
        views = setup.scenario.log.views
        connected_inputs = {(d, dv.name) for _, _, d, dv in setup.links}
        for unit in self.units:
            outs = [v for v in unit.md.modelVariables if v.causality == "output"]
            ins = [v for v in unit.md.modelVariables if v.causality == "input" and (unit.name, v.name) in connected_inputs]
            if setup.scenario.fmi == 3:
                self._groups3(unit, outs, ins)
            else:
                unit.out_real = [v.name for v in outs if v.type == "Real"]
                unit.out_int = [v.name for v in outs if v.type in ("Integer", "Enumeration")]
                unit.out_bool = [v.name for v in outs if v.type == "Boolean"]
                unit.in_real = [v.name for v in ins if v.type == "Real"]
                unit.in_int = [v.name for v in ins if v.type in ("Integer", "Enumeration")]
                unit.in_bool = [v.name for v in ins if v.type == "Boolean"]
            unit.logged = (unit.out_real + unit.in_real + unit.out_int + unit.out_bool + unit.in_int + unit.in_bool
                           + unit.out_clk_real + unit.out_clk_int + unit.in_clk_real + unit.in_clk_int)
            kept = setup.log_signals[unit.name] if setup.log_signals is not None else set(unit.logged)
            unit.log_columns = [j for j, name in enumerate(unit.logged) if name in kept]
            names = [unit.logged[j] for j in unit.log_columns]
            discrete = set(unit.out_int + unit.out_bool + unit.in_int + unit.in_bool + unit.out_clk_int + unit.in_clk_int)
            if names:
                writer.add_instance(unit.name, names, discrete=[n for n in names if n in discrete],
                                    view=views is None or unit.name in views)
        # one block for all instances, each its own columns: a row is one communication point
        widths = [len(unit.logged) for unit in self.units]
        self.block = np.zeros((block_steps, max(sum(widths), 1)))
        self._free: queue.SimpleQueue = queue.SimpleQueue()
        """Block buffers the log is done with (:meth:`flush`)."""
        col = 0
        for unit, width in zip(self.units, widths):
            unit.col0 = col
            col += width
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
        self.error_columns = [([est.col0 + j for j in e], [ref.col0 + j for j in r])
                              for _, ref, est, q_ref, u_ref, q_est, u_est in self.compare
                              for e, r in ((q_est, q_ref), (u_est, u_ref))]
        """The block columns of each estimate's q and u and of the measurement's, q then u by estimate: the
        groups of :func:`syncobs.native.column_distances` at each flush."""
        self.event_sources = _event_sources(self.units)
        if self.event_sources:
            writer.add_events_topic()
        self.health_sources = _health_sources(self.units, setup.parameters)
        if self.health_sources:
            writer.add_health_topic()
        self.block_start = 0
        self.loop_state = np.zeros(4, dtype=np.int64)
        self.step_time = 0.0
        self.loop_time = 0.0
        self.loop_log_time = 0.0
        self.table_data = None
        """The comparison table's collector (:class:`~.table_data.TableData`), given the rows of each flush on
        the log's writer thread (:meth:`_log`)."""
        self._bind()

    def _groups3(self, unit: _Unit, outs: list, ins: list) -> None:
        """An FMI 3.0 instance's exchanged outputs and connected inputs by type, the clocked ones apart; an output of
        a type the loop does not exchange is left out of the log with a warning, such an input is refused."""
        where = _name_of(self.setup.scenario)
        plain = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean"}
        left_out = sorted({v.name.split("[")[0] for v in outs if v.fmi3_type not in fmi3.EXCHANGED + ("Clock",)
                           or (v.clocks and v.fmi3_type == "Boolean")})
        if left_out:
            self.setup._warn(f"{unit.name}: {', '.join(left_out)} not logged: the loop exchanges the FMI 3.0 types "
                             f"{', '.join(fmi3.EXCHANGED)}")
        fmi3.check_clocks(where, unit.name, outs, ins, {sv.name for s, sv, _, _ in self.setup.links if s == unit.name})
        for v in ins:
            if v.fmi3_type not in fmi3.EXCHANGED:
                raise ScenarioError(f"{where}: {unit.name}.{v.name} is an FMI 3.0 {v.fmi3_type}: the loop connects "
                                    f"{', '.join(fmi3.EXCHANGED)}")
            if v.clocks and not self.setup.clock_sources.get((unit.name, v.name)):
                raise ScenarioError(f"{where}: {unit.name}.{v.name} is clocked: connect a clocked output to it")
        fmi3.check_whole_arrays(where, unit.name, ins)
        for prefix, group in (("out", outs), ("in", ins)):
            for kind, type3 in plain.items():
                attr = {"Real": "real", "Integer": "int", "Boolean": "bool"}[kind]
                setattr(unit, f"{prefix}_{attr}", [v.name for v in group if v.fmi3_type == type3 and not v.clocks])
                if kind != "Boolean":
                    setattr(unit, f"{prefix}_clk_{attr}", [v.name for v in group if v.fmi3_type == type3 and v.clocks])

    @property
    def rows(self) -> int:
        """Rows of the block filled since the last flush."""
        return int(self.loop_state[1])

    @property
    def k_done(self) -> int:
        """Communication steps done."""
        return int(self.loop_state[2])

    def _bind(self) -> None:
        """The plan of :mod:`.loop`: per instance its component, FMI function addresses,
        value references and block columns; the connections as block columns."""
        self.handles: list[int] = []
        self.vr_arrays: list[np.ndarray] = []
        # FMUs that call into Python take the GIL per call anyway: the loop keeps it for them
        self.hold_gil = any(u.md.generationTool.startswith("PythonFMU") for u in self.units)
        n_ibuf = 0
        cols = loop.columns()
        plan = np.zeros((len(self.units), len(cols)), dtype=np.int64)
        order = {u.name: i for i, u in enumerate(self.units)}
        moves: list[tuple[int, int, int]] = []
        for s, sv, d, dv in self.setup.links:
            src, dst = self.setup.units[s], self.setup.units[d]
            moves.append((order[s], src.col0 + src.logged.index(sv.name), dst.col0 + dst.logged.index(dv.name)))
        moves.sort(key=lambda m: m[0])
        for i, unit in enumerate(self.units):
            fmu = unit.fmu
            if unit.md.generationTool.startswith("PythonFMU"):
                # our own handle: released (dlclose) after fmi2FreeInstance, see release()
                self.handles.append(ctypes.PyDLL(fmu.dll._name)._handle)
            fns = [ctypes.cast(getattr(fmu.dll, name), ctypes.c_void_p).value if unit.md.fmiVersion == "2.0" else 0
                   for name in loop.CALL_NAMES]

            def vr(names, unit=unit):
                a = np.array([unit.variables[n].valueReference for n in names] or [0], dtype=np.uint32)
                self.vr_arrays.append(a)
                return a.ctypes.data

            n_or, n_ir = len(unit.out_real), len(unit.in_real)
            n_oi, n_ob, n_ii, n_ib = len(unit.out_int), len(unit.out_bool), len(unit.in_int), len(unit.in_bool)
            c = unit.col0
            ib_out, ib_in = n_ibuf, n_ibuf + n_oi + n_ob
            n_ibuf += n_oi + n_ob + n_ii + n_ib
            slopes = [(self.setup.units[src], rate, dv) for src, rate, dst, dv in self.setup.slopes if dst == unit.name]
            der = [np.array([dv.valueReference for _, _, dv in slopes] or [0], dtype=np.uint32),
                   np.array([u.col0 + u.logged.index(rate.name) for u, rate, _ in slopes] or [0], dtype=np.int64),
                   np.ones(max(len(slopes), 1), dtype=np.int32), np.zeros(max(len(slopes), 1))]
            self.vr_arrays += der
            first_move = next((j for j, m in enumerate(moves) if m[0] == i), len(moves))
            last_move = first_move + sum(1 for m in moves if m[0] == i)
            entries = {
                "component": int(fmu.component), "n_out_real": n_or, "vr_out_real": vr(unit.out_real),
                "col_out_real": c, "n_out_int": n_oi, "vr_out_int": vr(unit.out_int), "n_out_bool": n_ob,
                "vr_out_bool": vr(unit.out_bool), "ibuf_out": ib_out, "col_out_discrete": c + n_or + n_ir,
                "n_in_real": n_ir, "vr_in_real": vr(unit.in_real), "col_in_real": c + n_or,
                "n_in_int": n_ii, "vr_in_int": vr(unit.in_int), "n_in_bool": n_ib, "vr_in_bool": vr(unit.in_bool),
                "ibuf_in": ib_in, "col_in_discrete": c + n_or + n_ir + n_oi + n_ob,
                "moves_first": first_move, "moves_end": last_move, "n_in_der": len(slopes),
                "vr_in_der": der[0].ctypes.data, "col_in_der": der[1].ctypes.data, "order_in_der": der[2].ctypes.data,
                "buf_in_der": der[3].ctypes.data, **dict(zip(loop.CALL_NAMES, fns)),
            }
            for name, value in entries.items():
                plan[i, cols[name]] = value
        self.plan = plan
        self.ibuf = np.zeros(max(n_ibuf, 1), dtype=np.int32)
        self.moves = np.array([m[1:] for m in moves], dtype=np.int64).reshape(-1, 2)
        if self.setup.scenario.fmi == 3:
            self._bind3(order)
            self.ibuf = np.zeros(max(self._n_ibuf, 1), dtype=np.int32)

    def _bind3(self, order: dict[str, int]) -> None:
        """The plan's FMI 3.0 columns: the numbers of value references (an array is one), the Boolean bytes, the
        clocks, the clocked values' slots in :attr:`cbuf`, the clocked connections and the instances each clock
        reaches; the FMI 3.0 function addresses."""
        cols = loop.columns()
        plan = self.plan
        n_ibuf = int(max(self.ibuf.size, 1))
        slot, cbuf_start, cmoves, targets = 0, [], [], []
        where: dict[tuple[str, str], int] = {}
        for i, unit in enumerate(self.units):
            var = unit.variables

            def vrs(names):
                refs = list(dict.fromkeys(var[n].valueReference for n in names))
                a = np.array(refs or [0], dtype=np.uint32)
                self.vr_arrays.append(a)
                return len(refs), a.ctypes.data

            entries = {}
            for group in ("out_real", "out_int", "out_bool", "in_real", "in_int", "in_bool"):
                entries[f"nvr_{group}"], entries[f"vr_{group}"] = vrs(getattr(unit, group))
            bools = np.zeros(max(len(unit.out_bool), len(unit.in_bool), 1), dtype=np.uint8)
            self.vr_arrays.append(bools)
            out_clock = [v.valueReference for v in var.values() if v.causality == "output" and v.type == "Clock"]
            in_clock = [var[n].clocks[0] for n in unit.in_clk_real + unit.in_clk_int]
            clocked_out = unit.out_clk_real + unit.out_clk_int
            clocked_in = unit.in_clk_real + unit.in_clk_int
            entries.update(bbuf=bools.ctypes.data, clock=(out_clock or in_clock or [-1])[0],
                           cbuf_out=slot if out_clock else -1,
                           col_clk_out=unit.col0 + len(unit.logged) - len(clocked_out) - len(clocked_in),
                           ibuf_clk=n_ibuf)
            for name in clocked_out:
                where[(unit.name, name)] = slot
                cbuf_start.append(float(unit.clocked_start.get(name, 0.0)))
                slot += 1
            entries["cbuf_in"] = slot
            for name in clocked_in:
                where[(unit.name, name)] = slot
                cbuf_start.append(float(var[name].start) if var[name].start is not None else 0.0)
                slot += 1
            n_ibuf += max(len(unit.out_clk_int), len(unit.in_clk_int))
            for prefix, names_r, names_i in (("clk_out", unit.out_clk_real, unit.out_clk_int),
                                             ("clk_in", unit.in_clk_real, unit.in_clk_int)):
                entries[f"n_{prefix}_real"], entries[f"n_{prefix}_int"] = len(names_r), len(names_i)
                entries[f"nvr_{prefix}_real"], entries[f"vr_{prefix}_real"] = vrs(names_r)
                entries[f"nvr_{prefix}_int"], entries[f"vr_{prefix}_int"] = vrs(names_i)
            fmu = unit.fmu
            entries.update(zip(loop.CALL_NAMES3, (ctypes.cast(getattr(fmu.dll, name), ctypes.c_void_p).value
                                                  for name in loop.CALL_NAMES3)))
            for name, value in entries.items():
                plan[i, cols[name]] = value
        for i, unit in enumerate(self.units):
            mine = [(key, sv) for key, (s, sv) in self.setup.clock_sources.items() if s == unit.name]
            plan[i, cols["cmoves_first"]] = len(cmoves)
            cmoves += [(where[(unit.name, sv.name)], where[key]) for key, sv in mine]
            plan[i, cols["cmoves_end"]] = len(cmoves)
            plan[i, cols["targets_first"]] = len(targets)
            targets += sorted({order[d] for (d, _), _ in mine})
            plan[i, cols["targets_end"]] = len(targets)
        self._n_ibuf = n_ibuf
        self.cbuf = np.array(cbuf_start or [0.0])
        self.cmoves = np.array(cmoves or [(0, 0)], dtype=np.int64).reshape(-1, 2)
        self.targets = np.array(targets or [0], dtype=np.int64)
        self.flags = np.zeros(len(self.units), dtype=np.int32)
        self.times = np.zeros(len(self.units))

    def loop(self, n_steps: int, h: float, t0: float, progress, progress_every: int,
             check: Callable[[], None] = lambda: None) -> int:
        """Step the co-simulation in the compiled loop, flushing full blocks and reporting progress between
        calls; ``check`` (which may raise to stop the run) is called there too."""
        state = self.loop_state
        every = max(int(progress_every), 1)
        begun, logged = time.perf_counter(), self.writer.seconds
        try:
            self._run(state, n_steps, h, t0, progress, every, check)
        finally:
            self.loop_time = time.perf_counter() - begun
            self.loop_log_time = self.writer.seconds - logged
        if progress is not None:
            progress(self.k_done, n_steps)
        return self.k_done

    def _run(self, state, n_steps, h, t0, progress, every, check) -> None:
        while True:
            started = time.perf_counter()
            if self.setup.scenario.fmi == 3:
                status = loop.run_steps3(self.plan, self.block, self.ibuf, self.moves, state, n_steps, t0, h, every,
                                         self.cbuf, self.cmoves, self.targets, self.flags, self.times)
            else:
                status = loop.run_steps(self.plan, self.block, self.ibuf, self.moves, state, n_steps, t0, h, every,
                                        hold_gil=self.hold_gil)
            self.step_time += time.perf_counter() - started
            if status < 0:
                u, what = loop.failed_call(state)
                if what in ("fmi2DoStep", "fmi3DoStep"):
                    what += f" at t = {t0 + int(state[0]) * h!r} s"
                self._failed(self.units[u], what)
            if self.rows == self.B:
                self.flush()
            if status == 1:
                break
            check()
            if progress is not None and self.k_done % every == 0:
                progress(self.k_done, n_steps)

    def release(self) -> None:
        """Close our handles of the FMU libraries (after fmi2FreeInstance): a library that
        stays loaded until the interpreter exits runs pythonfmu's teardown too late."""
        for handle in self.handles:
            _ctypes.dlclose(handle)
        self.handles = []

    def _failed(self, unit: _Unit, what: str) -> None:
        messages = "; ".join(_fmu_messages(unit.name))
        raise CosimError(f"{unit.name}: {what} failed{': ' + messages if messages else ''}")

    def flush(self) -> None:
        """Log the rows gathered since the last flush: the error signals, events and health messages made
        here, the blocks and their views on the log's writer thread (:meth:`_log`), while the loop goes on in
        another block buffer."""
        if self.rows == 0:
            return
        n, block = self.rows, self.block
        rows = {unit.name: block[:n, unit.col0:unit.col0 + len(unit.logged)] for unit in self.units}
        norms = native.column_distances(block, n, self.error_columns)
        errors = [(est_name, norms[2 * i], norms[2 * i + 1]) for i, (est_name, *_) in enumerate(self.compare)]
        events = [(source, list(source.events(rows[source.unit.name]))) for source in self.event_sources]
        health = [(source, source.messages(rows[source.unit.name])) for source in self.health_sources]
        self.writer.defer(self._log, block, n, self.block_start, errors, events, health)
        try:
            self.block = self._free.get_nowait()
        except queue.Empty:
            self.block = np.zeros_like(block)
        self.block_start += n
        self.loop_state[1] = 0

    def _log(self, block: np.ndarray, n: int, block_start: int, errors, events, health) -> None:
        """On the log's writer thread: the first ``n`` rows of ``block`` (steps ``block_start …``) as blocks,
        then the error signals, events and health messages :meth:`flush` made of them; then the buffer is
        free again. The comparison table's columns are held here too (:attr:`table_data`), off the stepping
        thread."""
        try:
            if self.table_data is not None:
                self.table_data.add({unit.name: block[:n, unit.col0:unit.col0 + len(unit.logged)]
                                     for unit in self.units})
            for unit in self.units:
                rows = block[:n, unit.col0:unit.col0 + len(unit.logged)]
                if len(unit.log_columns) == len(unit.logged):
                    self.writer.write_block(unit.name, block_start, rows)
                elif unit.log_columns:
                    self.writer.write_block(unit.name, block_start, rows[:, unit.log_columns])
        finally:
            self._free.put(block)
        for est_name, e_q, e_u in errors:
            self.writer.write_errors(est_name, block_start, e_q, e_u)
        sc = self.setup.scenario
        for source, found in events:
            for k, g_pre, jumped in found:
                sample = block_start + k
                self.writer.write_event(sc.start + sample * sc.step, source.unit.name, source.kind, source.contact,
                                        g_pre, jumped, sample)
        for source, found in health:
            for k, kind, contact, synced, count, g_pre, reason in found:
                sample = block_start + k
                self.writer.write_health(sc.start + sample * sc.step, source.unit.name, kind, contact, sample,
                                         synced, count, g_pre, reason)
