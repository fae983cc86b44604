"""Cost of a communication step of the FMI 3.0 native FMUs against their FMI 2.0 kind: callgrind instructions.

    .venv/bin/python benchmarks/bench_fmi3_cost.py [--steps 20000] [--only SyncObserver]

Builds the native FMUs of both FMI versions (paper preset), compiles fmu_step_cost.c (a C host that dlopen()s
an FMU binary) with gcc, and runs it under ``valgrind --tool=callgrind --toggle-collect=one_step``: the
instructions of the steps (F and chi set, doStep) divided by their number, per FMU and FMI version, and the ratio
3.0 / 2.0. Instruction counts do not depend on the machine's load.
"""

from __future__ import annotations

import argparse
import re
import shutil
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

STEPPED = ("SyncObserver", "AdaptiveSyncObserver", "ImpactPlant")
"""The FMUs with the inputs F and (observers) chi of the host."""


def _build(folder: Path) -> dict[str, dict[str, Path]]:
    from fmpy import read_model_description

    from syncobs.fmi.build import build_fmus

    out = {}
    for version in ("2.0", "3.0"):
        for path in build_fmus(ROOT / "fmu_src", folder / version, native=True, fmi_version=version,
                               only=STEPPED):
            out.setdefault(read_model_description(str(path)).modelName, {})[version] = path
    return out


def _instructions(host: Path, fmu: Path, version: str, steps: int, work: Path) -> int:
    from fmpy import read_model_description

    md = read_model_description(str(fmu))
    unzipped = work / f"{fmu.stem}"
    with zipfile.ZipFile(fmu) as zf:
        zf.extractall(unzipped)
    names = {v.name: v.valueReference for v in md.modelVariables}
    f_name, chi_name = ("F[1]", "chi[1]") if version == "2.0" else ("F", "chi")
    chi = names.get(chi_name, names[f_name])  # the plant has no chi input: F set twice (one more set call)
    out = work / f"callgrind.{fmu.stem}"
    cmd = ["valgrind", "--tool=callgrind", "--toggle-collect=one_step", f"--callgrind-out-file={out}",
           str(host), version[0], str(unzipped), md.coSimulation.modelIdentifier, md.guid, str(names[f_name]),
           str(chi), str(steps)]
    done = subprocess.run(cmd, capture_output=True, text=True)
    if done.returncode != 0 or f"steps={steps} status=0" not in done.stdout:
        raise RuntimeError(f"{' '.join(cmd)} failed:\n{done.stdout}\n{done.stderr[-2000:]}")
    totals = re.search(r"^summary:\s+(\d+)", out.read_text(), re.MULTILINE)
    return int(totals.group(1))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--steps", type=int, default=20000)
    parser.add_argument("--only", action="append", choices=STEPPED)
    args = parser.parse_args(argv)
    if shutil.which("valgrind") is None or shutil.which("gcc") is None:
        print("needs valgrind and gcc", file=sys.stderr)
        return 2
    with tempfile.TemporaryDirectory(prefix="fmi3_cost_") as tmp:
        work = Path(tmp)
        host = work / "fmu_step_cost"
        subprocess.run(["gcc", "-O2", "-std=c99", "-D_GNU_SOURCE", "-o", str(host),
                        str(ROOT / "benchmarks" / "fmu_step_cost.c"), "-ldl"], check=True)
        fmus = _build(work / "fmus")
        print(f"| FMU | FMI 2.0 instr./step | FMI 3.0 instr./step | 3.0 / 2.0 |  ({args.steps} steps)")
        print("|---|---|---|---|")
        for name in args.only or STEPPED:
            per = {v: _instructions(host, fmus[name][v], v, args.steps, work) / args.steps for v in ("2.0", "3.0")}
            print(f"| {name} | {per['2.0']:.0f} | {per['3.0']:.0f} | {per['3.0'] / per['2.0']:.3f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
