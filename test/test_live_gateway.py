"""The live gateway (sim_node.rig.live_gateway) through real WebSocket connections, with a client
written from the Foxglove protocol's spec (test/foxglove_ws_client.py), during a real
``quadsil run --live`` (lockstep at real-time factor 0.5, recorded): what is advertised, the bytes
forwarded against the bag the recorder wrote, parameter sets that land and that are refused, a
read-only gateway, a stalled client, two clients at once; and the port already in use.

The tests of the run share one module fixture and go in file order (the last one waits for the
run to end and checks it did not notice anything).
"""

from __future__ import annotations

import json
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from quad_rbf_ipid.exit_codes import EXIT_INTERRUPTED

from conftest import REPO, make_ros_env, next_domain_id, starts_dds, start_module, stop_process, wait_for_text

pytest.importorskip("foxglove", reason="the live gateway needs foxglove-sdk (requirements.txt)")
pytest.importorskip("websockets", reason="the test client needs websockets (requirements.txt)")

import foxglove_ws_client as fws  # noqa: E402

KP = "/controller.ipid.kp"
#: sim seconds, paced at half real time: longer than the tests ever need to talk to the gateway (with a core
#: busy they took over 60 s, and a 12 s run, 24 s of wall time, had ended before the later tests); the last
#: test stops it with SIGINT, as Ctrl-C does, when the others are done
RUN_S = 600.0
PACE = 0.5
#: what every live run advertises (the shipped layout's topics are checked on top)
EXPECTED = {"/odom": "nav_msgs/msg/Odometry", "/rotor_speeds": "sensor_msgs/msg/JointState",
            "/controller/reference": "sensor_msgs/msg/JointState",
            "/controller/internals": "sensor_msgs/msg/JointState",
            "/vehicle/markers": "visualization_msgs/msg/MarkerArray", "/vehicle/path": "nav_msgs/msg/Path",
            "/controller/reference_path": "nav_msgs/msg/Path", "/clock": "rosgraph_msgs/msg/Clock"}


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def known(c: fws.Client, name: str, request_id: str, timeout: float = 30.0):
    """``name``'s value once the gateway has read it from its node (asked again every 0.2 s)."""
    end = time.monotonic() + timeout
    for i in range(10**6):
        v = c.get_parameters([name], f"{request_id}-{i}").get(name)
        if v is not None or time.monotonic() > end:
            return v
        time.sleep(0.2)


class Run:
    """The shared run: its process, port, folder, environment, and what the tests collected."""

    def __init__(self, proc: subprocess.Popen, port: int, out: Path, env: dict[str, str], log: Path) -> None:
        self.proc, self.port, self.out, self.env, self.log = proc, port, out, env, log
        self.odom: list[tuple[int, bytes]] = []
        self.kp_set: list[float] | None = None
        self.clients: list[fws.Client] = []

    def client(self) -> fws.Client:
        c = fws.Client(self.port)
        self.clients.append(c)
        return c


@pytest.fixture(scope="module")
@starts_dds
def run(tmp_path_factory: pytest.TempPathFactory):
    dom = next_domain_id()
    env = make_ros_env(dom)
    port = free_port()
    out = tmp_path_factory.mktemp("live") / "run"
    log = out.parent / "quadsil.log"
    proc = start_module("sim_node.cli", "run", "--live", f"127.0.0.1:{port}", "--duration", str(RUN_S),
                        "--real-time-factor", str(PACE), "--no-report", "--quiet", "--out", str(out),
                        "--domain-id", str(dom), env=env, log=log)
    r = Run(proc, port, out, env, log)
    try:
        wait_for_text(out / "logs" / "live.log", "live: serving ", timeout=60)
        yield r
    finally:
        for c in r.clients:
            c.close()
        stop_process(proc, timeout=60)       # normally stopped already by the last test


