"""The run log's work for paper_twin's blocks, alone: instruction counts under callgrind (issue 23).

    valgrind --tool=callgrind --separate-threads=yes --dump-before=adler32 \
        .venv/bin/python benchmarks/bench_log.py --blocks 60 /tmp/log60.mcap

Writes ``--blocks`` flushes of 1000 steps as the master makes them (three ``write_block`` of
paper_twin's 9, 14 and 10 signals on strided slices of one block, the two error topics), then
closes the log. ``zlib.adler32`` marks the end of the blocks' part and of the wait for the writer
thread, so that with ``--dump-before=adler32`` callgrind's last three dumps of thread 1 are: the
blocks (with everything before them), the wait, the close; thread 3 is the writer thread. The
difference between ``--blocks 60`` and ``--blocks 10``, divided by 50 000, is the cost per step.

``--inline`` makes every call at once on the calling thread, as the master's deferred ``_log`` makes them on the
writer thread: the whole of the writer's work is then one thread's, with no thread of its own.
"""

from __future__ import annotations

import argparse
import zlib

import numpy as np

from syncobs.mcaplog import RunWriter

SIGNALS = {
    "replay": ["F[1]", "q[1]", "q[2]", "u[1]", "u[2]", "t_collision[1]", "F_rate[1]", "collisions[1]", "chi[1]"],
    "observer": ["q[1]", "q[2]", "u[1]", "u[2]", "g[1]", "g_pre[1]", "F[1]", "F_rate[1]", "impacts[1]",
                 "stamps_dropped[1]", "rejected[1]", "jumped[1]", "synchronized", "chi[1]"],
    "simulation": ["q[1]", "q[2]", "u[1]", "u[2]", "g[1]", "t_collision[1]", "F[1]", "F_rate[1]", "collisions[1]",
                   "chi[1]"],
}
"""paper_twin's logged signals per instance, in the master's column order."""
DISCRETE = ("chi", "impacts", "jumped", "collisions", "synchronized", "stamps_dropped", "rejected")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("output")
    ap.add_argument("--blocks", type=int, default=60)
    ap.add_argument("--inline", action="store_true", help="every call on this thread (see the docstring)")
    args = ap.parse_args()
    if args.inline:
        RunWriter._on_thread = lambda self: True
    writer = RunWriter(args.output, 5e-5)
    rng = np.random.default_rng(0)
    block = np.zeros((1000, sum(len(v) for v in SIGNALS.values())))
    views, col = {}, 0
    for name, signals in SIGNALS.items():
        discrete = [s for s in signals if s.split("[")[0] in DISCRETE]
        writer.add_instance(name, signals, discrete=discrete)
        view = views[name] = block[:, col:col + len(signals)]
        col += len(signals)
        view[:] = rng.normal(size=view.shape)
        for j, s in enumerate(signals):
            if s in discrete:
                view[:, j] = np.repeat(np.arange(10), 100)  # a change every 100 steps
    for estimate in ("observer", "simulation"):
        writer.add_error_topic(estimate)
    e = rng.normal(size=1000)
    for k in range(args.blocks):
        for name, view in views.items():
            writer.write_block(name, 1000 * k, view)
        for estimate in ("observer", "simulation"):
            writer.write_errors(estimate, 1000 * k, e, e)
    zlib.adler32(b"blocks done")
    writer._join()
    zlib.adler32(b"writer thread done")
    writer.close({})


if __name__ == "__main__":
    main()
