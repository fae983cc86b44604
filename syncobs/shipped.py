"""What ships inside the package: the FMU scripts (``fmu_src/`` in the source tree, the
package ``syncobs.fmu_src`` when installed) and the scenarios and sweeps (``scenarios/``,
``syncobs.scenarios``). Found through :mod:`importlib.resources`, so an editable install, a
wheel and a source checkout all find the same files.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

__all__ = ["fmu_scripts_dir", "scenarios_dir", "sweeps_dir", "package_dir", "find_shipped"]


def _folder(package: str) -> Path:
    root = resources.files(package)
    if not isinstance(root, Path):  # a zipped install: our FMU builds and runs need real files
        raise RuntimeError(f"syncobs needs its package files on disk; {package} is in {root}")
    return root


def package_dir() -> Path:
    """The folder of the ``syncobs`` package."""
    return _folder("syncobs")


def fmu_scripts_dir() -> Path:
    """The folder of the pythonfmu FMU scripts."""
    return _folder("syncobs.fmu_src")


def scenarios_dir() -> Path:
    """The folder of the shipped scenarios."""
    return _folder("syncobs.scenarios")


def sweeps_dir() -> Path:
    """The folder of the shipped sweep files."""
    return scenarios_dir() / "sweeps"


def find_shipped(name: str | Path, folder: Path) -> Path:
    """``name`` itself if it is a file; a bare name (``sync_demo``) found as ``folder/<name>.toml``;
    otherwise ``name`` unchanged (the caller reports the missing file)."""
    path = Path(name)
    if not path.is_file() and path.suffix == "" and len(path.parts) == 1 and (folder / f"{path.name}.toml").is_file():
        return folder / f"{path.name}.toml"
    return path
