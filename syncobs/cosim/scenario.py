"""Scenario files (TOML): which FMUs, their parameters, the connections, the time grid
and the output, validated on load with messages naming the file, the key and the fault.

::

    name = "paper_twin"
    model = "paper_2dof"         # or a model file (a [system] table), or a [model] table (below)
    native = false               # our FMUs in their native kind (C, no Python inside); or syncobs run --native
    fmi = 2                      # the FMI version the master runs: 2 (default) or 3 (FMI 3.0 FMUs, native kind)
    step = 5e-5                  # communication step, s (the data's native rate)
    start = 0.0
    stop = 130.0
    output = "runs/paper_twin.mcap"
    overwrite = true             # replace the outputs of an earlier run (files syncobs wrote; others need --force)
    connections = ["replay.F -> observer.F", "replay.chi -> observer.chi"]

    [model]                      # instead of model = "…": the preset with other arguments, once for all
    preset = "paper_2dof"        # instances of our FMUs and the twin's plant (or file = "…", or a
    g0 = 3e-3                    # [model.system] table of arrays)

    [measurement]                # optional
    source = "twin"              # or the path of a measurement CSV (docs/design.md §8) or MCAP, e.g. your lab data
    file = "runs/paper_twin_measurement.mcap"  # where the twin experiment writes it (.mcap or .csv)

    [measurement.twin]           # TwinExperiment settings (duration defaults to stop)
    seed = 0

    [instances.replay]
    fmu = "MeasurementReplay"    # one we build, or the path of an .fmu
    parameters = { file = "@measurement" }
    native = true                # optional: the native kind of our FMU (default: the top-level native)

    [compare]                    # optional: error topics of estimates against a measurement
    measurement = "replay"
    estimates = ["observer"]

    [log]                        # optional: what the log holds (default: every signal, every view)
    signals = ["observer.q", "replay.*"]  # instance.variable (a vector by its name), or instance.* for all
    views = ["observer"]         # instances with a /<instance>/view topic ([] for none)

``a.x -> b.y`` connects output x of instance a to input y of b; a name without
an index (``chi``) stands for all of ``chi[1] … chi[m]``. Relative paths are
taken from the scenario file's folder, except ``output`` and the twin's
``file``, which are taken from the working directory.
"""

from __future__ import annotations

import difflib
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .._checks import input_file, load_toml
from ..exceptions import OutputError, ScenarioError
from ..fmi.interface import FMUS
from ..model import VibroImpactSystem, load_system, paper_2dof
from ..outputs import check_name
from ..shipped import find_shipped, scenarios_dir

__all__ = ["Scenario", "Instance", "Connection", "Measurement", "LogSelection", "load_scenario", "ScenarioError",
           "MEASUREMENT_REF", "FMI_VERSIONS"]

FMI_VERSIONS = {2: "2.0", 3: "3.0"}
"""The scenario's ``fmi`` key: the FMI version the master runs (the modelDescription's fmiVersion)."""

MEASUREMENT_REF = "@measurement"
"""A string parameter value that stands for the scenario's measurement file."""

_TOP_KEYS = {"name", "description", "model", "step", "start", "stop", "output", "connections", "measurement",
             "instances", "compare", "block_steps", "view_rate", "native", "overwrite", "log", "fmi"}
_CONNECTION = re.compile(r"^\s*([A-Za-z_][\w]*)\.(\S+)\s*->\s*([A-Za-z_][\w]*)\.(\S+)\s*$")


@dataclass(frozen=True)
class Instance:
    """One FMU instance of a scenario; ``native`` (for our FMUs): the native kind instead of
    pythonfmu, None for the scenario's default."""

    name: str
    fmu: str
    parameters: dict[str, Any]
    native: bool | None = None


@dataclass(frozen=True)
class Connection:
    """``source.output -> target.input`` (names as written; vectors are expanded by the master)."""

    source: str
    output: str
    target: str
    input: str

    def __str__(self) -> str:
        return f"{self.source}.{self.output} -> {self.target}.{self.input}"


