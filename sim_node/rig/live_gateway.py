"""The ``live`` gateway: watch and tune a run in Foxglove over WebSocket, without a ROS install.

Run::

    ros2 run quad_rbf_ipid live [--address [HOST:]PORT] [--read-only] [--max-rate HZ]
    python -m sim_node.rig.live_gateway ...          # the same, without ros2
    quadsil run --live [HOST:]PORT                   # started (and stopped) with a run

It does what ``foxglove_bridge`` does, on the Foxglove WebSocket protocol (subprotocol
``foxglove.websocket.v1``) served by the ``foxglove-sdk`` package:

* every topic of the graph is a channel named like the topic (``/odom``), schema name the ROS
  type (``nav_msgs/msg/Odometry``), message encoding ``cdr``, schema encoding ``ros2msg`` with
  the full concatenated definition (:func:`sim_node.bag.storage.message_definition`, the text
  the bags embed); topics that appear later are advertised when they appear (the graph is
  polled every 0.5 s).  The bytes forwarded are the serialized CDR as it comes off DDS (raw
  subscriptions): nothing is decoded or re-encoded.
* a topic is subscribed on DDS only while a client is subscribed to its channel, so a gateway
  nobody watches costs the loop nothing; readers are best-effort (latched topics such as
  ``/controller/reference_path``: reliable + transient-local, depth 1, so a late client still
  gets the path), in their own participant with the recorder's Fast DDS profile (UDP only,
  config/fastdds_recorder.xml: a gateway that dies cannot block the nodes' writers).
* each client has a bounded backlog (``--backlog`` messages, default 1024) that drops the oldest
  for a client that reads too slowly; ``--max-rate HZ`` limits each channel (default 100 Hz of
  wall time, 0: every message; the loop's topics run at 1 kHz); the process runs at CPU niceness
  ``--nice`` (10), so the nodes' DDS threads get the CPU first.
* the gateway's work is bounded by ``--max-rate``, not by how fast the loop publishes: with a
  rate set, the forwarded topics' readers keep only their newest message (depth 1) and are read
  by a timer at that rate (:meth:`Gateway.poll`), never by a per-message callback.  A gateway
  starved of CPU (a busy machine, its niceness) therefore forwards less often, but never builds
  a backlog of callbacks that outlives the load (with one callback per message, a client
  subscribed to every channel on a busy machine left the gateway minutes behind and deaf to
  Ctrl-C).  ``--max-rate 0`` forwards every message through callbacks, as foxglove_bridge does.
* parameters of every node in the graph: get, set and subscribe, named ``/node.parameter``
  (``/controller.ipid.kp``) as foxglove_bridge names them (:mod:`sim_node.rig.live_params`).
  A set goes through the node's ``SetParameters`` service, so the node's validator decides; a
  refusal comes back to the client as an error status and the value stays.  ``--read-only``
  refuses every set.
* time: the server time follows ``/clock`` (sim time in lockstep and realtime alike) and every
  message is stamped on that base (its header stamp, else the latest sim time), so Foxglove's
  plots and 3D view run on sim time.
* where ``tf2_msgs`` is missing (the wheel-based venv: the plant publishes no ``/tf``), a
  ``foxglove.FrameTransforms`` channel ``/tf`` carries ``odom -> base_link`` from ``/odom``
  (:mod:`sim_node.rig.odom_cdr`), so the 3D panel can follow the vehicle.

Safe by default: it binds 127.0.0.1; any other address prints that anyone who can reach the port
can set gains (:mod:`sim_node.rig.live_options`).

Exit codes: 0 stopped by SIGINT/SIGTERM; 2 foxglove-sdk missing, a bad option, or the port
cannot be bound (in use: the message says so; nothing is left running).  It prints
``live: serving ws://HOST:PORT`` on stderr once clients can connect (:func:`wait_gateway_started`).
"""

from __future__ import annotations

import argparse
import contextlib
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterator, Sequence

from quad_rbf_ipid.exit_codes import EXIT_OK, EXIT_USAGE
from quad_rbf_ipid.ros_runtime import COUNT, Session, StartupError, build_arg_parser, run_executable
from sim_node.rig import live_params
from sim_node.rig.live_options import DEFAULT_HOST, DEFAULT_PORT, INSTALL_HINT, exposure_warning, parse_address, url

