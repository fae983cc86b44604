"""``syncobs run --live``: a WebSocket client speaking Foxglove's protocol (the ``websockets``
package, not Foxglove's code) connects, subscribes, and receives the run's view messages while
the run goes; they decode with the log's schemas and equal the log's."""

import json
import struct
import threading
import time

import numpy as np
import pytest

pytest.importorskip("foxglove")
websockets_sync = pytest.importorskip("websockets.sync.client")

from google.protobuf import descriptor_pb2, descriptor_pool, message_factory  # noqa: E402

from syncobs.cosim import load_scenario, run_scenario  # noqa: E402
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
