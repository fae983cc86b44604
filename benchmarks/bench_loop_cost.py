"""Instructions a step of the master loop's own code (loop.c's so_run_steps), without the FMUs: a plan of
paper_twin's size (3 instances, 35 FMI calls and 5 moves a step) whose FMI functions are one no-op returning
fmi2OK. Callgrind counts the instructions, so the figure does not depend on the machine's load.

    .venv/bin/python benchmarks/bench_loop_cost.py --build /tmp/lb [--rev REV]   # libloop.so (and REV's)
    valgrind --tool=callgrind --callgrind-out-file=cg.10k .venv/bin/python benchmarks/bench_loop_cost.py /tmp/lb/libloop.so 10000
    valgrind --tool=callgrind --callgrind-out-file=cg.20k .venv/bin/python benchmarks/bench_loop_cost.py /tmp/lb/libloop.so 20000
    callgrind_annotate cg.20k   # the loop's function: its Ir at 20000 minus that at 10000, over 10000 steps

(callgrind names an exported function reached through libffi by the address in libffi it came from,
``???:0x…6250 [libffi…]``: that row is the loop's own cost; ``so_noop`` is the callees'.)
"""

from __future__ import annotations

import argparse
import ctypes
import subprocess
from pathlib import Path

import numpy as np

FMI2_CALLS = ("fmi2GetReal", "fmi2SetReal", "fmi2GetInteger", "fmi2SetInteger", "fmi2GetBoolean", "fmi2SetBoolean",
              "fmi2DoStep", "fmi2SetRealInputDerivatives")
UNITS = ({"n_out_real": 8, "n_out_int": 1, "n_out_bool": 1},
         {"n_in_real": 2, "n_in_bool": 1, "n_out_real": 9, "n_out_int": 4, "n_out_bool": 2},
         {"n_in_real": 2, "n_out_real": 8, "n_out_int": 1, "n_out_bool": 1})
"""The replay, the observer and the simulation of paper_twin, by their numbers of values."""
MOVES = ((0, 20), (1, 21), (9, 22), (0, 42), (1, 43))


def build(out: Path, rev: str | None) -> None:
    """libloop.so of the worktree's loop.c (and libloop_<rev>.so of REV's), libnoop.so, with the host flags."""
    from syncobs.native.build import _CFLAGS, FMI2_HEADERS, FMI3_HEADERS, HERE, zig_command

    out.mkdir(parents=True, exist_ok=True)
    (out / "noop.c").write_text('__attribute__((visibility("default"))) int so_noop(void) { return 0; }\n')
    sources = {"loop": HERE / "loop.c", "noop": out / "noop.c"}
    if rev:
        old = out / f"loop_{rev}.c"
        old.write_text(subprocess.run(["git", "show", f"{rev}:syncobs/native/loop.c"], capture_output=True,
                                      text=True, check=True, cwd=HERE).stdout)
        sources[f"loop_{rev}"] = old
    for name, source in sources.items():
        subprocess.run(zig_command() + ["cc"] + _CFLAGS + ["-shared", "-DSO_EXPORT_API", "-fPIC", "-rtlib=none",
                                                           "-I", str(HERE), "-I", str(HERE / FMI2_HEADERS),
                                                           "-I", str(HERE / FMI3_HEADERS), str(source), "-o",
                                                           str(out / f"lib{name}.so")], check=True)


def run(library: Path, n: int) -> None:
    lib = ctypes.CDLL(str(library))
    noop = ctypes.cast(ctypes.CDLL(str(library.with_name("libnoop.so"))).so_noop, ctypes.c_void_p).value
    lib.so_plan_column_name.restype = ctypes.c_char_p
    cols = {lib.so_plan_column_name(i).decode(): i for i in range(lib.so_plan_columns())}
    keep = []

    def array(size, dtype=np.uint32):
        a = np.zeros(max(size, 1), dtype=dtype)
        keep.append(a)
        return a.ctypes.data

    plan = np.zeros((len(UNITS), len(cols)), dtype=np.int64)
    col = slot = 0
    for i, unit in enumerate(UNITS):
        e = {k: unit.get(k, 0) for k in ("n_out_real", "n_out_int", "n_out_bool", "n_in_real", "n_in_int", "n_in_bool")}
        width = sum(e.values())
        e.update(vr_out_real=array(e["n_out_real"]), vr_out_int=array(e["n_out_int"]),
                 vr_out_bool=array(e["n_out_bool"]), vr_in_real=array(e["n_in_real"]), vr_in_int=array(0),
                 vr_in_bool=array(e["n_in_bool"]), col_out_real=col, col_in_real=col + e["n_out_real"],
                 col_out_discrete=col + e["n_out_real"] + e["n_in_real"],
                 col_in_discrete=col + e["n_out_real"] + e["n_in_real"] + e["n_out_int"] + e["n_out_bool"],
                 ibuf_out=slot, ibuf_in=slot + e["n_out_int"] + e["n_out_bool"],
                 moves_first=0 if i == 0 else len(MOVES), moves_end=len(MOVES), vr_in_der=array(0),
                 col_in_der=array(0, np.int64), order_in_der=array(0, np.int32), buf_in_der=array(0, float),
                 **dict.fromkeys(FMI2_CALLS, noop))
        for key, value in e.items():
            plan[i, cols[key]] = value
        col += width
        slot += e["n_out_int"] + e["n_out_bool"] + e["n_in_bool"]
    moves = np.array(MOVES, dtype=np.int64)
    block, ibuf = np.zeros((n + 1, col)), np.zeros(slot + 1, dtype=np.int32)
    state = np.zeros(4, dtype=np.int64)
    p = ctypes.c_void_p
    lib.so_run_steps.argtypes = [p, ctypes.c_int64, p, ctypes.c_int64, ctypes.c_int64, p, p, p, ctypes.c_int64,
                                 ctypes.c_double, ctypes.c_double, ctypes.c_int64]
    done = lib.so_run_steps(plan.ctypes.data, len(UNITS), block.ctypes.data, n + 1, col, ibuf.ctypes.data,
                            moves.ctypes.data, state.ctypes.data, n, 0.0, 5e-5, n + 1)
    if done != 1 or state[2] != n:
        raise SystemExit(f"the loop stopped after {state[2]} of {n} steps ({done})")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("library", nargs="?", type=Path, help="a libloop*.so made with --build")
    ap.add_argument("steps", nargs="?", type=int, default=10000)
    ap.add_argument("--build", type=Path, help="compile the libraries into this folder")
    ap.add_argument("--rev", help="with --build: also loop.c of this git revision")
    args = ap.parse_args()
    if args.build:
        build(args.build, args.rev)
    if args.library:
        run(args.library, args.steps)


if __name__ == "__main__":
    main()
