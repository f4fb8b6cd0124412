"""A Foxglove WebSocket client for the tests, written from the protocol's published specification
(github.com/foxglove/ws-protocol, docs/spec.md, protocol v1), not from the gateway's code.

Text frames are JSON objects with an ``op``; binary frames start with a one-byte opcode, integers
little-endian: Message Data ``0x01 | uint32 subscription id | uint64 receive time [ns] | payload``,
Time ``0x02 | uint64 time [ns]``.  The client offers the subprotocols the Foxglove app offers
(``foxglove.websocket.v1`` of the spec and ``foxglove.sdk.v1``, the name the foxglove-sdk server
gives the same v1 messages).  :class:`Client` reads on a thread of its own and keeps everything it
got; :func:`stalled_client` does its own framing (RFC 6455) on a bare socket and then never reads.
"""

from __future__ import annotations

import base64
import json
import os
import socket
import struct
import threading
import time
from dataclasses import dataclass, field
from typing import Any, Callable

SUBPROTOCOLS = ("foxglove.websocket.v1", "foxglove.sdk.v1")
OP_MESSAGE_DATA = 0x01
OP_TIME = 0x02


@dataclass
class Received:
    """Everything a client got, by kind."""

    server_info: dict[str, Any] | None = None
    channels: dict[int, dict[str, Any]] = field(default_factory=dict)    # advertised, by channel id
    messages: dict[int, list[tuple[int, bytes]]] = field(default_factory=dict)  # by subscription id
    times: list[int] = field(default_factory=list)
    statuses: list[dict[str, Any]] = field(default_factory=list)
    parameter_values: list[dict[str, Any]] = field(default_factory=list)
    other: list[dict[str, Any]] = field(default_factory=list)


class Client:
    """One connection to ``ws://host:port`` (retried until ``timeout``)."""

    def __init__(self, port: int, host: str = "127.0.0.1", timeout: float = 30.0) -> None:
        from websockets.sync.client import connect

        end = time.monotonic() + timeout
        while True:
            try:
                # websockets' context-manager form (the direct one is deprecated in websockets 17)
                self._session = connect(f"ws://{host}:{port}", subprotocols=list(SUBPROTOCOLS), open_timeout=5,
                                        max_size=None)
                self.ws = self._session.__enter__()
                break
            except (OSError, Exception) as exc:  # noqa: BLE001 - refused while the server starts
                if time.monotonic() > end:
                    raise TimeoutError(f"no WebSocket server on {host}:{port}: {exc}") from None
                time.sleep(0.1)
        self.got = Received()
        self._cond = threading.Condition()
        self._next_sub = 0
        self._thread = threading.Thread(target=self._read, daemon=True)
        self._thread.start()

    # ------------------------------------------------------------------ reading
    def _read(self) -> None:
        try:
            for frame in self.ws:
                with self._cond:
                    if isinstance(frame, str):
                        self._text(json.loads(frame))
                    else:
                        self._binary(bytes(frame))
                    self._cond.notify_all()
        except Exception:  # noqa: BLE001 - the connection closed
            pass

    def _text(self, m: dict[str, Any]) -> None:
        op = m.get("op")
        if op == "serverInfo":
            self.got.server_info = m
        elif op == "advertise":
            for c in m["channels"]:
                self.got.channels[c["id"]] = c
        elif op == "unadvertise":
            for cid in m["channelIds"]:
                self.got.channels.pop(cid, None)
        elif op == "status":
            self.got.statuses.append(m)
        elif op == "parameterValues":
            self.got.parameter_values.append(m)
        else:
            self.got.other.append(m)

    def _binary(self, b: bytes) -> None:
        if b[0] == OP_MESSAGE_DATA:
            sub, ts = struct.unpack_from("<IQ", b, 1)
            self.got.messages.setdefault(sub, []).append((ts, b[13:]))
        elif b[0] == OP_TIME:
            self.got.times.append(struct.unpack_from("<Q", b, 1)[0])

    def wait(self, done: Callable[[Received], Any], timeout: float = 20.0, what: str = "") -> Any:
        """Wait until ``done(received)`` is truthy; return it (TimeoutError naming ``what`` otherwise)."""
        end = time.monotonic() + timeout
        with self._cond:
            while True:
                r = done(self.got)
                if r:
                    return r
                left = end - time.monotonic()
                if left <= 0:
                    raise TimeoutError(f"waited {timeout:g} s for {what or done}")
                self._cond.wait(min(left, 0.2))

    def channel(self, topic: str, timeout: float = 20.0) -> dict[str, Any]:
        """The advertised channel of ``topic`` (waits for it)."""
        return self.wait(lambda g: next((c for c in g.channels.values() if c["topic"] == topic), None),
                         timeout, f"channel {topic}")

    # ------------------------------------------------------------------ requests
    def send(self, op: str, **fields: Any) -> None:
        self.ws.send(json.dumps({"op": op, **fields}))

    def subscribe(self, *channel_ids: int) -> list[int]:
        """Subscribe to channels; returns the subscription ids (chosen here, as the spec says)."""
        subs = []
        for cid in channel_ids:
            subs.append({"id": self._next_sub, "channelId": cid})
            self._next_sub += 1
        self.send("subscribe", subscriptions=subs)
        return [s["id"] for s in subs]

    def unsubscribe(self, *sub_ids: int) -> None:
        self.send("unsubscribe", subscriptionIds=list(sub_ids))

    def _values(self, request_id: str, timeout: float) -> dict[str, Any]:
        m = self.wait(lambda g: next((p for p in g.parameter_values if p.get("id") == request_id), None),
                      timeout, f"parameterValues {request_id}")
        return {p["name"]: _value(p) for p in m["parameters"]}

    def get_parameters(self, names: list[str], request_id: str, timeout: float = 20.0) -> dict[str, Any]:
        self.send("getParameters", parameterNames=names, id=request_id)
        return self._values(request_id, timeout)

    def set_parameters(self, params: dict[str, Any], request_id: str, timeout: float = 20.0) -> dict[str, Any]:
        self.send("setParameters", parameters=[{"name": k, "value": v} for k, v in params.items()], id=request_id)
        return self._values(request_id, timeout)

    def subscribe_parameter_updates(self, names: list[str]) -> None:
        self.send("subscribeParameterUpdates", parameterNames=names)

    def close(self) -> None:
        self._session.__exit__(None, None, None)          # closes the connection
        self._thread.join(5)


