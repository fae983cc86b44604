"""Robustness studies: Monte Carlo and grids over the twin experiment (``syncobs sweep``).

A sweep file (TOML)::

    name = "stiffness_mismatch"
    samples = 200
    seed = 1

    [base]                       # TwinExperiment settings of every sample
    duration = 10.0
    rate = 20000.0
    jumps = ["K", "none"]
    excitation = "fixed"         # one record's excitation (seed) for all; "per_sample": seed + i

    [parameters]                 # what varies: a distribution or a grid per parameter
    "mismatch.stiffness" = { uniform = [0.9, 1.1] }
    "sensors.chi_delay" = { grid = [0.0, 5e-5, 1e-4] }

Distributions: ``uniform = [a, b]``, ``loguniform = [a, b]``, ``normal = [mean, sd]``,
``choice = [v1, v2, …]``; ``grid = [v1, …]`` values are laid out full-factorially
over the sample index (then repeated). Sample i draws from
``default_rng([seed, i])``: the same seed gives the same samples whatever the
order or the number of workers.

Each sample runs the twin experiment (offline engine, or the FMU co-simulation
with ``fmu = true``) and records, for every observer variant and the open-loop
simulation, the paper measure and the peaking-free measure. Rows stream to a
CSV file as samples finish (a sample whose draw the experiment refuses goes to
``<results>_failures.csv`` beside it, with its values and the reason); ``resume``
skips the samples already there, after checking that the sweep is the same one
(``<results>_fingerprint.json``: the sweep's definition, seed and samples, and the
code version) and dropping a last row that a kill cut short. Ctrl-C or SIGTERM stops
the workers at once and keeps every finished row.
"""

from __future__ import annotations

import csv
import difflib
import functools
import json
import math
import os
import signal
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np

from ._checks import load_toml
from .exceptions import OutputError, ScenarioError
from .draws import sample_values
from .interrupts import signals_interrupt
from .model import PAPER_G0
from .outputs import check_name, is_ours, output_lock, save_figure, write_text
from .shipped import find_shipped, sweeps_dir

__all__ = ["Sweep", "load_sweep", "parse_sweep", "sample_values", "run_sample", "sample_row", "run_sweep", "read_results",
           "read_failures", "failures_path", "fingerprint_path", "summarize_results", "fingerprint",
           "SWEEP_PARAMETERS", "SweepError", "twin_draws", "draw_statistics", "draws_table"]


class SweepError(ScenarioError):
    """A sweep file that cannot be run; the message names the file and the key."""


SWEEP_PARAMETERS = {
    "mismatch.mass": "factor on M of the real plant",
    "mismatch.damping": "factor on C",
    "mismatch.stiffness": "factor on K",
    "mismatch.coupling_stiffness": "extra factor on the off-diagonal entries of K",
    "mismatch.friction": "factor on μ",
    "mismatch.restitution": "factor on ε",
    "mismatch.stop_offset": "offset of the stop, m",
    "sensors.noise_q": "position noise, m",
    "sensors.noise_u": "velocity noise, m/s",
    "sensors.noise_F": "force noise, N",
    "sensors.chi_delay": "χ detection delay, s",
    "sensors.chi_jitter": "χ detection jitter, s",
    "sensors.force_gain_error": "relative force gain error",
    "sensors.force_highpass_inverse": "cut-off assumed when inverting the DAQ high-pass, Hz",
    "twin.rate": "sampling rate of the DAQ, Hz",
}
"""What a sweep can vary (the keys of its [parameters] table)."""

_BASE_KEYS = {"duration", "rate", "seed", "jumps", "contact_stiffness", "g0", "collision_inputs", "adaptive",
              "excitation"}
MAX_SAMPLES = 10_000_000
"""The most samples a sweep may have (its bookkeeping holds the sample indices in memory)."""
EXCITATIONS = ("fixed", "per_sample")
"""``base.excitation``: every sample under the excitation of ``base.seed``, or sample i under ``seed + i``."""
_DISTRIBUTIONS = {"uniform", "loguniform", "normal", "choice", "grid"}


@dataclass(frozen=True)
class Sweep:
    """A validated sweep (see the module docstring)."""

    name: str
    samples: int
    seed: int
    base: dict[str, Any]
    parameters: dict[str, dict[str, list]]
    fmu: bool = False
    path: Path | None = None

    def as_dict(self) -> dict[str, Any]:
        """Plain data for worker processes."""
        return {"name": self.name, "samples": self.samples, "seed": self.seed, "base": self.base,
                "parameters": self.parameters, "fmu": self.fmu}

    @property
    def jumps(self) -> list[str]:
        return list(self.base.get("jumps", ["K", "none"]))


