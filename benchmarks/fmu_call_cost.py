"""Instructions per communication step of each FMI call the master makes, per FMU, from a callgrind profile.

    valgrind --tool=callgrind --separate-threads=yes --callgrind-out-file=cg.%p.out \\
        .venv/bin/python -m syncobs run paper_twin --stop-time 1 --native --quiet --force
    .venv/bin/python benchmarks/fmu_call_cost.py --steps 20000 cg.<pid>.out-01

Callgrind counts instructions, so the figures do not depend on the machine's load (issue 23). A call's cost
is inclusive (what it calls, the C library's memcpy and memset too), taken from the call records whose caller
is outside the FMU binaries (the master loop) and whose callee is an ``fmi2*`` function of one. Then, with
``--functions``, each FMU binary's own instructions by function over the whole run, divided by the steps (the
start-up's functions, reading the replay's file for one, included: read those rows as totals, not per step).
"""

from __future__ import annotations

import argparse
import collections
import re
from pathlib import Path

_NAMED = re.compile(r"^(ob|fl|fi|fe|fn|cob|cfi|cfl|cfn|calls)=(.*)$")
_COMPRESSED = re.compile(r"\((\d+)\)(?: (.*))?")


def read_profile(path: Path, fmu_marker: str):
    """The inclusive cost of the calls into ``fmi2*`` functions from outside the FMU binaries, their counts, and
    the self cost of every (object, function), each keyed by (object, function); FMI 3.0 calls (``fmi3*``) too."""
    names: dict[str, dict[str, str]] = {"ob": {}, "fn": {}, "fl": {}}
    calls: collections.Counter = collections.Counter()
    counts: collections.Counter = collections.Counter()
    own: collections.Counter = collections.Counter()
    ob = fn = cob = cfn = None
    pending = None
    with open(path, errors="replace") as fh:
        for line in fh:
            m = _NAMED.match(line.rstrip("\n"))
            if m:
                key, value = m.groups()
                if key == "calls":
                    pending = int(value.split()[0])
                    continue
                kind = {"cob": "ob", "cfn": "fn", "fi": "fl", "fe": "fl", "cfi": "fl", "cfl": "fl"}.get(key, key)
                c = _COMPRESSED.match(value)
                if c:
                    if c.group(2):
                        names[kind][c.group(1)] = c.group(2)
                    value = names[kind][c.group(1)]
                if key == "ob":
                    ob, cob = value, None
                elif key == "fn":
                    fn, cob = value, None
                elif key == "cob":
                    cob = value
                elif key == "cfn":
                    cfn = value
                continue
            if not line[:1].isdigit() and line[:1] not in "+-*":
                continue
            parts = line.split()
            if len(parts) < 2:
                continue
            if pending is not None:
                callee = cob if cob is not None else ob
                if fmu_marker not in (ob or "") and fmu_marker in (callee or "") and cfn.startswith(("fmi2", "fmi3")):
                    calls[(callee, cfn)] += int(parts[1])
                    counts[(callee, cfn)] += pending
                pending, cob = None, None
            else:
                own[(ob, fn)] += int(parts[1])
    return calls, counts, own


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("profile", type=Path, help="callgrind's file of the thread that ran the loop (…out-01)")
    ap.add_argument("--steps", type=int, required=True, help="communication steps of the run")
    ap.add_argument("--marker", default="/binaries/", help="what the path of an FMU binary contains")
    ap.add_argument("--functions", action="store_true", help="also each FMU binary's own cost by function")
    args = ap.parse_args()
    calls, counts, own = read_profile(args.profile, args.marker)
    per_fmu: collections.Counter = collections.Counter()
    for (ob, fn), cost in sorted(calls.items()):
        per_fmu[ob] += cost
        print(f"{cost / args.steps:9.1f}  {Path(ob).stem:20s} {fn:28s} {counts[(ob, fn)] / args.steps:5.2f} calls a step")
    for ob, cost in per_fmu.items():
        print(f"{cost / args.steps:9.1f}  {Path(ob).stem}")
    print(f"{sum(per_fmu.values()) / args.steps:9.1f}  all FMUs, instructions a step")
    if args.functions:
        for (ob, fn), cost in own.most_common():
            if ob and args.marker in ob and cost / args.steps >= 5:
                print(f"{cost / args.steps:9.1f}  {Path(ob).stem:20s} {fn}")


if __name__ == "__main__":
    main()
