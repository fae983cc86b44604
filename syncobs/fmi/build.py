"""Build the syncobs FMUs with pythonfmu (used by the top-level build_fmu.py).

Each FMU bundles, in its resources: the syncobs package (so it runs where
syncobs is not installed), ``model.toml`` (the system it is sized for), the
replay's embedded data file if any, and the compiled numba kernels (numba keys
its cache by source content, so the kernels load in a fraction of a second
wherever the FMU is unpacked, on a machine like the one that built it; elsewhere
they compile once on first use).
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path

from ..measurement import read_measurement
from ..model import VibroImpactSystem, paper_2dof
from .slave import DATA_RESOURCE, MODEL_RESOURCE

__all__ = ["FMU_SCRIPTS", "build_fmus", "interface_markdown"]

FMU_SCRIPTS = {
    "SyncObserver": "syncobs_observer_fmu.py",
    "ImpactPlant": "syncobs_plant_fmu.py",
    "MeasurementReplay": "syncobs_replay_fmu.py",
}
"""FMU model name → script in fmu_src/ (each with a module name of its own)."""

_PACKAGE = Path(__file__).resolve().parents[1]

_WARM_UP = r"""
import sys, tomllib
from syncobs.model import VibroImpactSystem
from syncobs.fmi.interface import observer_interface, plant_interface
from syncobs.fmi.runtime import ObserverCore, PlantCore
with open(sys.argv[1], "rb") as fh:
    model = VibroImpactSystem.from_table(tomllib.load(fh)["system"])
obs = {s.name: s.start for s in observer_interface(model) if s.causality != "output"}
core = ObserverCore(model, obs)
core.do_step(0.0, core.h)
plant = {s.name: s.start for s in plant_interface(model) if s.causality != "output"}
for contact in ("rigid", "compliant"):
    plant["contact"] = contact
    core = PlantCore(model, plant)
    core.do_step(0.0, core.h)
import syncobs
assert syncobs.__file__.startswith(sys.argv[2]), syncobs.__file__
"""


def _stage_package(staging: Path) -> Path:
    dest = staging / "syncobs"
    shutil.copytree(_PACKAGE, dest, ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
    return dest


def _warm_numba_cache(staging: Path, model_file: Path) -> None:
    env = dict(os.environ, PYTHONPATH=str(staging))
    env.pop("NUMBA_CACHE_DIR", None)
    env.pop("NUMBA_DISABLE_JIT", None)
    subprocess.run([sys.executable, "-c", _WARM_UP, str(model_file), str(staging)], check=True, env=env,
                   cwd=staging)


def _add_numba_cache(fmu: Path, package: Path) -> int:
    files = [f for f in package.rglob("__pycache__/*") if f.suffix in (".nbi", ".nbc")]
    with zipfile.ZipFile(fmu, "a", compression=zipfile.ZIP_DEFLATED) as zf:
        for f in files:
            zf.write(f, arcname=str(Path("resources") / "syncobs" / f.relative_to(package)))
    return len(files)


def build_fmus(fmu_src: Path, out: Path, model: VibroImpactSystem | None = None, data: Path | None = None,
               only: tuple[str, ...] | None = None, log=None) -> list[Path]:
    """Build the FMUs into ``out``.

    Parameters
    ----------
    fmu_src : Path
        The folder of the FMU scripts.
    out : Path
        Destination folder (created).
    model : VibroImpactSystem, optional
        The system the observer, the plant and the replay are sized for (default: the paper preset).
    data : Path, optional
        A measurement file (CSV or syncobs MCAP) to embed in the replay FMU.
    only : tuple of str, optional
        Model names to build (default: all three).
    log : callable, optional
        Receives progress lines.

    Returns
    -------
    list of Path
        The FMU files.
    """
    from pythonfmu import FmuBuilder

    say = log or (lambda line: None)
    model = model or paper_2dof()
    names = only or tuple(FMU_SCRIPTS)
    unknown = sorted(set(names) - set(FMU_SCRIPTS))
    if unknown:
        raise ValueError(f"unknown FMU(s) {', '.join(unknown)}; known: {', '.join(FMU_SCRIPTS)}")
    if data is not None:
        meas = read_measurement(data, n=model.n)
        if meas.F.shape[1] != model.r or meas.chi.shape[1] != model.m:
            raise ValueError(f"{data}: {meas.F.shape[1]} force and {meas.chi.shape[1]} chi columns, "
                             f"the model has {model.r} inputs and {model.m} contacts")
    out.mkdir(parents=True, exist_ok=True)
    built = []
    with tempfile.TemporaryDirectory(prefix="syncobs_fmu_") as tmp:
        staging = Path(tmp)
        package = _stage_package(staging)
        model_file = staging / MODEL_RESOURCE
        model_file.write_text(model.to_toml("system"), encoding="utf-8")
        say("compiling the kernels for the FMUs' numba cache …")
        _warm_numba_cache(staging, model_file)
        for name in names:
            project_files = [package, model_file]
            if name == "MeasurementReplay" and data is not None:
                embedded = staging / f"{DATA_RESOURCE}{Path(data).suffix.lower()}"
                shutil.copyfile(data, embedded)
                project_files.append(embedded)
            fmu = FmuBuilder.build_FMU(fmu_src / FMU_SCRIPTS[name], dest=out / f"{name}.fmu",
                                       project_files=project_files, canGetAndSetFMUstate=True,
                                       canSerializeFMUstate=True)
            n_cache = _add_numba_cache(Path(fmu), package)
            say(f"built {fmu} ({n_cache} cached kernel files)")
            built.append(Path(fmu))
    return built


def interface_markdown(fmu: Path) -> str:
    """A markdown table of an FMU's variables, read from its modelDescription."""
    from fmpy import read_model_description

    md = read_model_description(str(fmu))
    lines = [f"**{md.modelName}** — {md.description}", "",
             "| variable | causality | type | unit | start | description |",
             "|---|---|---|---|---|---|"]
    order = {"input": 0, "output": 1, "parameter": 2}
    for v in sorted(md.modelVariables, key=lambda v: order.get(v.causality, 3)):
        start = "" if v.start is None else str(v.start)
        lines.append(f"| `{v.name}` | {v.causality} | {v.type} | {v.unit or ''} | {start} | {v.description or ''} |")
    return "\n".join(lines)