def _err(path, key, what) -> SweepError:
    return SweepError(f"{path if path is not None else 'sweep'}: {key}: {what}")


def parse_sweep(doc: dict[str, Any], path: Path | None = None) -> Sweep:
    """Validate a sweep document."""
    known = {"name", "samples", "seed", "base", "parameters", "fmu"}
    for key in doc:
        if key not in known:
            raise _err(path, key, f"unknown key; known: {', '.join(sorted(known))}")
    samples = doc.get("samples")
    if isinstance(samples, bool) or not isinstance(samples, int) or not 1 <= samples <= MAX_SAMPLES:
        raise _err(path, "samples", f"must be a whole number from 1 to {MAX_SAMPLES:_}, got {samples!r}")
    seed = doc.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise _err(path, "seed", f"must be a whole number ≥ 0, got {seed!r}")
    base = dict(doc.get("base", {}))
    for key in base:
        if key not in _BASE_KEYS:
            raise _err(path, f"base.{key}", f"unknown key; known: {', '.join(sorted(_BASE_KEYS))}")
    for key in ("duration", "rate"):
        if key in base and not (isinstance(base[key], (int, float)) and base[key] > 0):
            raise _err(path, f"base.{key}", f"must be > 0, got {base[key]!r}")
    jumps = base.get("jumps", ["K", "none"])
    if not jumps or any(j not in ("K", "M", "none") for j in jumps):
        raise _err(path, "base.jumps", f"must name observer variants among K, M, none, got {jumps!r}")
    inputs = base.get("collision_inputs", ["level"])
    if not isinstance(inputs, list) or not inputs or any(ci not in ("level", "counter", "time") for ci in inputs):
        raise _err(path, "base.collision_inputs", f"must list collision inputs among level, counter, time, "
                                                  f"got {inputs!r}")
    if not isinstance(base.get("adaptive", False), bool):
        raise _err(path, "base.adaptive", f"must be true or false, got {base['adaptive']!r}")
    if base.get("excitation", "fixed") not in EXCITATIONS:
        raise _err(path, "base.excitation", f"must be one of {', '.join(EXCITATIONS)}, got {base['excitation']!r}")
    params = doc.get("parameters", {})
    if not isinstance(params, dict) or not params:
        raise _err(path, "parameters", "give at least one parameter to vary")
    checked = {}
    for name, spec in params.items():
        key = f"parameters.{name}"
        if name not in SWEEP_PARAMETERS:
            close = difflib.get_close_matches(name, SWEEP_PARAMETERS, n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise _err(path, key, f"unknown parameter{hint}; known: {', '.join(sorted(SWEEP_PARAMETERS))}")
        if not isinstance(spec, dict) or len(spec) != 1 or next(iter(spec)) not in _DISTRIBUTIONS:
            raise _err(path, key, f"give one of {', '.join(sorted(_DISTRIBUTIONS))}, e.g. {{ uniform = [0.9, 1.1] }}")
        kind, values = next(iter(spec.items()))
        if not isinstance(values, list) or not values or not all(
                isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in values):
            raise _err(path, key, f"{kind} needs a non-empty list of finite numbers, got {values!r}")
        if kind in ("uniform", "loguniform", "normal") and len(values) != 2:
            raise _err(path, key, f"{kind} needs two numbers, got {values!r}")
        if kind in ("uniform", "loguniform") and not values[0] < values[1]:
            raise _err(path, key, f"empty range {values!r}: the low end must be below the high end")
        if kind == "loguniform" and values[0] <= 0:
            raise _err(path, key, f"loguniform needs a positive range, got {values!r}")
        if kind == "normal" and values[1] < 0:
            raise _err(path, key, f"normal needs a standard deviation ≥ 0, got {values[1]!r}")
        checked[name] = {kind: [float(v) for v in values]}
    fmu = doc.get("fmu", False)
    if not isinstance(fmu, bool):
        raise _err(path, "fmu", f"must be true or false, got {fmu!r}")
    name = doc.get("name", path.stem if path else "sweep")
    try:
        check_name(name, "name")
    except OutputError as exc:
        raise _err(path, "name", str(exc)) from None
    return Sweep(name=name, samples=samples, seed=seed, base=base, parameters=checked, fmu=fmu, path=path)


def load_sweep(path: str | Path) -> Sweep:
    """Read and validate a sweep file; a bare name (``stiffness_mismatch``) is looked up in the shipped sweeps."""
    path = find_shipped(path, sweeps_dir())
    if not path.exists():
        shipped = ", ".join(sorted(p.stem for p in sweeps_dir().glob("*.toml")))
        raise SweepError(f"{path}: no such sweep file (shipped: {shipped})")
    doc, _ = load_toml(path, "sweep file", SweepError)
    return parse_sweep(doc, path)


@functools.lru_cache(maxsize=1)
def _defaults() -> tuple[dict[str, float], dict[str, Any]]:
    """The mismatch and the sensors of what a sample does not vary: the default twin's real system (draw 0
    of the identification uncertainty, its force gain error in the sensors')."""
    from .twin import TwinExperiment, drawn_system

    drawn, gain = drawn_system(0)
    defaults = TwinExperiment().sensors
    sensors = {f: getattr(defaults, f) for f in defaults.__dataclass_fields__}
    sensors["force_gain_error"] = gain
    return {f: getattr(drawn, f) for f in drawn.__dataclass_fields__}, sensors


@functools.lru_cache(maxsize=4)
def _model(g0: float):
    """The paper preset with stop offset ``g0`` (immutable: shared by the samples)."""
    from .model import paper_2dof

    return paper_2dof(g0=g0)


def _experiment(sweep: dict[str, Any], i: int, values: dict[str, float]):
    from .mechanics import CONTACT_STIFFNESS
    from .twin import Mismatch, SensorModel, TwinExperiment

    base = sweep["base"]
    mismatch, sensors = (dict(d) for d in _defaults())
    mismatch.update({k.split(".", 1)[1]: v for k, v in values.items() if k.startswith("mismatch.")})
    sensors.update({k.split(".", 1)[1]: v for k, v in values.items() if k.startswith("sensors.")})
    sensors["seed"] = int(np.random.default_rng([sweep["seed"], i, 1]).integers(2**31))
    seed = int(base.get("seed", 0)) + (i if base.get("excitation", "fixed") == "per_sample" else 0)
    return TwinExperiment(model=_model(float(base.get("g0", PAPER_G0))), duration=float(base.get("duration", 10.0)),
                          rate=float(values.get("twin.rate", base.get("rate", 20e3))), seed=seed,
                          mismatch=Mismatch(**mismatch), sensors=SensorModel(**sensors),
                          contact_stiffness=float(base.get("contact_stiffness", CONTACT_STIFFNESS)),
                          jumps=tuple(base.get("jumps", ["K", "none"])),
                          collision_input=tuple(base.get("collision_inputs", ["level"])),
                          adaptive=bool(base.get("adaptive", False)))


_REAL_MOTIONS: dict[str, Any] = {}
"""This process's latest real motion (:meth:`~syncobs.twin.TwinExperiment.real_motion`), by what it is made
of (:func:`_real_key`): the samples of a sweep that varies only the sensors share it."""


def _real_key(sweep: dict[str, Any], exp) -> tuple:
    """What the real motion of a sample's experiment (:func:`_experiment`) is made of: the model (its stop
    offset g0), the mismatch, the contact stiffness, the duration, the rate and the excitation's seed; and what
    of it is recorded (all for the FMU co-simulation, the onsets for a collision input other than the level)."""
    return (float(sweep["base"].get("g0", PAPER_G0)), exp.mismatch, exp.unmodelled, exp.contact_stiffness,
            exp.duration, exp.rate, exp.seed, bool(sweep.get("fmu")), exp.collision_inputs)


def _real_motion(sweep: dict[str, Any], exp):
    """The real motion of a sample's experiment, computed once for a run of samples that share it (its arrays
    read-only); the FMU co-simulation's with all its records (its measurement file has every channel)."""
    key = repr(_real_key(sweep, exp))  # repr: floats told apart bit for bit (-0.0 from 0.0)
    real = _REAL_MOTIONS.get(key)
    if real is None:
        real = exp.real_motion(records=bool(sweep.get("fmu")))
        for value in vars(real).values():
            if isinstance(value, np.ndarray):
                value.setflags(write=False)
        _REAL_MOTIONS.clear()
        _REAL_MOTIONS[key] = real
    return real


def run_sample(sweep: dict[str, Any], i: int, threads: int | None = None) -> dict[str, Any]:
    """Run sample ``i``: a row with the sample's parameters and every estimate's measures; for a draw the
    experiment refuses (a negative factor from a normal distribution, …) a row with ``error`` instead.
    ``threads``: how many of the sample's estimates run side by side (default: one per core; 1 in a pool's
    worker or a Dask task, where the samples fill the cores)."""
    values = sample_values(sweep, i)
    try:
        exp = _experiment(sweep, i, values)
    except ValueError as exc:
        return {"sample": i, **values, "error": f"{type(exc).__name__}: {exc}"}
    real = _real_motion(sweep, exp)
    if sweep.get("fmu"):
        return sample_row(i, values, _run_sample_fmu(exp, real))
    return sample_row(i, values, exp.summaries(real=real, threads=threads))


def sample_row(i: int, values: dict[str, float], summaries: dict) -> dict[str, Any]:
    """A sample's row: its index, its parameter values, and the e_q, e_u and peaking-free measure of each
    estimate (``observer (K, counter)`` → columns ``observer_K_counter.e_q`` …)."""
    row: dict[str, Any] = {"sample": i, **values}
    for label, s in summaries.items():
        key = label.replace("observer (", "observer_").replace(", ", "_").replace(")", "")
        row.update({f"{key}.e_q": s.e_q, f"{key}.e_u": s.e_u, f"{key}.e_pf": s.e_pf})
    return row


def _run_sample_fmu(exp, real) -> dict:
    """The same twin experiment through the FMU co-simulation (replay → observers, simulation)."""
    import tempfile

    from .cosim import run_scenario
    from .cosim.scenario import parse_scenario
    from .mcaplog import read_run
    from .measurement import write_measurement
    from .report.table import TABLE_VECTORS, run_summaries

    with tempfile.TemporaryDirectory(prefix="syncobs_sweep_") as tmp:
        _, meas = exp.measure(real)
        data = Path(tmp) / "measurement.mcap"
        write_measurement(meas, data)
        instances = {"replay": {"fmu": "MeasurementReplay", "parameters": {"file": str(data)}},
                     "simulation": {"fmu": "ImpactPlant", "parameters": {"contact": "rigid"}}}
        connections = ["replay.F -> simulation.F", "replay.F_rate -> simulation.F_rate"]
        estimates = []
        several = len(exp.collision_inputs) > 1
        for ci in exp.collision_inputs:
            for jump in exp.jumps:
                name = f"observer_{jump}_{ci}" if several else f"observer_{jump}"
                instances[name] = {"fmu": "SyncObserver", "parameters": {"jump": jump}}
                connections += [f"replay.F -> {name}.F", f"replay.F_rate -> {name}.F_rate",
                                f"replay.chi -> {name}.chi"]
                if ci != "level":
                    connections.append(f"replay.collisions -> {name}.collisions")
                if ci == "time":
                    connections.append(f"replay.t_collision -> {name}.t_collision")
                estimates.append(name)
        doc = {"name": "sweep_sample", "native": True, "step": exp.h, "stop": exp.duration, "output": str(Path(tmp) / "run.mcap"),
               "instances": instances, "connections": connections,
               "compare": {"measurement": "replay", "estimates": estimates + ["simulation"]}}
        result = run_scenario(parse_scenario(doc))
        if not result.ok:
            raise RuntimeError(f"co-simulation {result.ended}: {result.reason}")
        summaries = run_summaries(read_run(Path(tmp) / "run.mcap", vectors=TABLE_VECTORS))
    return {(f"observer ({k.split('_', 1)[1].replace('_', ', ')})" if k.startswith("observer_") else k): v
            for k, v in summaries.items()}


def _worker(payload: tuple[dict[str, Any], int]) -> dict[str, Any]:
    """A sample in a local pool's worker: its estimates one after the other (the workers fill the cores)."""
    return run_sample(*payload, threads=1)


def _worker_start() -> None:
    """Workers leave Ctrl-C to the parent, which stops them."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def fingerprint(sweep: Sweep) -> dict[str, Any]:
    """What decides a sweep's results: its definition (samples, seed, base, parameters, fmu) and the code."""
    from . import __version__
    from .native.build import source_hash
    return {**sweep.as_dict(), "code": f"syncobs {__version__}, core {source_hash()[:16]}"}


def _changes(old: dict[str, Any], new: dict[str, Any]) -> list[str]:
    return [f"{key}: {json.dumps(old.get(key))} → {json.dumps(new.get(key))}"
            for key in sorted(set(old) | set(new)) if old.get(key) != new.get(key)]


def read_results(path: str | Path, *, repair: bool = False) -> list[dict[str, Any]]:
    """The rows of a results CSV (numbers as floats, ``sample`` as int), sorted by sample.

    A last row cut short (a sweep killed while writing it: no end of line, or too few fields) is left out;
    with ``repair`` it is also removed from the file (cut at the byte where it starts), so that the sample
    runs again and appended rows start on a line of their own.

    Raises
    ------
    SweepError
        A row before the last one that is not a row of the header's fields (the file was edited or mixed):
        naming its line.
    """
    path = Path(path)
    if not path.is_file():
        return []
    data = path.read_bytes()
    lines = data.splitlines(keepends=True)
    if not lines or not lines[0].endswith(b"\n"):
        if repair and data:
            with path.open("r+b") as fh:
                fh.truncate(0)
        return []
    header = next(csv.reader([lines[0].decode("utf-8", "replace")]))
    rows, good = [], len(lines[0])
    for number, line in enumerate(lines[1:], start=2):
        fields = next(csv.reader([line.decode("utf-8", "replace")]), [])
        try:
            if not line.endswith(b"\n") or len(fields) != len(header):
                raise ValueError(f"{len(fields)} fields where the header has {len(header)}")
            row = {k: (int(v) if k == "sample" else float(v)) for k, v in zip(header, fields)}
        except ValueError as exc:
            if number == len(lines):
                break  # the last row, cut short: dropped
            raise SweepError(f"{path}, line {number}: not a row of this sweep ({exc}); refusing to use or repair "
                             "the file (move it away, or pass --force to start over)") from None
        rows.append(row)
        good += len(line)
    if repair and good < len(data):
        with path.open("r+b") as fh:
            fh.truncate(good)
    return sorted(rows, key=lambda r: r["sample"])


def failures_path(results: str | Path) -> Path:
    """Where the failed samples of the results CSV ``results`` go: ``<stem>_failures.csv`` beside it."""
    results = Path(results)
    return results.with_name(f"{results.stem}_failures.csv")


def fingerprint_path(results: str | Path) -> Path:
    """Where the fingerprint of the results CSV ``results`` goes: ``<stem>_fingerprint.json`` beside it."""
    results = Path(results)
    return results.with_name(f"{results.stem}_fingerprint.json")


def read_failures(path: str | Path) -> list[dict[str, Any]]:
    """The samples whose draws the experiment refused (:func:`failures_path`): sample, values and error."""
    path = Path(path)
    if not path.is_file():
        return []
    with path.open(newline="", encoding="utf-8") as fh:
        return [dict(row, sample=int(row["sample"])) for row in csv.DictReader(fh) if row.get("error")]


@dataclass
class _Sink:
    """Appends rows to a CSV as they come, header first, each row whole (flushed to disk)."""

    path: Path
    columns: list[str] | None = None
    done: set[int] = field(default_factory=set)

    def write(self, row: dict[str, Any]) -> None:
        new = not self.path.exists() or self.path.stat().st_size == 0
        if self.columns is None:
            self.columns = list(row)
        with self.path.open("a", newline="", encoding="utf-8") as fh:
            w = csv.DictWriter(fh, fieldnames=self.columns)
            if new:
                w.writeheader()
            w.writerow({k: repr(float(v)) if isinstance(v, float) else v for k, v in row.items()})
            fh.flush()
            os.fsync(fh.fileno())
        self.done.add(int(row["sample"]))


def run_sweep(sweep: Sweep, results: str | Path, *, workers: int | None = None, scheduler: str | None = None,
              resume: bool = False, force: bool = False,
              progress: Callable[[int, int], None] | None = None) -> list[dict[str, Any]]:
    """Run every sample not yet in ``results`` (a CSV), streaming rows as they finish.

    Parameters
    ----------
    workers : int, optional
        Local processes (default: all cores; 1 runs in this process).
    scheduler : str, optional
        Address of a dask.distributed scheduler (e.g. ``tcp://host:8786``), or a
        ``distributed.Client`` / ``LocalCluster`` object.
    resume : bool
        Keep the rows already in ``results`` (and the failures beside it) and run only the missing
        samples, if the sweep's fingerprint is the one they were made with; without it (or ``force``)
        an existing file is an error.
    force : bool
        Start over: remove the results of an earlier run of a sweep first.

    Returns
    -------
    list of dict
        All rows, sorted by sample (the failed samples are in :func:`failures_path`).

    Raises
    ------
    SweepError
        Results of another sweep, or results without ``resume``.
    OutputBusyError
        Another process is running a sweep into ``results`` (the message names its pid).
    KeyboardInterrupt
        Ctrl-C or SIGTERM: the workers are stopped, every finished row is kept.
    """
    results = Path(results)
    if resume and force:
        raise SweepError("resume and force exclude each other: keep the rows, or start over")
    results.parent.mkdir(parents=True, exist_ok=True)
    with output_lock([results], what="the sweep's results"):
        return _run_sweep(sweep, results, workers, scheduler, resume, force, progress)


def _run_sweep(sweep: Sweep, results: Path, workers: int | None, scheduler, resume: bool, force: bool,
               progress: Callable[[int, int], None] | None) -> list[dict[str, Any]]:
    """:func:`run_sweep` while it holds the lock of its results."""
    sides = (results, failures_path(results), fingerprint_path(results))
    for path in sides:
        if path.is_dir():
            raise SweepError(f"{path} is a folder")
        if path.exists() and path.stat().st_size and not is_ours(path):
            raise SweepError(f"{path}: not a file of a syncobs sweep; refusing to touch it")
    if force:
        for path in sides:
            path.unlink(missing_ok=True)
    existing = read_results(results, repair=resume)
    failed = read_failures(failures_path(results))
    if (existing or failed) and not resume:
        raise SweepError(f"{results}: exists with {len(existing)} samples and {len(failed)} failed; pass resume "
                         "(--resume) to run the missing ones, or force (--force) to start over")
    stamp, stamp_path = fingerprint(sweep), fingerprint_path(results)
    if resume and (existing or failed):
        if not stamp_path.is_file():
            raise SweepError(f"{results}: no {stamp_path.name} beside it: not results of this sweep to resume")
        changed = _changes(json.loads(stamp_path.read_text(encoding="utf-8")), stamp)
        if changed:
            raise SweepError(f"{results}: made by another sweep; resuming would mix experiments. What changed: "
                             + "; ".join(changed))
    write_text(stamp_path, json.dumps(stamp, indent=1) + "\n")
    sink = _Sink(results, columns=list(existing[0]) if existing else None, done={r["sample"] for r in existing})
    failures = _Sink(failures_path(results), done={r["sample"] for r in failed})
    todo = [i for i in range(sweep.samples) if i not in sink.done and i not in failures.done]
    plain = sweep.as_dict()
    total = sweep.samples

    def take(row: dict[str, Any]) -> None:
        (failures if "error" in row else sink).write(row)
        if progress:
            progress(len(sink.done) + len(failures.done), total)

    if progress:
        progress(len(sink.done) + len(failures.done), total)
    with signals_interrupt():
        if scheduler is not None:
            _run_dask(scheduler, plain, todo, take)
        elif (workers or os.cpu_count() or 1) == 1:
            try:
                for i in todo:
                    take(run_sample(plain, i))
            finally:
                _REAL_MOTIONS.clear()  # not kept in this process after its sweep
        else:
            _run_pool(workers or os.cpu_count() or 1, plain, todo, take)
    return read_results(results)


WORKER_ENVIRONMENT = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1",
                      "MALLOC_MMAP_THRESHOLD_": str(32 << 20), "MALLOC_TRIM_THRESHOLD_": str(256 << 20)}
