"""Writing outputs without destroying anything: the checks every command makes before it
writes a file (not one of its inputs, not an existing file unless asked to, a name that stays
in its folder) and the writing itself (a temporary file in the destination folder, renamed into
place when complete).
"""

from __future__ import annotations

import os
import re
from contextlib import contextmanager
from pathlib import Path
from typing import Iterable, Iterator

from .exceptions import OutputError

__all__ = ["check_output", "check_name", "partial_path", "atomic_write", "write_text", "save_figure", "is_ours", "OutputError"]

_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.+-]*")
_MCAP_MAGIC = b"\x89MCAP0\r\n"


def check_name(name: str, what: str) -> str:
    """A name that becomes part of file names (a scenario's, a sweep's): letters, digits and ``_.+-``,
    so that it cannot leave its output folder (no ``/``, no ``..``)."""
    if not isinstance(name, str) or not _NAME.fullmatch(name) or ".." in name:
        raise OutputError(f"{what} {name!r} must be letters, digits and _ . + - (it names files; no / or ..)")
    return name


def partial_path(path: Path) -> Path:
    """Where an output is written until it is complete: ``<name>.part`` beside it."""
    return path.with_name(path.name + ".part")


def is_ours(path: Path) -> bool:
    """Whether a file is one syncobs writes (an MCAP log or measurement, a measurement CSV, a sweep's or a
    report's file), which an ``overwrite = true`` may replace; any other file needs ``--force``."""
    try:
        with path.open("rb") as fh:
            head = fh.read(4096)
    except OSError:
        return False
    if head.startswith(_MCAP_MAGIC):
        return b"syncobs" in head
    first = head.split(b"\n", 1)[0].strip()
    return first.startswith(b"t,F") or first.startswith(b"sample,") or path.suffix in (".png", ".md", ".html", ".json")


def check_output(path: str | Path, *, inputs: Iterable[str | Path] = (), force: bool = False,
                 overwrite: bool | None = None, what: str = "output") -> Path:
    """Refuse an output that is one of the run's inputs, or that exists (unless ``force``; or
    ``overwrite`` and the file is one of ours). ``overwrite`` is a scenario's key: None for an
    output that is not a scenario's (the message then names ``--force`` only).

    Raises
    ------
    OutputError
        Naming the file and what to do.
    """
    path = Path(path)
    target = path.resolve()
    for item in inputs:
        if item is not None and Path(item).resolve() == target:
            raise OutputError(f"{what} {path} is also an input of this run ({item}): refusing to write over it")
    if path.is_dir():
        raise OutputError(f"{what} {path} is a folder")
    if path.exists() and not force and not (overwrite and is_ours(path)):
        hint = "pass --force (or set overwrite = true in the scenario) to replace it" if overwrite is False else \
            "pass --force to replace it"
        raise OutputError(f"{what} {path} exists; {hint}")
    return path


@contextmanager
def atomic_write(path: str | Path, mode: str = "wb") -> Iterator:
    """Open ``<path>.part`` for writing; on success it replaces ``path``, on failure it is removed."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    part = partial_path(path)
    try:
        with part.open(mode) as fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(part, path)
    except BaseException:
        part.unlink(missing_ok=True)
        raise


def write_text(path: str | Path, text: str) -> Path:
    """A text file written whole or not at all."""
    with atomic_write(path, "w") as fh:
        fh.write(text)
    return Path(path)


def save_figure(fig, path: str | Path, dpi: int = 110) -> Path:
    """A matplotlib figure written whole or not at all (format from the suffix)."""
    path = Path(path)
    with atomic_write(path, "wb") as fh:
        fig.savefig(fh, dpi=dpi, format=path.suffix.lstrip(".") or "png")
    return path
