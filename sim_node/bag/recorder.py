"""The ``recorder`` node: every SIL run into a rosbag2 (MCAP) bag, raw CDR bytes, nothing dropped.

Run::

    ros2 run quad_rbf_ipid recorder --ros-args -p output_dir:=runs/x/bag -p profile_path:=config/paper.yaml
    python -m sim_node.bag.recorder --ros-args -p output_dir:=...        # the same, without ros2

Parameters (read-only after start):

``output_dir`` (string, required)  bag directory to create; it must not exist.  ``{stamp}``
    in it becomes the local time ``YYYYmmdd-HHMMSS`` (``runs/{stamp}-launch/bag``).
``topics`` (string[])  topics to record, ``NAME`` or ``NAME:pkg/msg/Type``; default
    :data:`sim_node.bag.DEFAULT_TOPICS`.  Unknown types are taken from the graph.
``profile_path`` (string)  a profile YAML to store in the bag (``/quadsil/profile`` and
    custom_data ``quadsil.profile_yaml``).
``param_nodes`` (string[], default ``[controller, plant]``)  nodes whose full parameter
    set is read (list_parameters + get_parameters) as soon as they are up and stored
    (``/quadsil/parameters`` and custom_data ``quadsil.parameters``); later changes are
    in ``/parameter_events``, recorded from the moment the gate opens (below): what a node
    declares while starting is its start set (the snapshot), not a change during the run.
    (The recorder subscribes ``/parameter_events`` at once, so whether a declaration's event
    reached it depended on how far discovery had got when the node declared: on a loaded
    machine a node's start-up ``new`` events were recorded as changes at t = 0, at random.)
``run_info`` (string, JSON object)  extra run facts for custom_data ``quadsil.run_info``.
``compression`` (``zstd`` | ``none``, default zstd)  MCAP chunk compression.
``chunk_bytes`` (int, 262144), ``chunk_span`` (double, 0.25 s of recorded time),
``flush_period`` (double, 0.25 s of wall time)  when a chunk is closed and flushed; a
    SIGKILL loses at most the open chunk (see :mod:`sim_node.bag.storage`).
``min_free_mb`` (int, 64)  refuse to start (exit 2) with less free space at output_dir.
``gate_topic`` (string, ``odom``), ``gate_timeout`` (double, 10 s)  the gate topic is
    subscribed last, once every other recorded data topic has a publisher and is
    matched and the ``param_nodes`` parameters have been read (or after
    gate_timeout): the plant starts when ``odom`` has its
    ``wait_for_subscribers`` subscriptions, so by then every recorded topic is matched
    and step 0 of each is recorded.
``drain_idle`` (double, 0.2 s), ``drain_timeout`` (double, 2 s)  after SIGINT/SIGTERM
    keep taking messages already delivered until none arrived for drain_idle (at most
    drain_timeout), then close the bag.  A second signal closes at once.

QoS: data topics RELIABLE + KEEP_ALL (reliability adapted to the publishers found, as
``ros2 bag record`` does: best-effort only if a publisher is best-effort), so a slow
recorder makes the lockstep wait instead of losing messages; ``/parameter_events`` with
``qos_profile_parameter_events``; ``/rosout`` with rcl's rosout profile (RELIABLE,
TRANSIENT_LOCAL, depth 1000).  Subscriptions are raw (bytes): the recorder never
deserializes; stamps are read from the CDR (see :mod:`sim_node.bag`).

Lost messages: in realtime the nodes' writers keep 1 s (KEEP_LAST 1000, so a stuck reader never
blocks the loop), so a recorder stalled for longer than that plus what its 4 MiB socket buffer holds
loses messages.  It counts the odometry samples missing between the first and the last it recorded
(gaps in the gate topic's stamps), prints ``recorder: warning: the bag lacks N samples ...`` at exit
and stores the count in custom_data ``quadsil.lost_messages``; ``quadsil report`` (and so ``quadsil
run``) marks the metrics of a bag with lost messages or missing steps partial and says why (measured:
a 10 s realtime run recorded beside another session's package installs lost 3854 of 10000 odometry
samples in nine gaps of 78-1149 ms, silently, before this).  The middleware's "message lost" event
would count every topic, but rclpy's EventsExecutor with subscription event handlers hung this
recorder's shutdown once in two fresh-clone test runs (ros2/rclpy#1644 reports crashes of that
combination), so it is not used.

Exit codes: 0 bag closed; 2 output_dir unusable (exists, not creatable, not writable,
too little free space, bad parameter) with a message naming the path; 1 a write error
during the run (the bag is closed as far as possible and ``quadsil bag-recover`` repairs
the rest).  The ``quadsil run`` orchestration starts it through
:func:`recorder_process_spec`.
"""

