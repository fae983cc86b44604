"""What ``syncobs run --live`` costs: paper_twin (native FMUs) with and without the live view.

    .venv/bin/python benchmarks/bench_live.py [--stop 20] [--repeat 3] [--workdir /tmp/syncobs_bench_live]

Three ways, each ``--repeat`` times, medians: no live view; the live view with no client (the
messages go to the Foxglove SDK, nobody takes them); the live view with a WebSocket client
subscribed to every topic (a thread of this process, the ``websockets`` package), which is what
Foxglove does. Reports the loop's wall time (``RunResult.loop_time``), the messages served and
the real-time factor.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import threading
from pathlib import Path


def _client(url: str, ready: threading.Event, done: threading.Event, counter: list) -> None:
    from websockets.sync.client import connect

    with connect(url, subprotocols=["foxglove.sdk.v1"], open_timeout=20, max_size=None) as ws:
        next_id = 1
        while not done.is_set():
            try:
                frame = ws.recv(timeout=0.2)
            except TimeoutError:
                continue
            if isinstance(frame, str):
                msg = json.loads(frame)
                if msg.get("op") == "advertise":
                    subs = [{"id": next_id + i, "channelId": ch["id"]} for i, ch in enumerate(msg["channels"])]
                    next_id += len(subs)
                    ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
                    ready.set()
            else:
                counter[0] += 1


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--stop", type=float, default=20.0)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--workdir", type=Path, default=Path("/tmp/syncobs_bench_live"))
    args = ap.parse_args()
    args.workdir.mkdir(parents=True, exist_ok=True)
    os.chdir(args.workdir)

    from syncobs.cosim import load_scenario, run_scenario
    from syncobs.cosim.live import LiveView

    scenario = load_scenario("paper_twin").with_stop(args.stop).with_output(args.workdir / "live.mcap")
    scenario = scenario.with_native(True)
    run_scenario(scenario, force=True)  # the measurement and the FMUs, once
    results = {}
    for mode in ("no live view", "live, no client", "live, a client"):
        loops, served, received = [], 0, 0
        for _ in range(args.repeat):
            live = None if mode == "no live view" else LiveView(port=0, wait=30.0 if mode == "live, a client" else 0)
            done, ready, counter = threading.Event(), threading.Event(), [0]
            client = None
            if mode == "live, a client":
                client = threading.Thread(target=_client, args=(live.url, ready, done, counter), daemon=True)
                client.start()
            try:
                result = run_scenario(scenario, force=True, live=live)
                if client is not None:  # what is in flight still arrives: until a second passes without a message
                    seen = -1
                    while counter[0] != seen:
                        seen = counter[0]
                        threading.Event().wait(1.0)
            finally:
                done.set()
                if client is not None:
                    client.join(timeout=30)
                if live is not None:
                    served = live.messages_sent
                    live.close()
            loops.append(result.loop_time)
            received = counter[0]
        results[mode] = (statistics.median(loops), loops, served, received)
    base = results["no live view"][0]
    n = scenario.n_steps
    print(f"paper_twin, {args.stop:g} s, {n} steps, native FMUs; medians of {args.repeat}")
    for mode, (median, loops, served, received) in results.items():
        print(f"  {mode:16s} loop {median:6.2f} s ({', '.join(f'{x:.2f}' for x in loops)}), "
              f"{args.stop / median:5.1f}x real time, ×{median / base:.2f}; served {served}, received {received}")


if __name__ == "__main__":
    main()