@dataclass(frozen=True)
class Measurement:
    """The measurement stage: a file to use, or one to generate with the twin experiment."""

    source: str
    file: Path
    twin: dict[str, Any]

    @property
    def generate(self) -> bool:
        return self.source == "twin"


@dataclass(frozen=True)
class LogSelection:
    """The ``[log]`` table: which signals go into the blocks and which instances get a view topic.

    ``signals`` holds ``(instance, variable)`` pairs as written (``variable`` a scalar's name, a
    vector's name for all its entries, or ``*`` for every signal of the instance), None for every
    signal; ``views`` the instances whose ``/<instance>/view`` topic is written, None for all. The
    variables are checked against the FMUs when the run starts (an instance logs its outputs and
    its connected inputs)."""

    signals: tuple[tuple[str, str], ...] | None = None
    views: tuple[str, ...] | None = None


@dataclass(frozen=True)
class Scenario:
    """A validated scenario (see the module docstring for the file format)."""

    path: Path | None
    name: str
    description: str
    model: str
    """Where the model comes from: ``paper_2dof``, ``paper_2dof(g0=…)``, or a model file's path."""
    system: VibroImpactSystem = field(compare=False, repr=False)
    """The model every instance of ours is built for (and the twin's plant)."""
    step: float
    start: float
    stop: float
    output: Path
    instances: dict[str, Instance]
    connections: list[Connection]
    measurement: Measurement | None = None
    compare: dict[str, Any] = field(default_factory=dict)
    block_steps: int = 1000
    view_rate: float = 1000.0
    text: str = ""
    """The scenario file as written (empty for a scenario made from a dict)."""
    doc: dict[str, Any] = field(default_factory=dict, repr=False, compare=False)
    """The parsed table the scenario was made from."""
    native: bool = False
    """Our FMUs in their native kind (C, no Python inside) unless an instance says otherwise."""
    overwrite: bool = False
    """Replace the outputs of an earlier run of this scenario (files syncobs wrote; others need --force)."""
    log: LogSelection = field(default_factory=LogSelection)
    """What the log holds (the ``[log]`` table; default: every signal and every view)."""
    fmi: int = 2
    """The FMI version of every FMU the master runs (:data:`FMI_VERSIONS`): with 3, our FMUs are the FMI 3.0 ones
    (native kind only), collisions go through their clocks in event mode (docs/cosim.md)."""

    @property
    def fmi_version(self) -> str:
        """``"2.0"`` or ``"3.0"``: the fmiVersion every FMU of the scenario must have."""
        return FMI_VERSIONS[self.fmi]

    @property
    def n_steps(self) -> int:
        """Communication steps from start to stop."""
        return int(round((self.stop - self.start) / self.step))

    def with_stop(self, stop: float) -> Scenario:
        """The same scenario ending at ``stop``."""
        _check_times(self.path, self.step, self.start, stop)
        return _replace(self, stop=float(stop))

    def with_output(self, output: str | Path) -> Scenario:
        return _replace(self, output=Path(output))

    def with_native(self, native: bool = True) -> Scenario:
        """The same scenario with every one of our FMUs in the native kind (or the pythonfmu kind)."""
        instances = {k: Instance(i.name, i.fmu, i.parameters, None) for k, i in self.instances.items()}
        return _replace(self, native=bool(native), instances=instances)

    def with_fmi(self, fmi: int) -> Scenario:
        """The same scenario run with the FMUs of another FMI version (:data:`FMI_VERSIONS`)."""
        if isinstance(fmi, bool) or not isinstance(fmi, int) or fmi not in FMI_VERSIONS:
            raise _err(self.path, "fmi", f"the FMI version the master runs: 2 or 3, got {fmi!r}")
        return _replace(self, fmi=fmi)

    def is_native(self, instance: str) -> bool:
        """Whether an instance of one of our FMUs runs its native kind."""
        own = self.instances[instance].native
        return self.native if own is None else own


def _replace(s: Scenario, **changes) -> Scenario:
    import dataclasses
    return dataclasses.replace(s, **changes)