"""The environment of a local pool's workers. One BLAS/OpenMP thread each, since the workers already fill the
cores (numpy's and scipy's OpenBLAS otherwise start a thread per core in every worker, which spin between
calls). glibc's malloc keeps the freed memory of a sample for the next (records below 32 MiB from the heap, and
up to 256 MiB of free heap kept): a sample's records (some 100 MB for 10 s at 20 kHz) otherwise come as fresh
pages from the system every time, each page a fault and zeroed (5000 a sample, some 8 ms of its CPU time)."""

def _run_pool(workers: int, plain: dict[str, Any], todo: list[int], take) -> None:
    """A local process pool fed lazily (a few samples ahead, not all at once); any exception or signal
    here terminates the workers at once (leaving the ``with``), so that nothing runs on. The workers are
    started with :data:`WORKER_ENVIRONMENT`: this process's environment holds it while the pool runs (the pool
    starts a new worker for one that dies) and is restored after."""
    import multiprocessing

    saved = {key: os.environ.get(key) for key in WORKER_ENVIRONMENT}
    os.environ.update(WORKER_ENVIRONMENT)
    try:
        with multiprocessing.get_context("spawn").Pool(workers, initializer=_worker_start) as pool:
            for row in pool.imap_unordered(_worker, ((plain, i) for i in todo)):
                take(row)
    finally:
        for key, value in saved.items():
            if value is None:
                os.environ.pop(key, None)
            else:
                os.environ[key] = value


