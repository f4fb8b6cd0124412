"""Fake SIL run for recorder tests: publishes the topics of a lockstep run from a known series.

Stands in for plant + controller so the recorder can be tested without them.
The series comes from the headless runner (``sim_node.experiments.runner.simulate``, the
paper profile), so the metrics of what was published are known exactly.
Every step k publishes, in this order, ``/clock``, ``odom``,
``controller/reference``, ``controller/internals`` and ``rotor_speeds``, all
stamped t_k = k h, RELIABLE + KEEP_ALL (the interface contract).  Messages are
serialized up front and published as bytes, so the publisher can go much
faster than 1 kHz (``--rate 0``).

    python test/bag_fake_publisher.py --steps 2000 --rate 1000 --wait-subs 1 --truth truth.json

--wait-subs N: wait until every topic has N subscriptions (like the plant's
``wait_for_subscribers``).  A publish that fails because a KEEP_ALL history
stayed full for 100 ms (a slow subscriber) is retried: the stand-in for "the
lockstep waits for the recorder" (counted in the truth file as
``publish_retries``).  --set-param-at K sets
the fake's parameter ``gain`` to 2.0 at step K (a /parameter_events entry).
--truth FILE writes the published stamps, the metrics of the published series
and the parameter change time as JSON.  Prints ``step K`` lines when
``--progress`` (used by the kill tests).  --history-depth N: KEEP_LAST(N) writers, as in realtime
(a reader that falls further behind loses messages; the lost-message test).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from quad_rbf_ipid.messages import REFERENCE_LABELS, internals_labels, state_to_odom_fields  # noqa: E402


def odom_fields_from_state(s):
    """(position, quaternion xyzw, body linear, body angular) of a state (quad_rbf_ipid.messages)."""
    f = state_to_odom_fields(s)
    return f.position, f.orientation, f.linear, f.angular


def build_messages(series, h):
    """Serialized messages per step: list of (clock, odom, reference, internals, rotor_speeds) bytes."""
    return list(iter_messages(series, h))


def iter_messages(series, h):
    """Serialized messages per step, one (clock, odom, reference, internals, rotor_speeds) tuple at a time.

    Serialized with rosbags (exact CDR; rclpy.serialization.serialize_message of the
    PyPI wheels appends 4-12 stray bytes that strict readers reject).
    """
    import numpy as np

    from sim_node.bag.storage import typestore

    ts = typestore()
    T = ts.types
    Time, Header = T["builtin_interfaces/msg/Time"], T["std_msgs/msg/Header"]
    Clock, JS, Odom = T["rosgraph_msgs/msg/Clock"], T["sensor_msgs/msg/JointState"], T["nav_msgs/msg/Odometry"]
    P, Q, V3 = T["geometry_msgs/msg/Point"], T["geometry_msgs/msg/Quaternion"], T["geometry_msgs/msg/Vector3"]
    Pose, PoseC = T["geometry_msgs/msg/Pose"], T["geometry_msgs/msg/PoseWithCovariance"]
    Tw, TwC = T["geometry_msgs/msg/Twist"], T["geometry_msgs/msg/TwistWithCovariance"]
    ser = ts.serialize_cdr
    n = len(series["t"])
    m = series["W"].shape[2]
    rlabels, ilabels = list(REFERENCE_LABELS), list(internals_labels(m))
    rotor_names = [f"rotor_{i}" for i in range(1, 5)]
    empty = np.zeros(0)
    cov = np.zeros(36)
    for k in range(n):
        ns = int(round(k * h * 1e9))
        st = Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)
        p, q, v, w = odom_fields_from_state(tuple(float(x) for x in series["state"][k]))
        od = Odom(header=Header(stamp=st, frame_id="odom"), child_frame_id="base_link",
                  pose=PoseC(pose=Pose(position=P(*p), orientation=Q(*q)), covariance=cov),
                  twist=TwC(twist=Tw(linear=V3(*v), angular=V3(*w)), covariance=cov))
        refv = np.concatenate([series["ref"][k], series["x_d"][k], series["x_d_dot"][k], series["x_d_dd"][k]])
        ref = JS(header=Header(stamp=st, frame_id=""), name=rlabels, position=refv.astype(float),
                 velocity=empty, effort=empty)
        itv = np.concatenate([series["u"][k], series["u_raw"][k], series["e"][k], series["e_dot"][k],
                              series["dH"][k], series["eps"][k], series["eps_f"][k], series["rho"][k],
                              series["W"][k].reshape(-1)])
        it = JS(header=Header(stamp=st, frame_id=""), name=ilabels, position=itv.astype(float),
                velocity=empty, effort=empty)
        rs = JS(header=Header(stamp=st, frame_id=""), name=rotor_names, position=empty,
                velocity=np.asarray(series["rotor_speeds"][k], dtype=float), effort=empty)
        yield (bytes(ser(Clock(clock=st), "rosgraph_msgs/msg/Clock")),
               bytes(ser(od, "nav_msgs/msg/Odometry")),
               bytes(ser(ref, "sensor_msgs/msg/JointState")),
               bytes(ser(it, "sensor_msgs/msg/JointState")),
               bytes(ser(rs, "sensor_msgs/msg/JointState")))


def headless_series(steps: int, controller: str | None = None):
    """(RunResult, h) of a headless paper-profile run of ``steps`` samples."""
    from dataclasses import replace

    from sim_node.plant.config import load, plant_from_profile
    from sim_node.experiments.runner import simulate

    prof = load("paper")
    plant = plant_from_profile(prof)
    cparams = prof.controller()
    if controller:
        cparams = replace(cparams, variant=controller)
    res = simulate(plant, cparams, steps=steps, controller_name=cparams.variant, profile_name=prof.name)
    return res, plant.h


def write_series_bag(path, series, h, *, run_info=None, profile_path=None, compression="zstd",
                     chunk_bytes=256 * 1024, close=True):
    """Write a series as the recorder would (same topics, stamps, writer), without DDS.  Returns the writer."""
    import json as _json
    from pathlib import Path

    from sim_node.bag.storage import BagWriter, qos_for_metadata, serialize_string

    w = BagWriter(path, compression=compression, chunk_bytes=chunk_bytes)
    w.open()
    q = qos_for_metadata()
    info = w.add("/quadsil/run_info", "std_msgs/msg/String", qos_for_metadata(keep_all=False, depth=1))
    w.write(info, 0, serialize_string(_json.dumps(run_info or {})))
    if profile_path:
        prof = w.add("/quadsil/profile", "std_msgs/msg/String", qos_for_metadata(keep_all=False, depth=1))
        text = Path(profile_path).read_text()
        w.write(prof, 0, serialize_string(text))
        w.set_custom_data("quadsil.profile_yaml", text)
    if run_info:
        w.set_custom_data("quadsil.run_info", _json.dumps(run_info))
    conns = [w.add("/clock", "rosgraph_msgs/msg/Clock", q), w.add("/odom", "nav_msgs/msg/Odometry", q),
             w.add("/controller/reference", "sensor_msgs/msg/JointState", q),
             w.add("/controller/internals", "sensor_msgs/msg/JointState", q),
             w.add("/rotor_speeds", "sensor_msgs/msg/JointState", q)]
    for k, parts in enumerate(iter_messages(series, h)):
        ns = int(round(k * h * 1e9))
        for c, data in zip(conns, parts):
            w.write(c, ns, data)
    if close:
        w.close()
    return w


def publish(pub, data: bytes) -> int:
    """Publish; while the KEEP_ALL history stays full (publish raises after 100 ms), retry.  Returns retries."""
    for n in range(600):
        try:
            pub.publish(data)
            return n
        except Exception as exc:  # noqa: BLE001 - RCLError "Failed to publish"
            if "cannot publish" not in str(exc):
                raise
    raise RuntimeError("publish kept failing for 60 s")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--rate", type=float, default=1000.0, help="steps per wall second (0: as fast as possible)")
    ap.add_argument("--wait-subs", type=int, default=1)
    ap.add_argument("--wait-timeout", type=float, default=30.0)
    ap.add_argument("--set-param-at", type=int, default=-1)
    ap.add_argument("--declare-when-heard", action="store_true",
                    help="declare 'gain' only once a /parameter_events reader (the recorder's) has matched: the "
                    "ordering a loaded machine gives at random (the declaration's event reaches the recorder)")
    ap.add_argument("--truth", default="")
    ap.add_argument("--progress", action="store_true")
    ap.add_argument("--node-name", default="fake_plant")
    ap.add_argument("--history-depth", type=int, default=0,
                    help="KEEP_LAST with this depth, as the realtime nodes' writers "
                    "(0: KEEP_ALL, the lockstep contract)")
    ap.add_argument("--linger", type=float, default=0.0, help="keep the node alive this long after the last step")
    args = ap.parse_args(argv)

    from sim_node.experiments.runner import metrics_from_series

    res, h = headless_series(args.steps)
    series = res.series
    t_build = time.perf_counter()
    # at full speed everything is serialized up front; paced runs serialize on the fly (~0.3 ms a step)
    msgs = build_messages(series, h) if args.rate <= 0 or args.rate > 2000 else iter_messages(series, h)
    t_build = time.perf_counter() - t_build

    import rclpy
    from rclpy.parameter import Parameter
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
    from nav_msgs.msg import Odometry
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState

    rclpy.init()
    node = rclpy.create_node(args.node_name)
    if args.declare_when_heard:
        end = time.monotonic() + args.wait_timeout
        while node._parameter_event_publisher.get_subscription_count() < 1 and time.monotonic() < end:
            time.sleep(0.01)
    node.declare_parameter("gain", 1.0)
    import threading

    from rclpy.executors import SingleThreadedExecutor

    executor = SingleThreadedExecutor()       # serves the parameter services (the recorder reads them)
    executor.add_node(node)
    spinner = threading.Thread(target=executor.spin, daemon=True)
    spinner.start()
    reliable = ReliabilityPolicy.RELIABLE
    qos = (QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=args.history_depth, reliability=reliable)
           if args.history_depth > 0 else QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=reliable))
    pubs = [node.create_publisher(Clock, "/clock", qos), node.create_publisher(Odometry, "odom", qos),
            node.create_publisher(JointState, "controller/reference", qos),
            node.create_publisher(JointState, "controller/internals", qos),
            node.create_publisher(JointState, "rotor_speeds", qos)]
    # the other topics a real run has (recorded by default), idle: the recorder finds a publisher for
    # each and opens its gate at once, as in a real run, instead of after gate_timeout
    from sim_node.bag import DEFAULT_TOPICS, KNOWN_TYPES, msg_class

    published = {"clock", "odom", "controller/reference", "controller/internals", "rotor_speeds",
                 "parameter_events", "rosout"}
    idle = [node.create_publisher(msg_class(KNOWN_TYPES[t.lstrip("/")]), t, qos)
            for t in DEFAULT_TOPICS if t.lstrip("/") not in published]
    deadline = time.monotonic() + args.wait_timeout
    while args.wait_subs > 0 and min(p.get_subscription_count() for p in pubs) < args.wait_subs:
        if time.monotonic() > deadline:
            print("fake: no subscribers", file=sys.stderr)
            return 4
        time.sleep(0.01)
    time.sleep(0.1)
    truth = {"h": h, "steps": args.steps, "metrics": metrics_from_series(
        series, h=h, controller=res.controller, profile=res.profile, duration_s=args.steps * h),
        "param_change_stamp_ns": None, "build_s": t_build}
    retries = 0
    t0 = time.perf_counter()
    period = 1.0 / args.rate if args.rate > 0 else 0.0
    for k, parts in enumerate(msgs):
        if k == args.set_param_at:
            node.set_parameters([Parameter("gain", Parameter.Type.DOUBLE, 2.0)])
            truth["param_change_stamp_ns"] = int(round(k * h * 1e9))
            truth["param_change_wall_ns"] = time.time_ns()
        for p, data in zip(pubs, parts):
            retries += publish(p, data)
        if args.progress and k % 100 == 0:
            print(f"step {k}", flush=True)
        if period:
            delay = t0 + (k + 1) * period - time.perf_counter()
            if delay > 0:
                time.sleep(delay)
    wall = time.perf_counter() - t0
    # every reliable writer, the node's /parameter_events one included: the --set-param-at change must
    # reach the recorder before this process ends (under load it did not, and the bag missed it)
    for p in [*pubs, *(q for q in node.publishers if q not in pubs)]:
        p.wait_for_all_acked(rclpy.duration.Duration(seconds=10))
    truth["wall_s"] = wall
    truth["publish_retries"] = retries
    truth["steps_per_s"] = args.steps / wall if wall > 0 else None
    if args.truth:
        with open(args.truth, "w") as f:
            json.dump(truth, f, indent=1)
    print(f"fake: published {args.steps} steps in {wall:.3f} s", flush=True)
    if args.linger:
        time.sleep(args.linger)
    executor.shutdown(timeout_sec=1.0)
    spinner.join(timeout=2.0)
    for p in idle:
        node.destroy_publisher(p)
    node.destroy_node()
    rclpy.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
