"""The measurement record of docs/design.md §8: what the replay FMU reads and twin experiments write.

CSV, comma-separated, one header line, SI units::

    t,F,chi,q1,q2,u1,u2

``t`` strictly increasing and uniformly sampled, ``chi`` 0 or 1; the q and u
columns may be absent. With several inputs or contacts the columns are
``F1 … Fr`` and ``chi1 … chim``. Bad files are refused with a
:class:`~syncobs.exceptions.MeasurementFileError` naming file, line and column.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import shutil
import stat
import tempfile
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from . import native
from ._checks import input_file
from .exceptions import MeasurementFileError, OutputError
from .outputs import atomic_path
from .record import Measurement

__all__ = ["Measurement", "read_csv", "write_csv", "read_measurement", "write_measurement", "column_names",
           "as_csv", "MeasurementCache", "clean_cache", "MeasurementSpan", "measurement_span"]


@dataclass(frozen=True)
class MeasurementCache:
    """Where :func:`as_csv` keeps the CSV copies of MCAP measurements that the replay FMUs read, and how many.

    The folder is private: created with mode 0700 and, before every use, checked to be a folder (not a
    symlink) owned by this user that no one else may enter; otherwise it is refused. A copy is named by
    content hashes, ``<sha256 of the MCAP file>-<sha256 of the CSV>.csv`` (32 hex digits each), and is used
    only if its content still has the hash its name says (a file under a copy's name that does not is removed
    and the copy made again; files under other names are never used). Least recently used copies are removed
    beyond ``max_bytes`` or ``max_entries`` (the copy just made or used is kept even if it alone exceeds
    them), with their stamps, and so are the temporary folders of writers that are no longer running.

    A hash is read once per file version, not per use: beside each copy its stamp ``<copy>.stamp`` records,
    for the MCAP file last found to have the copy's first hash and for the copy itself, the file's identity
    when it was hashed (device, inode, size, mtime and ctime in ns). A file whose identity is still the one
    recorded is not read again. A write changes the mtime and ctime to the file system's clock at that moment
    (and restoring the mtime, as ``touch -d`` or ``rsync -t`` do, still sets the ctime), but a clock's tick is
    coarse: a write in the same tick as the one before leaves both as they were. So an identity is recorded
    only once the file's mtime and ctime are older than the moment its hashing began by more than the
    timestamps' granularity (:func:`_grain`: 2 s where they fall on whole seconds, as on FAT or ext3, else
    20 ms, above a kernel tick), so that any later write shows; a younger file is hashed again at its next use.
    A copy this module makes gets an mtime 10 s in the past: a write to it after that can only move it.
    Using a copy whose stamp holds costs a few ``stat`` calls; otherwise reading both files for their hashes.

    Attributes
    ----------
    folder : Path, optional
        Default: ``<temporary directory>/syncobs-measurements-<uid>``.
    max_bytes : int
        Bound of the copies' total size, bytes (2 GiB: six copies of a 130 s paper-twin record, 331 MB).
    max_entries : int
        Bound of the number of copies.
    """

    folder: Path | None = None
    max_bytes: int = 2 * 1024 ** 3
    max_entries: int = 16

    def path(self) -> Path:
        """The cache folder (not checked; :func:`as_csv` checks it)."""
        if self.folder is not None:
            return Path(self.folder)
        return Path(tempfile.gettempdir()) / f"syncobs-measurements-{os.getuid()}"


_ENTRY = re.compile(r"([0-9a-f]{32})-([0-9a-f]{32})\.csv")
_STAMP_SUFFIX = ".stamp"
_COARSE_GRAIN_NS = 2_000_000_000
_FINE_GRAIN_NS = 20_000_000
_COPY_AGE_NS = 10_000_000_000
_WRITING = re.compile(r"[0-9a-f]{32}\.(\d+)\.[^/]*\.part")
_STAMP_WRITING = re.compile(r"\.[0-9a-f]{32}-[0-9a-f]{32}\.csv\.stamp\.(\d+)\.\d+")
_HASH_CHUNK = 1 << 20


def column_names(r: int, m: int, n: int | None, *, collisions: bool = False, t_collision: bool = False) -> list[str]:
    """CSV header for r inputs, m contacts, n coordinates (None: no q/u columns) and the optional
    collision columns, as :func:`write_csv` writes it (the writer's own header, ``native.csv_header``)."""
    return native.csv_header(r, m, n or 0, collisions, t_collision)


def write_csv(measurement: Measurement, path: str | Path) -> None:
    """Write a measurement as the CSV of docs/design.md §8 (17 significant digits: lossless), into a
    temporary file renamed into place when complete."""
    with atomic_path(path) as tmp:
        try:
            native.csv_write(tmp, measurement.t, measurement.F, measurement.chi, measurement.q, measurement.u,
                             measurement.collisions, measurement.t_collision)
        except native.CsvError as exc:
            raise MeasurementFileError(str(exc).replace(str(tmp), str(path))) from None


def read_csv(path: str | Path, *, n: int | None = None) -> Measurement:
    """Read and validate a measurement CSV (the native core's reader, the same as the replay FMUs').

    Parameters
    ----------
    path : path-like
    n : int, optional
        Expected number of coordinates: q1…qn, u1…un, if present, must be that many.

    Raises
    ------
    MeasurementFileError
        Missing file or column, a value that is not a number, NaN, time not strictly
        increasing or not uniform, chi not 0/1, fewer than two samples, collision columns
        that decrease or count beyond 2**31 - 1 (an FMU's Integer) — with file, line (as in
        the file) and column.
    """
    try:
        data = native.csv_read(path, n)
    except native.CsvError as exc:
        raise MeasurementFileError(str(exc)) from None
    return Measurement(t=data["t"], F=data["F"], chi=data["chi"].astype(np.int8), q=data["q"], u=data["u"],
                       collisions=None if data["collisions"] is None else data["collisions"].astype(np.int64),
                       t_collision=data["t_collision"])


def _sha(path: Path) -> str:
    digest = hashlib.sha256()
    with path.open("rb") as fh:
        while chunk := fh.read(_HASH_CHUNK):
            digest.update(chunk)
    return digest.hexdigest()[:32]


def _identity(st: os.stat_result) -> list[int]:
    """What a stamp compares of a file: device, inode, size, mtime and ctime (ns)."""
    return [st.st_dev, st.st_ino, st.st_size, st.st_mtime_ns, st.st_ctime_ns]


def _grain(identity: list[int]) -> int:
    """The granularity assumed of a file's timestamps, ns: 2 s where mtime and ctime fall on whole seconds
    (FAT keeps 2 s, ext3 and HFS+ 1 s), else 20 ms (nanosecond stamps from the kernel's coarse clock, which
    advances once a tick: 1 to 10 ms)."""
    whole = identity[3] % 1_000_000_000 == 0 and identity[4] % 1_000_000_000 == 0
    return _COARSE_GRAIN_NS if whole else _FINE_GRAIN_NS


def _settled(identity: list[int], began_ns: int) -> bool:
    """Whether a file with ``identity`` when its hashing began at ``began_ns`` (``time.time_ns``) shows any
    later write: its mtime and ctime older than that by more than their granularity, so that a write from
    then on stamps later ones."""
    return max(identity[3], identity[4]) + _grain(identity) < began_ns


def _hashed(path: Path, *, follow: bool = True) -> tuple[str, list[int] | None]:
    """The file's hash and, if it may be recorded, its identity: the same before and after the reading,
    and settled (:func:`_settled`) when the reading began; else None."""
    began = time.time_ns()
    before = _identity(path.stat() if follow else path.lstat())
    digest = _sha(path)
    after = _identity(path.stat() if follow else path.lstat())
    return digest, before if before == after and _settled(before, began) else None


@dataclass(frozen=True)
class MeasurementSpan:
    """What a run's checks need of a measurement file read whole: its widths and its time span.

    Attributes
    ----------
    r, m : int
        Force and chi columns.
    n : int or None
        Coordinates q (None: no q, u columns).
    t_first, t_last : float
        First and last sample time, s.
    h : float
        :attr:`Measurement.h`, s.
    """

    r: int
    m: int
    n: int | None
    t_first: float
    t_last: float
    h: float

    @classmethod
    def of(cls, meas: Measurement) -> MeasurementSpan:
        return cls(r=int(meas.F.shape[1]), m=int(meas.chi.shape[1]), n=None if meas.q is None else int(meas.q.shape[1]),
                   t_first=float(meas.t[0]), t_last=float(meas.t[-1]), h=meas.h)


def measurement_span(path: str | Path, *, n: int | None = None,
                     cache: MeasurementCache = MeasurementCache()) -> MeasurementSpan:
    """:meth:`MeasurementSpan.of` the file read whole (:func:`read_measurement`, which refuses a bad one); for a
    syncobs MCAP file whose CSV copy's stamp holds (:class:`MeasurementCache`), the span recorded when the file
    was read whole before, under the same identity (then recorded if the stamp had none).

    Raises
    ------
    MeasurementFileError
        As :func:`read_measurement`; a recorded span with other than ``n`` coordinates as it would.
    OutputError
        A cache folder that is not private to this user.
    """
    path = Path(path)
    if path.suffix.lower() != ".mcap" or not path.is_file():
        return MeasurementSpan.of(read_measurement(path, n=n))
    found = _stamped_copy(path, _private_folder(cache.path()))
    stamp = _read_stamp(found) if found is not None else {}
    try:
        span = MeasurementSpan(**stamp["span"])
    except (KeyError, TypeError):
        span = MeasurementSpan.of(read_measurement(path, n=n))
        if found is not None:
            _write_stamp(found, stamp.get("source"), stamp.get("copy"), span)
        return span
    if n is not None and span.n is not None and span.n != n:
        raise MeasurementFileError(f"{path}: {span.n} coordinates q, expected {n}")
    return span


def _stamp_of(copy: Path) -> Path:
    return copy.with_name(copy.name + _STAMP_SUFFIX)


def _read_stamp(copy: Path) -> dict:
    """A copy's stamp: ``{"source": identity or None, "copy": identity or None, "span": MeasurementSpan fields
    or None}`` (empty if none or unreadable)."""
    try:
        stamp = json.loads(_stamp_of(copy).read_text())
    except (OSError, ValueError):
        return {}
    return stamp if isinstance(stamp, dict) else {}


def _write_stamp(copy: Path, source: list[int] | None, made: list[int] | None,
                 span: MeasurementSpan | None = None) -> None:
    """Record the identities and the span of the MCAP file the copy was made of (replacing the stamp whole;
    without ``span``, the one it had: the copy's name holds the MCAP file's hash); its mtime is the copy's
    last use."""
    stamp = _stamp_of(copy)
    kept = asdict(span) if span is not None else _read_stamp(copy).get("span")
    part = stamp.with_name(f".{stamp.name}.{os.getpid()}.{time.time_ns()}")
    part.write_text(json.dumps({"source": source, "copy": made, "span": kept}))
    os.replace(part, stamp)
    _used(copy)


def _used(copy: Path) -> None:
    """Mark a copy the most recently used: its stamp's mtime now, to the ns (not the file system's tick)."""
    now = time.time_ns()
    os.utime(_stamp_of(copy), ns=(now, now))


def _stamped_copy(path: Path, folder: Path) -> Path | None:
    """The copy of ``path`` whose stamp holds: the identity of ``path`` and of the copy as recorded."""
    source = _identity(path.stat())
    for stamp in folder.glob(f"*.csv{_STAMP_SUFFIX}"):
        copy = stamp.with_name(stamp.name[:-len(_STAMP_SUFFIX)])
        if not _ENTRY.fullmatch(copy.name) or copy.is_symlink() or not copy.is_file():
            continue
        recorded = _read_stamp(copy)
        if recorded.get("source") == source and recorded.get("copy") == _identity(copy.lstat()):
            return copy
    return None


def _private_folder(folder: Path) -> Path:
    """The cache folder, made if missing, refused unless it is a folder of this user's that only they may use."""
    try:
        folder.mkdir(mode=0o700, parents=True)
    except FileExistsError:
        pass
    st = folder.lstat()
    if stat.S_ISLNK(st.st_mode) or not stat.S_ISDIR(st.st_mode):
        why = "is not a folder (a symlink or a file)"
    elif st.st_uid != os.getuid():
        why = f"is owned by uid {st.st_uid}, not by this user (uid {os.getuid()})"
    elif st.st_mode & 0o077:
        why = f"has mode {stat.S_IMODE(st.st_mode):04o}: others may write or read it"
    else:
        return folder
    raise OutputError(f"{folder}: the measurement cache {why}; refusing to use it (remove it, or set TMPDIR)")


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def clean_cache(cache: MeasurementCache = MeasurementCache(), keep: Path | None = None) -> list[Path]:
    """Remove the cache's least recently used copies beyond its bounds (never ``keep``; a copy's last use is
    its stamp's mtime, else its own), the stamps without their copy and the temporary folders and stamps of
    writers that are no longer running (other files are left alone, and never used). Returns what was
    removed."""
    folder = _private_folder(cache.path())
    removed, entries, stamps = [], [], []
    for item in folder.iterdir():
        writing = _WRITING.fullmatch(item.name) or _STAMP_WRITING.fullmatch(item.name)
        if writing:
            if not _alive(int(writing.group(1))):
                if item.is_dir():
                    shutil.rmtree(item, ignore_errors=True)
                else:
                    item.unlink(missing_ok=True)
                removed.append(item)
        elif _ENTRY.fullmatch(item.name) and item.is_file() and not item.is_symlink():
            entries.append(item)
        elif item.name.endswith(_STAMP_SUFFIX) and _ENTRY.fullmatch(item.name[:-len(_STAMP_SUFFIX)]):
            stamps.append(item)
    used = {}
    for item in entries:
        try:
            used[item] = max(item.stat().st_mtime_ns, _stamp_of(item).stat().st_mtime_ns)
        except FileNotFoundError:
            used[item] = item.stat().st_mtime_ns
    total, count = 0, 0
    for item in sorted(entries, key=lambda e: used[e], reverse=True):
        size = item.stat().st_size
        if item == keep or (total + size <= cache.max_bytes and count < cache.max_entries):
            total, count = total + size, count + 1
            continue
        item.unlink(missing_ok=True)
        removed.append(item)
    for stamp in stamps:
        if not stamp.with_name(stamp.name[:-len(_STAMP_SUFFIX)]).is_file():
            stamp.unlink(missing_ok=True)
            removed.append(stamp)
    return removed


def as_csv(path: str | Path, cache: MeasurementCache = MeasurementCache()) -> Path:
    """A measurement file as the CSV of docs/design.md §8, for the replay FMUs: the file itself, or for a
    syncobs MCAP file its CSV copy in the private cache (:class:`MeasurementCache`: found by the MCAP
    file's content hash, verified by its own, made if missing; the cache is then trimmed to its bounds).

    Raises
    ------
    OutputError
        A cache folder that is not private to this user.
    """
    path = Path(path)
    if path.suffix.lower() != ".mcap":
        return path
    folder = _private_folder(cache.path())
    found = _stamped_copy(path, folder)
    if found is not None:
        _used(found)
        clean_cache(cache, keep=found)
        return found
    key, source = _hashed(path)
    for item in sorted(folder.glob(f"{key}-*.csv")):
        entry = _ENTRY.fullmatch(item.name)
        if entry and item.is_file() and not item.is_symlink():
            copy = _read_stamp(item).get("copy")
            if copy is not None and copy == _identity(item.lstat()):  # the copy as stamped: not read again
                found = item
                break
            digest, copy = _hashed(item, follow=False)
            if digest == entry.group(2):
                found = item
                break
        item.unlink(missing_ok=True)  # not the copy its name says: made again below
        _stamp_of(item).unlink(missing_ok=True)
    span = None
    if found is None:
        found, copy, span = _make_copy(path, key, folder)
    _write_stamp(found, source, copy, span)
    clean_cache(cache, keep=found)
    return found


def _make_copy(path: Path, key: str, folder: Path) -> tuple[Path, list[int] | None, MeasurementSpan]:
    """The CSV copy of ``path`` (whose hash is ``key``) made in ``folder``, its identity once in place, its
    mtime set :data:`_COPY_AGE_NS` in the past (None if it changed meanwhile), and the span of ``path``."""
    scratch = Path(tempfile.mkdtemp(prefix=f"{key}.{os.getpid()}.", suffix=".part", dir=folder))
    try:
        made = scratch / "measurement.csv"
        meas = read_measurement(path)
        write_csv(meas, made)
        digest = _sha(made)
        began = time.time_ns()
        os.utime(made, ns=(began, began - _COPY_AGE_NS))
        found = folder / f"{key}-{digest}.csv"
        os.replace(made, found)
    finally:
        shutil.rmtree(scratch, ignore_errors=True)
    placed = _identity(found.lstat())
    return found, placed if placed[3] == began - _COPY_AGE_NS else None, MeasurementSpan.of(meas)


def read_measurement(path: str | Path, *, n: int | None = None) -> Measurement:
    """Read a measurement from a CSV file or, for ``.mcap``, a syncobs MCAP file (a regular file: not a
    named pipe, which would block the reader)."""
    input_file(path, "measurement file", MeasurementFileError)
    if Path(path).suffix.lower() == ".mcap":
        from .mcaplog.measurement import read_measurement_mcap  # the MCAP libraries only for MCAP files

        return read_measurement_mcap(path, n=n)
    return read_csv(path, n=n)


def write_measurement(measurement: Measurement, path: str | Path, metadata: dict[str, str] | None = None) -> None:
    """Write a measurement as CSV or, for ``.mcap``, as a syncobs MCAP file (much faster for long records;
    ``metadata`` goes into its metadata record, a CSV file has none)."""
    if Path(path).suffix.lower() == ".mcap":
        from .mcaplog.measurement import write_measurement_mcap

        write_measurement_mcap(measurement, path, metadata=metadata)
    else:
        write_csv(measurement, path)