def _run_dask(scheduler, plain: dict[str, Any], todo: list[int], take) -> None:
    from distributed import Client, as_completed

    client = scheduler if hasattr(scheduler, "submit") else Client(scheduler)
    futures = [client.submit(run_sample, plain, i, 1, pure=False) for i in todo]
    try:
        for fut in as_completed(futures):
            take(fut.result())
    except BaseException:
        client.cancel(futures)
        raise


def summarize_results(sweep: Sweep, rows: list[dict[str, Any]], out: str | Path,
                      failures: list[dict[str, Any]] | None = None) -> Path:
    """Summary statistics (summary.json), plots of error against each varied parameter with
    quantile bands (PNG), and sweep_report.md into ``out``; ``failures`` (:func:`read_failures`) are
    counted and listed."""
    import json

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    failures = failures or []
    if not rows:
        why = f": all {len(failures)} samples failed, e.g. sample {failures[0]['sample']}: {failures[0]['error']}" \
            if failures else ""
        raise SweepError(f"{sweep.name}: no results to summarize{why}")
    estimates = sorted({k.rsplit(".", 1)[0] for k in rows[0] if k.endswith(".e_q")})
    summary: dict[str, Any] = {"sweep": sweep.name, "samples": len(rows), "failed": len(failures),
                               "failed_samples": sorted(f["sample"] for f in failures), "seed": sweep.seed,
                               "estimates": {}}
    for est in estimates:
        summary["estimates"][est] = {}
        for measure in ("e_q", "e_u", "e_pf"):
            v = np.array([r[f"{est}.{measure}"] for r in rows])
            summary["estimates"][est][measure] = {"mean": float(v.mean()), "median": float(np.median(v)),
                                                  "p10": float(np.quantile(v, 0.1)),
                                                  "p90": float(np.quantile(v, 0.9))}
    write_text(out / "summary.json", json.dumps(summary, indent=2) + "\n")
    figures = []
    colors = ["tab:red", "tab:orange", "tab:purple", "tab:green", "tab:brown"]
    for param in sweep.parameters:
        x = np.array([r[param] for r in rows])
        fig, axes = plt.subplots(1, 2, figsize=(11, 4))
        levels = np.unique(x)
        if levels.size > 12:  # continuous: quantile bins
            edges = np.unique(np.quantile(x, np.linspace(0, 1, 11)))
            idx = np.clip(np.searchsorted(edges, x, side="right") - 1, 0, edges.size - 2)
            centers = 0.5 * (edges[:-1] + edges[1:])
        else:
            idx = np.searchsorted(levels, x)
            centers = levels
        for ax, measure, label in ((axes[0], "e_q", "e_q [%]"), (axes[1], "e_pf", "peaking-free [%]")):
            for j, est in enumerate(estimates):
                y = np.array([r[f"{est}.{measure}"] for r in rows])
                med, lo, hi = [], [], []
                for b in range(len(centers)):
                    yb = y[idx == b]
                    med.append(np.median(yb) if yb.size else np.nan)
                    lo.append(np.quantile(yb, 0.1) if yb.size else np.nan)
                    hi.append(np.quantile(yb, 0.9) if yb.size else np.nan)
                c = colors[j % len(colors)] if est != "simulation" else "tab:green"
                ax.plot(centers, med, marker="o", color=c, label=f"{est} (median)")
                ax.fill_between(centers, lo, hi, color=c, alpha=0.2)
            ax.set_xlabel(f"{param} ({SWEEP_PARAMETERS[param]})")
            ax.set_ylabel(label)
        axes[0].legend(fontsize=8)
        fig.suptitle(f"{sweep.name}: error against {param} (median, 10–90 % band, {len(rows)} samples)")
        fig.tight_layout()
        path = out / f"{param.replace('.', '_')}.png"
        save_figure(fig, path)
        plt.close(fig)
        figures.append(path)
    lines = [f"# Sweep {sweep.name}", "", f"{len(rows)} samples, seed {sweep.seed}; varied: "
             + ", ".join(f"`{p}` {sweep.parameters[p]}" for p in sweep.parameters), "",
             "| estimate | e_q median [%] | e_q 10–90 % | e_u median [%] | peaking-free median [%] |",
             "|---|---|---|---|---|"]
    for est, m in summary["estimates"].items():
        lines.append(f"| {est} | {m['e_q']['median']:.2f} | {m['e_q']['p10']:.2f}–{m['e_q']['p90']:.2f} | "
                     f"{m['e_u']['median']:.2f} | {m['e_pf']['median']:.2f} |")
    if failures:
        lines += ["", f"{len(failures)} samples failed (their draws were refused; not in the statistics):", ""]
        lines += [f"- sample {f['sample']}: {f['error']}" for f in sorted(failures, key=lambda f: f["sample"])[:20]]
        if len(failures) > 20:
            lines.append(f"- … and {len(failures) - 20} more")
    lines += [""] + [f"![{p.stem}]({p.name})" for p in figures]
    write_text(out / "sweep_report.md", "\n".join(lines) + "\n")
    return out


