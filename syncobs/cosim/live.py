"""A live view of a run in Foxglove: the run's per-sample views, error topics and events, served
over Foxglove's WebSocket protocol while the run goes (``syncobs run SCENARIO --live``).

The messages are the log's own (same topics, schemas, bytes and log times: a tap on
:class:`~syncobs.mcaplog.RunWriter`), so the shipped layout works live and on the file alike;
the log is the same with or without the live view. Needs the optional ``foxglove-sdk``
(``pip install "syncobs[live]"``).

The SDK's server speaks the WebSocket subprotocol ``foxglove.sdk.v1`` only: a client that offers
nothing but the older name ``foxglove.websocket.v1`` (the same protocol) is refused with HTTP 400.
"""

from __future__ import annotations

import math
import threading
import time

import numpy as np

from ..exceptions import LiveViewError, ParameterRangeError

__all__ = ["LiveView", "DEFAULT_PORT", "STOP_TIMEOUT"]

DEFAULT_PORT = 8765
"""Foxglove's default WebSocket port."""

STOP_TIMEOUT = 2.0
"""Seconds :meth:`LiveView.close` waits for the server to stop. The SDK's stop waits for every
client's connection to take what is queued for it; a viewer that stopped reading (a stalled
connection) would hold it, and the command, for as long as it stays connected."""


class LiveView:
    """A Foxglove WebSocket server fed by a run.

    Parameters
    ----------
    port : int
        TCP port (0: any free one, see :attr:`port`).
    host : str
        Interface to listen on (default: this machine only).
    wait : float
        Seconds :meth:`wait_for_client` waits for a client to subscribe before the run starts
        (0: start at once).
    backlog : int
        Messages queued per client before the server drops the oldest (a run much faster than
        real time outpaces a viewer's connection).

    Raises
    ------
    ModuleNotFoundError
        Without foxglove-sdk (or when it cannot be imported), saying how to install it.
    ParameterRangeError
        A port outside 0 … 65535, a negative or non-finite wait.
    LiveViewError
        The server cannot listen (the port is in use, the host is not this machine's).
    """

    def __init__(self, port: int = DEFAULT_PORT, host: str = "127.0.0.1", wait: float = 0.0,
                 backlog: int = 1 << 17) -> None:
        if isinstance(port, bool) or not isinstance(port, int) or not 0 <= port <= 65535:
            raise ParameterRangeError(f"live view port {port!r}: must be a TCP port, 0 … 65535 (0: any free one)")
        if not (math.isfinite(float(wait)) and float(wait) >= 0.0):
            raise ParameterRangeError(f"live view wait {wait!r}: must be finite and ≥ 0 s")
        try:
            import foxglove
        except ImportError as exc:
            raise ModuleNotFoundError(f'the live view needs foxglove-sdk: pip install "syncobs[live]" ({exc})') from None
        self._foxglove = foxglove
        self.wait = float(wait)
        self._subscribed = threading.Event()
        self._context = foxglove.Context()
        self._channels: dict[str, object] = {}
        self.messages_sent = 0
        self._listener = _Listener(self._subscribed)
        try:
            self._server = foxglove.start_server(name="syncobs", host=host, port=port, context=self._context,
                                                 server_listener=self._listener,
                                                 message_backlog_size=int(backlog))
        except RuntimeError as exc:  # the SDK's FoxgloveError, e.g. "Failed to bind port: Address already in use"
            reason = str(exc).removeprefix("FoxgloveError: ")
            hint = " (another live view or Foxglove bridge? --live PORT picks another, 0 any free one)" \
                if "in use" in reason else ""
            raise LiveViewError(f"live view: cannot listen on {host}:{port}: {reason}{hint}") from None
        self.port = self._server.port

    @property
    def url(self) -> str:
        return f"ws://localhost:{self.port}"

    # -- the tap of RunWriter ---------------------------------------------------------------
    def channel(self, topic: str, schema_name: str, schema_data: bytes) -> None:
        fg = self._foxglove
        self._channels[topic] = fg.Channel(topic, schema=fg.Schema(name=schema_name, encoding="protobuf",
                                                                   data=schema_data),
                                           message_encoding="protobuf", context=self._context)

    def messages(self, topic: str, log_times: np.ndarray, blob: bytes, size: int) -> None:
        channel = self._channels[topic]
        view = memoryview(blob)
        for i, log_time in enumerate(log_times.tolist()):
            channel.log(bytes(view[i * size:(i + 1) * size]), log_time=log_time)
        self.messages_sent += len(log_times)

    def message(self, topic: str, log_time: int, data: bytes) -> None:
        self._channels[topic].log(data, log_time=int(log_time))
        self.messages_sent += 1

    # -- life ---------------------------------------------------------------------------------
    def wait_for_client(self, settle: float = 0.3) -> bool:
        """Wait up to :attr:`wait` seconds for a client's first subscription, then until ``settle``
        seconds pass without another (a client subscribes to its topics one by one); whether one came."""
        if not (self._subscribed.wait(self.wait) if self.wait > 0 else self._subscribed.is_set()):
            return False
        while time.monotonic() - self._listener.last < settle:
            time.sleep(0.05)
        return True

    def close(self, timeout: float = STOP_TIMEOUT) -> bool:
        """Stop the server, waiting at most ``timeout`` seconds; whether it stopped in that time.

        The stop runs in a daemon thread: a client that stopped reading keeps it waiting on its
        connection (see :data:`STOP_TIMEOUT`); it is then left to end with the process. The wait can
        be interrupted (Ctrl-C).
        """
        server, self._server = self._server, None
        if server is None:
            return True
        stopper = threading.Thread(target=server.stop, name="syncobs-live-stop", daemon=True)
        stopper.start()
        stopper.join(timeout)
        return not stopper.is_alive()


class _Listener:
    """Foxglove's ServerListener: notes the first subscription."""

    def __init__(self, subscribed: threading.Event) -> None:
        self._subscribed = subscribed
        self.last = 0.0
        """time.monotonic() of the latest subscription."""

    def on_subscribe(self, client, channel) -> None:
        self.last = time.monotonic()
        self._subscribed.set()

    def on_unsubscribe(self, client, channel) -> None:
        return None
