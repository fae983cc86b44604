"""Build the syncobs FMUs (SyncObserver, ImpactPlant, MeasurementReplay): with pythonfmu, or
native (C, no Python inside; the binaries were compiled at install time, this only packs).

    python build_fmu.py                      # the paper preset, into build/fmus/
    python build_fmu.py --native             # the native kind (linux64, win64, darwin64 and sources)
    python build_fmu.py --out DIR
    python build_fmu.py --model FILE.toml    # sized for the [system] table of FILE.toml
    python build_fmu.py --data meas.csv      # embed a measurement in MeasurementReplay
    python build_fmu.py --tables             # print the interface tables (markdown)
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent


def main(argv=None) -> int:
    from syncobs.fmi.build import FMU_SCRIPTS, build_fmus, interface_markdown
    from syncobs.model import load_system

    ap = argparse.ArgumentParser(description="Build the syncobs FMUs (pythonfmu, or --native).")
    ap.add_argument("--out", type=Path, default=HERE / "build" / "fmus", help="destination folder")
    ap.add_argument("--model", type=Path, help="TOML file with a [system] table (default: the paper preset)")
    ap.add_argument("--data", type=Path, help="measurement CSV to embed in MeasurementReplay")
    ap.add_argument("--native", action="store_true", help="native FMUs (C, no Python inside) instead of pythonfmu")
    ap.add_argument("--only", action="append", choices=list(FMU_SCRIPTS), help="build only these (repeatable)")
    ap.add_argument("--tables", action="store_true", help="print the interface tables of the built FMUs")
    args = ap.parse_args(argv)
    try:
        model = load_system(args.model) if args.model else None
        fmus = build_fmus(HERE / "fmu_src", args.out, model=model, data=args.data,
                          only=tuple(args.only) if args.only else None, native=args.native,
                          log=lambda line: print(line, file=sys.stderr))
    except (ValueError, OSError) as exc:
        print(f"build_fmu: error: {exc}", file=sys.stderr)
        return 2
    if args.tables:
        for fmu in fmus:
            print(interface_markdown(fmu) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