from __future__ import annotations

import json
import os
import shutil
import sys
import time
from pathlib import Path
from typing import Any, Callable, Sequence

from quad_rbf_ipid.exit_codes import EXIT_FAIL, EXIT_OK
from quad_rbf_ipid.profile import DOUBLE, INTEGER, STRING, STRING_ARRAY, ParamSpec, make_schema
from quad_rbf_ipid.ros_params import declare_schema, param_text
from quad_rbf_ipid.ros_runtime import COUNT, Session, StartupError, build_arg_parser, run_executable
from sim_node.bag.paths import check_inside
from sim_node.bag import (
    CD_LOST, CD_PARAMETERS, CD_PROFILE_PATH, CD_PROFILE_YAML, CD_RUN_INFO, DEFAULT_TOPICS, KNOWN_TYPES,
    PARAMETERS_TOPIC, PROFILE_TOPIC, RUN_INFO_TOPIC, msg_class,
)

AUX_TOPICS = ("parameter_events", "rosout")
WALL_STAMP_NS = 10**17          # stamps above this (1973-03-03) are wall clock, below: sim time
#: a write error during the run (the bag is closed as far as possible)
EXIT_WRITE_ERROR = EXIT_FAIL
GATE_SETTLE_S = 0.05

#: The recorder's parameters (all read-only), declared like the nodes' (ros_params.declare_schema).
RECORDER_SCHEMA = make_schema([
    ParamSpec("output_dir", STRING, "", "bag directory to create (must not exist)", read_only=True),
    ParamSpec("topics", STRING_ARRAY, tuple(DEFAULT_TOPICS), "topics to record: NAME or NAME:pkg/msg/Type",
              read_only=True),
    ParamSpec("profile_path", STRING, "", "profile YAML stored in the bag", read_only=True),
    ParamSpec("param_nodes", STRING_ARRAY, ("controller", "plant"), "nodes whose parameters are stored",
              read_only=True),
    ParamSpec("run_info", STRING, "", "JSON object stored as custom_data quadsil.run_info", read_only=True),
    ParamSpec("compression", STRING, "zstd", "MCAP chunk compression", choices=("zstd", "none"), read_only=True),
    ParamSpec("chunk_bytes", INTEGER, 256 * 1024, "close a chunk at this size [bytes]", read_only=True),
    ParamSpec("chunk_span", DOUBLE, 0.25, "close a chunk spanning this much recorded time [s]", read_only=True),
    ParamSpec("flush_period", DOUBLE, 0.25, "close a chunk open this long [s wall]", read_only=True),
    ParamSpec("min_free_mb", INTEGER, 64, "free space required at start [MiB]", read_only=True),
    ParamSpec("gate_topic", STRING, "odom", "subscribed last, when the other data topics are matched", read_only=True),
    ParamSpec("gate_timeout", DOUBLE, 10.0, "subscribe the gate topic after this long anyway [s]", read_only=True),
    ParamSpec("drain_idle", DOUBLE, 0.2, "drain: stop after this long without messages [s]", read_only=True),
    ParamSpec("drain_timeout", DOUBLE, 2.0, "drain: at most this long [s]", read_only=True),
    ParamSpec("run_dir", STRING, "", "if set, output_dir must lie inside this folder ('' = anywhere)",
              read_only=True),
])


class RecorderSetupError(StartupError):
    """Unusable configuration or output directory (exit code 2)."""


