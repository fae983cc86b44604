"""The ``syncobs`` command.

``syncobs twin``: the paper's comparison as a twin experiment (offline engine),
printing the paper-style error table.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Sequence

__all__ = ["main"]


def _stage(message: str, quiet: bool) -> float:
    if not quiet:
        print(message, file=sys.stderr, flush=True)
    return time.perf_counter()


def _twin(args: argparse.Namespace) -> int:
    from .model import load_system, paper_2dof
    from .twin import TwinExperiment

    model = load_system(args.model) if args.model else paper_2dof(g0=args.g0)
    exp = TwinExperiment(model=model, duration=args.duration, rate=args.rate, seed=args.seed,
                         jumps=tuple(args.jump))
    t0 = _stage(f"twin experiment: {exp.n_samples - 1} steps at {exp.rate:g} Hz "
                "(the first run compiles the kernels, ~10 s)", args.quiet)
    result = exp.run()
    _stage(f"done in {time.perf_counter() - t0:.1f} s", args.quiet)
    print(result.table())
    if args.csv:
        from .measurement import write_csv
        write_csv(result.measurement, args.csv)
        _stage(f"measurement written to {args.csv}", args.quiet)
    return 0


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="syncobs", description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="command", required=True)
    t = sub.add_parser("twin", help="run the paper's comparison as a twin experiment and print the error table")
    t.add_argument("--duration", type=float, default=130.0, help="record length, s (default 130, as in the paper)")
    t.add_argument("--rate", type=float, default=20e3, help="sampling rate, Hz (default 20000)")
    t.add_argument("--seed", type=int, default=0, help="excitation seed (default 0)")
    t.add_argument("--g0", type=float, default=2e-3, help="stop position of the paper preset, m (default 0.002)")
    t.add_argument("--model", help="a TOML file with a [system] table instead of the paper preset")
    t.add_argument("--jump", action="append", choices=["K", "M", "none"],
                   help="observer variants (repeatable; default K and none)")
    t.add_argument("--csv", help="also write the measurement to this CSV file (DESIGN §8)")
    t.add_argument("--quiet", action="store_true", help="print only the table")
    t.set_defaults(func=_twin)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; returns the exit status."""
    args = _parser().parse_args(argv)
    if getattr(args, "jump", None) is None:
        args.jump = ["K", "none"]
    try:
        return args.func(args)
    except (ValueError, OSError) as exc:
        print(f"syncobs: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("syncobs: interrupted", file=sys.stderr)
        return 130