#: the line :func:`wait_gateway_started` waits for (then clients can connect)
READY_LINE = "live: serving "
#: graph poll period [s] (new topics and nodes)
GRAPH_POLL_S = 0.5
#: housekeeping period [s]: DDS subscriptions follow the clients' subscriptions, server time is sent
TICK_S = 0.05
#: the FrameTransforms channel (odom -> base_link) at most this often [Hz wall]
TF_RATE_HZ = 50.0
#: a parameter set waits this long for the node's answer [s]
SET_TIMEOUT_S = 5.0
#: the derived channel's topic (what the 3D panel reads; the same name /tf has on a ROS install)
TF_TOPIC = "/tf"
#: time stamps at or above this are wall clock (the recorder's rule, sim_node.bag.recorder)
WALL_STAMP_NS = 10**17
#: each topic at most this often to the clients by default [Hz wall] (the loop's topics run at 1 kHz)
DEFAULT_MAX_RATE_HZ = 100.0
#: the gateway's CPU niceness by default (it yields the CPU to the nodes' DDS threads, see main());
#: 10, not 19: a gateway that gets almost no CPU on a busy machine also stops late on Ctrl-C
DEFAULT_NICE = 10


def foxglove_available() -> bool:
    """True if the ``foxglove`` module (foxglove-sdk) can be imported."""
    import importlib.util

    try:
        return importlib.util.find_spec("foxglove") is not None
    except (ImportError, ValueError):
        return False


@dataclass
class _Topic:
    """One forwarded topic: its channel, its DDS subscription (only while watched), its counters."""

    name: str
    msgtype: str
    channel: Any
    latched: bool
    stamp: str                       # "first" (header/Time first), "element" (first element's), "none"
    clients: int = 0                 # client subscriptions to the channel
    sub: Any = None                  # its callback is :meth:`Gateway._handler`'s function for this topic
    last: bytes | None = None        # latched: the last message (re-sent when a client subscribes)
    resend: bool = False
    forwarded: int = 0


@dataclass
class _NodeParams:
    """A node whose parameters the gateway serves: its parameter service clients and fetch state."""

    fqn: str
    list_client: Any
    get_client: Any
    set_client: Any
    state: str = "wait"              # wait -> listing -> getting -> done
    names: list[str] = field(default_factory=list)