def recorder_process_spec(
    out_dir: str | os.PathLike,
    profile_path: str | os.PathLike | None = None,
    *,
    topics: Sequence[str] | None = None,
    run_info: dict[str, Any] | None = None,
    namespace: str | None = None,
    extra_params: dict[str, Any] | None = None,
    python: str | None = None,
) -> tuple[list[str], dict[str, str]]:
    """argv and environment additions to start the recorder as a process.

    ``subprocess.Popen(argv, env={**os.environ, **env})``.  The process prints
    ``recorder: recording to DIR`` on stderr when its bag is open, and a summary line
    when it closed it; stop it with SIGINT and wait (it drains, closes the bag, exits 0).
    """
    params: dict[str, Any] = {"output_dir": str(out_dir)}
    if profile_path:
        params["profile_path"] = str(profile_path)
    if topics is not None:
        params["topics"] = list(topics)
    if run_info:
        params["run_info"] = json.dumps(run_info, sort_keys=True)
    params.update(extra_params or {})
    argv = [python or sys.executable, "-m", "sim_node.bag.recorder", "--ros-args"]
    if namespace:
        argv += ["-r", f"__ns:={namespace}"]
    for k, v in params.items():
        argv += ["-p", f"{k}:={param_text(v)}"]
    return argv, {"PYTHONUNBUFFERED": "1"}


def new_run_dir(root: str | os.PathLike = "runs", controller: str = "run", *, now: float | None = None) -> Path:
    """Create and return ``root/<YYYYmmdd-HHMMSS>-<controller>/`` (``-2``, ``-3`` ... if taken).

    ``quadsil run`` layout: ``RUN/bag/`` (the recorder's output_dir), ``RUN/report/``
    (``quadsil report RUN/bag``), plus whatever the orchestration writes itself.
    """
    stamp = time.strftime("%Y%m%d-%H%M%S", time.localtime(now))
    base = Path(root) / f"{stamp}-{controller}"
    d, n = base, 1
    while True:
        try:
            d.mkdir(parents=True)
            return d
        except FileExistsError:
            n += 1
            d = base.with_name(f"{base.name}-{n}")


def wait_recorder_started(proc, bag: str | os.PathLike, timeout: float = 20.0) -> int | None:
    """Wait until the recorder process has created its bag (None) or exited (its exit code).

    Raises TimeoutError if neither happens within ``timeout``.  The bag existing means the
    output checks passed and the recorder is subscribing; the plant's wait for
    ``wait_for_subscribers`` = 2 does the rest.
    """
    end = time.monotonic() + timeout
    bag = Path(bag)
    while time.monotonic() < end:
        code = proc.poll()
        if code is not None:
            return code
        if bag.is_dir() and any(bag.glob("*.mcap")):
            return None
        time.sleep(0.02)
    raise TimeoutError(f"recorder did not start within {timeout:g} s")


# --------------------------------------------------------------------------- output checks
def prepare_output(out_dir: str | os.PathLike, min_free_mb: int) -> Path:
    """Check that ``out_dir`` can become a bag; create its parents.  Raises RecorderSetupError."""
    if not str(out_dir):
        raise RecorderSetupError("parameter output_dir is required (the bag directory to create)")
    if "{stamp}" in str(out_dir):                 # e.g. runs/{stamp}-launch/bag (a launch file default)
        out_dir = str(out_dir).replace("{stamp}", time.strftime("%Y%m%d-%H%M%S"))
    path = Path(out_dir).expanduser()
    if path.exists() or path.is_symlink():
        raise RecorderSetupError(f"{path}: exists already (the recorder creates a new bag directory)")
    parent = path.parent
    try:
        parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise RecorderSetupError(f"{path}: cannot create parent directory {parent}: {exc.strerror or exc}") from None
    if not parent.is_dir():
        raise RecorderSetupError(f"{path}: parent {parent} is not a directory")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise RecorderSetupError(f"{path}: parent directory {parent} is not writable")
    free = shutil.disk_usage(parent).free
    if free < int(min_free_mb) * 2**20:
        raise RecorderSetupError(
            f"{path}: only {free / 2**20:.1f} MiB free on {parent} (min_free_mb = {int(min_free_mb)})")
    return path


