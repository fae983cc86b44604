"""``syncobs run --live``: a WebSocket client speaking Foxglove's protocol (the ``websockets``
package, not Foxglove's code) connects, subscribes, and receives the run's view messages while
the run goes; they decode with the log's schemas and equal the log's."""

import json
import os
import socket
import struct
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("foxglove")
websockets_sync = pytest.importorskip("websockets.sync.client")

from google.protobuf import descriptor_pb2, descriptor_pool, message_factory  # noqa: E402

from syncobs.cosim import load_scenario, run_scenario  # noqa: E402
from syncobs.cli import main  # noqa: E402
from syncobs.cosim.live import LiveView  # noqa: E402
from syncobs.mcaplog import read_run  # noqa: E402


def _client(url: str, received: dict, ready: threading.Event, done: threading.Event, seen: dict) -> None:
    with websockets_sync.connect(url, subprotocols=["foxglove.sdk.v1", "foxglove.websocket.v1"], open_timeout=20) as ws:
        channels, subscribed = {}, {}
        while not done.is_set():
            try:
                frame = ws.recv(timeout=0.2)
            except TimeoutError:
                continue
            seen["last_frame"] = time.monotonic()
            if isinstance(frame, str):
                msg = json.loads(frame)
                if msg.get("op") == "advertise":
                    subs = []
                    for ch in msg["channels"]:
                        channels[ch["id"]] = ch
                        sid = len(subscribed) + 1
                        subscribed[sid] = ch
                        subs.append({"id": sid, "channelId": ch["id"]})
                    ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
                    ready.set()
                continue
            if frame[0] == 0x01:  # message data: subscription id u32, timestamp u64, payload
                sid, log_time = struct.unpack_from("<IQ", frame, 1)
                ch = subscribed[sid]
                received.setdefault(ch["topic"], []).append((log_time, bytes(frame[13:]), ch))


def _decoder(ch: dict):
    import base64
    fds = descriptor_pb2.FileDescriptorSet.FromString(base64.b64decode(ch["schema"]))
    pool = descriptor_pool.DescriptorPool()
    for f in fds.file:
        pool.Add(f)
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(ch["schemaName"]))


def test_a_client_receives_the_views_and_events_during_a_two_second_run(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    live = LiveView(port=0, wait=30.0)
    received, ready, done, seen = {}, threading.Event(), threading.Event(), {}
    client = threading.Thread(target=_client, args=(live.url, received, ready, done, seen), daemon=True)
    try:
        client.start()
        scenario = load_scenario("sync_demo").with_stop(2.0).with_output(tmp_path / "live.mcap").with_native(True)
        result = run_scenario(scenario, live=live, force=True)
        assert result.ok
        assert ready.is_set()
        waited = time.monotonic()  # let the client drain what is on its way (a loaded machine lags)
        while time.monotonic() - seen.get("last_frame", waited) < 1.0 and time.monotonic() - waited < 30.0:
            time.sleep(0.1)
        done.set()
        client.join(timeout=20)
    finally:
        done.set()
        live.close()
    run = read_run(tmp_path / "live.mcap")
    assert live.messages_sent > 0
    views = received.get("/observer/view", [])
    assert len(views) > 1000, {t: len(v) for t, v in received.items()}
    message = _decoder(views[0][2])
    t = np.array([message.FromString(data).t for _, data, _ in views])
    q = np.array([message.FromString(data).q_1 for _, data, _ in views])
    full_t, full_q = run["observer"]["t"], run["observer"]["q[1]"]
    index = np.searchsorted(full_t, t)
    np.testing.assert_array_equal(full_t[index], t)
    np.testing.assert_array_equal(full_q[index], q)  # the log's samples, bit for bit
    origin = int(run.metadata["log_time_origin_ns"])
    assert [lt for lt, _, _ in views] == [origin + round(x * 1e9) for x in t]  # the log's log times
    events = received.get("/events", [])
    assert len(events) == len(run.events) > 0


# -- a viewer that stops reading, the port, the extra, the subprotocol ------------------------------------

_STALLED_VIEWER = r"""
import json, socket, sys, time
from websockets.sync.client import connect
s = socket.socket()
s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)  # a small window: the server's queue backs up
s.connect(("127.0.0.1", int(sys.argv[1])))
with connect(f"ws://127.0.0.1:{sys.argv[1]}", sock=s, subprotocols=["foxglove.sdk.v1"], open_timeout=30,
             max_size=None, max_queue=1, ping_interval=None) as ws:
    while True:
        msg = ws.recv(timeout=30)
        if isinstance(msg, str) and json.loads(msg).get("op") == "advertise":
            channels = json.loads(msg)["channels"]
            ws.send(json.dumps({"op": "subscribe",
                                "subscriptions": [{"id": i + 1, "channelId": c["id"]} for i, c in enumerate(channels)]}))
            break
    print("stalled", flush=True)
    time.sleep(float(sys.argv[2]))  # connected, reading nothing
"""


def _stalled_viewer(port: int, seconds: float) -> subprocess.Popen:
    viewer = subprocess.Popen([sys.executable, "-c", _STALLED_VIEWER, str(port), str(seconds)],
                              stdout=subprocess.PIPE, text=True)
    assert viewer.stdout.readline().strip() == "stalled"
    return viewer


def _backed_up(live: LiveView, seconds: float) -> subprocess.Popen:
    """A viewer in another process that subscribed and then reads nothing, and 40 MB queued for it."""
    live.channel("/bulk", "bulk", b"")
    viewer = _stalled_viewer(live.port, seconds)
    time.sleep(0.5)  # its subscription reaches the server
    for i in range(4000):
        live.message("/bulk", i, bytes(10_000))
    return viewer


def test_close_is_bounded_while_a_viewer_stalls():
    live = LiveView(port=0)
    viewer = _backed_up(live, 120.0)
    try:
        outcome = {}
        closer = threading.Thread(target=lambda: outcome.setdefault("stopped", live.close()), daemon=True)
        closer.start()
        closer.join(60.0)  # a guard for the old, unbounded stop: not a measure of speed
        assert not closer.is_alive(), "close() still waiting on the stalled viewer"
        # False: the server's stop was left running behind it (the SDK waits on the stalled connection);
        # True only if the stop ended (the SDK may also drop that queue), so no stop thread is left.
        if outcome["stopped"]:
            assert not any(t.name == "syncobs-live-stop" and t.is_alive() for t in threading.enumerate())
        else:
            assert outcome["stopped"] is False
        assert viewer.poll() is None  # the viewer is still connected and stalled
    finally:
        viewer.kill()
        viewer.wait()


_INTERRUPTED_CLOSE = r"""
import os, signal, sys, threading
sys.path[:0] = [{tests!r}]
from test_live import LiveView, _backed_up
live = LiveView(port=0)
viewer = _backed_up(live, 100.0)
threading.Timer(1.0, os.kill, (os.getpid(), signal.SIGINT)).start()
try:
    live.close(timeout=600.0)
    print("closed")
except KeyboardInterrupt:
    print("interrupted")
finally:
    viewer.kill()
    viewer.wait()
"""


def test_ctrl_c_interrupts_a_close_held_by_a_stalled_viewer():
    code = _INTERRUPTED_CLOSE.replace("{tests!r}", repr(str(Path(__file__).parent)))
    try:
        proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=90)
    except subprocess.TimeoutExpired:
        pytest.fail("SIGINT did not interrupt close() while a viewer stalled")
    assert proc.stdout.split() == ["interrupted"], (proc.stdout, proc.stderr[-2000:])


