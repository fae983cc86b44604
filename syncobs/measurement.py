"""The measurement record of DESIGN §8: what the replay FMU reads and twin experiments write.

CSV, comma-separated, one header line, SI units::

    t,F,chi,q1,q2,u1,u2

``t`` strictly increasing and uniformly sampled, ``chi`` 0 or 1; the q and u
columns may be absent. With several inputs or contacts the columns are
``F1 … Fr`` and ``chi1 … chim``. Bad files are refused with a
:class:`~syncobs.exceptions.MeasurementFileError` naming file, line and column.
"""

from __future__ import annotations

import csv
import io
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .exceptions import MeasurementFileError

__all__ = ["Measurement", "read_csv", "write_csv", "read_measurement", "write_measurement", "column_names"]

UNIFORM_RTOL = 1e-6
"""Largest relative deviation of a time step from the mean step for a uniformly sampled file."""


def column_names(r: int, m: int, n: int | None) -> list[str]:
    """CSV header for r inputs, m contacts and n coordinates (None: no q/u columns)."""
    names = ["t"]
    names += ["F"] if r == 1 else [f"F{j + 1}" for j in range(r)]
    names += ["chi"] if m == 1 else [f"chi{i + 1}" for i in range(m)]
    if n:
        names += [f"q{i + 1}" for i in range(n)] + [f"u{i + 1}" for i in range(n)]
    return names


@dataclass(frozen=True, eq=False)
class Measurement:
    """A measured record.

    Attributes
    ----------
    t : ndarray, shape (N,)
        Sample times, s, uniformly spaced.
    F : ndarray, shape (N, r)
        Measured inputs, N.
    chi : ndarray, shape (N, m), int8
        Measured contact signal.
    q, u : ndarray, shape (N, n), or None
        Measured positions (m) and velocities (m/s), if any.
    """

    t: np.ndarray
    F: np.ndarray
    chi: np.ndarray
    q: np.ndarray | None = None
    u: np.ndarray | None = None

    @property
    def h(self) -> float:
        """Sample period, s."""
        return float((self.t[-1] - self.t[0]) / (len(self.t) - 1)) if len(self.t) > 1 else float("nan")

    def __len__(self) -> int:
        return int(self.t.shape[0])

    def window(self, start: float, stop: float) -> Measurement:
        """The samples with ``start ≤ t ≤ stop``."""
        sel = (self.t >= start) & (self.t <= stop)
        return Measurement(self.t[sel], self.F[sel], self.chi[sel],
                           None if self.q is None else self.q[sel], None if self.u is None else self.u[sel])


def write_csv(measurement: Measurement, path: str | Path) -> None:
    """Write a measurement as the CSV of DESIGN §8 (17 significant digits: lossless)."""
    n = None if measurement.q is None else measurement.q.shape[1]
    header = column_names(measurement.F.shape[1], measurement.chi.shape[1], n)
    cols = [measurement.t[:, None], measurement.F, measurement.chi.astype(float)]
    if n:
        cols += [measurement.q, measurement.u]
    data = np.hstack(cols)
    fmt = ["%.17g"] * data.shape[1]
    for j in range(1 + measurement.F.shape[1], 1 + measurement.F.shape[1] + measurement.chi.shape[1]):
        fmt[j] = "%d"
    np.savetxt(path, data, delimiter=",", header=",".join(header), comments="", fmt=fmt)


def _locate_bad_value(path: Path, header: list[str]) -> MeasurementFileError:
    with path.open(newline="", encoding="utf-8") as fh:
        reader = csv.reader(fh)
        next(reader)
        for line_no, row in enumerate(reader, start=2):
            if len(row) != len(header):
                return MeasurementFileError(
                    f"{path}, line {line_no}: {len(row)} values, the header has {len(header)} columns")
            for col_no, (name, text) in enumerate(zip(header, row), start=1):
                try:
                    float(text)
                except ValueError:
                    return MeasurementFileError(
                        f"{path}, line {line_no}, column {col_no} ({name}): {text!r} is not a number")
    return MeasurementFileError(f"{path}: cannot be read as numbers")


