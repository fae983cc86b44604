"""Where the FMUs of a scenario come from: a path, or one of ours, built on demand.

Our FMUs are built once per (syncobs sources, model) into a cache folder
(``$SYNCOBS_FMU_CACHE`` or ``~/.cache/syncobs/fmus``), keyed by a hash of both,
so a scenario run never uses FMUs older than the code.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

from ..model import VibroImpactSystem
from ..shipped import fmu_scripts_dir, package_dir

__all__ = ["resolve_fmu", "fmu_cache_dir"]


def fmu_cache_dir(model: VibroImpactSystem, native: bool = False, fmi_version: str = "2.0") -> Path:
    """The folder holding our FMUs of one kind and FMI version for this model and these sources (Python and C)."""
    from ..native.build import source_hash
    h = hashlib.sha256(model.to_toml().encode())
    h.update(source_hash().encode())
    h.update(b"native" if native else b"pythonfmu")
    if fmi_version != "2.0":
        h.update(f"FMI {fmi_version}".encode())
    for folder in (package_dir(), fmu_scripts_dir()):
        for f in sorted(folder.rglob("*.py")):
            h.update(f"{folder.name}/{f.relative_to(folder).as_posix()}".encode())
            h.update(f.read_bytes())
    base = Path(os.environ.get("SYNCOBS_FMU_CACHE", Path.home() / ".cache" / "syncobs" / "fmus"))
    return base / h.hexdigest()[:16]


def resolve_fmu(fmu: str, model: VibroImpactSystem, log=None, native: bool = False, fmi_version: str = "2.0") -> Path:
    """The .fmu file for a scenario's ``fmu`` entry (building ours, of the kind and FMI version asked for, when
    needed: ``SyncObserver.fmu``, ``SyncObserver_fmi3.fmu``)."""
    from ..fmi.build import build_fmus, fmu_file_name
    from ..fmi.interface import FMUS

    if fmu not in FMUS:
        return Path(fmu)
    folder = fmu_cache_dir(model, native, fmi_version)
    path = folder / fmu_file_name(fmu, fmi_version)
    if not path.is_file():
        if log:
            kind = "native" if native else "pythonfmu"
            log(f"building the {kind} FMI {fmi_version} FMUs for {model.name} into {folder} (once) …")
        tmp = folder.with_name(folder.name + f".tmp{os.getpid()}")
        built = build_fmus(fmu_scripts_dir(), tmp, model=model, native=native, fmi_version=fmi_version)
        folder.mkdir(parents=True, exist_ok=True)
        for f in built:
            os.replace(f, folder / f.name)
        tmp.rmdir()
    return path
