"""quad_rbf_ipid.messages: REP-103/105 conversions, exact stamps, CDR codecs (no DDS)."""

from __future__ import annotations

import math
import random

import pytest

from quad_rbf_ipid import messages as M


def random_states(n: int = 200, seed: int = 1) -> list[tuple[float, ...]]:
    rng = random.Random(seed)
    out = []
    for _ in range(n):
        out.append((
            rng.uniform(-50, 50), rng.uniform(-50, 50), rng.uniform(-50, 50),
            rng.uniform(-1.5, 1.5), rng.uniform(-1.5, 1.5), rng.uniform(-3.1, 3.1),
            *(rng.uniform(-10, 10) for _ in range(6)),
        ))
    out.append((0.3, 0.2, 0.0, 0.05, 0.035, 0.0) + (0.0,) * 6)   # paper initial state
    return out


def max_diff(a, b) -> float:
    return max(abs(x - y) for x, y in zip(a, b))


def test_state_round_trip_1e12():
    for s in random_states():
        f = M.state_to_odom_fields(s)
        back = M.odom_fields_to_state(f.position, f.orientation, f.linear, f.angular)
        assert max_diff(s, back) < 1e-12, (s, back)


def test_quaternion_is_unit_and_matches_rotation_matrix():
    for s in random_states(50):
        x, y, z, w = M.euler_to_quaternion(*s[3:6])
        assert abs(x * x + y * y + z * z + w * w - 1.0) < 1e-15
        # rotation matrix of the quaternion (Hamilton, active, body -> world)
        rq = ((1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)),
              (2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)),
              (2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)))
        r = M.rotation_matrix(*s[3:6])
        assert max(abs(rq[i][j] - r[i][j]) for i in range(3) for j in range(3)) < 1e-14


def test_zyx_convention_yaw_only_and_roll_only():
    # yaw 90 deg: body x (forward) points to world +y (ENU, REP-103)
    r = M.rotation_matrix(0.0, 0.0, math.pi / 2)
    assert abs(r[1][0] - 1.0) < 1e-15 and abs(r[0][0]) < 1e-15
    # roll: body y (left) tilts towards world +z
    r = M.rotation_matrix(0.3, 0.0, 0.0)
    assert r[2][1] > 0


def test_linear_twist_is_body_frame():
    for s in random_states(50):
        f = M.state_to_odom_fields(s)
        r = M.rotation_matrix(*s[3:6])
        v = [sum(r[i][j] * f.linear[j] for j in range(3)) for i in range(3)]   # R v_body = v_world
        assert max_diff(v, s[6:9]) < 1e-12


def test_body_rates_match_rotation_derivative():
    """(p, q, r) = vee(R^T dR/dt) with R(t) along the Euler rates (independent of the formula)."""
    rng = random.Random(3)
    for _ in range(30):
        e = [rng.uniform(-1.2, 1.2), rng.uniform(-1.2, 1.2), rng.uniform(-3, 3)]
        ed = [rng.uniform(-2, 2) for _ in range(3)]
        dt = 1e-6
        rp = M.rotation_matrix(*(a + dt * b for a, b in zip(e, ed)))
        rm = M.rotation_matrix(*(a - dt * b for a, b in zip(e, ed)))
        r = M.rotation_matrix(*e)
        rdot = [[(rp[i][j] - rm[i][j]) / (2 * dt) for j in range(3)] for i in range(3)]
        w = [[sum(r[k][i] * rdot[k][j] for k in range(3)) for j in range(3)] for i in range(3)]
        omega = (w[2][1], w[0][2], w[1][0])
        pqr = M.euler_rates_to_body_rates(e[0], e[1], *ed)
        assert max_diff(omega, pqr) < 1e-7
        assert max_diff(M.body_rates_to_euler_rates(e[0], e[1], *pqr), ed) < 1e-12


def test_yaw_unwrapping():
    s = (0, 0, 0, 0.1, 0.2, 3.5, 0, 0, 0, 0, 0, 1.0)
    f = M.state_to_odom_fields(s)
    wrapped = M.odom_fields_to_state(f.position, f.orientation, f.linear, f.angular)
    assert abs(wrapped[5] - (3.5 - 2 * math.pi)) < 1e-12
    unwrapped = M.odom_fields_to_state(f.position, f.orientation, f.linear, f.angular, psi_near=3.45)
    assert max_diff(unwrapped, s) < 1e-12


def test_stamps_exact_for_k_times_h():
    h = 0.001
    h_ns = M.step_ns(h)
    assert h_ns == 1_000_000
    for k in (0, 1, 2, 999, 1000, 12345, 20_000, 10**7 + 3):
        ns = M.stamp_ns(k, h_ns)
        sec, nsec = M.ns_to_stamp(ns)
        assert 0 <= nsec < 10**9 and M.stamp_to_ns(sec, nsec) == ns
        assert M.step_index(ns, h_ns) == k
    with pytest.raises(ValueError):
        M.step_index(1_000_001, h_ns)
    assert M.step_index(1_600_000, h_ns, strict=False) == 2
    with pytest.raises(ValueError):
        M.step_ns(1.5e-10)
    assert M.step_ns(0.0025) == 2_500_000


def test_labels():
    assert len(M.REFERENCE_LABELS) == 24 and M.REFERENCE_LABELS[12] == "z_d"
    lab = M.internals_labels(5)
    assert len(lab) == 4 * 8 + 4 * 5
    assert lab[:4] == ("U_z", "U_phi", "U_theta", "U_psi")
    assert "u_raw_phi" in lab and "e_dot_psi" in lab and "eps_f_theta" in lab and lab[-1] == "W_psi_4"