def read_csv(path: str | Path, *, n: int | None = None) -> Measurement:
    """Read and validate a measurement CSV.

    Parameters
    ----------
    path : path-like
    n : int, optional
        Expected number of coordinates: q1…qn, u1…un, if present, must be that many.

    Raises
    ------
    MeasurementFileError
        Missing file or column, a value that is not a number, NaN, time not
        strictly increasing or not uniform, chi not 0/1 — with file, line and column.
    """
    path = Path(path)
    if not path.is_file():
        raise MeasurementFileError(f"{path}: no such file")
    with path.open(encoding="utf-8") as fh:
        header_line = fh.readline()
    header = [h.strip() for h in next(csv.reader(io.StringIO(header_line)), [])]
    if not header or header == [""]:
        raise MeasurementFileError(f"{path}, line 1: empty file, expected the header t,F,chi,…")
    pos = {name: j for j, name in enumerate(header)}
    if len(pos) != len(header):
        raise MeasurementFileError(f"{path}, line 1: a column name appears twice in {header_line.strip()!r}")
    if "t" not in pos:
        raise MeasurementFileError(f"{path}, line 1: missing column 't'")
    f_cols = ["F"] if "F" in pos else sorted((c for c in pos if c[:1] == "F" and c[1:].isdigit()), key=lambda c: int(c[1:]))
    chi_cols = ["chi"] if "chi" in pos else sorted((c for c in pos if c.startswith("chi") and c[3:].isdigit()),
                                                   key=lambda c: int(c[3:]))
    if not f_cols:
        raise MeasurementFileError(f"{path}, line 1: missing column 'F'")
    if not chi_cols:
        raise MeasurementFileError(f"{path}, line 1: missing column 'chi'")
    q_cols = sorted((c for c in pos if c[:1] == "q" and c[1:].isdigit()), key=lambda c: int(c[1:]))
    n_file = len(q_cols)
    if n is not None and n_file not in (0, n):
        raise MeasurementFileError(f"{path}, line 1: expected columns q1…q{n}, found {q_cols or 'none'}")
    for name in [f"q{i + 1}" for i in range(n_file)] + [f"u{i + 1}" for i in range(n_file)]:
        if name not in pos:
            raise MeasurementFileError(f"{path}, line 1: missing column '{name}'")

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)  # "input contained no data": reported below
            data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    except ValueError:
        raise _locate_bad_value(path, header) from None
    if data.shape[0] == 0:
        raise MeasurementFileError(f"{path}: no data lines after the header")
    if data.shape[1] != len(header):
        raise _locate_bad_value(path, header)
    bad = ~np.isfinite(data)
    if np.any(bad):
        k, j = np.argwhere(bad)[0]
        raise MeasurementFileError(f"{path}, line {k + 2}, column {j + 1} ({header[j]}): {float(data[k, j])} is not finite")

    t = data[:, pos["t"]]
    col_t = pos["t"] + 1
    if t.size > 1:
        dt = np.diff(t)
        if np.any(dt <= 0.0):
            k = int(np.flatnonzero(dt <= 0.0)[0]) + 1
            raise MeasurementFileError(
                f"{path}, line {k + 2}, column {col_t} (t): time {float(t[k])!r} does not increase (previous {float(t[k - 1])!r})")
        h = (t[-1] - t[0]) / (t.size - 1)
        dev = np.abs(dt - h) > UNIFORM_RTOL * h + 4 * np.spacing(np.abs(t[1:]))
        if np.any(dev):
            k = int(np.flatnonzero(dev)[0]) + 1
            raise MeasurementFileError(
                f"{path}, line {k + 2}, column {col_t} (t): not uniformly sampled "
                f"(step {dt[k - 1]:.9g} s, mean step {h:.9g} s)")
    chi = data[:, [pos[c] for c in chi_cols]]
    bad = (chi != 0.0) & (chi != 1.0)
    if np.any(bad):
        k, i = np.argwhere(bad)[0]
        name = chi_cols[i]
        raise MeasurementFileError(
            f"{path}, line {k + 2}, column {pos[name] + 1} ({name}): chi must be 0 or 1, got {float(chi[k, i])!r}")
    q = data[:, [pos[c] for c in q_cols]] if n_file else None
    u = data[:, [pos[f"u{i + 1}"] for i in range(n_file)]] if n_file else None
    return Measurement(
        t=np.ascontiguousarray(t),
        F=np.ascontiguousarray(data[:, [pos[c] for c in f_cols]]),
        chi=chi.astype(np.int8),
        q=None if q is None else np.ascontiguousarray(q),
        u=None if u is None else np.ascontiguousarray(u),
    )



def read_measurement(path: str | Path, *, n: int | None = None) -> Measurement:
    """Read a measurement from a CSV file or, for ``.mcap``, a syncobs MCAP file."""
    if Path(path).suffix.lower() == ".mcap":
        from .mcaplog.measurement import read_measurement_mcap
        return read_measurement_mcap(path, n=n)
    return read_csv(path, n=n)


def write_measurement(measurement: Measurement, path: str | Path) -> None:
    """Write a measurement as CSV or, for ``.mcap``, as a syncobs MCAP file (much faster for long records)."""
    if Path(path).suffix.lower() == ".mcap":
        from .mcaplog.measurement import write_measurement_mcap
        write_measurement_mcap(measurement, path)
    else:
        write_csv(measurement, path)
