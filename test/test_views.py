"""Seeing it fly (issue 12): display topics in a recorded run, viewer layouts, progress, live path.

Domain ids 51-54 and 56 (+ QUAD_TEST_DOMAIN_OFFSET).  Nothing here asserts a speed: the display
cost is a benchmark (benchmarks/bench_display.py).
"""

from __future__ import annotations

import io
import json
import math
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

sys.path.insert(0, str(Path(__file__).resolve().parent))
from conftest import DOMAIN_OFFSET, REPO, make_ros_env, starts_dds  # noqa: E402

DURATION = 2.0
H = 0.001
N = int(round(DURATION / H))


# -- pure builders -------------------------------------------------------------------------

def test_vehicle_parts_level_hover():
    from sim_node.rig.visuals import ARROW, CYLINDER, LINE_LIST, speed_colour, vehicle_geometry, vehicle_parts

    g = vehicle_geometry(0.17, 1.0, 9.81, 1.8e-4)
    state = (1.0, 2.0, 3.0, 0.0, 0.0, 0.0) + (0.0,) * 6
    w = (g.hover_speed, g.hover_speed, 2 * g.hover_speed, 0.0)
    parts = vehicle_parts(state, w, 9.81, g)
    kinds = {p.id: p.kind for p in parts}
    assert kinds[0] == LINE_LIST and kinds[6] == ARROW and [kinds[i] for i in range(2, 6)] == [CYLINDER] * 4
    rotors = [p for p in parts if p.kind == CYLINDER]
    # rotor 1 at +y, 2 at +x, 3 at -y, 4 at -x (Eq. 40), posed in odom
    expect = [(1.0, 2.17, 3.0), (1.17, 2.0, 3.0), (1.0, 1.83, 3.0), (0.83, 2.0, 3.0)]
    for r, e in zip(rotors, expect):
        assert r.position == pytest.approx(e)
    assert rotors[0].colour == speed_colour(1.0) == (0.0, 1.0, 0.0, 1.0)      # hover: green
    assert rotors[2].colour[0] == 1.0 and rotors[3].colour[2] == 1.0           # fast red, stopped blue
    arrow = parts[-1]
    assert arrow.points[1] == pytest.approx((0.0, 0.0, g.arrow_per_hover))    # U_z = m g
    with pytest.raises(ValueError, match="4 rotor speeds"):
        vehicle_parts(state, (1.0, 2.0), 9.81, g)
    with pytest.raises(ValueError, match="finite positive"):
        vehicle_geometry(0.17, -1.0, 9.81, 1.8e-4)


def test_vehicle_parts_follow_attitude():
    """Yawed by 90 degrees, rotor 2 (body +x) points along odom +y."""
    from sim_node.rig.visuals import vehicle_geometry, vehicle_parts

    g = vehicle_geometry(0.2, 1.0, 9.81, 1.8e-4)
    parts = vehicle_parts((0, 0, 1, 0, 0, math.pi / 2) + (0,) * 6, (1, 1, 1, 1), 9.81, g)
    assert parts[3].position == pytest.approx((0.0, 0.2, 1.0), abs=1e-12)
    assert parts[3].orientation == pytest.approx((0, 0, math.sin(math.pi / 4), math.cos(math.pi / 4)))


@pytest.mark.parametrize("vehicle", ["hummingbird", "crazyflie"])
def test_a_vehicle_is_drawn_with_its_own_rotors_and_size(vehicle):
    """A rigid-body vehicle (doc/vehicles.md) is drawn as its x frame at its arm length, rotors coloured
    against its own hover speed sqrt(m g / 4 k_eta), not as the Eq. 40 + frame of the mixer defaults."""
    from sim_node.plant.config import PLANT_SCHEMA, load, plant_from_profile
    from sim_node.rig.display import geometry_of
    from sim_node.rig.visuals import CYLINDER, speed_colour, vehicle_parts

    prof = load(vehicle)
    setup = plant_from_profile(prof)
    rb = setup.rigid_body
    values = prof.values("plant", PLANT_SCHEMA)
    g = geometry_of(values, setup)
    assert g.hover_speed == pytest.approx(math.sqrt(rb.mass_kg * rb.g / (4 * rb.k_eta)))
    assert g.arm_length == pytest.approx(math.hypot(*rb.rotors[0].position_m[:2]))
    state = (1.0, 2.0, 3.0) + (0.0,) * 9
    rotors = [p for p in vehicle_parts(state, (g.hover_speed,) * 4, rb.mass_kg * rb.g, g) if p.kind == CYLINDER]
    for p, r in zip(rotors, rb.rotors):
        assert p.position == pytest.approx(tuple(a + b for a, b in zip(state[:3], r.position_m)))
        assert p.colour == speed_colour(1.0)                  # hover: green on this vehicle's own scale
    assert geometry_of(values, None).rotor_positions is None  # no setup: the Eq. 40 + frame, as before