def twin_draws(n: int, *, duration: float = 130.0, rate: float = 20e3, seed: int = 0, g0: float = PAPER_G0,
               jumps: tuple[str, ...] = ("K", "none"), collision_inputs: tuple[str, ...] = ("level",),
               excitation: str = "per_sample") -> Sweep:
    """The sweep of ``n`` real systems drawn from the twin's identification uncertainty
    (:data:`syncobs.twin.IDENTIFICATION_UNCERTAINTY`; draw i is the real system of
    ``TwinExperiment(draw=i)``), each under its own excitation (seed ``seed + i``; ``excitation="fixed"``:
    all under the record of ``seed``), with the twin experiment's other settings."""
    from .twin import IDENTIFICATION_UNCERTAINTY, UNCERTAINTY_SEED

    return parse_sweep({"name": "twin_draws", "samples": int(n), "seed": UNCERTAINTY_SEED,
                        "base": {"duration": float(duration), "rate": float(rate), "seed": int(seed), "g0": float(g0),
                                 "jumps": list(jumps), "collision_inputs": list(collision_inputs),
                                 "excitation": excitation},
                        "parameters": dict(IDENTIFICATION_UNCERTAINTY)})


def draw_statistics(rows: list[dict[str, Any]]) -> dict[str, dict[str, Any]]:
    """Per estimate of a sweep's rows: median and 10–90 % band of e_q, e_u and the peaking-free measure,
    and for each observer the share of draws in which its e_q is below the simulation's, and the ratio
    simulation e_q / observer e_q: its median and its minimum (the draw where the observer helps least;
    below 1 it loses)."""
    estimates = sorted({k.rsplit(".", 1)[0] for k in rows[0] if k.endswith(".e_q")})
    stats: dict[str, dict[str, Any]] = {}
    for est in estimates:
        stats[est] = {m: {"median": float(np.median(v)), "p10": float(np.quantile(v, 0.1)),
                          "p90": float(np.quantile(v, 0.9))}
                      for m in ("e_q", "e_u", "e_pf") for v in [np.array([r[f"{est}.{m}"] for r in rows])]}
        if est.startswith("observer") and "simulation.e_q" in rows[0]:
            stats[est]["beats_simulation"] = float(np.mean([r[f"{est}.e_q"] < r["simulation.e_q"] for r in rows]))
            ratio = np.array([r["simulation.e_q"] / r[f"{est}.e_q"] for r in rows])
            stats[est]["ratio"] = {"median": float(np.median(ratio)), "min": float(np.min(ratio))}
    return stats


def draws_table(stats: dict[str, dict[str, Any]], n: int) -> str:
    """The distribution over draws as a Markdown table."""
    lines = [f"| estimate ({n} draws) | e_q median [%] (10–90 %) | e_u median [%] (10–90 %) | "
             "peaking-free median [%] (10–90 %) | beats the simulation | loses | simulation ÷ observer e_q: "
             "median, minimum |", "|---|---|---|---|---|---|---|"]
    for est, s in stats.items():
        cells = [f"{s[m]['median']:.2f} ({s[m]['p10']:.2f}–{s[m]['p90']:.2f})" for m in ("e_q", "e_u", "e_pf")]
        share = f"{100 * s['beats_simulation']:.0f} % of draws" if "beats_simulation" in s else ""
        loses = f"{100 * (1 - s['beats_simulation']):.0f} % of draws" if "beats_simulation" in s else ""
        ratio = f"{s['ratio']['median']:.2f}, {s['ratio']['min']:.2f}" if "ratio" in s else ""
        label = f"observer ({est.split('_', 1)[1].replace('_', ', ')})" if est.startswith("observer_") else est
        lines.append(f"| {label} | " + " | ".join(cells) + f" | {share} | {loses} | {ratio} |")
    return "\n".join(lines)
