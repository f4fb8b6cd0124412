"""Eq. 5 plant: free fall, hover, RK4 against the generic integrator, disturbances."""

import math

import pytest

from sim_node.plant.disturbances import Disturbance, DisturbanceParams
from sim_node.plant.dynamics import PlantParams, QuadrotorDynamics, hover_thrust
from sim_node.plant.integrator import rk4_step

OFF = DisturbanceParams(scale=0.0)


def test_free_fall_without_thrust():
    q = QuadrotorDynamics(disturbance=OFF)
    for _ in range(1000):
        q.step((0.0, 0.0, 0.0, 0.0), 0.0)
    assert q.t == pytest.approx(1.0, abs=1e-15)
    assert q.state[2] == pytest.approx(-9.81 / 2, abs=1e-9)
    assert q.state[8] == pytest.approx(-9.81, abs=1e-9)
    assert q.state[0] == q.state[1] == 0.0


def test_hover_thrust_holds_the_state():
    s0 = (0.3, -0.2, 1.0, 0.0, 0.0, 0.4, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    q = QuadrotorDynamics(disturbance=OFF, state=s0)
    for _ in range(2000):
        q.step((hover_thrust(q.params), 0.0, 0.0, 0.0), 0.0)
    assert q.state == pytest.approx(s0, abs=1e-12)


@pytest.mark.parametrize("as_torque", [False, True])
def test_fused_rk4_matches_generic_rk4(as_torque):
    d = DisturbanceParams(attitude_as_torque=as_torque, phase=(0.1, 0.2, 0.3, 0.4, 0.5, 0.6))
    q = QuadrotorDynamics(disturbance=d, state=(0.3, 0.2, 0.0, 0.05, 0.035, 0.2) + (0.1,) * 6)
    s, t = q.state, 0.0
    u, om = (4.9, 0.001, 0.002, -0.001), 12.0
    for _ in range(200):
        s = rk4_step(lambda tt, x: q.derivative(tt, x, u, om), t, s, 0.001)
        t += 0.001
        q.step(u, om)
    assert q.state == pytest.approx(s, abs=1e-12)


def test_disturbance_matches_eq42():
    dist = Disturbance(DisturbanceParams())
    t, v = 0.7, (0.1, -0.2, 0.3, 0.4, -0.5, 0.6)
    d = dist(t, v)
    expect = (
        -0.9 * 0.1 + 2 * math.sin(1.5 * t) + 0.8,
        -0.9 * -0.2 + 4 * math.sin(2 * t) + 0.7,
        -0.9 * 0.3 + 3 * math.sin(3 * t) + 1.5,
        -0.9 * 0.4 + 3 * math.sin(2 * t) + 0.9,
        -0.9 * -0.5 + 3 * math.sin(3 * t) + 0.7,
        -0.9 * 0.6 + 3 * math.sin(1.5 * t) + 0.8,
    )
    assert d == pytest.approx(expect, abs=1e-15)
    assert Disturbance(DisturbanceParams(scale=0.0))(t, v) == (0.0,) * 6
    assert Disturbance(DisturbanceParams(scale=2.0))(t, v) == pytest.approx([2 * x for x in expect])


def test_disturbance_as_torque_is_divided_by_inertia():
    p = PlantParams()
    s = (0.0,) * 12
    u = (hover_thrust(p), 0.0, 0.0, 0.0)
    acc = QuadrotorDynamics(disturbance=DisturbanceParams()).derivative(0.0, s, u, 0.0)
    tq = QuadrotorDynamics(disturbance=DisturbanceParams(attitude_as_torque=True)).derivative(0.0, s, u, 0.0)
    assert acc[9] == pytest.approx(0.9)          # offset only at t = 0, as an acceleration
    assert tq[9] == pytest.approx(0.9 / p.Ix)     # the printed form: a torque
    assert acc[6:9] == tq[6:9]


def test_gyroscopic_and_coupling_terms():
    p = PlantParams()
    q = QuadrotorDynamics(disturbance=OFF)
    s = (0, 0, 0, 0, 0, 0, 0, 0, 0, 0.5, -0.3, 0.2)
    d = q.derivative(0.0, s, (0.0, 0.0, 0.0, 0.0), 100.0)
    assert d[9] == pytest.approx((-0.3 * 0.2 * (p.Iy - p.Iz) - p.Jr * 100.0 * -0.3) / p.Ix)
    assert d[10] == pytest.approx((0.5 * 0.2 * (p.Iz - p.Ix) + p.Jr * 100.0 * 0.5) / p.Iy)
    assert d[11] == pytest.approx((-0.3 * 0.5 * (p.Ix - p.Iy)) / p.Iz)


def test_thrust_direction_follows_rotation_matrix():
    q = QuadrotorDynamics(disturbance=OFF)
    ph, th, ps = 0.1, 0.2, 0.3
    d = q.derivative(0.0, (0, 0, 0, ph, th, ps) + (0,) * 6, (5.0, 0, 0, 0), 0.0)
    f = 5.0 / 0.5
    c, s = math.cos, math.sin
    assert d[6] == pytest.approx((c(ph) * s(th) * c(ps) + s(ph) * s(ps)) * f)
    assert d[7] == pytest.approx((c(ph) * s(th) * s(ps) - s(ph) * c(ps)) * f)
    assert d[8] == pytest.approx(c(ph) * c(th) * f - 9.81)