def test_run_live_on_a_port_in_use_is_a_one_line_error(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        code = main(["run", "sync_demo", "--native", "--stop-time", "0.1", "--out", str(tmp_path / "r.mcap"),
                     "--live", str(port)])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1, err
    assert f"cannot listen on 127.0.0.1:{port}" in err and "in use" in err
    assert not (tmp_path / "r.mcap").exists()


@pytest.mark.parametrize("argument", [["--live", "70000"], ["--live", "-5"], ["--live", "0", "--live-wait", "-1"]])
def test_run_live_refuses_a_port_or_wait_that_cannot_work(tmp_path, monkeypatch, capsys, argument):
    monkeypatch.chdir(tmp_path)
    assert main(["run", "sync_demo", "--native", "--stop-time", "0.1", *argument]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith("syncobs: error: live view"), err


def test_run_live_without_the_extra_is_a_one_line_error(tmp_path):
    shadow = tmp_path / "shadow" / "foxglove"
    shadow.mkdir(parents=True)
    (shadow / "__init__.py").write_text("raise ModuleNotFoundError(\"No module named 'foxglove'\", name='foxglove')\n")
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(shadow.parent), os.environ.get("PYTHONPATH", "")]))
    proc = subprocess.run([sys.executable, "-m", "syncobs", "run", "sync_demo", "--native", "--stop-time", "0.1",
                           "--out", str(tmp_path / "r.mcap"), "--live", "0"], cwd=tmp_path, env=env,
                          capture_output=True, text=True, timeout=120)
    err = proc.stderr.strip()
    assert proc.returncode == 2 and len(err.splitlines()) == 1, err
    assert 'the live view needs foxglove-sdk: pip install "syncobs[live]"' in err


def test_only_the_sdk_subprotocol_is_accepted_as_the_readme_says():
    from websockets.exceptions import InvalidStatus

    live = LiveView(port=0)
    try:
        with websockets_sync.connect(live.url, subprotocols=["foxglove.websocket.v1", "foxglove.sdk.v1"],
                                     open_timeout=20) as ws:
            assert ws.subprotocol == "foxglove.sdk.v1"
        with pytest.raises(InvalidStatus) as refused:
            websockets_sync.connect(live.url, subprotocols=["foxglove.websocket.v1"], open_timeout=20)
        assert refused.value.response.status_code == 400
    finally:
        live.close()
