"""Test peer for the fault tests: a scripted stand-in for the plant or the controller.

``python test/fault_peer.py plant IN.npz OUT.npz``: plays the plant's side
for a controller under test: publishes the odometry samples of IN (``state``
N×12, optional ``corrupt`` N×int codes: 0 ok, 1 NaN position, 2 zero
quaternion, 3 truncated bytes), one at a time, waits for the command stamped
with that sample, and writes the commands received (``w`` N×4, NaN where none
came) to OUT.

``python test/fault_peer.py controller IN.npz OUT.npz``: plays the
controller's side for a plant under test: answers each odometry sample k with
the rotor speeds ``w[k]`` of IN, sent as a malformed message where
``corrupt[k]`` is 1 (NaN speed), 2 (a speed beyond the limit) or 3 (wrong
names); writes the states received to OUT.
"""

from __future__ import annotations

import sys
import time

import numpy as np
import rclpy
from nav_msgs.msg import Odometry
from rclpy.experimental import EventsExecutor
from sensor_msgs.msg import JointState

from quad_rbf_ipid.controller_node import close_executor, lockstep_qos
from quad_rbf_ipid.messages import (
    JointStateCodec, OdometryCodec, RotorSpeedsCodec, step_index, step_ns,
)

H_NS = step_ns(0.001)


def corrupt_odom(good: bytes, codec: OdometryCodec, ns: int, state, code: int) -> bytes:
    if code == 1:
        s = list(state)
        s[0] = float("nan")
        return codec.encode(ns, s)
    if code == 2:   # zero quaternion: pose.orientation is 4 doubles after 3 position doubles
        off = codec._end + 24
        return good[:off] + b"\x00" * 32 + good[off + 32:]
    if code == 3:
        return good[:40]
    return good


def play_plant(node, ex, data, out: str) -> None:
    states, corrupt = data["state"], data["corrupt"]
    codec, cmd = OdometryCodec(), RotorSpeedsCodec()
    got: dict[int, tuple] = {}

    def on_cmd(b: bytes) -> None:
        ns, w = cmd.decode_speeds(b)
        got[step_index(ns, H_NS, strict=False)] = w

    pub = node.create_publisher(Odometry, "odom", lockstep_qos())
    node.create_subscription(JointState, "rotor_speeds", on_cmd, lockstep_qos(), raw=True)
    wait_match(ex, lambda: pub.get_subscription_count() >= 1)
    ws = np.full((len(states), 4), np.nan)
    for k, s in enumerate(states):
        ns = k * H_NS
        good = codec.encode(ns, tuple(float(v) for v in s))
        pub.publish(corrupt_odom(good, codec, ns, s, int(corrupt[k])))
        end = time.monotonic() + (0.3 if corrupt[k] == 3 else 3.0)
        while k not in got and time.monotonic() < end:
            ex.spin_once(timeout_sec=0.01)
        if k in got:
            ws[k] = got[k]
    np.savez(out, w=ws)


def play_controller(node, ex, data, out: str) -> None:
    w_in, corrupt = data["w"], data["corrupt"]
    cmd = RotorSpeedsCodec()
    wrong = JointStateCodec(("a", "b", "c", "d"))
    odom = OdometryCodec()
    states: dict[int, tuple] = {}
    pub = node.create_publisher(JointState, "rotor_speeds", lockstep_qos())

    def on_odom(b: bytes) -> None:
        ns, s = odom.decode(b)
        k = step_index(ns, H_NS, strict=False)
        if k in states or k >= len(w_in):
            return
        states[k] = s
        w = tuple(float(v) for v in w_in[k])
        c = int(corrupt[k])
        if c == 1:
            w = (float("nan"),) + w[1:]
        elif c == 2:
            w = (1e9,) + w[1:]
        pub.publish(wrong.encode(ns, velocity=w) if c == 3 else cmd.encode_speeds(ns, w))

    node.create_subscription(Odometry, "odom", on_odom, lockstep_qos(), raw=True)
    end = time.monotonic() + 60.0
    while len(states) < len(w_in) and time.monotonic() < end:
        ex.spin_once(timeout_sec=0.05)
    s = np.array([states.get(k, (np.nan,) * 12) for k in range(len(w_in))])
    np.savez(out, state=s)


def play_stale(node, ex, data, out: str) -> None:
    """Publish odometry at ~1 kHz with a gap (``gap`` = [start, end) sample indices, wall-clock
    paced); record every command with its receive time [s since start] and stamp."""
    states, gap = data["state"], [int(v) for v in data["gap"]]
    codec, cmd = OdometryCodec(), RotorSpeedsCodec()
    rows: list[tuple] = []
    t0 = [0.0]

    def on_cmd(b: bytes) -> None:
        ns, w = cmd.decode_speeds(b)
        rows.append((time.monotonic() - t0[0], ns / 1e9, *w))

    pub = node.create_publisher(Odometry, "odom", lockstep_qos())
    node.create_subscription(JointState, "rotor_speeds", on_cmd, lockstep_qos(), raw=True)
    wait_match(ex, lambda: pub.get_subscription_count() >= 1)
    t0[0] = time.monotonic()
    for k, s in enumerate(states):
        while time.monotonic() - t0[0] < k * 0.001:
            ex.spin_once(timeout_sec=0.0002)
        if not gap[0] <= k < gap[1]:
            pub.publish(codec.encode(k * H_NS, tuple(float(v) for v in s)))
    end = time.monotonic() + 0.2
    while time.monotonic() < end:
        ex.spin_once(timeout_sec=0.01)
    np.savez(out, rows=np.array(rows))


def wait_match(ex, cond, timeout: float = 30.0) -> None:
    end = time.monotonic() + timeout
    while not cond() and time.monotonic() < end:
        ex.spin_once(timeout_sec=0.01)
    time.sleep(0.3)


def main() -> int:
    role, src, out = sys.argv[1:4]
    data = np.load(src)
    rclpy.init()
    node = rclpy.create_node(f"fault_peer_{role}")
    ex = EventsExecutor()
    ex.add_node(node)
    try:
        {"plant": play_plant, "controller": play_controller, "stale": play_stale}[role](node, ex, data, out)
    finally:
        close_executor(ex, [node])
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