def test_channels_and_schemas_are_advertised_as_foxglove_bridge_does(run: Run) -> None:
    from sim_node.bag.layouts import layout_topics

    c = run.client()
    info = c.wait(lambda g: g.server_info, what="serverInfo")
    assert {"parameters", "parametersSubscribe", "time"} <= set(info["capabilities"])
    layout = json.loads((REPO / "config" / "foxglove_layout.json").read_text())
    # /quadsil/* are the recorder's own bag topics (the layout's "recorded snapshot" panel; live, its
    # Parameters panel beside it shows the parameters): every other topic of the layout is live
    shown = {t for t in layout_topics(layout) if not t.startswith("/quadsil/")}
    assert {"/odom", "/controller/reference", "/controller/internals"} <= shown
    assert "Parameters!live" in layout["configById"]
    for topic in sorted(set(EXPECTED) | shown):
        ch = c.channel(topic, timeout=40)
        if topic == "/tf" and ch["schemaName"] == "foxglove.FrameTransforms":
            continue                                   # the derived frame channel (no tf2_msgs)
        assert ch["encoding"] == "cdr", ch
        assert ch["schemaEncoding"] == "ros2msg", ch
        if topic in EXPECTED:
            assert ch["schemaName"] == EXPECTED[topic]
    odom = c.channel("/odom")["schema"]
    # the full concatenated definition: the type's fields, then each nested type after a separator
    assert odom.splitlines()[0] == "std_msgs/Header header"
    for part in ("MSG: std_msgs/Header", "MSG: builtin_interfaces/Time", "MSG: geometry_msgs/PoseWithCovariance",
                 "float64[36] covariance", "MSG: geometry_msgs/Quaternion", "MSG: geometry_msgs/TwistWithCovariance"):
        assert part in odom
    assert "=" * 80 in odom


def test_odometry_bytes_come_through_and_time_is_sim_time(run: Run) -> None:
    from nav_msgs.msg import Odometry
    from rclpy.serialization import deserialize_message

    c = run.client()
    (sub,) = c.subscribe(c.channel("/odom")["id"])
    msgs = c.wait(lambda g: len(g.messages.get(sub, ())) >= 200 and g.times and g.messages[sub], timeout=30,
                  what="200 /odom messages and a time message")
    run.odom = list(msgs)
    for ts, payload in run.odom[:50]:
        m = deserialize_message(payload, Odometry)
        assert m.header.frame_id == "odom" and m.child_frame_id == "base_link"
        assert ts == m.header.stamp.sec * 10**9 + m.header.stamp.nanosec     # receive time = sim time
    stamps = [ts for ts, _ in run.odom]
    assert stamps == sorted(stamps) and stamps[-1] < 10**12                   # sim seconds, not wall clock
    times = c.wait(lambda g: len(g.times) >= 3 and list(g.times), what="time messages")
    assert times == sorted(times) and times[-1] < 10**12
    c.unsubscribe(sub)


def test_a_late_client_gets_the_latched_path_and_the_vehicle_frame(run: Run) -> None:
    from nav_msgs.msg import Path as PathMsg
    from rclpy.serialization import deserialize_message

    from sim_node.bag import _tf_importable

    c = run.client()
    (sp,) = c.subscribe(c.channel("/controller/reference_path")["id"])   # published once, long ago
    ((_, payload),) = c.wait(lambda g: g.messages.get(sp, [])[:1], what="the latched reference path")
    assert len(deserialize_message(payload, PathMsg).poses) > 10
    tf = c.channel("/tf")
    if _tf_importable():
        assert tf["schemaName"] == "tf2_msgs/msg/TFMessage"
        return
    assert tf["schemaName"] == "foxglove.FrameTransforms"
    (st,) = c.subscribe(tf["id"])
    msgs = c.wait(lambda g: len(g.messages.get(st, ())) >= 5 and g.messages[st], what="frame transforms")
    for ts, payload in msgs:
        assert ts < 10**12 and b"odom" in payload and b"base_link" in payload   # protobuf strings: raw bytes


def test_a_parameter_set_lands_and_a_refused_one_changes_nothing(run: Run) -> None:
    a, b = run.client(), run.client()
    before = known(a, KP, "get-1")
    assert isinstance(before, list) and len(before) == 4
    b.subscribe_parameter_updates([KP])
    time.sleep(0.3)
    new = [round(v * 1.25, 3) for v in before]
    assert a.set_parameters({KP: new}, "set-1")[KP] == pytest.approx(new)
    assert a.get_parameters([KP], "get-2")[KP] == pytest.approx(new)
    b.wait(lambda g: any(p["name"] == KP and p["value"] == pytest.approx(new)
                         for m in g.parameter_values for p in m["parameters"]), what="the update on client B")
    run.kp_set = new
    # refused by the controller's validator (gains must be positive): error status, value stays
    n_status = len(a.got.statuses)
    assert a.set_parameters({KP: [-1.0, 8.0, 8.0, 8.0]}, "set-2")[KP] == pytest.approx(new)
    st = a.wait(lambda g: g.statuses[n_status:], what="an error status")
    assert st[0]["level"] == 2 and "ipid.kp" in st[0]["message"], st
    assert a.get_parameters([KP], "get-3")[KP] == pytest.approx(new)
    # a JSON integer for a double goes through as the double it means
    ints = [int(round(v)) for v in new]
    assert a.set_parameters({KP: ints}, "set-3")[KP] == pytest.approx(ints)
    assert a.set_parameters({KP: new}, "set-4")[KP] == pytest.approx(new)