def _err(path, key: str, what: str) -> ScenarioError:
    where = f"{path}" if path is not None else "scenario"
    return ScenarioError(f"{where}: {key}: {what}")


def _number(path, table: dict, key: str, default=None, where: str = "") -> float:
    label = f"{where}{key}"
    if key not in table:
        if default is None:
            raise _err(path, label, "missing")
        return float(default)
    value = table[key]
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise _err(path, label, f"must be a finite number, got {value!r}")
    return float(value)


def _check_times(path, step: float, start: float, stop: float) -> None:
    if step <= 0.0:
        raise _err(path, "step", f"must be > 0, got {step!r}")
    if stop <= start:
        raise _err(path, "stop", f"stop = {stop!r} is not after start = {start!r}")
    n = (stop - start) / step
    if abs(n - round(n)) > 1e-6 * max(1.0, n):
        raise _err(path, "stop", f"stop − start = {stop - start!r} s is not a whole number of steps of {step!r} s")


def _resolve(base: Path | None, value: str) -> Path:
    p = Path(value).expanduser()
    return p if p.is_absolute() or base is None else base / p


_PRESET_KEYS = ("g0", "m1", "m2", "k1", "k2", "k3", "c1", "c2", "mu1", "mu2", "restitution", "gravity")


def _model(path: Path | None, base: Path, value: Any) -> tuple[str, VibroImpactSystem]:
    """The ``model`` key: ``"paper_2dof"``, a model file, or a ``[model]`` table — ``preset =
    "paper_2dof"`` with any of its arguments (``g0 = 3e-3``), ``file = "…"``, or a ``[model.system]``
    table of arrays."""
    try:
        if isinstance(value, str):
            if value == "paper_2dof":
                return value, paper_2dof()
            file = _resolve(base, value)
            if not file.is_file():
                raise _err(path, "model", f"no such file {str(file)!r} (give 'paper_2dof', a TOML with a "
                                          "[system] table, or a [model] table)")
            return str(file), load_system(file)
        if not isinstance(value, dict):
            raise _err(path, "model", f"{value!r} is neither a name, a file nor a table")
        kinds = [k for k in ("preset", "file", "system") if k in value]
        if len(kinds) != 1:
            raise _err(path, "model", "give exactly one of preset = \"paper_2dof\" (with its arguments), "
                                      "file = \"…\" or a [model.system] table")
        kind, rest = kinds[0], {k: v for k, v in value.items() if k != kinds[0]}
        if kind == "preset":
            if value["preset"] != "paper_2dof":
                raise _err(path, "model.preset", f"{value['preset']!r}: the preset is paper_2dof")
            unknown = sorted(set(rest) - set(_PRESET_KEYS))
            if unknown:
                close = difflib.get_close_matches(unknown[0], _PRESET_KEYS, n=1)
                hint = f" (did you mean {close[0]!r}?)" if close else ""
                raise _err(path, f"model.{unknown[0]}", f"unknown argument of paper_2dof{hint}; known: "
                                                        f"{', '.join(_PRESET_KEYS)}")
            for key, v in rest.items():
                if isinstance(v, bool) or not isinstance(v, (int, float)):
                    raise _err(path, f"model.{key}", f"must be a number, got {v!r}")
            args = ", ".join(f"{k}={float(v)!r}" for k, v in rest.items())
            return f"paper_2dof({args})", paper_2dof(**{k: float(v) for k, v in rest.items()})
        if rest:
            raise _err(path, f"model.{sorted(rest)[0]}", f"unknown key beside {kind}")
        if kind == "file":
            return _model(path, base, str(value["file"]))
        return "[model.system]", VibroImpactSystem.from_table(value["system"], source=f"{path} [model.system]")
    except ValueError as exc:
        if isinstance(exc, ScenarioError):
            raise
        raise _err(path, "model", str(exc)) from None


