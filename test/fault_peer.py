"""Test peer for the fault tests: a scripted stand-in for the plant or the controller.

``python test/fault_peer.py plant IN.npz OUT.npz``: plays the plant's side
for a controller under test: publishes the odometry samples of IN (``state``
N×12, optional ``corrupt`` N×int codes: 0 ok, 1 NaN position, 2 zero
quaternion, 3 truncated bytes, 4 position 1e300 m), one at a time, waits for
the command stamped with that sample, and writes the commands received (``w``
N×4, NaN where none came) to OUT.  Optional ``extra`` N×int: before sample k,
also publish a hostile copy of it (not waited for) stamped (1) with nanosec
>= 1e9, (2) a negative second, (3) 10 s ahead, (4) 2^31 - 1 s, (5) 10 or 20 s
ahead by turns.

``python test/fault_peer.py controller IN.npz OUT.npz``: plays the
controller's side for a plant under test: answers each odometry sample k with
the rotor speeds ``w[k]`` of IN, sent as a malformed message where
``corrupt[k]`` is 1 (NaN speed), 2 (a speed beyond the limit), 3 (wrong
names), 4 (a duplicate name), 5 (five names and speeds), 6 (four names, five
speeds) or 7 (5000 rad/s: under the old fixed limit, over the vehicle's);
writes the states received to OUT.
"""

from __future__ import annotations

import struct
import sys
import time

import numpy as np
import rclpy
from nav_msgs.msg import Odometry
from rclpy.experimental import EventsExecutor
from sensor_msgs.msg import JointState

from quad_rbf_ipid.ros_runtime import close_executor, lockstep_qos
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
    if code == 4:
        s = list(state)
        s[0] = 1e300
        return codec.encode(ns, s)
    return good


def hostile_stamp(good: bytes, code: int) -> bytes:
    """``good`` with its header stamp replaced (see the module docstring's ``extra`` codes)."""
    sec, nsec = struct.unpack_from("<iI", good, 4)
    far = 10 if (nsec // 1_000_000) % 2 == 0 else 20
    sec, nsec = {1: (sec, 1_500_000_000), 2: (-1 - sec, nsec), 3: (sec + 10, nsec), 4: (2 ** 31 - 1, nsec),
                 5: (sec + far, nsec)}[code]
    return good[:4] + struct.pack("<iI", sec, nsec) + good[12:]


def play_plant(node, ex, data, out: str) -> None:
    states, corrupt = data["state"], data["corrupt"]
    extra = data["extra"] if "extra" in data else np.zeros(len(states), dtype=int)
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
        if extra[k]:
            pub.publish(hostile_stamp(good, int(extra[k])))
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
    dup = JointStateCodec(("rotor_1", "rotor_2", "rotor_3", "rotor_3"))
    five = JointStateCodec(("rotor_1", "rotor_2", "rotor_3", "rotor_4", "rotor_5"))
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
        elif c == 7:
            w = (5000.0,) + w[1:]
        if c == 3:
            msg = wrong.encode(ns, velocity=w)
        elif c == 4:
            msg = dup.encode(ns, velocity=w)
        elif c == 5:
            msg = five.encode(ns, velocity=w + (w[0],))
        elif c == 6:
            msg = cmd.encode(ns, velocity=w + (w[0],))
        else:
            msg = cmd.encode_speeds(ns, w)
        pub.publish(msg)

    node.create_subscription(Odometry, "odom", on_odom, lockstep_qos(), raw=True)
    end = time.monotonic() + 60.0
    while len(states) < len(w_in) and time.monotonic() < end:
        ex.spin_once(timeout_sec=0.05)
    s = np.array([states.get(k, (np.nan,) * 12) for k in range(len(w_in))])
    np.savez(out, state=s)
    # the last answer must reach the plant before this process goes (a reliable writer that is
    # destroyed right after publishing can take its last sample with it: the plant then waits
    # command_timeout for it)
    import rclpy.duration

    pub.wait_for_all_acked(rclpy.duration.Duration(seconds=5))


def play_stale(node, ex, data, out: str) -> None:
    """Publish odometry at ~1 kHz with a gap (``gap`` = [start, end) sample indices, wall-clock
    paced): nothing in the gap, or (``gap_code`` c > 0) every gap sample with hostile stamp c;
    optional ``extra`` as for ``plant``; record every command with its receive time [s since
    start] and stamp."""
    states, gap = data["state"], [int(v) for v in data["gap"]]
    gap_code = int(data["gap_code"]) if "gap_code" in data else 0
    extra = data["extra"] if "extra" in data else np.zeros(len(states), dtype=int)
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
        good = codec.encode(k * H_NS, tuple(float(v) for v in s))
        if extra[k]:
            pub.publish(hostile_stamp(good, int(extra[k])))
        if not gap[0] <= k < gap[1]:
            pub.publish(good)
        elif gap_code:
            pub.publish(hostile_stamp(good, gap_code))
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