def test_controller_signals_as_labelled_vectors():
    from quad_rbf_ipid.laws.controller import Controller

    ctl = Controller()
    ctl.step(0.0, (0.3, 0.2, 0.0, 0.05, 0.035, 0.0) + (0.0,) * 6)
    ref = M.reference_values(ctl)
    ints = M.internals_values(ctl)
    assert len(ref) == len(M.REFERENCE_LABELS) and len(ints) == len(M.internals_labels(5))
    parts = M.split_internals(ints, 5)
    assert parts["u"] == list(ctl.u) and parts["W"] == [list(w) for w in ctl.rbf.W]
    assert parts["rho"] == list(ctl.robust.rho)
    r = M.split_reference(ref)
    assert r["ref"] == list(ctl.ref) and r["x_d"] == list(ctl.x_d) and r["x_d_dd"] == list(ctl.x_d_dd)


# -- CDR codecs against rclpy's own serialization ---------------------------------------

def _ros():
    pytest.importorskip("rclpy")
    from nav_msgs.msg import Odometry
    from rclpy.serialization import deserialize_message, serialize_message
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState

    return Odometry, JointState, Clock, serialize_message, deserialize_message


def test_odometry_codec_matches_rclpy():
    Odometry, _, _, ser, deser = _ros()
    codec = M.OdometryCodec()
    for i, s in enumerate(random_states(40)):
        ns = M.stamp_ns(i * 997, 1_000_000)
        msg = deser(codec.encode(ns, s), Odometry)
        assert msg.header.frame_id == "odom" and msg.child_frame_id == "base_link"
        assert M.header_ns(msg.header) == ns
        ref = M.fill_odometry(Odometry(), s, ns)
        for a, b in ((msg.pose.pose.position, ref.pose.pose.position),
                     (msg.twist.twist.linear, ref.twist.twist.linear),
                     (msg.twist.twist.angular, ref.twist.twist.angular)):
            assert (a.x, a.y, a.z) == (b.x, b.y, b.z)
        o, q = msg.pose.pose.orientation, ref.pose.pose.orientation
        assert (o.x, o.y, o.z, o.w) == (q.x, q.y, q.z, q.w)
        assert not any(msg.pose.covariance) and not any(msg.twist.covariance)
        # rclpy bytes -> codec, and message object -> state
        ns2, s2 = codec.decode(ser(ref))
        assert ns2 == ns and max_diff(s, s2) < 1e-12
        ns3, s3 = M.odometry_to_state(msg)
        assert ns3 == ns and s3 == s2


def test_odometry_codec_other_frame_ids_generic_path():
    Odometry, _, _, ser, _ = _ros()
    s = random_states(1)[0]
    ref = M.fill_odometry(Odometry(), s, 123_000_000, frame_id="world_enu_long", child_frame_id="uav1/base_link")
    ns, frame, child, _ = M.OdometryCodec.decode_fields(ser(ref))
    assert (ns, frame, child) == (123_000_000, "world_enu_long", "uav1/base_link")
    assert max_diff(M.OdometryCodec().decode(ser(ref))[1], s) < 1e-12


def test_rotor_speeds_codec_matches_rclpy():
    _, JointState, _, ser, deser = _ros()
    codec = M.RotorSpeedsCodec()
    w = (412.5, -3.25, 400.0, 1e-3)
    msg = deser(codec.encode_speeds(7_000_000, w), JointState)
    assert list(msg.name) == list(M.ROTOR_NAMES) and tuple(msg.velocity) == w
    assert len(msg.position) == 0 and len(msg.effort) == 0 and M.header_ns(msg.header) == 7_000_000
    assert codec.decode_speeds(ser(M.fill_rotor_speeds(JointState(), w, 5))) == (5, w)
    # another publisher may order names differently and fill position/effort
    other = JointState(name=["rotor_3", "rotor_1", "rotor_4", "rotor_2"], position=[1.0, 2.0, 3.0, 4.0],
                       velocity=[w[2], w[0], w[3], w[1]])
    other.header.frame_id = "base_link"
    assert codec.decode_speeds(ser(other))[1] == w
    with pytest.raises(ValueError):
        codec.decode_speeds(ser(JointState(name=["a", "b", "c", "d"], velocity=[1.0] * 4)))


def test_labelled_codec_matches_rclpy():
    _, JointState, _, ser, deser = _ros()
    labels = M.internals_labels(5)
    codec = M.LabelledCodec(labels)
    vals = [math.sin(i) * 10 ** (i % 7) for i in range(len(labels))]
    msg = deser(codec.encode_values(2 * 10**9 + 1, vals), JointState)
    assert tuple(msg.name) == labels and list(msg.position) == vals
    assert codec.decode_list(ser(msg)) == (2 * 10**9 + 1, vals)
    ns, d = codec.decode_values(ser(M.fill_labelled(JointState(), labels[:3], vals[:3], 9)))
    assert ns == 9 and d == dict(zip(labels[:3], vals[:3]))
    ns, lst = codec.decode_list(ser(M.fill_labelled(JointState(), labels[:3], vals[:3], 9)))
    assert lst[:3] == vals[:3] and all(math.isnan(x) for x in lst[3:])


def test_clock_codec_matches_rclpy():
    _, _, Clock, _, deser = _ros()
    c = deser(M.encode_clock(20 * 10**9 - 10**6), Clock)
    assert (c.clock.sec, c.clock.nanosec) == (19, 999_000_000)
    assert M.decode_stamp(M.encode_clock(42)) == 42