def test_marker_array_encoder_matches_rclpy():
    from rclpy.serialization import deserialize_message, serialize_message
    from visualization_msgs.msg import MarkerArray

    from sim_node.rig.visuals import (MarkerArrayEncoder, fill_marker_array, new_marker_array, vehicle_geometry,
                                  vehicle_parts)

    g = vehicle_geometry(0.17, 1.0, 9.81, 1.8e-4)
    enc = MarkerArrayEncoder(vehicle_parts((0,) * 12, (1, 1, 1, 1), 1.0, g))
    parts = vehicle_parts((0.3, -0.2, 1.5, 0.1, -0.05, 0.7) + (0,) * 6, (150, 160, 170, 180), 12.0, g)
    ns = 1_234_567_000
    got = deserialize_message(enc.encode(parts, ns), MarkerArray)
    want = deserialize_message(serialize_message(fill_marker_array(new_marker_array(len(parts)), parts, ns)),
                               MarkerArray)
    assert got == want
    assert got.markers[0].header.frame_id == "odom" and got.markers[6].header.stamp.nanosec == 234_567_000
    with pytest.raises(ValueError, match="template"):
        enc.encode(parts[:-1], ns)


def test_path_encoder_roundtrip_and_cap():
    from nav_msgs.msg import Path as PathMsg
    from rclpy.serialization import deserialize_message

    from quad_rbf_ipid.reference_path import PathEncoder

    e = PathEncoder(max_poses=3)
    for i in range(5):
        e.append(i * 100_000_000, (float(i), 2.0, 3.0), (0.0, 0.0, 0.0, 1.0))
    m = deserialize_message(e.encode(7_000_000_000), PathMsg)
    assert m.header.frame_id == "odom" and m.header.stamp.sec == 7
    assert [p.pose.position.x for p in m.poses] == [2.0, 3.0, 4.0]
    assert m.poses[-1].header.stamp.nanosec == 400_000_000 and m.poses[0].header.frame_id == "odom"
    assert deserialize_message(PathEncoder().encode(0), PathMsg).poses == []
    with pytest.raises(ValueError, match="frame id"):
        PathEncoder("map")
    with pytest.raises(ValueError, match="max_poses"):
        PathEncoder(max_poses=0)


def test_reference_times_and_decimation():
    from quad_rbf_ipid.reference_path import REFERENCE_MAX_POSES, reference_times
    from sim_node.rig.display import decimation

    t = reference_times(20.0)
    assert t[0] == 0.0 and t[-1] == 20.0 and len(t) == 1001
    assert len(reference_times(1e5)) == REFERENCE_MAX_POSES and reference_times(0.0) == [0.0]
    with pytest.raises(ValueError, match="duration"):
        reference_times(-1.0)
    assert decimation(30.0, 0.001) == 33 and decimation(0.0, 0.001) == 0 and decimation(5000.0, 0.001) == 1
    with pytest.raises(ValueError):
        decimation(math.nan, 0.001)


# -- progress ------------------------------------------------------------------------------