class Gateway:
    """The gateway's ROS side: one node, the topics and parameters it serves through ``server``.

    ``server`` is a started foxglove WebSocketServer (or anything with its ``broadcast_time``,
    ``publish_parameter_values`` and ``publish_status``); the SDK calls the ``on_*`` methods of
    :class:`_Listener` from its own threads, everything else runs on the node's executor.

    With ``max_rate_hz`` > 0 the forwarded topics' subscriptions live on a second node, ``readers``,
    that no executor spins: nothing calls back per message; :meth:`poll` (a timer of ``node`` at
    ``max_rate_hz``) takes each one's newest message.  :meth:`close` destroys that node.
    """

    def __init__(self, node: Any, *, read_only: bool = False, max_rate_hz: float = 0.0,
                 tf_channel: bool | None = None) -> None:
        self.node = node
        self.readers: Any = None
        self.server: Any = None
        self.read_only = read_only
        self.max_rate_hz = max(0.0, float(max_rate_hz))
        self.topics: dict[str, _Topic] = {}
        self.by_channel: dict[int, _Topic] = {}
        self.skipped: set[str] = set()
        self.params: dict[str, Any] = {}
        self.param_nodes: dict[str, _NodeParams] = {}
        self.now_ns = 0
        self._sent_time = -1
        self._lock = threading.Lock()
        self._tf_clients = 0
        self._tf_next_ns = 0
        self._last_poll = 0.0
        if tf_channel is None:
            from sim_node.bag import _tf_importable

            tf_channel = not _tf_importable()
        self.tf_channel = None
        if tf_channel:
            from foxglove.channels import FrameTransformsChannel

            self.tf_channel = FrameTransformsChannel(TF_TOPIC)
        from rcl_interfaces.msg import ParameterEvent
        from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

        # best-effort like every reader of the gateway on the nodes' writers: a gateway starved of CPU
        # (it runs niced) must never make a node's writer resend to it
        self._events = node.create_subscription(
            ParameterEvent, "/parameter_events", self._on_param_event,
            QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100, reliability=ReliabilityPolicy.BEST_EFFORT))
        self._timer = node.create_timer(TICK_S, self.tick)
        self._poll_timer = None
        if self.max_rate_hz > 0:
            from rclpy.node import Node

            # hidden (leading underscore): `ros2 node list` and this gateway's own graph poll skip it
            self.readers = Node("_" + node.get_name() + "_readers", namespace=node.get_namespace(),
                                context=node.context, start_parameter_services=False)
            self._poll_timer = node.create_timer(1.0 / self.max_rate_hz, self.poll)

    def close(self) -> None:
        """Destroy the readers' node (the gateway's subscriptions go with it)."""
        if self.readers is not None:
            for t in self.topics.values():
                t.sub = None
            self.readers.destroy_node()
            self.readers = None

    # ------------------------------------------------------------------ graph
    def poll_graph(self) -> None:
        """Advertise topics that appeared; start reading the parameters of nodes that appeared."""
        me = self.node.get_fully_qualified_name()
        for name, types in self.node.get_topic_names_and_types():
            if name in self.topics or name in self.skipped or not types or (name == TF_TOPIC and self.tf_channel):
                continue
            self._advertise(name, types[0])
        for nname, ns in self.node.get_node_names_and_namespaces():
            fqn = (ns.rstrip("/") + "/" + nname) if ns else "/" + nname
            if fqn == me or nname.startswith("_") or fqn in self.param_nodes:
                continue
            self._watch_node(fqn)
        for p in self.param_nodes.values():
            if p.state == "wait" and p.list_client.service_is_ready() and p.get_client.service_is_ready():
                self._list(p)

    def _advertise(self, name: str, msgtype: str) -> None:
        import foxglove

        from sim_node.bag import msg_class
        from sim_node.bag.storage import first_element_is_stamped, first_field_is_stamp, message_definition

        try:
            msg_class(msgtype)                        # the type support the raw subscription needs
            text, encoding = message_definition(msgtype)
            stamp = "first" if first_field_is_stamp(msgtype) else (
                "element" if first_element_is_stamped(msgtype) else "none")
        except (KeyError, ImportError, AttributeError, ValueError) as exc:
            self.skipped.add(name)
            self.node.get_logger().warning(f"not forwarding {name} ({msgtype}): {exc}")
            return
        from rclpy.qos import DurabilityPolicy

        pubs = self.node.get_publishers_info_by_topic(name)
        latched = bool(pubs) and all(p.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in pubs)
        ch = foxglove.Channel(name, message_encoding="cdr",
                              schema=foxglove.Schema(name=msgtype, encoding=encoding, data=text.encode()))
        t = _Topic(name, msgtype, ch, latched, stamp)
        with self._lock:
            self.topics[name] = t
            self.by_channel[ch.id()] = t

    # ------------------------------------------------------------------ client subscriptions (SDK threads)
    def client_subscribed(self, channel_id: int, delta: int) -> None:
        with self._lock:
            t = self.by_channel.get(channel_id)
            if t is not None:
                t.clients = max(0, t.clients + delta)
                if delta > 0 and t.latched:
                    t.resend = True
            elif self.tf_channel is not None and channel_id == self.tf_channel.id():
                self._tf_clients = max(0, self._tf_clients + delta)

    # ------------------------------------------------------------------ housekeeping (executor)
    def tick(self) -> None:
        """Housekeeping (every TICK_S): poll the graph, follow the clients' subscriptions on DDS,
        re-send latched messages to new subscribers, send the server time."""
        now = time.monotonic()
        if now - self._last_poll >= GRAPH_POLL_S:
            self._last_poll = now
            self.poll_graph()
        with self._lock:
            watched = any(t.clients for t in self.topics.values()) or self._tf_clients > 0
            want = {name for name, t in self.topics.items() if t.clients}
            if self._tf_clients:
                want.add("/odom")
            if watched:
                want.add("/clock")                    # the server time, while anybody watches
            resend = [t for t in self.topics.values() if t.resend]
            for t in resend:
                t.resend = False
        for name, t in self.topics.items():
            if name in want and t.sub is None:
                self._subscribe(t)
            elif name not in want and t.sub is not None:
                (self.readers or self.node).destroy_subscription(t.sub)
                t.sub = None
        for t in resend:
            if t.last is not None:
                t.channel.log(t.last, log_time=self.now_ns)
        if self.server is not None and self.now_ns != self._sent_time and watched:
            self._sent_time = self.now_ns
            self.server.broadcast_time(self.now_ns)

    def _subscribe(self, t: _Topic) -> None:
        from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

        from sim_node.bag import msg_class

        if t.latched:
            qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
        else:
            # polled: only the newest message matters; per-message callbacks: a little slack
            qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1 if self.readers is not None else 10,
                             reliability=ReliabilityPolicy.BEST_EFFORT, durability=DurabilityPolicy.VOLATILE)
        t.sub = (self.readers or self.node).create_subscription(msg_class(t.msgtype), t.name, self._handler(t),
                                                                qos, raw=True)

    def poll(self) -> None:
        """Take the newest message of every subscribed topic (``/clock`` first, the time base) and
        forward it: one take per topic per call, whatever the loop published meanwhile."""
        if self.readers is None:
            return
        subscribed = [t for t in self.topics.values() if t.sub is not None]
        subscribed.sort(key=lambda t: t.name != "/clock")
        for t in subscribed:
            sub = t.sub
            with sub.handle:
                got = sub.handle.take_message(sub.msg_type, True)
            if got is not None:
                sub.callback(got[0])

    def _handler(self, t: _Topic):
        """What one message of ``t`` goes through: the time base, the latched copy, /tf, the clients."""
        from sim_node.bag.storage import cdr_first_element_stamp_ns, cdr_stamp_ns

        log = t.channel.log
        gw = self
        is_clock, is_odom = t.name == "/clock", t.name == "/odom"

        def cb(data: bytes) -> None:
            if t.stamp == "first":
                ts = cdr_stamp_ns(data)
            elif t.stamp == "element":
                ts = cdr_first_element_stamp_ns(data)
            else:
                ts = None
            if ts is None or (ts >= WALL_STAMP_NS) != (gw.now_ns >= WALL_STAMP_NS):
                ts = gw.now_ns                        # un-stamped, or wall-stamped (rosout, parameter events)
            elif ts > gw.now_ns and (is_clock or t.stamp == "first"):
                gw.now_ns = ts
            if t.latched:
                t.last = data
            if is_odom and gw._tf_clients:
                gw._forward_tf(data)
            if not t.clients:
                return
            t.forwarded += 1
            log(data, log_time=ts)

        return cb

    def _forward_tf(self, data: bytes) -> None:
        wall = time.monotonic_ns()
        if wall < self._tf_next_ns:
            return
        self._tf_next_ns = wall + int(1e9 / TF_RATE_HZ)
        from foxglove.messages import FrameTransform, FrameTransforms, Quaternion, Timestamp, Vector3

        from sim_node.rig.odom_cdr import odom_pose

        try:
            p = odom_pose(data)
        except ValueError:
            return
        sec, nsec = divmod(p.stamp_ns, 1_000_000_000)
        msg = FrameTransforms(transforms=[FrameTransform(
            timestamp=Timestamp(sec, nsec), parent_frame_id=p.frame_id or "odom",
            child_frame_id=p.child_frame_id or "base_link",
            translation=Vector3(x=p.position[0], y=p.position[1], z=p.position[2]),
            rotation=Quaternion(x=p.orientation[0], y=p.orientation[1], z=p.orientation[2], w=p.orientation[3]))])
        self.tf_channel.log(msg, log_time=p.stamp_ns)

    # ------------------------------------------------------------------ parameters
    def _watch_node(self, fqn: str) -> None:
        from rcl_interfaces.srv import GetParameters, ListParameters, SetParameters

        n = self.node
        self.param_nodes[fqn] = _NodeParams(
            fqn, n.create_client(ListParameters, f"{fqn}/list_parameters"),
            n.create_client(GetParameters, f"{fqn}/get_parameters"),
            n.create_client(SetParameters, f"{fqn}/set_parameters"))

    def _list(self, p: _NodeParams) -> None:
        from rcl_interfaces.srv import ListParameters

        p.state = "listing"
        p.list_client.call_async(ListParameters.Request(depth=0)).add_done_callback(lambda f: self._on_list(p, f))

    def _on_list(self, p: _NodeParams, fut: Any) -> None:
        from rcl_interfaces.srv import GetParameters

        res = fut.result()
        if res is None:
            p.state = "wait"
            return
        p.names = sorted(res.result.names)
        p.state = "getting"
        p.get_client.call_async(GetParameters.Request(names=p.names)).add_done_callback(lambda f: self._on_get(p, f))

    def _on_get(self, p: _NodeParams, fut: Any) -> None:
        from rclpy.parameter import parameter_value_to_python

        res = fut.result()
        if res is None:
            p.state = "wait"
            return
        new = {live_params.join(p.fqn, n): live_params.plain(parameter_value_to_python(v))
               for n, v in zip(p.names, res.values)}
        with self._lock:
            self.params.update(new)
        p.state = "done"
        self._publish(list(new))

    def _on_param_event(self, ev: Any) -> None:
        from rclpy.parameter import parameter_value_to_python

        if ev.node not in self.param_nodes or self.param_nodes[ev.node].state != "done":
            return                                    # its full set comes with the first read
        changed = []
        with self._lock:
            for p in (*ev.new_parameters, *ev.changed_parameters):
                name = live_params.join(ev.node, p.name)
                self.params[name] = live_params.plain(parameter_value_to_python(p.value))
                changed.append(name)
            for p in ev.deleted_parameters:
                self.params.pop(live_params.join(ev.node, p.name), None)
        self._publish(changed)

    def _publish(self, names: Sequence[str]) -> None:
        if self.server is not None and names:
            self.server.publish_parameter_values([self.fox_parameter(n) for n in names])

    def fox_parameter(self, name: str) -> Any:
        """The foxglove Parameter of ``name`` (value None if unknown); floats typed as float64."""
        from foxglove import Parameter, ParameterType

        with self._lock:
            v = self.params.get(name)
        if isinstance(v, float):
            return Parameter(name, value=v, type=ParameterType.Float64)
        if isinstance(v, list) and v and all(isinstance(x, float) for x in v):
            return Parameter(name, value=v, type=ParameterType.Float64Array)
        if isinstance(v, list) and not v:
            return Parameter(name)
        return Parameter(name, value=v)

    def get_parameters(self, names: Sequence[str]) -> list[Any]:
        with self._lock:
            known = sorted(self.params) if not names else [n for n in names if n in self.params]
        return [self.fox_parameter(n) for n in known]

    def set_parameters(self, params: Sequence[Any]) -> list[Any]:
        """Set through each node's SetParameters service (called from an SDK thread; waits for the answers).
        Returns every named parameter with the value now in force."""
        names = [p.name for p in params]
        if self.read_only:
            self._status(f"parameters are read-only on this gateway (--live-read-only): not set: {', '.join(names)}")
            return self.get_parameters(names)
        from rcl_interfaces.srv import SetParameters
        from rclpy.parameter import Parameter as RosParameter

        by_node: dict[str, list[tuple[str, str, Any]]] = {}
        for p in params:
            try:
                node, pname = live_params.split(p.name)
            except ValueError as exc:
                self._status(str(exc))
                continue
            if node not in self.param_nodes:
                self._status(f"{p.name}: no node {node} in the graph")
                continue
            with self._lock:
                current = self.params.get(p.name)
            if current is None:                      # not read yet: ask the node, so 3 can become 3.0
                current = self._fetch(node, pname)
            by_node.setdefault(node, []).append((p.name, pname, live_params.coerce(current, p.get_value())))
        for node, items in by_node.items():
            try:
                msgs = [RosParameter(pname, value=v).to_parameter_msg() for _, pname, v in items]
            except (TypeError, ValueError, AttributeError) as exc:
                self._status(f"{', '.join(n for n, _, _ in items)}: cannot be sent to {node}: {exc}")
                continue
            done = threading.Event()
            fut = self.param_nodes[node].set_client.call_async(SetParameters.Request(parameters=msgs))
            fut.add_done_callback(lambda f: done.set())
            if not done.wait(SET_TIMEOUT_S) or fut.result() is None:
                self._status(f"{node}: no answer to set_parameters within {SET_TIMEOUT_S:g} s")
                continue
            for (name, _, v), result in zip(items, fut.result().results):
                if result.successful:
                    with self._lock:
                        self.params[name] = v
                else:
                    self._status(f"{name}: refused by {node}: {result.reason}")
        return self.get_parameters(names)

    def _fetch(self, node: str, pname: str) -> Any:
        """One parameter's value straight from the node (None if it does not answer); SDK thread."""
        from rcl_interfaces.srv import GetParameters
        from rclpy.parameter import parameter_value_to_python

        done = threading.Event()
        fut = self.param_nodes[node].get_client.call_async(GetParameters.Request(names=[pname]))
        fut.add_done_callback(lambda f: done.set())
        if not done.wait(SET_TIMEOUT_S) or fut.result() is None or not fut.result().values:
            return None
        return live_params.plain(parameter_value_to_python(fut.result().values[0]))

    def _status(self, message: str) -> None:
        from foxglove import StatusLevel

        self.node.get_logger().warning(message)
        if self.server is not None:
            self.server.publish_status(message, StatusLevel.Error)


