"""The measurement record of DESIGN §8: what the replay FMU reads and twin experiments write.

CSV, comma-separated, one header line, SI units::

    t,F,chi,q1,q2,u1,u2

``t`` strictly increasing and uniformly sampled, ``chi`` 0 or 1; the q and u
columns may be absent. With several inputs or contacts the columns are
``F1 … Fr`` and ``chi1 … chim``. Bad files are refused with a
:class:`~syncobs.exceptions.MeasurementFileError` naming file, line and column.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from . import native
from .exceptions import MeasurementFileError
from .outputs import atomic_path
from .record import Measurement

__all__ = ["Measurement", "read_csv", "write_csv", "read_measurement", "write_measurement", "column_names",
           "as_csv"]


def column_names(r: int, m: int, n: int | None) -> list[str]:
    """CSV header for r inputs, m contacts and n coordinates (None: no q/u columns)."""
    names = ["t"]
    names += ["F"] if r == 1 else [f"F{j + 1}" for j in range(r)]
    names += ["chi"] if m == 1 else [f"chi{i + 1}" for i in range(m)]
    if n:
        names += [f"q{i + 1}" for i in range(n)] + [f"u{i + 1}" for i in range(n)]
    return names


def write_csv(measurement: Measurement, path: str | Path) -> None:
    """Write a measurement as the CSV of DESIGN §8 (17 significant digits: lossless), into a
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
        that decrease — with file, line (as in the file) and column.
    """
    try:
        data = native.csv_read(path, n)
    except native.CsvError as exc:
        raise MeasurementFileError(str(exc)) from None
    return Measurement(t=data["t"], F=data["F"], chi=data["chi"].astype(np.int8), q=data["q"], u=data["u"],
                       collisions=None if data["collisions"] is None else data["collisions"].astype(np.int64),
                       t_collision=data["t_collision"])


def as_csv(path: str | Path) -> Path:
    """A measurement file as the CSV of DESIGN §8, for the replay FMUs: the file itself, or for a
    syncobs MCAP file a CSV copy in a cache folder of the temporary directory (made once per file
    version)."""
    path = Path(path)
    if path.suffix.lower() != ".mcap":
        return path
    import hashlib
    import tempfile
    stat = path.stat()
    key = hashlib.sha256(f"{path.resolve()}|{stat.st_mtime_ns}|{stat.st_size}".encode()).hexdigest()[:20]
    out = Path(tempfile.gettempdir()) / "syncobs-measurements" / f"{path.stem}-{key}.csv"
    if not out.is_file():
        out.parent.mkdir(parents=True, exist_ok=True)
        write_csv(read_measurement(path), out)
    return out


def read_measurement(path: str | Path, *, n: int | None = None) -> Measurement:
    """Read a measurement from a CSV file or, for ``.mcap``, a syncobs MCAP file."""
    if Path(path).suffix.lower() == ".mcap":
        from .mcaplog.measurement import read_measurement_mcap  # the MCAP libraries only for MCAP files

        return read_measurement_mcap(path, n=n)
    return read_csv(path, n=n)


def write_measurement(measurement: Measurement, path: str | Path) -> None:
    """Write a measurement as CSV or, for ``.mcap``, as a syncobs MCAP file (much faster for long records)."""
    if Path(path).suffix.lower() == ".mcap":
        from .mcaplog.measurement import write_measurement_mcap

        write_measurement_mcap(measurement, path)
    else:
        write_csv(measurement, path)
