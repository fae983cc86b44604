"""The ``syncobs`` command.

- ``syncobs twin``: the paper's comparison as a twin experiment (offline engine);
- ``syncobs run SCENARIO``: a co-simulation of FMUs from a scenario file, logged to MCAP;
- ``syncobs info RUN.mcap``: what a run log holds;
- ``syncobs export-ssp SCENARIO``: the scenario as an SSP file;
- ``syncobs report RUN.mcap``: table, figures and metrics.json of a run;
- ``syncobs compare A.mcap B.mcap …``: one table for several runs;
- ``syncobs sweep SWEEP.toml``: a robustness study over the twin experiment;
- ``syncobs export RUN.mcap``: a run as one table, CSV or Parquet;
- ``syncobs layout RUN.mcap``: a Foxglove layout for a run;
- ``syncobs build-fmu``: the FMUs (pythonfmu or native) into a folder;
- ``syncobs identify MEASUREMENT``: which model parameters the collision times determine;
- ``syncobs adapt MEASUREMENT``: the adaptive observer, the adapted model as TOML and its report.
"""

from __future__ import annotations

import argparse
import math
import os
import signal
import sys
import time
from collections.abc import Sequence
from pathlib import Path

from .interrupts import signum_of

__all__ = ["main"]


def _checked(convert, test, what: str):
    """An argparse type: ``convert(text)`` that passes ``test``, else an error naming ``what`` it must be."""
    def parse(text: str):
        try:
            value = convert(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a {what}") from None
        if not test(value):
            raise argparse.ArgumentTypeError(f"{text} is not a {what}")
        return value
    parse.__name__ = what
    return parse


_FINITE = _checked(float, math.isfinite, "finite number")
_POSITIVE = _checked(float, lambda v: math.isfinite(v) and v > 0.0, "positive finite number")
_COUNT = _checked(int, lambda v: v >= 0, "whole number ≥ 0")
_AT_LEAST_ONE = _checked(int, lambda v: v >= 1, "whole number ≥ 1")


def _folder(path) -> Path:
    """An output folder (``--out``): a path that does not exist yet or is a folder."""
    from .exceptions import OutputError

    p = Path(path)
    if p.exists() and not p.is_dir():
        raise OutputError(f"--out {p}: exists and is not a folder")
    return p


def _stage(message: str, quiet: bool) -> float:
    if not quiet:
        print(message, file=sys.stderr, flush=True)
    return time.perf_counter()


def _twin(args: argparse.Namespace) -> int:
    from .model import load_system, paper_2dof
    from .twin import TwinExperiment

    if args.csv:
        from .outputs import check_output
        check_output(args.csv, inputs=[args.model] if args.model else [], force=args.force, what="--csv")
    if args.draws is not None:
        return _twin_draws(args)
    model = load_system(args.model) if args.model else paper_2dof(g0=args.g0)
    exp = TwinExperiment(model=model, duration=args.duration, rate=args.rate, seed=args.seed,
                         jumps=tuple(args.jump), collision_input=tuple(args.collision_input or ["level"]),
                         draw=args.draw, adaptive=args.adaptive)
    t0 = _stage(f"twin experiment: {exp.n_samples - 1} steps at {exp.rate:g} Hz", args.quiet)
    result = exp.run()
    _stage(f"done in {time.perf_counter() - t0:.1f} s", args.quiet)
    print(result.table())
    for label, est in result.estimates.items():
        if est.synchronized is not None and not est.synchronized[-1]:
            print(f"syncobs twin: warning: {label} ends not synchronized (synchronized "
                  f"{100 * est.synchronized.mean():.0f} % of the record; {est.collisions.size} collisions applied, "
                  f"{int(est.rejected.sum())} onsets rejected)", file=sys.stderr)
    if args.csv:
        from .measurement import write_csv
        write_csv(result.measurement, args.csv)
        _stage(f"measurement written to {args.csv}", args.quiet)
    return 0


def _twin_draws(args: argparse.Namespace) -> int:
    from pathlib import Path

    from .outputs import write_text
    from .sweep import draw_statistics, draws_table, run_sweep, twin_draws

    if args.model:
        raise ValueError("--draws draws the real system around the paper preset: --model is not supported with it")
    sweep = twin_draws(args.draws, duration=args.duration, rate=args.rate, seed=args.seed, g0=args.g0,
                       jumps=tuple(args.jump), collision_inputs=tuple(args.collision_input or ["level"]),
                       excitation="fixed" if args.same_excitation else "per_sample")
    out = _folder(args.out or Path("runs") / f"twin_draws_{args.draws}x{args.duration:g}s")
    t0 = _stage(f"{args.draws} draws of the real system, {args.duration:g} s each → {out}/results.csv "
                "(an interrupted run continues)", args.quiet)
    bar = _Progress()
    try:
        rows = run_sweep(sweep, out / "results.csv", workers=args.workers, resume=True, progress=bar)
    finally:
        bar.finish()
    _stage(f"done in {time.perf_counter() - t0:.1f} s", args.quiet)
    table = draws_table(draw_statistics(rows), len(rows))
    write_text(out / "draws.md", table + "\n")
    print(table)
    return 0


class _Progress:
    """A one-line progress bar with rate and time left, on a terminal only: redrawn at most every
    0.2 s, drawn once at the end, and its line ended by :meth:`finish` however the work ended."""

    def __init__(self, stream=None) -> None:
        self.stream = stream if stream is not None else sys.stderr  # the one of now (pytest swaps it)
        self.enabled = self.stream.isatty()
        self.start = time.perf_counter()
        self.last = 0.0
        self.open = False   # a bar is drawn and its line not yet ended
        self.ended = False  # the final bar (k = n) is drawn

    def __call__(self, k: int, n: int) -> None:
        if not self.enabled or self.ended:
            return
        now = time.perf_counter()
        if now - self.last < 0.2 and k < n:
            return
        self.last = now
        rate = k / max(now - self.start, 1e-9)
        left = (n - k) / rate if rate > 0 else float("inf")
        done = int(30 * k / max(n, 1))
        self.stream.write(f"\r[{'#' * done}{'.' * (30 - done)}] {100 * k / max(n, 1):5.1f}% {k}/{n} steps "
                          f"{rate:,.0f} steps/s, {left:,.0f} s left ")
        self.open = True
        if k >= n:
            self.ended = True
            self.finish()
        self.stream.flush()

    def finish(self) -> None:
        """End the bar's line (after the last step, an interruption or an error)."""
        if self.open:
            self.stream.write("\n")
            self.stream.flush()
            self.open = False


def _run(args: argparse.Namespace) -> int:
    from .cosim import load_scenario, run_scenario

    scenario = load_scenario(args.scenario)
    if args.stop_time is not None:
        scenario = scenario.with_stop(args.stop_time)
    if args.out is not None:
        scenario = scenario.with_output(args.out)
    if args.native or args.pythonfmu:
        scenario = scenario.with_native(args.native)
    say = (lambda line: None) if args.quiet else (lambda line: print(line, file=sys.stderr, flush=True))
    live = None
    if args.live is not None:
        from .cosim.live import STOP_TIMEOUT, LiveView
        try:
            live = LiveView(port=args.live, wait=args.live_wait)
        except ModuleNotFoundError as exc:  # foxglove-sdk is optional: syncobs[live]
            print(f"syncobs: error: {exc}", file=sys.stderr)
            return 2
    bar = _Progress()
    try:
        result = run_scenario(scenario, log=say, progress=None if args.quiet else bar, force=args.force, live=live,
                              table=bool(scenario.compare) and not args.quiet)
    finally:
        bar.finish()
        if live is not None and not live.close():
            print(f"syncobs: live view: a viewer was still connected, not reading, after {STOP_TIMEOUT:g} s; "
                  "left it behind", file=sys.stderr)
    per_step = result.wall_time / max(result.steps, 1) * 1e6
    print(f"{scenario.name}: {result.ended} after {result.steps} of {result.planned_steps} steps "
          f"({result.wall_time:.1f} s, {per_step:.1f} µs/step, logging {result.log_time:.1f} s) → {result.output}")
    for name, health in result.health.items():
        if health["synchronized_at_end"] is False:
            state = "ends not synchronized" if health.get("ever_synchronized") else "never synchronized (its warm-up not over)"
            print(f"syncobs run: warning: {name} {state} (synchronized "
                  f"{100 * health['synchronized_share']:.1f} % of the run; {sum(health['rejected'])} onsets rejected, "
                  f"{sum(health['stamps_dropped'])} time stamps dropped; when and why: the log's /health topic)",
                  file=sys.stderr)
    if not result.ok:
        print(f"syncobs: {result.ended}: {result.reason}", file=sys.stderr)
        return 128 + result.signal if result.ended == "interrupted" else 1
    if scenario.compare and not args.quiet:
        from .mcaplog import read_run
        from .report.table import TABLE_VECTORS, comparison_table
        held = result.table_data
        print(comparison_table(held if held is not None else read_run(result.output, vectors=TABLE_VECTORS)))
    return 0


def _info(args: argparse.Namespace) -> int:
    from .mcaplog import describe, read_run

    print(describe(read_run(args.run)))
    return 0


def _export_ssp(args: argparse.Namespace) -> int:
    from .cosim import load_scenario
    from .cosim.ssp import export_ssp

    scenario = load_scenario(args.scenario)
    out = export_ssp(scenario, args.out, log=lambda line: print(line, file=sys.stderr), force=args.force)
    print(out)
    return 0


def _report(args: argparse.Namespace) -> int:
    from .report import make_report

    out = make_report(args.run, args.out, args.window, log=lambda line: print(line, file=sys.stderr),
                      collision=args.collision)
    print(f"report written to {out}/ (report.html, report.md, metrics.json, PNG figures)")
    return 0


def _compare(args: argparse.Namespace) -> int:
    from .report import compare_runs

    print(compare_runs(args.runs))
    return 0


def _sweep(args: argparse.Namespace) -> int:
    import dataclasses
    from pathlib import Path

    from .sweep import failures_path, load_sweep, read_failures, read_results, run_sweep, summarize_results

    sweep = load_sweep(args.sweep)
    if args.samples is not None:
        from .sweep import MAX_SAMPLES, SweepError
        if args.samples > MAX_SAMPLES:
            raise SweepError(f"--samples {args.samples}: at most {MAX_SAMPLES:_}")
        sweep = dataclasses.replace(sweep, samples=args.samples)
    if args.fmu:
        sweep = dataclasses.replace(sweep, fmu=True)
    out = _folder(args.out or Path("runs") / f"sweep_{sweep.name}")
    results = out / "results.csv"
    bar = _Progress()
    try:
        rows = run_sweep(sweep, results, workers=args.workers, scheduler=args.scheduler,
                         resume=args.resume, force=args.force, progress=bar)
    except KeyboardInterrupt:
        bar.finish()
        print(f"{sweep.name}: stopped; {len(read_results(results))} rows kept in {results} "
              "(run again with --resume to finish)", file=sys.stderr)
        raise
    failed = read_failures(failures_path(results))
    summarize_results(sweep, rows, out, failed)
    failed_note = f", {len(failed)} failed (see {failures_path(results).name})" if failed else ""
    print(f"{sweep.name}: {len(rows)} samples{failed_note} → {results}, summary.json, sweep_report.md and plots")
    return 0


def _export(args: argparse.Namespace) -> int:
    from .mcaplog.export import export_run

    try:
        out = export_run(args.run, args.out, fmt=args.format, topics=args.topics, force=args.force)
    except ModuleNotFoundError as exc:  # pandas / pyarrow are optional: syncobs[data]
        print(f"syncobs: error: {exc}", file=sys.stderr)
        return 2
    print(out)
    return 0


def _layout(args: argparse.Namespace) -> int:
    import json
    from pathlib import Path

    from .mcaplog import read_run
    from .mcaplog.layout import event_kinds, foxglove_layout, layout_text
    from .outputs import check_output, output_of, write_text

    run = read_run(args.run, instances=[])
    compare = json.loads(run.metadata.get("compare", "{}") or "{}")
    if not compare.get("measurement"):
        raise ValueError(f"{args.run}: the run has no [compare] table (measurement and estimates) to lay out")
    out = Path(args.out) if args.out else output_of(run.path).with_suffix(".layout.json")
    check_output(out, inputs=[run.path], force=args.force, overwrite=True, what="layout")
    write_text(out, layout_text(foxglove_layout(compare["measurement"], compare.get("estimates", []),
                                                kinds=event_kinds(run.path))))
    print(f"Foxglove layout written to {out} (Foxglove: Layouts → Import from file)")
    return 0


def _build_fmu(args: argparse.Namespace) -> int:
    from .fmi.build import build_fmus, interface_markdown
    from .model import load_system
    from .shipped import fmu_scripts_dir

    model = load_system(args.model) if args.model else None
    fmus = build_fmus(fmu_scripts_dir(), _folder(args.out), model=model, data=args.data,
                      only=tuple(args.only) if args.only else None, native=args.native,
                      fmi_version=f"{args.fmi}.0", log=lambda line: print(line, file=sys.stderr))
    if args.tables:
        for fmu in fmus:
            print(interface_markdown(fmu) + "\n")
    else:
        for fmu in fmus:
            print(fmu)
    return 0


def _adaptive_inputs(args: argparse.Namespace):
    """The measurement, the model and the observer's collision inputs of ``identify`` / ``adapt``."""
    from .measurement import read_measurement
    from .model import load_system, paper_2dof

    meas = read_measurement(args.measurement)
    model = load_system(args.model) if args.model else paper_2dof(g0=args.g0)
    extra = {}
    if args.collision_input in ("counter", "time"):
        if meas.collisions is None or (args.collision_input == "time" and meas.t_collision is None):
            raise ValueError(f"{args.measurement} has no {'collisions' if args.collision_input == 'counter' else 't_collision'}"
                             f" column: --collision-input {args.collision_input} needs it")
        extra["collisions"] = meas.collisions
        if args.collision_input == "time":
            extra["t_collision"] = meas.t_collision
    return meas, model, extra


def _parameter_list(text: str | None, default: tuple[str, ...]) -> tuple[str, ...]:
    return default if not text else tuple(p.strip() for p in text.split(",") if p.strip())


def _identify(args: argparse.Namespace) -> int:
    from .adaptive import PARAMETERS, identify

    meas, model, extra = _adaptive_inputs(args)
    t0 = _stage(f"identifiability from {args.measurement}: {len(meas) - 1} steps", args.quiet)
    default = tuple(p for p in PARAMETERS if p != "force_highpass" or args.force_highpass_inverse > 0)
    ident = identify(model, meas.h, meas.F, meas.chi, parameters=_parameter_list(args.params, default),
                     threshold=args.threshold, t0=float(meas.t[0]),
                     force_highpass_inverse=args.force_highpass_inverse, **extra)
    _stage(f"done in {time.perf_counter() - t0:.1f} s", args.quiet)
    print(ident.table())
    return 0


def _adapt(args: argparse.Namespace) -> int:
    from pathlib import Path

    from .adaptive import DEFAULT_PARAMETERS, AdaptiveSyncObserver, identify
    from .observer import SyncObserver
    from .outputs import atomic_write, check_output, write_text
    from .report.adaptation import write_adaptation_report

    meas, model, extra = _adaptive_inputs(args)
    out = _folder(args.out or Path("runs") / f"adapt_{Path(args.measurement).stem}")
    names = ("adapted.toml", "theta.csv", "report.md", "theta.png", "g_pre.png", "error.png")
    for name in names:
        check_output(out / name, inputs=[args.measurement, args.model], force=args.force)
    params = _parameter_list(args.params, DEFAULT_PARAMETERS + (("force_highpass",) if args.force_highpass_inverse > 0
                                                                 else ()))
    ident = None
    directions = None
    if args.directions == "identifiable":
        t0 = _stage("identifiability at the nominal model (the directions to adapt in)", args.quiet)
        ident = identify(model, meas.h, meas.F, meas.chi, parameters=params, t0=float(meas.t[0]),
                         force_highpass_inverse=args.force_highpass_inverse, **extra)
        directions = ident.directions
        if directions.shape[1] == 0:
            raise ValueError(f"no direction of {', '.join(params)} is identifiable from {args.measurement}")
        _stage(f"  {directions.shape[1]} of {len(params)} directions identifiable "
               f"({time.perf_counter() - t0:.1f} s)", args.quiet)
    obs = AdaptiveSyncObserver(model, meas.h, parameters=params, directions=directions, warmup=args.warmup,
                               **({} if args.forgetting is None else {"forgetting": args.forgetting}),
                               force_highpass_inverse=args.force_highpass_inverse)
    t0 = _stage(f"adaptive observer over {args.measurement}: {len(meas) - 1} steps, θ = {', '.join(params)}",
                args.quiet)
    bar = _Progress()
    try:
        run = obs.run(meas.F, meas.chi, t0=float(meas.t[0]), progress=bar, **extra)
    finally:
        bar.finish()
    _stage(f"done in {time.perf_counter() - t0:.1f} s", args.quiet)
    fixed = SyncObserver(model, meas.h).run(meas.F, meas.chi, t0=float(meas.t[0]), **extra)
    header = "".join(f"# {line}\n" for line in run.table().splitlines())
    write_text(out / "adapted.toml", f"# adapted by syncobs adapt from {args.measurement}\n{header}\n"
                                     + run.model.to_toml("system"))
    with atomic_write(out / "theta.csv", "w") as fh:
        fh.write(",".join(["t"] + list(run.parameters) + [f"std_{n}" for n in run.parameters]) + "\n")
        np_rows = zip(run.t, run.theta, run.theta_std)
        for t, th, sd in np_rows:
            fh.write(",".join(f"{v:.17g}" for v in [t, *th, *sd]) + "\n")
    write_adaptation_report(out, run, meas, fixed=fixed, identifiability=ident)
    print(run.table())
    if run.model_misfit:
        print(f"syncobs adapt: warning: model misfit: the collisions of {args.measurement} are not explained by the "
              "model class; θ̂ is its best fit, but its σ is no confidence", file=sys.stderr)
    _stage(f"adapted model: {out / 'adapted.toml'} (accepted by --model everywhere); report: {out / 'report.md'}",
           args.quiet)
    return 0


def _adaptive_arguments(a: argparse.ArgumentParser) -> None:
    from .model import PAPER_G0
    from .native.tables import theta_table

    a.add_argument("measurement", help="a measurement (CSV, docs/design.md §8, or syncobs MCAP): F and the collision "
                                       "information are used, q and u only to evaluate")
    a.add_argument("--model", help="the nominal model: a TOML file with a [system] table (default: the paper preset)")
    a.add_argument("--g0", type=_FINITE, default=PAPER_G0, help=f"stop position of the paper preset, m (default {PAPER_G0:g})")
    a.add_argument("--params", metavar="A,B", help="the parameters, comma-separated, of "
                                                   f"{', '.join(p.name for p in theta_table())}")
    a.add_argument("--collision-input", choices=["level", "counter", "time"], default="level",
                   help="what the observer takes of the collisions (default level, the sampled χ)")
    a.add_argument("--force-highpass-inverse", type=_FINITE, default=0.0, metavar="HZ",
                   help="the corner the DAQ inverted its force sensor's high-pass with: the real corner is then "
                        "identified too (parameter force_highpass; the twin's DAQ: 0.34)")
    a.add_argument("--quiet", action="store_true", help="print only the table")


def _parser() -> argparse.ArgumentParser:
    from .model import PAPER_G0

    from . import __version__
    from .fmi.interface import FMUS

    p = argparse.ArgumentParser(prog="syncobs", description=__doc__.splitlines()[0])
    p.add_argument("--version", action="version", version=f"syncobs {__version__}")
    sub = p.add_subparsers(dest="command", required=True)
    t = sub.add_parser("twin", help="run the paper's comparison as a twin experiment and print the error table")
    t.add_argument("--duration", type=_FINITE, default=130.0, help="record length, s (default 130, as in the paper)")
    t.add_argument("--rate", type=_FINITE, default=20e3, help="sampling rate, Hz (default 20000)")
    t.add_argument("--seed", type=_COUNT, default=0, help="excitation seed (default 0)")
    t.add_argument("--g0", type=_FINITE, default=PAPER_G0, help=f"stop position of the paper preset, m (default {PAPER_G0:g})")
    t.add_argument("--model", help="a TOML file with a [system] table instead of the paper preset")
    t.add_argument("--jump", action="append", choices=["K", "M", "none"],
                   help="observer variants (repeatable; default K and none)")
    t.add_argument("--collision-input", action="append", choices=["level", "counter", "time"],
                   help="what the observers get of the collisions (repeatable: one observer per input; "
                        "default: level, the paper's sampled contact signal)")
    t.add_argument("--draw", type=_COUNT, default=0,
                   help="which draw of the identification uncertainty the real system is (default 0)")
    t.add_argument("--draws", type=_AT_LEAST_ONE, metavar="N",
                   help="run N draws of the real system and print the distribution of the errors")
    t.add_argument("--same-excitation", action="store_true",
                   help="with --draws: every draw under the record of --seed (default: draw i under seed + i)")
    t.add_argument("--workers", type=_AT_LEAST_ONE, help="with --draws: local worker processes (default: all cores)")
    t.add_argument("--out", help="with --draws: the results folder (default runs/twin_draws_<N>x<duration>s)")
    t.add_argument("--adaptive", action="store_true",
                   help="also run the adaptive observer (docs/design.md §11) and the oracle observer (the real parameters)")
    t.add_argument("--csv", help="also write the measurement to this CSV file (docs/design.md §8)")
    t.add_argument("--force", action="store_true", help="replace an existing --csv file")
    t.add_argument("--quiet", action="store_true", help="print only the table")
    t.set_defaults(func=_twin)
    r = sub.add_parser("run", help="co-simulate a scenario (TOML) of FMUs and log it to MCAP")
    r.add_argument("scenario", help="a scenario file, or the name of a shipped one (sync_demo, paper_twin, …)")
    r.add_argument("--stop-time", type=_FINITE, help="end the run at this time instead, s")
    r.add_argument("--out", help="the MCAP file to write (default: the scenario's output)")
    kind = r.add_mutually_exclusive_group()
    kind.add_argument("--native", action="store_true",
                      help="our FMUs in their native kind (C, no Python inside) for every instance")
    kind.add_argument("--pythonfmu", action="store_true", help="our FMUs in their pythonfmu kind for every instance")
    r.add_argument("--force", action="store_true", help="replace existing outputs (the log, the twin's measurement)")
    r.add_argument("--quiet", action="store_true", help="no progress bar, only the result line")
    r.add_argument("--live", nargs="?", type=int, const=8765, metavar="PORT",
                   help="serve the views, errors and events to Foxglove over WebSocket while the run goes "
                        "(default port 8765; needs pip install \"syncobs[live]\")")
    r.add_argument("--live-wait", type=_FINITE, default=0.0, metavar="S",
                   help="with --live: wait up to S seconds for Foxglove to subscribe before the run starts")
    r.set_defaults(func=_run)
    i = sub.add_parser("info", help="what a run log (MCAP) holds: instances, variables, samples, how it ended")
    i.add_argument("run", help="an MCAP file written by syncobs run")
    i.set_defaults(func=_info)
    e = sub.add_parser("export-ssp", help="write a scenario as an SSP file (system structure, connections, parameters)")
    e.add_argument("scenario")
    e.add_argument("--out", help="the .ssp file (default: next to the scenario's output)")
    e.add_argument("--force", action="store_true", help="replace an existing file")
    e.set_defaults(func=_export_ssp)
    rp = sub.add_parser("report", help="the comparison report of a run: table, figures, metrics.json")
    rp.add_argument("run", help="an MCAP file with a measurement and at least one estimate")
    rp.add_argument("--window", help="time window of the time-series figures, start:stop in s (default: 5 s "
                                     "in the middle)")
    rp.add_argument("--out", help="the report folder (default: <run>_report next to the run)")
    rp.add_argument("--collision", type=_FINITE, metavar="T",
                    help="time in s: the close-up shows the collision nearest to it (default: a representative "
                         "one after synchronization)")
    rp.set_defaults(func=_report)
    cp = sub.add_parser("compare", help="one table of the figures of several runs")
    cp.add_argument("runs", nargs="+", help="MCAP files")
    cp.set_defaults(func=_compare)
    sw = sub.add_parser("sweep", help="Monte Carlo / grid robustness study over the twin experiment")
    sw.add_argument("sweep", help="a sweep file (TOML), e.g. scenarios/sweeps/stiffness_mismatch.toml")
    sw.add_argument("--samples", type=_AT_LEAST_ONE, help="override the number of samples")
    sw.add_argument("--workers", type=_AT_LEAST_ONE, help="local worker processes (default: all cores)")
    sw.add_argument("--scheduler", help="address of a dask.distributed scheduler to run on instead")
    again = sw.add_mutually_exclusive_group()
    again.add_argument("--resume", action="store_true", help="continue an interrupted sweep in the same folder")
    again.add_argument("--force", action="store_true", help="start over, removing the results of an earlier run")
    sw.add_argument("--fmu", action="store_true", help="run each sample through the FMU co-simulation")
    ex = sub.add_parser("export", help="a run log (MCAP) as one table, CSV or Parquet: t, then <instance>.<variable>")
    ex.add_argument("run", help="an MCAP file written by syncobs run")
    ex.add_argument("--format", choices=["csv", "parquet"], default="csv",
                    help="csv (default: 17 significant digits, needs numpy only) or parquet (float64 columns, "
                         "needs pyarrow)")
    ex.add_argument("--topics", metavar="A,B", help="instances to include, comma-separated: observer,plant or "
                                                    "/observer/block (default: all)")
    ex.add_argument("--out", help="the file to write (default: the run with the suffix .csv or .parquet)")
    ex.add_argument("--force", action="store_true", help="replace an existing file")
    ex.set_defaults(func=_export)
    lo = sub.add_parser("layout", help="a Foxglove layout for a run log: states, errors, chi, collisions, events")
    lo.add_argument("run", help="an MCAP file written by syncobs run")
    lo.add_argument("--out", help="the layout file (default: <run>.layout.json)")
    lo.add_argument("--force", action="store_true", help="replace an existing file that is not one of ours")
    lo.set_defaults(func=_layout)
    about = f"build the FMUs ({', '.join(FMUS)})"
    b = sub.add_parser("build-fmu", help=about, description=about)
    b.add_argument("--out", default="build/fmus", help="destination folder (default build/fmus)")
    b.add_argument("--model", help="a TOML file with a [system] table (default: the paper preset)")
    b.add_argument("--data", help="a measurement (CSV or syncobs MCAP) to embed in MeasurementReplay")
    b.add_argument("--native", action="store_true", help="the native kind (C, no Python inside) instead of pythonfmu")
    b.add_argument("--fmi", type=int, choices=(2, 3), default=2,
                   help="FMI version of the native kind (default 2; 3: <name>_fmi3.fmu, with arrays)")
    b.add_argument("--only", action="append", choices=sorted(FMUS),
                   help="build only this FMU (repeatable)")
    b.add_argument("--tables", action="store_true", help="print the interface tables (markdown) of the built FMUs")
    b.set_defaults(func=_build_fmu)
    sw.add_argument("--out", help="output folder (default: runs/sweep_<name>)")
    sw.set_defaults(func=_sweep)
    idf = sub.add_parser("identify", help="which parameter combinations a measurement's collision times determine "
                                          "(Fisher information of the pre-impact gaps)")
    _adaptive_arguments(idf)
    idf.add_argument("--threshold", type=_POSITIVE, default=100.0,
                     help="Fisher eigenvalue (prior-whitened) from which a direction is identifiable (default 100: "
                          "posterior σ ≤ 10 %% of the prior's)")
    idf.set_defaults(func=_identify)
    ad = sub.add_parser("adapt", help="run the adaptive observer over a measurement: θ̂(t) with its band, the "
                                      "adapted model as TOML, a report")
    _adaptive_arguments(ad)
    ad.add_argument("--directions", choices=["all", "identifiable"], default="all",
                    help="adapt every parameter from its prior (default), or only the directions identify finds")
    ad.add_argument("--warmup", type=_FINITE, default=5.0, help="seconds before the first update (default 5)")
    ad.add_argument("--forgetting", type=_FINITE, metavar="LAMBDA",
                    help="stabilized forgetting factor in (0, 1]: about the last 1/(1 − λ) collisions count "
                         "(1: all; default: AdaptiveSyncObserver's)")
    ad.add_argument("--out", help="output folder (default runs/adapt_<measurement>)")
    ad.add_argument("--force", action="store_true", help="replace the files of an earlier adapt in that folder")
    ad.set_defaults(func=_adapt)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; returns the exit status (the console script leaves through :func:`console`)."""
    args = _parser().parse_args(argv)
    if getattr(args, "jump", None) is None:
        args.jump = ["K", "none"]
    try:
        return args.func(args)
    except (ValueError, OSError) as exc:
        print(f"syncobs: error: {exc}", file=sys.stderr)
        return 2
    except MemoryError as exc:
        print(f"syncobs: error: not enough memory for what was asked ({exc or 'no detail'})", file=sys.stderr)
        return 2
    except KeyboardInterrupt as exc:
        signum = signum_of(exc)
        print(f"syncobs: interrupted ({signal.Signals(signum).name})", file=sys.stderr)
        return 128 + signum


def console() -> None:
    """The console script: :func:`main`, then exit without the interpreter's teardown when
    FMUs were loaded (pythonfmu 0.7's library teardown can abort a process at exit)."""
    code = main()
    if "pythonfmu" in sys.modules:
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)
    sys.exit(code)