def _listener(gw: Gateway) -> Any:
    """The SDK's ServerListener: client events handed to ``gw``."""
    from foxglove.websocket import ServerListener

    class Listener(ServerListener):
        def on_subscribe(self, client: Any, channel: Any) -> None:
            gw.client_subscribed(channel.id, +1)

        def on_unsubscribe(self, client: Any, channel: Any) -> None:
            gw.client_subscribed(channel.id, -1)

        def on_get_parameters(self, client: Any, param_names: list[str], request_id: str | None = None) -> list:
            return gw.get_parameters(param_names)

        def on_set_parameters(self, client: Any, parameters: list, request_id: str | None = None) -> list:
            return gw.set_parameters(parameters)

    return Listener()


def start_server(gw: Gateway, host: str, port: int, backlog: int) -> Any:
    """Bind and start the WebSocket server for ``gw``; StartupError (exit 2) if the address is unusable."""
    import foxglove
    from foxglove.websocket import Capability

    try:
        server = foxglove.start_server(
            name="quad_rbf_ipid live gateway", host=host, port=port, server_listener=_listener(gw),
            capabilities=[Capability.Parameters, Capability.Time], message_backlog_size=int(backlog))
    except RuntimeError as exc:
        text = str(exc)
        hint = " (port in use: stop the other server or pick another with --live HOST:PORT)" \
            if "in use" in text.lower() else ""
        raise StartupError(f"cannot listen on {host}:{port}: {text}{hint}") from None
    gw.server = server
    return server