def test_a_read_only_gateway_refuses_sets(run: Run, tmp_path: Path) -> None:
    port = free_port()
    p = start_module("sim_node.rig.live_gateway", "--address", f"127.0.0.1:{port}", "--read-only",
                     env=run.env, log=tmp_path / "ro.log")
    try:
        wait_for_text(tmp_path / "ro.log", "live: serving ", timeout=30)
        c = fws.Client(port)
        try:
            value = known(c, KP, "ro-get")
            n = len(c.got.statuses)
            assert c.set_parameters({KP: [v + 1.0 for v in value]}, "ro-set")[KP] == pytest.approx(value)
            st = c.wait(lambda g: g.statuses[n:], what="the read-only status")
            assert st[0]["level"] == 2 and "read-only" in st[0]["message"]
        finally:
            c.close()
    finally:
        assert stop_process(p) == 0


def test_a_stalled_client_and_a_second_client_do_not_disturb_each_other(run: Run) -> None:
    a, b = run.client(), run.client()
    for topic in EXPECTED:                             # everything advertised first (as the first test waits)
        a.channel(topic, timeout=40)
    ids = [c["id"] for c in a.wait(lambda g: list(g.channels.values()), what="channels")]
    stalled = fws.stalled_client(run.port, ids)        # subscribes to everything, then never reads
    try:
        (sa,) = a.subscribe(a.channel("/odom")["id"])
        (sb,) = b.subscribe(b.channel("/rotor_speeds")["id"])
        time.sleep(2.0)                                   # the stalled one's buffers fill meanwhile
        na = len(a.got.messages.get(sa, ()))
        nb = len(b.got.messages.get(sb, ()))
        a.wait(lambda g: len(g.messages.get(sa, ())) > na + 100, what="more /odom on A while one client stalls")
        b.wait(lambda g: len(g.messages.get(sb, ())) > nb + 100, what="more /rotor_speeds on B")
    finally:
        fws.drop(stalled)                                 # vanishes without a close handshake
    a.wait(lambda g: len(g.messages.get(sa, ())) > na + 300, what="/odom on A after the stalled client vanished")


def test_the_run_noticed_nothing_and_the_bytes_are_the_plants(run: Run) -> None:
    from mcap.reader import make_reader
    from rcl_interfaces.msg import ParameterEvent
    from rclpy.serialization import deserialize_message

    assert run.proc.poll() is None, "the run ended before the tests were done: " + run.log.read_text()[-3000:]
    run.proc.send_signal(signal.SIGINT)             # the tests are done: Ctrl-C
    code = run.proc.wait(120)
    assert code == EXIT_INTERRUPTED, run.log.read_text()[-3000:]
    sil = json.loads((run.out / "sil.json").read_text())
    assert sil["interrupted"] and sil["exit_codes"].get("live") == 0, sil
    summary = json.loads((run.out / "summary.json").read_text())
    assert summary["missed_commands"] == 0 and summary["interrupted"] and summary["steps"] > 0, summary
    (mcap_file,) = (run.out / "bag").glob("*.mcap")
    recorded, events = {}, []
    with open(mcap_file, "rb") as f:
        for _schema, channel, message in make_reader(f).iter_messages(topics=["/odom", "/parameter_events"]):
            if channel.topic == "/odom":
                recorded[message.log_time] = message.data
            else:
                events.append(deserialize_message(message.data, ParameterEvent))
    assert len(run.odom) >= 200
    for ts, payload in run.odom:
        assert recorded.get(ts) == payload, f"/odom at {ts} ns differs from the bag's"
    assert run.kp_set is not None
    landed = [list(p.value.double_array_value) for e in events if e.node == "/controller"
              for p in e.changed_parameters if p.name == "ipid.kp"]
    assert any(v == pytest.approx(run.kp_set) for v in landed), landed
    assert not any(v and v[0] < 0 for v in landed)