def _value(p: dict[str, Any]) -> Any:
    if p.get("type") == "byte_array":
        return base64.b64decode(p["value"])
    return p.get("value")


def _frame(payload: bytes, opcode: int = 0x1) -> bytes:
    """One final, masked client frame (RFC 6455 5.2)."""
    head = bytes([0x80 | opcode])
    n = len(payload)
    if n < 126:
        head += bytes([0x80 | n])
    elif n < 1 << 16:
        head += bytes([0x80 | 126]) + struct.pack(">H", n)
    else:
        head += bytes([0x80 | 127]) + struct.pack(">Q", n)
    mask = os.urandom(4)
    return head + mask + bytes(b ^ mask[i % 4] for i, b in enumerate(payload))


def stalled_client(port: int, channel_ids: list[int], host: str = "127.0.0.1") -> socket.socket:
    """A bare-socket client: handshake, subscribe to ``channel_ids``, and from then on read nothing
    (its receive buffer fills, the server's writes to it stall).  Close it with :func:`drop`."""
    s = socket.create_connection((host, port), timeout=10)
    s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
    key = base64.b64encode(os.urandom(16)).decode()
    s.sendall((f"GET / HTTP/1.1\r\nHost: {host}:{port}\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
               f"Sec-WebSocket-Key: {key}\r\nSec-WebSocket-Version: 13\r\n"
               f"Sec-WebSocket-Protocol: {', '.join(SUBPROTOCOLS)}\r\n\r\n").encode())
    head = b""
    while b"\r\n\r\n" not in head:
        chunk = s.recv(1)
        if not chunk:
            raise ConnectionError("closed during the handshake")
        head += chunk
    if b" 101 " not in head.split(b"\r\n", 1)[0]:
        raise ConnectionError(f"handshake refused: {head[:200]!r}")
    subs = [{"id": i, "channelId": c} for i, c in enumerate(channel_ids)]
    s.sendall(_frame(json.dumps({"op": "subscribe", "subscriptions": subs}).encode()))
    return s


def drop(s: socket.socket) -> None:
    """Close abruptly (RST, no close handshake): a client that vanished."""
    s.setsockopt(socket.SOL_SOCKET, socket.SO_LINGER, struct.pack("ii", 1, 0))
    s.close()