def gateway_process_spec(host: str = DEFAULT_HOST, port: int = DEFAULT_PORT, *, read_only: bool = False,
                         max_rate_hz: float | None = None,
                         python: str | None = None) -> tuple[list[str], dict[str, str]]:
    """argv and environment additions to start the gateway as a process (see the module docstring)."""
    argv = [python or sys.executable, "-m", "sim_node.rig.live_gateway", "--address",
            f"[{host}]:{port}" if ":" in host else f"{host}:{port}"]
    if read_only:
        argv.append("--read-only")
    if max_rate_hz is not None:
        argv += ["--max-rate", repr(float(max_rate_hz))]
    return argv, {"PYTHONUNBUFFERED": "1"}


def wait_gateway_started(proc: Any, log: str | os.PathLike, timeout: float = 60.0) -> int | None:
    """Wait until the gateway process serves (None) or exited (its exit code; 2: e.g. port in use).

    Raises TimeoutError if neither happens within ``timeout``."""
    end = time.monotonic() + timeout
    path = Path(log)
    while time.monotonic() < end:
        code = proc.poll()
        if code is not None:
            return code
        try:
            if READY_LINE in path.read_text(errors="replace"):
                return None
        except OSError:
            pass
        time.sleep(0.02)
    raise TimeoutError(f"the live gateway did not start within {timeout:g} s (see {path})")