def test_progress_file_and_printer(tmp_path):
    from sim_node.rig.progress import Progress, ProgressPrinter, ProgressWriter, read_progress

    w = ProgressWriter(tmp_path / "p.json", 2000, 0.001)
    assert w.next_k == -1 and read_progress(tmp_path / "p.json") is None
    w.start()
    assert read_progress(tmp_path / "p.json").k == 0
    w.finish(2000)
    p = read_progress(tmp_path / "p.json")
    assert p.done and p.sim_s == 2.0 and p.duration_s == 2.0
    (tmp_path / "bad.json").write_text("{not json")
    assert read_progress(tmp_path / "bad.json") is None
    assert ProgressWriter("", 10, 0.001).next_k == -1            # off: the plant never calls it

    tty = io.StringIO()
    pr = ProgressPrinter("run", tty, tty=True)
    pr(Progress(500, 2000, 0.001, 0.25))
    pr(Progress(2000, 2000, 0.001, 1.0, done=True))
    pr.close()
    assert tty.getvalue() == ("\rrun: sim 0.50 / 2.00 s ( 25 %), 2.00x real time"
                              "\rrun: sim 2.00 / 2.00 s (100 %), 2.00x real time\n")
    log = io.StringIO()
    pr = ProgressPrinter("run", log, tty=False)
    for k in range(0, 2001, 100):
        pr(Progress(k, 2000, 0.001, k / 4000.0, done=k == 2000))
    pr.close()
    lines = log.getvalue().splitlines()
    assert len(lines) == 2 and "\r" not in log.getvalue()        # the first, then the final one
    assert lines[-1] == "run: sim 2.00 / 2.00 s (100 %), 4.00x real time"


def _quadsil(*args: str, domain: int) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "sim_node.cli", *args], env=make_ros_env(domain), cwd=REPO,
                          capture_output=True, text=True, timeout=180)


@pytest.mark.dds
@pytest.mark.timeout(240)
def test_quadsil_run_progress_and_quiet(tmp_path):
    p = _quadsil("run", "--duration", "1", "--no-record", "--out", str(tmp_path / "a"),
                 domain=DOMAIN_OFFSET + 52)
    assert p.returncode == 0, p.stderr[-2000:]
    assert "proposed: sim 1.00 / 1.00 s (100 %)" in p.stderr and "x real time" in p.stderr, p.stderr[-2000:]
    assert "\r" not in p.stderr                                   # not a terminal: plain lines
    assert "sim 1.00 / 1.00 s" not in (tmp_path / "a" / "logs" / "plant.log").read_text()
    q = _quadsil("run", "--duration", "1", "--no-record", "--quiet", "--out", str(tmp_path / "b"),
                 domain=DOMAIN_OFFSET + 52)
    assert q.returncode == 0, q.stderr[-2000:]
    assert " / 1.00 s" not in q.stderr and "real time" not in q.stderr, q.stderr[-2000:]


# -- a recorded run ----------------------------------------------------------------------

@pytest.fixture(scope="module")
@starts_dds
def demo_bag(tmp_path_factory) -> Path:
    from sim_node.rig.sil import SilConfig, run_sil

    out = tmp_path_factory.mktemp("views") / "run"
    r = run_sil(SilConfig("paper", "proposed", DURATION, "lockstep", out, record=True, sample_log=True,
                          domain_id=DOMAIN_OFFSET + 51))
    assert r.ok, (r.exit_codes, [p.read_text()[-1500:] for p in r.logs.values()])
    return r.bag