def _log_selection(path, value: Any, instances: dict[str, Instance]) -> LogSelection:
    """The ``[log]`` table: ``signals`` as ``instance.variable`` strings, ``views`` as instance names."""
    if not isinstance(value, dict):
        raise _err(path, "log", "must be a table with signals and views")
    bad = sorted(set(value) - {"signals", "views"})
    if bad:
        raise _err(path, f"log.{bad[0]}", "unknown key; the log table has signals and views")

    def instance(key: str, name: Any) -> str:
        if name not in instances:
            close = difflib.get_close_matches(str(name), list(instances), n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise _err(path, key, f"unknown instance {name!r}{hint}; instances: {', '.join(instances)}")
        return name

    signals = views = None
    if "signals" in value:
        if not isinstance(value["signals"], list):
            raise _err(path, "log.signals", "must be a list of \"instance.variable\" strings")
        pairs = []
        for i, item in enumerate(value["signals"]):
            key = f"log.signals[{i}]"
            if not isinstance(item, str) or "." not in item:
                raise _err(path, key, f"{item!r} is not of the form \"instance.variable\" (or \"instance.*\")")
            name, variable = item.split(".", 1)
            pairs.append((instance(key, name), variable.strip()))
        signals = tuple(pairs)
    if "views" in value:
        if not isinstance(value["views"], list):
            raise _err(path, "log.views", "must be a list of instance names")
        views = tuple(instance(f"log.views[{i}]", name) for i, name in enumerate(value["views"]))
    return LogSelection(signals, views)


def parse_scenario(doc: dict[str, Any], path: Path | None = None, text: str = "") -> Scenario:
    """Validate a scenario document (the parsed TOML)."""
    base = path.parent if path is not None else None
    unknown = sorted(set(doc) - _TOP_KEYS)
    if unknown:
        close = difflib.get_close_matches(unknown[0], _TOP_KEYS, n=1)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise _err(path, unknown[0], f"unknown key{hint}; known keys: {', '.join(sorted(_TOP_KEYS))}")
    name = doc.get("name", path.stem if path is not None else "scenario")
    try:
        check_name(name, "name")
    except OutputError as exc:
        raise _err(path, "name", str(exc)) from None
    step = _number(path, doc, "step")
    start = _number(path, doc, "start", 0.0)
    stop = _number(path, doc, "stop")
    _check_times(path, step, start, stop)
    model, system = _model(path, base, doc.get("model", "paper_2dof"))

    instances_doc = doc.get("instances")
    if not isinstance(instances_doc, dict) or not instances_doc:
        raise _err(path, "instances", "missing: at least one [instances.<name>] table with an fmu")
    instances = {}
    for iname, table in instances_doc.items():
        where = f"instances.{iname}"
        if not re.fullmatch(r"[A-Za-z_]\w*", iname):
            raise _err(path, where, "instance names are letters, digits and _")
        if not isinstance(table, dict):
            raise _err(path, where, "must be a table")
        bad = sorted(set(table) - {"fmu", "parameters", "native"})
        if bad:
            raise _err(path, f"{where}.{bad[0]}", "unknown key; an instance has fmu, parameters and native")
        if "native" in table and not isinstance(table["native"], bool):
            raise _err(path, f"{where}.native", f"must be true or false, got {table['native']!r}")
        if "fmu" not in table:
            raise _err(path, f"{where}.fmu", "missing")
        fmu = str(table["fmu"])
        if fmu not in FMUS:
            candidate = _resolve(base, fmu)
            if candidate.suffix != ".fmu" or not candidate.is_file():
                raise _err(path, f"{where}.fmu", f"unknown FMU {fmu!r}: give one of {', '.join(FMUS)} "
                                                 "or the path of an existing .fmu file")
            fmu = str(candidate)
        params = table.get("parameters", {})
        if not isinstance(params, dict):
            raise _err(path, f"{where}.parameters", "must be a table of name = value")
        instances[iname] = Instance(iname, fmu, dict(params), table.get("native"))

    connections = []
    raw = doc.get("connections", [])
    if not isinstance(raw, list):
        raise _err(path, "connections", "must be a list of \"a.x -> b.y\" strings")
    for i, text_c in enumerate(raw):
        m = _CONNECTION.match(str(text_c))
        if not m:
            raise _err(path, f"connections[{i}]", f"{text_c!r} is not of the form \"a.x -> b.y\"")
        c = Connection(*m.groups())
        for inst in (c.source, c.target):
            if inst not in instances:
                raise _err(path, f"connections[{i}]", f"{str(c)!r}: unknown instance {inst!r} "
                                                      f"(instances: {', '.join(instances)})")
        connections.append(c)

    measurement = None
    if "measurement" in doc:
        mdoc = doc["measurement"]
        if not isinstance(mdoc, dict):
            raise _err(path, "measurement", "must be a table")
        bad = sorted(set(mdoc) - {"source", "file", "twin"})
        if bad:
            raise _err(path, f"measurement.{bad[0]}", "unknown key; the measurement table has source, file, twin")
        source = str(mdoc.get("source", "twin"))
        twin = dict(mdoc.get("twin", {}))
        if source == "twin":
            file = Path(str(mdoc.get("file", f"runs/{name}_measurement.mcap")))
        else:
            file = _resolve(base, source)
            try:
                input_file(file, "measurement file", ScenarioError)
            except ScenarioError as exc:
                raise _err(path, "measurement.source", f"{exc} (or give \"twin\")") from None
        measurement = Measurement(source=source, file=file, twin=twin)

    compare = dict(doc.get("compare", {}))
    if compare:
        if compare.get("measurement") not in instances:
            raise _err(path, "compare.measurement", f"{compare.get('measurement')!r} is not an instance")
        for est in compare.get("estimates", []):
            if est not in instances:
                raise _err(path, "compare.estimates", f"{est!r} is not an instance")

    block_steps = int(doc.get("block_steps", 1000))
    if block_steps < 1:
        raise _err(path, "block_steps", f"must be ≥ 1, got {block_steps}")
    view_rate = _number(path, doc, "view_rate", 1000.0)
    if view_rate <= 0:
        raise _err(path, "view_rate", f"must be > 0, got {view_rate}")
    log = _log_selection(path, doc["log"], instances) if "log" in doc else LogSelection()
    native, overwrite = doc.get("native", False), doc.get("overwrite", False)
    for key, value in (("native", native), ("overwrite", overwrite)):
        if not isinstance(value, bool):
            raise _err(path, key, f"must be true or false, got {value!r}")
    fmi = doc.get("fmi", 2)
    if isinstance(fmi, bool) or not isinstance(fmi, int) or fmi not in FMI_VERSIONS:
        raise _err(path, "fmi", f"the FMI version the master runs: 2 or 3, got {fmi!r}")
    if fmi == 3:
        pythonfmu = [i.name for i in instances.values()
                     if i.fmu in FMUS and not (native if i.native is None else i.native)]
        if pythonfmu:
            raise _err(path, f"instances.{pythonfmu[0]}.fmu", "fmi = 3: our FMI 3.0 FMUs are of the native kind "
                       "only; set native = true (top level or the instance's)")
    return Scenario(
        path=path, name=name, description=str(doc.get("description", "")), model=model, system=system,
        step=step, start=start,
        stop=stop, output=Path(str(doc.get("output", f"runs/{name}.mcap"))), instances=instances,
        connections=connections, measurement=measurement, compare=compare, block_steps=block_steps,
        view_rate=view_rate, text=text, doc=doc, native=native, overwrite=overwrite, log=log, fmi=fmi,
    )


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario file; a bare name (``sync_demo``) is looked up in the shipped scenarios."""
    p = find_shipped(path, scenarios_dir())
    if not p.exists():
        raise ScenarioError(f"{p}: no such scenario file (shipped: {', '.join(shipped_scenarios())})")
    doc, text = load_toml(p, "scenario file", ScenarioError)
    return parse_scenario(doc, p, text)


def shipped_scenarios() -> list[str]:
    """Names of the shipped scenarios (:func:`syncobs.shipped.scenarios_dir`)."""
    return sorted(p.stem for p in scenarios_dir().glob("*.toml"))