@contextlib.contextmanager
def serving(host: str, port: int, *, read_only: bool = False, max_rate_hz: float | None = None,
            log: str | os.PathLike | None = None, env: dict[str, str] | None = None) -> Iterator[subprocess.Popen]:
    """The gateway as a child process for the duration of a ``with`` block (``quadsil replay --live``;
    ``quadsil run`` starts it through :func:`sim_node.rig.sil.live_spec`).  Under
    :mod:`sim_node.rig.parent_watch` (it stops when this process dies), with the recorder's DDS
    profile; waits until it serves.  StartupError (exit 2) if it could not (port in use), with its
    message; stopped with SIGINT (then SIGKILL) at the end of the block."""
    from sim_node.rig.dds_profile import fastdds_profile
    from sim_node.rig.parent_watch import wrap

    argv, extra = gateway_process_spec(host, port, read_only=read_only, max_rate_hz=max_rate_hz)
    full = {**os.environ, **(env or {}), **extra}
    profile = fastdds_profile("fastdds_recorder.xml")
    if profile is not None and "FASTRTPS_DEFAULT_PROFILES_FILE" not in (env or {}):
        full["FASTRTPS_DEFAULT_PROFILES_FILE"] = profile
    path = Path(log) if log is not None else Path(tempfile.mkstemp(prefix="quadsil-live-", suffix=".log")[1])
    with open(path, "wb") as f:
        proc = subprocess.Popen(wrap(argv), env=full, stdout=f, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)
    try:
        code = wait_gateway_started(proc, path)
        if code is not None:
            lines = [ln for ln in path.read_text(errors="replace").splitlines() if ln.strip()]
            raise StartupError(lines[-1] if lines else f"the live gateway exited with {code}")
        yield proc
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
            try:
                proc.wait(10)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(5)