@pytest.mark.dds
def test_port_in_use_is_a_clear_error_and_nothing_is_left_running(tmp_path: Path) -> None:
    import psutil

    dom = next_domain_id()
    env = make_ros_env(dom)
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        out = tmp_path / "run"
        r = subprocess.run([sys.executable, "-m", "sim_node.cli", "run", "--live", f"127.0.0.1:{port}",
                            "--duration", "1", "--no-record", "--quiet", "--out", str(out), "--domain-id", str(dom)],
                           env=env, capture_output=True, text=True, timeout=120, cwd=REPO, stdin=subprocess.DEVNULL)
        assert r.returncode == 2, r.stderr
        assert "in use" in r.stderr and str(port) in r.stderr, r.stderr
        assert not (out / "logs" / "plant.log").exists() and not (out / "logs" / "controller.log").exists()
        assert not (out / "summary.json").exists()
        left = [p for p in psutil.process_iter(["cmdline"]) if f"127.0.0.1:{port}" in " ".join(p.info["cmdline"] or [])]
        assert not left, left
        g = subprocess.run([sys.executable, "-m", "sim_node.rig.live_gateway", "--address", f"127.0.0.1:{port}"],
                           env=env, capture_output=True, text=True, timeout=60, cwd=REPO, stdin=subprocess.DEVNULL)
        assert g.returncode == 2 and "in use" in g.stderr, g.stderr


@pytest.mark.dds
@pytest.mark.timeout(120)
def test_a_gateway_that_fell_behind_forwards_the_newest_message_not_a_backlog() -> None:
    """A gateway that got no CPU while the loop published 300 messages (here: never spun) forwards the
    newest one when it runs again, not the ones it missed: its readers keep one message and nothing
    calls back per message (with per-message callbacks, a starved gateway fell minutes behind)."""
    import rclpy
    from nav_msgs.msg import Odometry
    from rclpy.experimental import EventsExecutor
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rclpy.signals import SignalHandlerOptions

    from sim_node.bag.storage import cdr_stamp_ns
    from sim_node.rig.live_gateway import Gateway

    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=next_domain_id(), signal_handler_options=SignalHandlerOptions.NO)
    try:
        loop = rclpy.create_node("loop", context=ctx)
        pub = loop.create_publisher(Odometry, "/odom", QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT))
        seen: list[int] = []                              # an observer that takes every message
        loop.create_subscription(Odometry, "/odom", lambda m: seen.append(m.header.stamp.nanosec),
                                 QoSProfile(depth=1000, reliability=ReliabilityPolicy.BEST_EFFORT))
        ex = EventsExecutor(context=ctx)
        ex.add_node(loop)
        node = rclpy.create_node("live_gateway", context=ctx, start_parameter_services=False)
        gw = Gateway(node, max_rate_hz=100.0, tf_channel=False)
        end = time.monotonic() + 30
        while "/odom" not in gw.topics and time.monotonic() < end:
            gw.poll_graph()
            time.sleep(0.05)
        t = gw.topics["/odom"]
        sent: list[bytes] = []

        class Channel:                                    # what the clients would get
            def id(self) -> int:
                return ch_id

            def log(self, data: bytes, log_time: int) -> None:
                sent.append(bytes(data))

        ch_id = t.channel.id()
        t.channel = Channel()
        gw.client_subscribed(ch_id, +1)                   # a client subscribes to /odom
        gw.tick()
        assert t.sub is not None and all(s.topic_name != "/odom" for s in node.subscriptions)
        while pub.get_subscription_count() < 2 and time.monotonic() < end:
            time.sleep(0.05)
        msg = Odometry()
        for i in range(1, 301):                           # the loop runs on; the gateway gets no CPU
            msg.header.stamp.nanosec = i * 1000
            pub.publish(msg)
        while (not seen or seen[-1] != 300_000) and time.monotonic() < end:
            ex.spin_once(timeout_sec=0.05)
        assert seen and seen[-1] == 300_000, "the observer did not get the burst"
        while (not sent or cdr_stamp_ns(sent[-1]) != 300_000) and time.monotonic() < end:
            gw.poll()                                     # the gateway runs again
            time.sleep(0.01)
        assert sent and cdr_stamp_ns(sent[-1]) == 300_000
        assert len(sent) <= 2, f"forwarded {len(sent)} old messages first"   # 2: the burst's very end raced
        for _ in range(5):
            gw.poll()
        assert len(sent) <= 2 and t.forwarded == len(sent)                  # nothing new: nothing sent
        gw.close()
    finally:
        rclpy.try_shutdown(context=ctx)
