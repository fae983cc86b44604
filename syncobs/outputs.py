"""Writing outputs without destroying anything: the checks every command makes before it
writes a file (not one of its inputs, not an existing file unless asked to, a name that stays
in its folder), the writing itself (a temporary file in the destination folder, renamed into
place when complete) and the lock that keeps two processes from writing the same output.

Every temporary file is ``<name>.<pid>.<random>.part`` beside its output, created with
``O_CREAT | O_EXCL | O_NOFOLLOW``: unique per process and per write, never a file or symlink
that was there before (:func:`open_partial`; :func:`partial_files` finds those of an output, e.g.
the log of a run that was killed). A writer that opens its file by name (the native CSV writer)
gets a path inside a fresh private folder there (:func:`atomic_path`). A run or a sweep holds
:func:`output_lock` on its outputs: ``.<name>.lock`` beside each, an ``flock`` released when the
process ends however it ends (a lock file left by a dead process is taken over), holding the pid
of the process that writes.
"""

from __future__ import annotations

import errno
import fcntl
import os
import re
import secrets
import shutil
import stat
import tempfile
from contextlib import contextmanager
from pathlib import Path
from typing import IO, Iterable, Iterator

from .exceptions import OutputError

__all__ = ["check_output", "check_name", "partial_path", "partial_files", "output_of", "open_partial", "atomic_write",
           "atomic_path", "output_lock", "lock_path", "OutputBusyError", "write_text", "save_figure", "is_ours",
           "OutputError"]

_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.+-]*")
_MCAP_MAGIC = b"\x89MCAP0\r\n"
_PART = re.compile(r"(\.\d+\.[0-9a-f]+)?\.part$")
_PART_FLAGS = os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW | os.O_CLOEXEC


class OutputBusyError(OutputError):
    """An output another process is writing (it holds the output's lock); the message names the process."""


def check_name(name: str, what: str) -> str:
    """A name that becomes part of file names (a scenario's, a sweep's): letters, digits and ``_.+-``,
    so that it cannot leave its output folder (no ``/``, no ``..``)."""
    if not isinstance(name, str) or not _NAME.fullmatch(name) or ".." in name:
        raise OutputError(f"{what} {name!r} must be letters, digits and _ . + - (it names files; no / or ..)")
    return name


def partial_path(path: str | Path) -> Path:
    """A new name for an output while it is written: ``<name>.<pid>.<random>.part`` beside it (unique per
    process and per call; :func:`open_partial` creates it exclusively)."""
    path = Path(path)
    return path.with_name(f"{path.name}.{os.getpid()}.{secrets.token_hex(6)}.part")


def partial_files(path: str | Path) -> list[Path]:
    """The unfinished temporary files of ``path`` (a writer killed before it renamed its file), newest first:
    ``<name>.<pid>.<random>.part``, and ``<name>.part`` of earlier versions."""
    path = Path(path)
    pattern = re.compile(re.escape(path.name) + _PART.pattern)
    found = []
    try:
        names = [p for p in path.parent.iterdir() if pattern.match(p.name)]
    except OSError:
        return []
    for p in names:
        try:
            st = p.stat(follow_symlinks=False)
        except OSError:  # renamed into place meanwhile
            continue
        if stat.S_ISREG(st.st_mode):
            found.append((st.st_mtime_ns, p))
    return [p for _, p in sorted(found, reverse=True)]


def output_of(path: str | Path) -> Path:
    """The output a temporary file of :func:`partial_path` (or an earlier ``<name>.part``) is written for;
    any other path itself."""
    path = Path(path)
    return path.with_name(_PART.sub("", path.name))


def open_partial(path: str | Path, mode: str = "wb") -> tuple[IO, Path]:
    """Create and open a new temporary file for ``path`` beside it (:func:`partial_path`), exclusively: never
    a file or a symlink that was there (``O_EXCL | O_NOFOLLOW``). Returns the open file and its path."""
    path = Path(path)
    if mode not in ("wb", "w"):
        raise ValueError(f"open_partial: mode must be 'wb' or 'w', got {mode!r}")
    for _ in range(100):
        part = partial_path(path)
        try:
            fd = os.open(part, _PART_FLAGS, 0o666)
        except FileExistsError:
            continue
        return (os.fdopen(fd, "wb") if mode == "wb" else os.fdopen(fd, "w", encoding="utf-8")), part
    raise OutputError(f"{path}: could not create a temporary file beside it")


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
    """Open a new temporary file beside ``path`` (:func:`open_partial`); on success it replaces ``path``,
    on failure it is removed."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fh, part = open_partial(path, mode)
    try:
        with fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(part, path)
    except BaseException:
        part.unlink(missing_ok=True)
        raise


@contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """A path for a writer that opens its file by name: ``<name>`` inside a new private folder
    (``.<name>.<random>.part``, mode 0700) beside ``path``; on success the file replaces ``path``, and the
    folder is removed either way."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    folder = Path(tempfile.mkdtemp(prefix=f".{path.name}.{os.getpid()}.", suffix=".part", dir=path.parent))
    try:
        yield folder / path.name
        os.replace(folder / path.name, path)
    finally:
        shutil.rmtree(folder, ignore_errors=True)


def lock_path(path: str | Path) -> Path:
    """The lock file of an output: ``.<name>.lock`` beside it."""
    path = Path(path)
    return path.with_name(f".{path.name}.lock")


def _holder(fd: int) -> str:
    try:
        text = os.pread(fd, 200, 0).decode("utf-8", "replace").split()
    except OSError:
        text = []
    return f"process {text[0]}" if text and text[0].isdigit() else "another process"


def _acquire(path: Path, what: str) -> tuple[int, Path]:
    lock = lock_path(path)
    while True:
        try:
            fd = os.open(lock, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW | os.O_CLOEXEC, 0o644)
        except OSError as exc:
            why = "is a symlink" if exc.errno == errno.ELOOP else f"cannot be opened ({exc.strerror})"
            raise OutputError(f"{what} {path}: its lock file {lock} {why}; refusing to write") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = _holder(fd)
            os.close(fd)
            raise OutputBusyError(f"{what} {path} is being written by {holder} (lock {lock}); wait for it to end "
                                  "or choose another output") from None
        try:
            same = os.stat(lock, follow_symlinks=False).st_ino == os.fstat(fd).st_ino
        except FileNotFoundError:
            same = False
        if same:  # not a lock file its last holder removed while we waited for it
            os.ftruncate(fd, 0)
            os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
            return fd, lock
        os.close(fd)


@contextmanager
def output_lock(paths: Iterable[str | Path | None], what: str = "output") -> Iterator[None]:
    """Hold the lock of each output in ``paths`` (None entries skipped) for the ``with`` block, or refuse.

    Raises
    ------
    OutputBusyError
        Another process holds one of the locks; the message names its pid.
    OutputError
        A lock file that is a symlink or cannot be created.
    """
    targets = []
    for p in paths:
        if p is not None:
            p = Path(p)
            p.parent.mkdir(parents=True, exist_ok=True)
            targets.append(p.parent.resolve() / p.name)
    held: list[tuple[int, Path]] = []
    try:
        for target in sorted(set(targets)):
            held.append(_acquire(target, what))
        yield
    finally:
        for fd, lock in reversed(held):
            try:
                lock.unlink(missing_ok=True)
            finally:
                os.close(fd)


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