def _address(text: str) -> tuple[str, int]:
    try:
        return parse_address(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _rate(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a rate in Hz >= 0, got {text!r}") from None
    if not (v >= 0.0 and v < float("inf")):
        raise argparse.ArgumentTypeError(f"expected a rate in Hz >= 0, got {text!r}")
    return v


def _backlog(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a message count >= 1, got {text!r}") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"expected a message count >= 1, got {text!r}")
    return v


def build_parser() -> argparse.ArgumentParser:
    p = build_arg_parser("live", __doc__.split("\n\n")[0])
    p.add_argument("--address", type=_address, default=(DEFAULT_HOST, DEFAULT_PORT), metavar="[HOST:]PORT",
                   help=f"where to listen (default {DEFAULT_HOST}:{DEFAULT_PORT}: this machine only)")
    p.add_argument("--read-only", action="store_true", help="refuse every parameter set (get and subscribe stay)")
    p.add_argument("--max-rate", type=_rate, default=DEFAULT_MAX_RATE_HZ, metavar="HZ",
                   help=f"forward each topic at most this often [Hz wall] (default {DEFAULT_MAX_RATE_HZ:g}; "
                   "0: every message)")
    p.add_argument("--nice", type=int, default=DEFAULT_NICE, metavar="N",
                   help=f"CPU niceness of the gateway (default {DEFAULT_NICE}: the nodes' threads come first)")
    p.add_argument("--backlog", type=_backlog, default=1024, metavar="N",
                   help="messages queued per client before the oldest are dropped (default 1024)")
    return p


def main(argv: list[str] | None = None) -> int:
    """``live`` executable (see the module docstring)."""
    if not foxglove_available():
        if not any(a in ("-h", "--help") for a in (sys.argv[1:] if argv is None else argv)):
            print(f"live: error: the live gateway needs the foxglove-sdk package: {INSTALL_HINT}",
                  file=sys.stderr, flush=True)
            return EXIT_USAGE
    gateways: list[Gateway] = []

    def make_nodes(s: Session) -> None:
        from rclpy.node import Node

        host, port = s.args.address
        warning = exposure_warning(host, port, s.args.read_only)
        # Before the DDS participant and the server exist, so that every thread of theirs inherits it:
        # on a busy machine the nodes' own DDS threads (normal priority, unlike their FIFO loops)
        # get the CPU first, and a client's load stays the gateway's problem.
        if s.args.nice:
            try:
                os.nice(s.args.nice)
            except OSError:
                pass
        node = Node("live_gateway", start_parameter_services=False)
        s.nodes.append(node)
        gw = Gateway(node, read_only=s.args.read_only, max_rate_hz=s.args.max_rate)
        gateways.append(gw)
        start_server(gw, host, port, s.args.backlog)
        if warning:
            print(f"live: {warning}", file=sys.stderr, flush=True)
        mode = "read-only" if s.args.read_only else "get, set, subscribe"
        print(f"{READY_LINE}{url(host, port)} (Foxglove: Open connection -> {url(host, port)}; parameters: {mode})",
              file=sys.stderr, flush=True)

    def run(s: Session) -> int:
        ex = s.make_executor()
        while not s.stops:
            ex.spin_once(timeout_sec=0.1)
        return EXIT_OK

    def on_exit(s: Session) -> None:
        for gw in gateways:
            if gw.server is not None:
                gw.server.stop()
                gw.server = None
            gw.close()
            forwarded = {t.name: t.forwarded for t in gw.topics.values() if t.forwarded}
            print(f"live: stopped; forwarded {sum(forwarded.values())} messages"
                  + (": " + ", ".join(f"{k} {v}" for k, v in sorted(forwarded.items())) if forwarded else ""),
                  file=sys.stderr, flush=True)

    return run_executable(argv, build_parser(), make_nodes, run, label="live", interrupts=COUNT, on_exit=on_exit)


if __name__ == "__main__":
    sys.exit(main())
