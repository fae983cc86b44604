"""Measurement CSV benchmark: so_csv_write and so_csv_read of a long record, this tree's core against another build.

    .venv/bin/python benchmarks/bench_csv.py --old /path/to/libsyncobs.so [--rows 2600000] [--repeat 3]
    .venv/bin/python benchmarks/bench_csv.py --old /path/to/libsyncobs.so --callgrind [--rows 20000]

The record has the columns of a paper-twin measurement with its onset inputs (t, F, chi, collisions,
t_collision, q1, q2, u1, u2); ``--rows 2600000`` is the 130 s record at 20 kHz. Each library writes it
and reads the file the first library wrote; the files written must be byte-identical and the arrays
read bit-identical, else the benchmark stops. Timed: the median of ``--repeat`` wall-clock runs; with
``--callgrind``, the instructions executed inside so_csv_read of that file and so_csv_write of what it
read (valgrind's callgrind around a small C program: a count that a loaded machine does not change). ``--old``
names the host library of another build (e.g. the main branch's ``syncobs/native/_build/host/``); the
two must share the so_measurement ABI of csv.h.
"""

from __future__ import annotations

import argparse
import ctypes
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from syncobs.native import declarations  # noqa: E402

CALLS = ("so_csv_write", "so_csv_read", "so_measurement_free")


def record(rows: int) -> dict[str, np.ndarray]:
    """A measurement of `rows` samples at 20 kHz with the value spread of a simulated one, by column family."""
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


def load(path: str) -> ctypes.CDLL:
    lib = ctypes.CDLL(path)
    for name in CALLS:
        declarations.typed(lib, declarations.DECLARATIONS[name])
    return lib


def columns(lib: ctypes.CDLL) -> list[tuple[str, str]]:
    """The library's column families (``so_csv_column``): (name, the so_measurement member giving the width)."""
    declarations.typed(lib, declarations.DECLARATIONS["so_csv_column"])
    out, count = [], ctypes.c_char_p()
    while (name := lib.so_csv_column(len(out), ctypes.byref(count))) is not None:
        out.append((name.decode(), count.value.decode()))
    return out


def write(lib: ctypes.CDLL, data: dict[str, np.ndarray], path: Path) -> float:
    arrays = {name: np.ascontiguousarray(a, dtype=np.float64) for name, a in data.items()}
    meas = declarations.Measurement(rows=len(arrays["t"]), r=arrays["F"].shape[1], m=arrays["chi"].shape[1],
                                    n=arrays["q"].shape[1], has_collisions=1, has_t_collision=1)
    for name, a in arrays.items():
        setattr(meas, name, a.ctypes.data_as(declarations.Doubles))
    err = ctypes.create_string_buffer(1024)
    start = time.perf_counter()
    if lib.so_csv_write(str(path).encode(), ctypes.byref(meas), err, len(err)):
        raise SystemExit(err.value.decode())
    return time.perf_counter() - start


def read(lib: ctypes.CDLL, path: Path) -> tuple[float, dict[str, np.ndarray]]:
    meas = declarations.Measurement()
    err = ctypes.create_string_buffer(1024)
    start = time.perf_counter()
    if lib.so_csv_read(str(path).encode(), -1, ctypes.byref(meas), err, len(err)):
        raise SystemExit(err.value.decode())
    elapsed = time.perf_counter() - start
    out = {name: np.ctypeslib.as_array(getattr(meas, name), shape=(meas.rows * (getattr(meas, count) if count else 1),)).copy()
           for name, count in columns(lib)}
    lib.so_measurement_free(ctypes.byref(meas))
    return elapsed, out


DRIVER = r"""
#include <dlfcn.h>
#include <stdio.h>
#include "csv.h"
int main(int argc, char **argv)   /* driver LIB IN OUT: so_csv_read IN, so_csv_write it to OUT */
{
    void *h = dlopen(argv[1], RTLD_NOW);
    int (*rd)(const char *, int32_t, so_measurement *, char *, size_t);
    int (*wr)(const char *, const so_measurement *, char *, size_t);
    so_measurement m;
    char err[1024];
    if (argc != 4 || !h) return 2;
    *(void **)&rd = dlsym(h, "so_csv_read");
    *(void **)&wr = dlsym(h, "so_csv_write");
    if (rd(argv[2], -1, &m, err, sizeof err) || wr(argv[3], &m, err, sizeof err)) return fprintf(stderr, "%s\n", err), 1;
    return 0;
}
"""


def instructions(library: str, path: Path, folder: Path) -> dict[str, int]:
    """The instructions callgrind counts inside so_csv_read of path and so_csv_write of what it read, run
    from a small C program (under ctypes callgrind does not see the calls begin)."""
    from syncobs.native.build import HERE, zig_command

    exe = folder / "driver"
    if not exe.exists():
        (folder / "driver.c").write_text(DRIVER)
        subprocess.run(zig_command() + ["cc", "-O1", "-I", str(HERE), str(folder / "driver.c"), "-o", str(exe), "-ldl"],
                       check=True)
    counts = {}
    for call in CALLS[:2]:
        out = folder / f"{call}.callgrind"
        subprocess.run(["valgrind", "--tool=callgrind", f"--toggle-collect={call}", f"--callgrind-out-file={out}",
                        str(exe), library, str(path), str(folder / "driver.csv")], check=True, capture_output=True)
        counts[call] = int(re.search(r"^summary: (\d+)", out.read_text(), re.MULTILINE).group(1))
    return counts


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--old", required=True, help="the host library of the build to compare with")
    parser.add_argument("--rows", type=int)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--callgrind", action="store_true", help="count instructions instead of timing")
    args = parser.parse_args()
    rows = args.rows or (20_000 if args.callgrind else 2_600_000)
    from syncobs import native
    from syncobs.native.build import BUILD_DIR, host_library_name

    native.lib()  # this tree's build, made if stale
    data = record(rows)
    paths = {"old": args.old, "new": str(BUILD_DIR / "host" / host_library_name())}
    libs = {label: load(path) for label, path in paths.items()}
    if columns(libs["old"]) != columns(libs["new"]):
        raise SystemExit("the two libraries declare different columns")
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
            for name, a in data.items():
                if not np.array_equal(runs[0][1][name].view(np.uint64), np.ascontiguousarray(a).ravel().view(np.uint64)):
                    raise SystemExit(f"{label}: {name} read back differs from what was written")
        if args.callgrind:
            counts = {label: instructions(paths[label], files["old"], Path(tmp)) for label in libs}
            print(f"{rows} rows, {size / 1e6:.1f} MB; instructions (callgrind) inside the call")
            for label, c in counts.items():
                print(f"{label}: write {c['so_csv_write']:,} ({c['so_csv_write'] / rows:.0f} a row), "
                      f"read {c['so_csv_read']:,} ({c['so_csv_read'] / rows:.0f} a row)")
            return
    print(f"{rows} rows, {size / 1e6:.0f} MB, median of {args.repeat}")
    for label in libs:
        w, r = statistics.median(times[label]), statistics.median(reads[label])
        print(f"{label}: write {w:.2f} s ({w / rows * 1e9:.0f} ns a row), read {r:.2f} s "
              f"({r / rows * 1e9:.0f} ns a row)   writes {', '.join(f'{x:.2f}' for x in times[label])}; "
              f"reads {', '.join(f'{x:.2f}' for x in reads[label])}")


if __name__ == "__main__":
    main()
