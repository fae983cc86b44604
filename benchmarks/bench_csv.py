"""Measurement CSV benchmark: so_csv_write and so_csv_read of a long record, this tree's core against another build.

    .venv/bin/python benchmarks/bench_csv.py --old /path/to/libsyncobs.so [--rows 2600000] [--repeat 3]

The record has the columns of a paper-twin measurement with its onset inputs (t, F, chi, collisions,
t_collision, q1, q2, u1, u2); ``--rows 2600000`` is the 130 s record at 20 kHz. Each library writes it
(median of ``--repeat``) and reads the file the first library wrote (median of ``--repeat``); the files
written must be byte-identical and the arrays read bit-identical, else the benchmark stops. ``--old``
names the host library of another build (e.g. the main branch's ``syncobs/native/_build/host/``); the
two must share the so_measurement ABI of csv.h.
"""

from __future__ import annotations

import argparse
import ctypes
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from syncobs import native  # noqa: E402

FIELDS = [name for name, _ in native._csv_columns()]


def record(rows: int) -> dict[str, np.ndarray]:
    """A measurement of `rows` samples at 20 kHz with the value spread of a simulated one."""
    rng = np.random.default_rng(1)
    t = np.arange(rows) * 5e-5
    chi = (np.sin(2 * np.pi * 7.0 * t) > 0.6).astype(np.float64)[:, None]
    onsets = np.concatenate([[0.0], np.diff(chi[:, 0]) > 0]).astype(np.float64)
    collisions = np.cumsum(onsets)[:, None]
    last = np.where(onsets > 0, t, -1.0)
    t_collision = np.maximum.accumulate(last)[:, None]
    q = np.column_stack([1e-3 * np.sin(2 * np.pi * 7.0 * t), 1e-3 * np.cos(2 * np.pi * 3.0 * t)]) + rng.normal(0, 1e-6, (rows, 2))
    u = np.gradient(q, t, axis=0)
    F = 2.0 * np.sin(2 * np.pi * 7.0 * t)[:, None] + rng.normal(0, 0.01, (rows, 1))
    return {"t": t, "F": F, "chi": chi, "collisions": collisions, "t_collision": t_collision, "q": q, "u": u}


def load(path: str | None) -> ctypes.CDLL:
    lib = native.lib() if path is None else ctypes.CDLL(path)
    M = ctypes.POINTER(native._Measurement)
    lib.so_csv_write.restype = lib.so_csv_read.restype = ctypes.c_int
    lib.so_csv_write.argtypes = [ctypes.c_char_p, M, ctypes.c_char_p, ctypes.c_size_t]
    lib.so_csv_read.argtypes = [ctypes.c_char_p, ctypes.c_int32, M, ctypes.c_char_p, ctypes.c_size_t]
    lib.so_measurement_free.argtypes = [M]
    lib.so_measurement_free.restype = None
    return lib


def write(lib: ctypes.CDLL, data: dict[str, np.ndarray], path: Path) -> float:
    N = data["t"].shape[0]
    meas = native._Measurement(rows=N, r=1, m=1, n=2, has_collisions=1, has_t_collision=1)
    arrays = {name: np.ascontiguousarray(data[name], dtype=np.float64) for name in FIELDS}
    for name in FIELDS:
        setattr(meas, name, native.pointer(arrays[name]))
    err = ctypes.create_string_buffer(1024)
    start = time.perf_counter()
    if lib.so_csv_write(str(path).encode(), ctypes.byref(meas), err, len(err)):
        raise SystemExit(err.value.decode())
    return time.perf_counter() - start


def read(lib: ctypes.CDLL, path: Path) -> tuple[float, dict[str, np.ndarray]]:
    meas = native._Measurement()
    err = ctypes.create_string_buffer(1024)
    start = time.perf_counter()
    if lib.so_csv_read(str(path).encode(), -1, ctypes.byref(meas), err, len(err)):
        raise SystemExit(err.value.decode())
    elapsed = time.perf_counter() - start
    out = {name: np.ctypeslib.as_array(getattr(meas, name), shape=(meas.rows * (getattr(meas, count) if count else 1),)).copy()
           for name, count in native._csv_columns()}
    lib.so_measurement_free(ctypes.byref(meas))
    return elapsed, out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--old", required=True, help="the host library of the build to compare with")
    parser.add_argument("--rows", type=int, default=2_600_000)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    data = record(args.rows)
    libs = {"old": load(args.old), "new": load(None)}
    with tempfile.TemporaryDirectory() as tmp:
        files = {label: Path(tmp) / f"{label}.csv" for label in libs}
        times = {label: [write(lib, data, files[label]) for _ in range(args.repeat)] for label, lib in libs.items()}
        if files["old"].read_bytes() != files["new"].read_bytes():
            raise SystemExit("the two writers wrote different files")
        size = files["old"].stat().st_size
        reads = {}
        for label, lib in libs.items():
            runs = [read(lib, files["old"]) for _ in range(args.repeat)]
            reads[label] = [r[0] for r in runs]
            values = runs[0][1]
            for name in FIELDS:
                want = np.ascontiguousarray(data[name], dtype=np.float64).ravel()
                if not np.array_equal(values[name].view(np.uint64), want.view(np.uint64)):
                    raise SystemExit(f"{label}: {name} read back differs from what was written")
    print(f"{args.rows} rows, {size / 1e6:.0f} MB, median of {args.repeat}")
    for label in libs:
        w, r = statistics.median(times[label]), statistics.median(reads[label])
        print(f"{label}: write {w:.2f} s ({w / args.rows * 1e9:.0f} ns a row), read {r:.2f} s "
              f"({r / args.rows * 1e9:.0f} ns a row)   writes {', '.join(f'{x:.2f}' for x in times[label])}; "
              f"reads {', '.join(f'{x:.2f}' for x in reads[label])}")


if __name__ == "__main__":
    main()