def _known_type(topic: str) -> str | None:
    return KNOWN_TYPES.get(topic.lstrip("/"))


def _qos_to_rosbags(q) -> list:
    """rclpy QoSProfile -> [rosbags Qos] for metadata offered_qos_profiles."""
    from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime

    def dur(d) -> QosTime:
        ns = d.nanoseconds if hasattr(d, "nanoseconds") else 0
        if ns <= 0 or ns >= 2**63 - 1:
            return QosTime(sec=9223372036, nsec=854775807)
        return QosTime(sec=ns // 10**9, nsec=ns % 10**9)

    def enum(cls, v, default):
        try:
            return cls(int(v))
        except (ValueError, TypeError):
            return default

    return [Qos(
        history=enum(QosHistory, q.history, QosHistory.KEEP_LAST),
        depth=int(q.depth),
        reliability=enum(QosReliability, q.reliability, QosReliability.RELIABLE),
        durability=enum(QosDurability, q.durability, QosDurability.VOLATILE),
        deadline=dur(q.deadline), lifespan=dur(q.lifespan),
        liveliness=enum(QosLiveliness, q.liveliness, QosLiveliness.AUTOMATIC),
        liveliness_lease_duration=dur(q.liveliness_lease_duration),
        avoid_ros_namespace_conventions=bool(q.avoid_ros_namespace_conventions),
    )]


class _StampGaps:
    """Samples missing from a periodic stamped topic, from its stamps alone: the period is the smallest
    step between two stamps seen, so ``(last - first) / period + 1`` samples span what was recorded, and
    the ones not seen are missing (repeats of a stamp count once).  Three integer compares a message."""

    __slots__ = ("first", "last", "period", "seen")

    def __init__(self) -> None:
        self.first = self.last = -1
        self.period = 0
        self.seen = 0

    def see(self, ts: int) -> None:
        if ts > self.last:
            if self.last >= 0:
                d = ts - self.last
                if self.period == 0 or d < self.period:
                    self.period = d
            else:
                self.first = ts
            self.last = ts
            self.seen += 1

    def missing(self) -> int:
        if self.period <= 0:
            return 0
        return max(0, round((self.last - self.first) / self.period) + 1 - self.seen)


class _Topic:
    __slots__ = ("given", "name", "msgtype", "aux", "gate", "sub", "conn", "stamped", "elem_stamped", "gaps")

    def __init__(self, given: str, msgtype: str | None, aux: bool, gate: bool) -> None:
        self.given, self.msgtype, self.aux, self.gate = given, msgtype, aux, gate
        self.name = given
        self.sub = None
        self.conn = None
        self.stamped = False
        self.elem_stamped = False       # MarkerArray, TFMessage: the first element's stamp
        self.gaps: _StampGaps | None = None   # the gate topic (odom): the samples its stamps say are missing


class Recorder:
    """The recorder: a node named ``recorder`` plus a :class:`~sim_node.bag.storage.BagWriter`."""

    def __init__(self, context=None) -> None:
        import rclpy
        from rclpy.clock import Clock, ClockType

        self.node = rclpy.create_node("recorder", context=context)
        node = self.node
        v = declare_schema(node, RECORDER_SCHEMA)
        self.drain_idle = float(v["drain_idle"])
        self.drain_timeout = float(v["drain_timeout"])
        compression = v["compression"]
        try:
            check_inside(v["output_dir"], v["run_dir"], "output_dir")
        except ValueError as exc:
            raise RecorderSetupError(str(exc)) from None
        self.path = prepare_output(v["output_dir"], v["min_free_mb"])
        self.profile_path = v["profile_path"]
        profile_text = None
        if self.profile_path:
            from quad_rbf_ipid.safe_yaml import MAX_BYTES, YamlLimitError, decode_text

            try:
                with open(self.profile_path, "rb") as f:
                    raw = f.read(MAX_BYTES + 1)
                if len(raw) > MAX_BYTES:
                    raise YamlLimitError(f"larger than {MAX_BYTES} bytes")
                profile_text = decode_text(raw)            # UTF-8 only, as the profile loader
            except OSError as exc:
                raise RecorderSetupError(f"profile_path {self.profile_path}: {exc.strerror or exc}") from None
            except YamlLimitError as exc:
                raise RecorderSetupError(f"profile_path {self.profile_path}: {exc}") from None
        run_info: dict[str, Any] = {}
        if v["run_info"]:
            try:
                run_info = dict(json.loads(v["run_info"]))
            except (ValueError, TypeError) as exc:
                raise RecorderSetupError(f"run_info must be a JSON object: {exc}") from None

        from sim_node.bag.storage import BagWriter, first_element_is_stamped, first_field_is_stamp, serialize_string

        self._serialize_string = serialize_string
        self._first_field_is_stamp = first_field_is_stamp
        self._first_element_is_stamped = first_element_is_stamped
        self.writer = BagWriter(self.path, compression=compression, chunk_bytes=v["chunk_bytes"],
                                chunk_span_s=v["chunk_span"], flush_period_s=v["flush_period"])
        try:
            self.writer.open()
        except Exception as exc:  # noqa: BLE001 - any failure to create the bag is a setup error
            msg = getattr(exc, "strerror", None) or str(exc)
            self._cleanup_failed_open()
            raise RecorderSetupError(f"{self.path}: cannot create the bag: {msg}") from None

        self._now = 0                 # latest sim stamp received [ns]
        self._string_conns: dict[str, Any] = {}
        self.topics: list[_Topic] = []
        gate = v["gate_topic"].lstrip("/")
        for spec in v["topics"]:
            name, _, typ = spec.partition(":")
            name = name.strip()
            if not name:
                continue
            typ = typ.strip() or _known_type(name)
            short = name.lstrip("/")
            self.topics.append(_Topic(name, typ, aux=short in AUX_TOPICS, gate=(short == gate)))
        self._gate_deadline = time.monotonic() + float(v["gate_timeout"])
        self._gate_open = not any(t.gate for t in self.topics)
        self._matched_since: float | None = None
        self._started = time.monotonic()

        # run info, profile: written first, flushed at once (they survive a kill)
        info = {
            "recorder": "sim_node.bag.recorder", "started_wall_ns": time.time_ns(), "host_pid": os.getpid(),
            "topics": list(v["topics"]), "compression": compression,
            "chunk_bytes": int(v["chunk_bytes"]), "chunk_span_s": float(v["chunk_span"]),
            "flush_period_s": float(v["flush_period"]),
            "namespace": node.get_namespace(), **run_info,
        }
        self.writer.set_custom_data(CD_RUN_INFO, json.dumps(info, sort_keys=True))
        self._write_string(RUN_INFO_TOPIC, json.dumps(info, sort_keys=True))
        if profile_text is not None:
            self.writer.set_custom_data(CD_PROFILE_PATH, str(self.profile_path))
            self.writer.set_custom_data(CD_PROFILE_YAML, profile_text)
            self._write_string(PROFILE_TOPIC, profile_text)
        self.writer.flush()

        # parameter snapshot clients
        from rcl_interfaces.srv import GetParameters, ListParameters

        self._params: dict[str, dict[str, Any]] = {}
        self._param_clients = {}
        for pn in v["param_nodes"]:
            if not pn:
                continue
            self._param_clients[pn] = {
                "list": node.create_client(ListParameters, f"{pn}/list_parameters"),
                "get": node.create_client(GetParameters, f"{pn}/get_parameters"),
                "state": "wait",
            }

        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._subscribe_ready()
        self._poll_timer = node.create_timer(0.02, self._poll, clock=steady)
        self._flush_timer = node.create_timer(0.05, self.writer.tick, clock=steady)

    # ------------------------------------------------------------------ subscriptions
    def _cleanup_failed_open(self) -> None:
        try:
            if self.path.is_dir() and not any(self.path.iterdir()):
                self.path.rmdir()
        except OSError:
            pass

    def _write_string(self, topic: str, text: str) -> None:
        """Write a std_msgs/String on one of the recorder's own topics, stamped with the current sim time."""
        conn = self._string_conns.get(topic)
        if conn is None:
            from sim_node.bag.storage import qos_for_metadata

            conn = self._string_conns[topic] = self.writer.add(
                topic, "std_msgs/msg/String", qos_for_metadata(keep_all=False, depth=1, transient_local=True))
        self.writer.write(conn, self._now, self._serialize_string(text))

    def _subscribe_ready(self) -> None:
        """Subscribe every topic that can be subscribed now (see the gate rule)."""
        node = self.node
        pending_data = False
        for t in self.topics:
            if t.sub is not None or t.gate:
                continue
            if t.aux:
                self._subscribe(t, None)
                continue
            pubs = node.get_publishers_info_by_topic(node.resolve_topic_name(t.given))
            if not pubs:
                pending_data = True
                continue
            if t.msgtype is None:
                t.msgtype = pubs[0].topic_type
            self._subscribe(t, pubs)
        if not self._gate_open:
            others = [t for t in self.topics if not t.aux and not t.gate and t.sub is not False]
            matched = not pending_data and all(t.sub is not None and t.sub.get_publisher_count() > 0 for t in others)
            # ... and the parameter snapshots are in: the plant starts when the gate opens, and a
            # short run could otherwise end before its parameters were read
            params_in = all(c["state"] == "done" for c in self._param_clients.values())
            matched = matched and params_in
            now = time.monotonic()
            if not matched:
                self._matched_since = None
            elif self._matched_since is None:
                self._matched_since = now
            # open the gate once everything else has been matched for GATE_SETTLE_S (the remote writers
            # learn about our readers at about the same time), or at gate_timeout
            if (matched and now - self._matched_since >= GATE_SETTLE_S) or now > self._gate_deadline:
                if not matched:
                    missing = [t.given for t in others if t.sub is None or t.sub.get_publisher_count() == 0]
                    missing += [f"{n} parameters" for n, c in self._param_clients.items()
                                if c["state"] != "done"]
                    node.get_logger().warning(f"gate_timeout: subscribing {[t.given for t in self.topics if t.gate]} "
                                              f"without {missing}")
                for t in self.topics:
                    if t.gate and t.sub is None:
                        pubs = node.get_publishers_info_by_topic(node.resolve_topic_name(t.given))
                        if t.msgtype is None and pubs:
                            t.msgtype = pubs[0].topic_type
                        if t.msgtype is not None:
                            self._subscribe(t, pubs)
                self._gate_open = all(t.sub is not None for t in self.topics if t.gate)

    def _subscribe(self, t: _Topic, pubs) -> None:
        from rclpy.duration import Duration
        from rclpy.qos import (DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy,
                               qos_profile_parameter_events)

        short = t.given.lstrip("/")
        if short == "parameter_events":
            qos = qos_profile_parameter_events
        elif short == "rosout":
            qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL, lifespan=Duration(seconds=10))
        else:
            best_effort = bool(pubs) and any(
                p.qos_profile.reliability == ReliabilityPolicy.BEST_EFFORT for p in pubs)
            # latched topics (controller/reference_path): transient-local too, or what was published
            # before this subscription (at the publisher's start) would be missed
            latched = bool(pubs) and all(p.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in pubs)
            qos = QoSProfile(history=HistoryPolicy.KEEP_ALL,
                             reliability=ReliabilityPolicy.BEST_EFFORT if best_effort else ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)
        offered = _qos_to_rosbags(pubs[0].qos_profile) if pubs else _qos_to_rosbags(qos)
        t.name = self.node.resolve_topic_name(t.given)
        try:
            t.stamped = self._first_field_is_stamp(t.msgtype)
            t.elem_stamped = not t.stamped and self._first_element_is_stamped(t.msgtype)
            t.conn = self.writer.add(t.name, t.msgtype, offered)
            cls = msg_class(t.msgtype)
        except (KeyError, ImportError, AttributeError, ValueError) as exc:
            self.node.get_logger().error(f"cannot record {t.name} ({t.msgtype}): {exc}")
            t.gate = False
            t.sub = False  # type: ignore[assignment]
            return
        t.sub = self.node.create_subscription(cls, t.name, self._callback(t), qos, raw=True)

    def _callback(self, t: _Topic):
        write = self.writer.write
        conn = t.conn
        from sim_node.bag.storage import cdr_first_element_stamp_ns, cdr_stamp_ns

        if t.elem_stamped and not t.aux:
            def cb(data: bytes) -> None:         # MarkerArray, TFMessage: the first element's stamp
                ts = cdr_first_element_stamp_ns(data)
                if ts is None:
                    ts = self._now
                elif ts > self._now:
                    self._now = ts
                write(conn, ts, data)
        elif t.stamped and not t.aux and t.gate:
            gaps = t.gaps = _StampGaps()
            see = gaps.see

            def cb(data: bytes) -> None:         # the gate topic (odom): its stamp, and its gaps counted
                ts = cdr_stamp_ns(data)
                if ts > self._now:
                    self._now = ts
                see(ts)
                write(conn, ts, data)
        elif t.stamped and not t.aux:
            def cb(data: bytes) -> None:         # data topics: their stamp (sim time t_k)
                ts = cdr_stamp_ns(data)
                if ts > self._now:
                    self._now = ts
                write(conn, ts, data)
        elif t.stamped and t.given.lstrip("/") == "parameter_events":
            def cb(data: bytes) -> None:         # parameter events: from the gate on (see below), own stamp
                if not self._gate_open:
                    return
                ts = cdr_stamp_ns(data)
                if (ts >= WALL_STAMP_NS) != (self._now >= WALL_STAMP_NS):
                    ts = self._now
                write(conn, ts, data)
        elif t.stamped:
            def cb(data: bytes) -> None:         # rosout: own stamp if on the sim base
                ts = cdr_stamp_ns(data)
                if (ts >= WALL_STAMP_NS) != (self._now >= WALL_STAMP_NS):
                    ts = self._now
                write(conn, ts, data)
        else:
            def cb(data: bytes) -> None:         # un-stamped: current sim time
                write(conn, self._now, data)
        return cb

    # ------------------------------------------------------------------ periodic work
    def _poll(self) -> None:
        if not self._gate_open or any(t.sub is None for t in self.topics):
            self._subscribe_ready()
        for name, c in self._param_clients.items():
            if c["state"] == "wait" and c["list"].service_is_ready() and c["get"].service_is_ready():
                c["state"] = "listing"
                from rcl_interfaces.srv import ListParameters

                fut = c["list"].call_async(ListParameters.Request(depth=0))
                fut.add_done_callback(lambda f, name=name: self._on_list(name, f))
        if (self._gate_open and all(t.sub is not None for t in self.topics)
                and all(c["state"] == "done" for c in self._param_clients.values())):
            self._poll_timer.cancel()

    def _on_list(self, name: str, fut) -> None:
        from rcl_interfaces.srv import GetParameters

        res = fut.result()
        c = self._param_clients[name]
        if res is None:
            c["state"] = "wait"
            return
        names = list(res.result.names)
        c["names"] = names
        c["state"] = "getting"
        f2 = c["get"].call_async(GetParameters.Request(names=names))
        f2.add_done_callback(lambda f, name=name: self._on_get(name, f))

    def _on_get(self, name: str, fut) -> None:
        from rclpy.parameter import parameter_value_to_python

        res = fut.result()
        c = self._param_clients[name]
        if res is None:
            c["state"] = "wait"
            return
        values = {}
        for n, v in zip(c["names"], res.values):
            val = parameter_value_to_python(v)
            if not isinstance(val, (str, bytes, bool, int, float)) and val is not None:
                val = list(val)
            values[n] = val
        full = self.node.resolve_topic_name(name) if not name.startswith("/") else name
        self._params[full] = values
        c["state"] = "done"
        self._write_string(PARAMETERS_TOPIC, json.dumps(
            {"node": full, "stamp_ns": self._now, "parameters": values}, sort_keys=True, default=str))
        self.writer.set_custom_data(CD_PARAMETERS, json.dumps(self._params, sort_keys=True, default=str))
        self.writer.flush()

    # ------------------------------------------------------------------ close
    def lost(self) -> dict[str, int]:
        """Topic -> samples missing between the first and the last recorded (the gate topic's stamps; only
        a topic that lacks any)."""
        return {t.name: t.gaps.missing() for t in self.topics if t.gaps is not None and t.gaps.missing()}

    def summary(self) -> str:
        w = self.writer
        counts = {c.topic: w.counts[c.id] for c in w.connections}
        wall = time.monotonic() - self._started
        return (f"recorder: wrote {w.message_count} messages to {self.path} in {wall:.1f} s: "
                + ", ".join(f"{k} {v}" for k, v in counts.items()))

    def lost_note(self) -> str | None:
        """The warning for a bag that lacks messages (None when nothing was lost)."""
        lost = self.lost()
        if not lost:
            return None
        return (f"recorder: warning: the bag lacks {sum(lost.values())} samples between its first and last ("
                + ", ".join(f"{k} {v}" for k, v in lost.items()) + ", from the gaps in their stamps): this process "
                "fell further behind than the writers keep (realtime: 1 s); the bag says so in custom_data "
                + CD_LOST)

    def close(self) -> None:
        lost = self.lost()
        if lost:
            self.writer.set_custom_data(CD_LOST, json.dumps(lost, sort_keys=True))
        self.writer.close()


