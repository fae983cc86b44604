"""A measurement record (docs/design.md §8) as a syncobs MCAP file — the fast alternative to the CSV.

Written as one instance, ``measurement``, whose block topic holds ``F[j]``,
``chi[i]``, ``q[i]``, ``u[i]`` and, where the record has them, the collision channels
``collisions[i]`` and ``t_collision[i]`` (the names of the replay FMU's outputs). Read from such a file, or from any syncobs run
log: the instance named ``measurement``, or else the one instance that logs F and chi.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..exceptions import MeasurementFileError
from ..record import Measurement
from .reader import read_run
from .writer import RunWriter

__all__ = ["write_measurement_mcap", "read_measurement_mcap", "MEASUREMENT_INSTANCE"]

MEASUREMENT_INSTANCE = "measurement"
_MAX_COUNT = 2**31 - 1
"""The largest collision count an FMU's Integer output holds (the CSV reader's limit too)."""


def write_measurement_mcap(meas: Measurement, path: str | Path, block_steps: int = 10000,
                           metadata: dict[str, str] | None = None) -> None:
    """Write ``meas`` as a syncobs MCAP file (with ``metadata`` in its metadata record)."""
    r, m = meas.F.shape[1], meas.chi.shape[1]
    names = [f"F[{j + 1}]" for j in range(r)] + [f"chi[{i + 1}]" for i in range(m)]
    cols = [meas.F, meas.chi.astype(float)]
    if meas.q is not None:
        n = meas.q.shape[1]
        names += [f"q[{i + 1}]" for i in range(n)] + [f"u[{i + 1}]" for i in range(n)]
        cols += [meas.q, meas.u]
    for name, channel in (("collisions", meas.collisions), ("t_collision", meas.t_collision)):
        if channel is not None:
            names += [f"{name}[{i + 1}]" for i in range(m)]
            cols.append(np.asarray(channel, dtype=float))
    data = np.hstack(cols)
    writer = RunWriter(path, meas.h, float(meas.t[0]))
    try:
        writer.add_instance(MEASUREMENT_INSTANCE, names)
        for start in range(0, len(meas), block_steps):
            writer.write_block(MEASUREMENT_INSTANCE, start, data[start:start + block_steps])
    except BaseException:
        writer.abort()  # a measurement is whole or absent: no half record under the file's name
        raise
    writer.close({**(metadata or {}), "scenario": "measurement", "ended": "completed", "steps": len(meas) - 1,
                  "step": repr(meas.h), "start_time": repr(float(meas.t[0]))})


def read_measurement_mcap(path: str | Path, n: int | None = None) -> Measurement:
    """Read a measurement from a syncobs MCAP file (see the module docstring)."""
    path = Path(path)
    if not path.is_file():
        raise MeasurementFileError(f"{path}: no such file")
    try:
        run = read_run(path)
    except Exception as exc:  # noqa: BLE001 - any decoding failure is a bad file
        raise MeasurementFileError(f"{path}: not a readable syncobs MCAP file ({exc})") from None
    candidates = [MEASUREMENT_INSTANCE] if MEASUREMENT_INSTANCE in run.data else [
        name for name, cols in run.data.items() if "F[1]" in cols and "chi[1]" in cols]
    if len(candidates) != 1:
        raise MeasurementFileError(f"{path}: no single instance with F and chi (instances: {', '.join(run.data)})")
    cols = run.data[candidates[0]]

    def vec(name):
        k, out = 1, []
        while f"{name}[{k}]" in cols:
            out.append(cols[f"{name}[{k}]"])
            k += 1
        return np.column_stack(out) if out else None

    q, u = vec("q"), vec("u")
    if n is not None and q is not None and q.shape[1] != n:
        raise MeasurementFileError(f"{path}: {q.shape[1]} coordinates q, expected {n}")
    chi = vec("chi")
    if np.any((chi != 0.0) & (chi != 1.0)):
        raise MeasurementFileError(f"{path}: chi must be 0 or 1")
    collisions, t_collision = vec("collisions"), vec("t_collision")
    for name, channel in (("collisions", collisions), ("t_collision", t_collision)):
        if channel is not None and channel.shape[1] != chi.shape[1]:
            raise MeasurementFileError(f"{path}: {channel.shape[1]} columns {name}, expected one per contact "
                                       f"({chi.shape[1]})")
    if collisions is not None:
        if not np.all((collisions >= 0) & (collisions <= _MAX_COUNT) & (collisions == np.floor(collisions))):
            raise MeasurementFileError(f"{path}: collisions must be whole counts from 0 to {_MAX_COUNT}")
        if np.any(np.diff(collisions, axis=0) < 0):
            raise MeasurementFileError(f"{path}: collisions must not decrease")
        collisions = collisions.astype(np.int64)
    if t_collision is not None and not np.all(np.isfinite(t_collision)):
        raise MeasurementFileError(f"{path}: t_collision must be finite (-1: no collision yet)")
    return Measurement(t=cols["t"].copy(), F=vec("F"), chi=chi.astype(np.int8), q=q, u=u, collisions=collisions,
                       t_collision=t_collision)