def _rosbags_messages(bag: Path) -> dict[str, list]:
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    out: dict[str, list] = {}
    with AnyReader([bag], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as r:
        types = {c.topic: c.msgtype for c in r.connections}
        conns = [c for c in r.connections if c.topic.startswith(("/vehicle", "/controller/reference_path"))]
        for c, ts, raw in r.messages(connections=conns):
            out.setdefault(c.topic, []).append((ts, r.deserialize(raw, c.msgtype)))
    out["_types"] = types  # type: ignore[assignment]
    return out


def _mcap_messages(bag: Path) -> dict[str, list]:
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    out: dict[str, list] = {}
    with open(next(bag.glob("*.mcap")), "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for schema, channel, message, decoded in reader.iter_decoded_messages(
                topics=["/vehicle/markers", "/vehicle/path", "/controller/reference_path"]):
            out.setdefault(channel.topic, []).append((schema.name, message.log_time, decoded))
    return out


@pytest.mark.timeout(240)
def test_bag_holds_display_topics(demo_bag):
    rb = _rosbags_messages(demo_bag)
    types = rb.pop("_types")
    assert types["/vehicle/markers"] == "visualization_msgs/msg/MarkerArray"
    assert types["/vehicle/path"] == types["/controller/reference_path"] == "nav_msgs/msg/Path"
    every, trail_every = 33, 100                      # 30 Hz and 10 Hz of sim time at h = 1 ms
    markers = rb["/vehicle/markers"]
    assert [ts for ts, _ in markers] == [k * 1_000_000 for k in range(0, N, every)]
    for ts, m in markers:                             # log time = the drawn sample's stamp
        assert len(m.markers) == 7 and all(x.header.frame_id == "odom" for x in m.markers)
        assert m.markers[0].header.stamp.sec * 10**9 + m.markers[0].header.stamp.nanosec == ts
    trail = rb["/vehicle/path"]
    assert [ts for ts, _ in trail] == [k * 1_000_000 for k in range(0, N, trail_every)]
    assert [len(m.poses) for _, m in trail] == list(range(1, len(trail) + 1))    # it grows, 10 Hz
    (ts, ref), = rb["/controller/reference_path"]                               # latched, once
    assert ts == 0 and ref.header.frame_id == "odom"
    assert ref.poses[0].header.stamp.sec == 0 and ref.poses[-1].header.stamp.sec == int(DURATION)

    mc = _mcap_messages(demo_bag)                    # the independent reader agrees
    assert {t: len(v) for t, v in mc.items()} == {t: len(v) for t, v in rb.items()}
    assert mc["/vehicle/markers"][0][0] == "visualization_msgs/msg/MarkerArray"
    assert mc["/vehicle/markers"][5][2].markers[3].pose.position.x == markers[5][1].markers[3].pose.position.x
    assert len(mc["/controller/reference_path"][0][2].poses) == len(ref.poses)


@pytest.mark.timeout(240)
def test_trail_matches_odometry(demo_bag):
    """The travelled path's poses are the odometry of the same samples."""
    from sim_node.bag.reader import topic_messages
    from quad_rbf_ipid.messages import OdometryCodec

    odom = {ts: raw for topic, ts, raw in topic_messages(demo_bag, ["/odom"])}
    _, last = _rosbags_messages(demo_bag)["/vehicle/path"][-1]
    for p in last.poses[::5]:
        ns = p.header.stamp.sec * 10**9 + p.header.stamp.nanosec
        _, s = OdometryCodec().decode(odom[ns])
        assert (p.pose.position.x, p.pose.position.y, p.pose.position.z) == pytest.approx(s[:3], abs=1e-12)


@pytest.mark.timeout(240)
def test_layouts_name_topics_of_a_demo_bag(demo_bag):
    from rosbags.highlevel import AnyReader

    from sim_node.bag.layouts import foxglove_layout, layout_topics, render

    shipped = (REPO / "config" / "foxglove_layout.json").read_text()
    layout = json.loads(shipped)
    assert shipped == render(foxglove_layout(5)), "regenerate: python -m sim_node.bag.layouts"
    with AnyReader([demo_bag]) as r:
        topics = {c.topic for c in r.connections}
    assert layout_topics(layout) <= topics, layout_topics(layout) - topics
    for t in ("/vehicle/markers", "/vehicle/path", "/controller/reference_path", "/odom"):
        assert layout["configById"]["3D!sil"]["topics"][t]["visible"]
    tabs = {t["title"] for t in layout["configById"]["Tab!signals"]["tabs"]}
    assert {"z", "phi", "theta", "psi", "parameters"} <= tabs
    rviz = yaml.safe_load((REPO / "config" / "sil.rviz").read_text())
    assert rviz["Visualization Manager"]["Global Options"]["Fixed Frame"] == "odom"
    named = {d["Topic"]["Value"] for d in rviz["Visualization Manager"]["Displays"] if "Topic" in d}
    assert named <= topics and "/vehicle/markers" in named


@pytest.mark.timeout(300)
@pytest.mark.dds
def test_layout_names_topics_of_a_vehicle_bag(tmp_path):
    """`quadsil run --profile hummingbird` (rigid body, issue 25): the shipped Foxglove layout's topics are
    in its bag, and the recorded vehicle markers are the Hummingbird's x frame (rotor 1 at +45 degrees,
    0.17 m from the hub), not the Eq. 40 + frame."""
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    from sim_node.bag.layouts import layout_topics
    from sim_node.rig.sil import SilConfig, run_sil

    r = run_sil(SilConfig("hummingbird", "proposed", 0.5, "lockstep", tmp_path / "run", record=True,
                          sample_log=True, domain_id=DOMAIN_OFFSET + 56))
    assert r.ok, (r.exit_codes, [p.read_text()[-1500:] for p in r.logs.values()])
    layout = json.loads((REPO / "config" / "foxglove_layout.json").read_text())
    with AnyReader([r.bag], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as rd:
        counts = {c.topic: c.msgcount for c in rd.connections}
        conn = [c for c in rd.connections if c.topic == "/vehicle/markers"]
        first = next(rd.deserialize(raw, c.msgtype) for c, _, raw in rd.messages(connections=conn))
    assert layout_topics(layout) <= set(counts), layout_topics(layout) - set(counts)
    assert all(counts[t] > 0 for t in layout_topics(layout)), counts
    hub, rotor1 = first.markers[1].pose.position, first.markers[2].pose.position
    dx, dy = rotor1.x - hub.x, rotor1.y - hub.y
    assert math.hypot(dx, dy) == pytest.approx(0.17, abs=0.01)
    assert math.degrees(math.atan2(dy, dx)) == pytest.approx(45.0, abs=5.0)


@pytest.mark.timeout(240)
def test_report_of_a_bag_with_display_topics(demo_bag):
    """The bag reader and report take the run as before (metrics from odom and the signals)."""
    from sim_node.bag.reader import read_run

    run = read_run(demo_bag)
    assert run.series["state"].shape[0] == N
    sil = json.loads((demo_bag.parent / "metrics.json").read_text())
    m = run.metrics()
    for ax in ("x", "z", "psi"):                    # bit for bit, as without the display topics
        assert m["axes"][ax]["rmse"] == sil["axes"][ax]["rmse"]


def test_replay_keeps_the_reference_path_latched():
    """`quadsil replay` republishes the reference path transient-local, as the controller does (a
    transient-local reader, e.g. RViz's config, does not match a volatile writer)."""
    from rclpy.qos import DurabilityPolicy

    from sim_node.bag.replay import _qos_for

    assert _qos_for("/controller/reference_path").durability == DurabilityPolicy.TRANSIENT_LOCAL
    assert _qos_for("/vehicle/markers").durability == DurabilityPolicy.VOLATILE


# -- the reference path follows a live trajectory change ------------------------------------

@pytest.mark.dds
@pytest.mark.timeout(120)
def test_reference_path_republished_on_live_trajectory_change():
    import rclpy
    from nav_msgs.msg import Path as PathMsg
    from rclpy.experimental import EventsExecutor
    from rclpy.parameter import Parameter
    from rclpy.signals import SignalHandlerOptions

    from quad_rbf_ipid.controller_node import ControllerNode
    from quad_rbf_ipid.reference_path import REFERENCE_PATH_TOPIC, reference_path_qos

    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=DOMAIN_OFFSET + 53, signal_handler_options=SignalHandlerOptions.NO)
    got: list = []
    try:
        ctl = ControllerNode(context=ctx, parameter_overrides=[Parameter("reference_path.duration", value=5.0)])
        viewer = rclpy.create_node("viewer", context=ctx)
        viewer.create_subscription(PathMsg, f"/{REFERENCE_PATH_TOPIC}", got.append, reference_path_qos())
        ex = EventsExecutor(context=ctx)
        ex.add_node(ctl)
        ex.add_node(viewer)

        def spin_until(n: int, timeout: float = 20.0) -> None:
            end = time.monotonic() + timeout
            while len(got) < n and time.monotonic() < end:
                ex.spin_once(timeout_sec=0.05)

        spin_until(1)                        # latched: published before the viewer existed
        assert len(got) == 1
        radius = lambda m: max(math.hypot(p.pose.position.x, p.pose.position.y) for p in m.poses)  # noqa: E731
        r0 = radius(got[0])                  # the spiral's (1 - e^(-a t)) R at t = 5 s, R = 1 m
        assert r0 == pytest.approx(1.0 - math.exp(-0.5 * 5.0), rel=1e-3) and got[0].poses[-1].header.stamp.sec == 5
        res = ctl.set_parameters([Parameter("ipid.kp", value=[9.0, 9.0, 9.0, 9.0])])
        assert res[0].successful
        spin_until(2, 1.0)
        assert len(got) == 1                 # not a trajectory parameter: no new path
        res = ctl.set_parameters([Parameter("trajectory.radius", value=2.0)])
        assert res[0].successful, res[0].reason
        spin_until(2)
        assert len(got) == 2 and radius(got[1]) == pytest.approx(2.0 * r0)
        res = ctl.set_parameters([Parameter("reference_path.duration", value=-1.0)])
        assert not res[0].successful         # range-checked like every parameter
    finally:
        try:
            ex.shutdown()
        except Exception:  # noqa: BLE001
            pass
        rclpy.try_shutdown(context=ctx)
