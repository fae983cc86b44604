"""Child process of the bad-calls test: a hundred failing calls of each kind on one FMU instance,
then good calls. Prints the statuses seen; exits 0 only if the process survives to its end.

    python bad_calls.py FMU
"""

from __future__ import annotations

import sys
from collections import Counter

from fmpy.fmi1 import FMICallException

from fmu_driver import Driver

H = 5e-5


def _status(call) -> int:
    try:
        call()
    except FMICallException as exc:
        return int(str(exc).rsplit("status", 1)[1].strip(" .")[0])
    return 0


def main(path: str) -> int:
    d = Driver(path, "bad")
    fmu = d.fmu
    seen: Counter = Counter()
    seen["doStep before initialization", _status(lambda: fmu.doStep(0.0, H))] += 1
    d.initialize()
    F, M11, q1 = d.vr("F[1]"), d.vr("M[1,1]"), d.vr("q[1]")
    state = fmu.getFMUstate()
    blob = bytes(fmu.serializeFMUstate(state))

    def restore(data: bytes) -> None:
        """Deserialize and set: the native FMU refuses the bytes at once, pythonfmu's wrapper only
        stores them and our code refuses them when they are set."""
        copy = fmu.deSerializeFMUstate(data)
        try:
            fmu.setFMUstate(copy)
        finally:
            fmu.freeFMUstate(copy)

    calls = {
        "F = nan": lambda: fmu.setReal([F], [float("nan")]),
        "F = inf": lambda: fmu.setReal([F], [float("inf")]),
        "step not a multiple of h": lambda: fmu.doStep(0.0, 3e-5),
        "currentTime not the FMU's": lambda: fmu.doStep(1.0, H),
        "fixed parameter after init": lambda: fmu.setReal([M11], [1.0]),
        "set an output": lambda: fmu.setReal([q1], [1.0]),
        "unknown value reference": lambda: fmu.getReal([10_000]),
        "short state": lambda: restore(blob[:40]),
        "flipped state header": lambda: restore(bytes(b ^ 0xFF for b in blob[:8]) + blob[8:]),
        "zero state": lambda: restore(bytes(len(blob))),
    }
    for _ in range(100):
        for name, call in calls.items():
            seen[name, _status(call)] += 1
    fmu.setReal([F], [1.0])
    fmu.doStep(0.0, H)
    q = fmu.getReal([q1])[0]
    fmu.freeFMUstate(state)
    log = d.log_text()
    d.close()
    for (name, status), n in sorted(seen.items()):
        print(f"{name}: status {status} ×{n}")
    print(f"after: q[1] = {q!r}")
    for needle in ("F[1] = nan is not finite", "M[1,1] is a fixed parameter", "q[1] is an output and cannot be set"):
        print(f"logged: {needle}: {needle in log}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1]))