def _spin(rec: Recorder, executor: Any, stops: Callable[[], int]) -> None:
    """Spin until a signal (``stops()`` > 0), then drain what was already delivered (see ``drain_*``)."""
    last_n, last_change, drain_start = -1, 0.0, None
    spin_once = executor.spin_once
    while True:
        spin_once(timeout_sec=0.05)
        n_stops = stops()
        if n_stops:
            now = time.monotonic()
            n = rec.writer.message_count
            if drain_start is None:
                drain_start, last_change, last_n = now, now, n
            elif n != last_n:
                last_change, last_n = now, n
            if (n_stops > 1 or now - last_change >= rec.drain_idle
                    or now - drain_start >= rec.drain_timeout):
                return


def main(argv: list[str] | None = None) -> int:
    """``recorder`` executable: ``python -m sim_node.bag.recorder --ros-args -p output_dir:=...``."""
    recorders: list[Recorder] = []

    def make_nodes(s: Session) -> None:
        try:
            rec = Recorder()
        except RecorderSetupError:
            raise
        except Exception as exc:  # noqa: BLE001 - parameter type errors from rclpy etc.
            if type(exc).__name__ in ("InvalidParameterTypeException", "ParameterException",
                                      "InvalidParameterValueException"):
                raise StartupError(str(exc)) from None
            raise
        recorders.append(rec)
        s.nodes.append(rec.node)

    def run(s: Session) -> int:
        rec = recorders[0]
        code = EXIT_OK
        print(f"recorder: recording to {rec.path}", file=sys.stderr, flush=True)
        try:
            _spin(rec, s.make_executor(), lambda: s.stops)
        except OSError as exc:
            print(f"recorder: error: writing {rec.path} failed: {exc}; run `quadsil bag-recover {rec.path}`",
                  file=sys.stderr, flush=True)
            code = EXIT_WRITE_ERROR
        try:
            rec.close()
        except OSError as exc:
            print(f"recorder: error: closing {rec.path} failed: {exc}; run `quadsil bag-recover {rec.path}`",
                  file=sys.stderr, flush=True)
            code = EXIT_WRITE_ERROR
        else:
            print(rec.summary(), file=sys.stderr, flush=True)
            note = rec.lost_note()
            if note is not None:
                print(note, file=sys.stderr, flush=True)
        return code

    parser = build_arg_parser("recorder", __doc__.split("\n\n")[0])
    return run_executable(argv, parser, make_nodes, run, label="recorder", interrupts=COUNT,
                          node_transport=True)


if __name__ == "__main__":
    sys.exit(main())
