"""Quadrotor rigid-body model (Eq. 5, Table 1, doc/equations.md §2).

State (12-vector, SI units)::

    [x, y, z, phi, theta, psi,                         m, rad   (ENU world, z up)
     x_dot, y_dot, z_dot, phi_dot, theta_dot, psi_dot]  m/s, rad/s

Euler rates stand in for body rates (the paper's small-angle kinematics)::

    x_dd     = (c_phi s_theta c_psi + s_phi s_psi) U_z / m + D_x
    y_dd     = (c_phi s_theta s_psi - s_phi c_psi) U_z / m + D_y
    z_dd     = (c_phi c_theta) U_z / m - g + D_z
    phi_dd   = [theta_dot psi_dot (I_y - I_z) - J_r Om theta_dot + U_phi] / I_x + D_phi
    theta_dd = [phi_dot psi_dot (I_z - I_x) + J_r Om phi_dot + U_theta] / I_y + D_theta
    psi_dd   = [theta_dot phi_dot (I_x - I_y) + U_psi] / I_z + D_psi

Inputs: U_z [N], U_phi/U_theta/U_psi [N·m], Om [rad/s] total rotor speed.
No ROS imports: the plant node, the headless runner and the tests all drive
this same class.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from sim_node.plant.disturbances import Disturbance, DisturbanceParams

State = tuple[float, ...]


@dataclass(frozen=True)
class PlantParams:
    """Physical parameters (Table 1).  m [kg], I [kg·m²], J_r [kg·m²], g [m/s²]."""

    m: float = 0.5
    Ix: float = 0.0023
    Iy: float = 0.0023
    Iz: float = 0.0051
    Jr: float = 6.5e-5
    g: float = 9.81


def derivative(
    p: PlantParams,
    dist: Disturbance,
    t: float,
    s: State,
    u: tuple[float, float, float, float],
    om: float,
) -> State:
    """Time derivative of the state at ``t`` for held inputs ``u`` and ``Om`` (Eq. 5)."""
    _, _, _, ph, th, ps, xd, yd, zd, phd, thd, psd = s
    uz, uph, uth, ups = u
    d = dist(t, (xd, yd, zd, phd, thd, psd))
    cph, sph = math.cos(ph), math.sin(ph)
    cth, sth = math.cos(th), math.sin(th)
    cps, sps = math.cos(ps), math.sin(ps)
    f = uz / p.m
    if dist.params.attitude_as_torque:
        tph, tth, tps = d[3], d[4], d[5]
        aph = ath = aps = 0.0
    else:
        tph = tth = tps = 0.0
        aph, ath, aps = d[3], d[4], d[5]
    return (
        xd, yd, zd, phd, thd, psd,
        (cph * sth * cps + sph * sps) * f + d[0],
        (cph * sth * sps - sph * cps) * f + d[1],
        cph * cth * f - p.g + d[2],
        (thd * psd * (p.Iy - p.Iz) - p.Jr * om * thd + uph + tph) / p.Ix + aph,
        (phd * psd * (p.Iz - p.Ix) + p.Jr * om * phd + uth + tth) / p.Iy + ath,
        (thd * phd * (p.Ix - p.Iy) + ups + tps) / p.Iz + aps,
    )


@dataclass
class QuadrotorDynamics:
    """Eq. 5 plant integrated with classic RK4 (zero-order-hold inputs, doc/equations.md §2).

    ``step(u, om)`` advances ``state`` from ``t`` to ``t + h`` with the inputs
    held; the disturbance is evaluated inside every RK4 stage at that stage's
    time and velocities.
    """

    params: PlantParams = field(default_factory=PlantParams)
    disturbance: DisturbanceParams = field(default_factory=DisturbanceParams)
    h: float = 0.001
    state: State = (0.0,) * 12
    t: float = 0.0
    steps: int = 0

    def __post_init__(self) -> None:
        self._dist = Disturbance(self.disturbance)
        self.state = tuple(float(v) for v in self.state)
        self.t0 = self.t
        self._fused = self._build_fused()

    def reset(self, state: State, t: float = 0.0) -> None:
        """Set the state (12 values) and time [s]; step count restarts."""
        if len(state) != 12:
            raise ValueError(f"state needs 12 values, got {len(state)}")
        self.state = tuple(float(v) for v in state)
        self.t = self.t0 = float(t)
        self.steps = 0

    def derivative(self, t: float, s: State, u: tuple[float, float, float, float], om: float) -> State:
        """Eq. 5 right-hand side (see :func:`derivative`)."""
        return derivative(self.params, self._dist, t, s, u, om)

    def step(self, u: tuple[float, float, float, float], om: float) -> State:
        """One RK4 step of length h with held U [N, N·m] and Om [rad/s]; returns the new state.

        Numerically the same RK4 as :func:`sim_node.plant.integrator.rk4_step` over
        :func:`derivative` (a test holds them to 1e-12); this version is
        fused for speed because it is the inner loop of every run.
        """
        self.state = self._fused(self.state, self.t, u, om)
        self.steps += 1
        # t_k = t0 + k h, computed from the count so it never drifts.
        self.t = self.t0 + self.steps * self.h
        return self.state

    def _build_fused(self):  # noqa: C901 - one flat function on purpose (speed)
        """Return ``rk4(s, t, u, om) -> s_next`` with every constant bound locally."""
        p, dp, h = self.params, self.disturbance, self.h
        m_inv = 1.0 / p.m
        g = p.g
        ix_inv, iy_inv, iz_inv = 1.0 / p.Ix, 1.0 / p.Iy, 1.0 / p.Iz
        cyz, czx, cxy = p.Iy - p.Iz, p.Iz - p.Ix, p.Ix - p.Iy
        jr = p.Jr
        sc = dp.scale
        kd = sc * dp.k_drag
        a0, a1, a2, a3, a4, a5 = (sc * a for a in dp.amplitude)
        c0, c1, c2, c3, c4, c5 = (sc * c for c in dp.offset)
        f0, f1, f2, f3, f4, f5 = dp.frequency
        p0, p1, p2, p3, p4, p5 = dp.phase
        # Attitude terms of Eq. 42 (drag included) as accelerations (default)
        # or, with attitude_as_torque, as torques divided by the inertia.
        gi3, gi4, gi5 = (ix_inv, iy_inv, iz_inv) if dp.attitude_as_torque else (1.0, 1.0, 1.0)
        kd3, kd4, kd5 = kd * gi3, kd * gi4, kd * gi5
        sin, cos = math.sin, math.cos
        hh = 0.5 * h
        h6 = h / 6.0

        def forcing(t: float) -> tuple[float, ...]:
            return (
                a0 * sin(f0 * t + p0) + c0,
                a1 * sin(f1 * t + p1) + c1,
                a2 * sin(f2 * t + p2) + c2,
                gi3 * (a3 * sin(f3 * t + p3) + c3),
                gi4 * (a4 * sin(f4 * t + p4) + c4),
                gi5 * (a5 * sin(f5 * t + p5) + c5),
            )

        def accel(ph, th, ps, xd, yd, zd, phd, thd, psd, fo, f, jo, uph, uth, ups):
            """The six accelerations of Eq. 5 at one RK4 stage."""
            cph = cos(ph)
            sph = sin(ph)
            sth = sin(th)
            cps = cos(ps)
            sps = sin(ps)
            return (
                (cph * sth * cps + sph * sps) * f + fo[0] - kd * xd,
                (cph * sth * sps - sph * cps) * f + fo[1] - kd * yd,
                cph * cos(th) * f - g + fo[2] - kd * zd,
                (thd * psd * cyz - jo * thd + uph) * ix_inv + fo[3] - kd3 * phd,
                (phd * psd * czx + jo * phd + uth) * iy_inv + fo[4] - kd4 * thd,
                (thd * phd * cxy + ups) * iz_inv + fo[5] - kd5 * psd,
            )

        def rk4(s: State, t: float, u: tuple[float, float, float, float], om: float) -> State:
            # Position derivatives are the stage velocities, so only the six
            # accelerations are evaluated per stage (a, b, c, d = k1..k4).
            x, y, z, ph, th, ps, xd, yd, zd, phd, thd, psd = s
            uz, uph, uth, ups = u
            f = uz * m_inv
            jo = jr * om
            fm = forcing(t + hh)
            a = accel(ph, th, ps, xd, yd, zd, phd, thd, psd, forcing(t), f, jo, uph, uth, ups)
            xd2, yd2, zd2 = xd + hh * a[0], yd + hh * a[1], zd + hh * a[2]
            phd2, thd2, psd2 = phd + hh * a[3], thd + hh * a[4], psd + hh * a[5]
            b = accel(ph + hh * phd, th + hh * thd, ps + hh * psd, xd2, yd2, zd2, phd2, thd2, psd2,
                      fm, f, jo, uph, uth, ups)
            xd3, yd3, zd3 = xd + hh * b[0], yd + hh * b[1], zd + hh * b[2]
            phd3, thd3, psd3 = phd + hh * b[3], thd + hh * b[4], psd + hh * b[5]
            c = accel(ph + hh * phd2, th + hh * thd2, ps + hh * psd2, xd3, yd3, zd3, phd3, thd3, psd3,
                      fm, f, jo, uph, uth, ups)
            xd4, yd4, zd4 = xd + h * c[0], yd + h * c[1], zd + h * c[2]
            phd4, thd4, psd4 = phd + h * c[3], thd + h * c[4], psd + h * c[5]
            d = accel(ph + h * phd3, th + h * thd3, ps + h * psd3, xd4, yd4, zd4, phd4, thd4, psd4,
                      forcing(t + h), f, jo, uph, uth, ups)
            return (
                x + h6 * (xd + 2.0 * (xd2 + xd3) + xd4),
                y + h6 * (yd + 2.0 * (yd2 + yd3) + yd4),
                z + h6 * (zd + 2.0 * (zd2 + zd3) + zd4),
                ph + h6 * (phd + 2.0 * (phd2 + phd3) + phd4),
                th + h6 * (thd + 2.0 * (thd2 + thd3) + thd4),
                ps + h6 * (psd + 2.0 * (psd2 + psd3) + psd4),
                xd + h6 * (a[0] + 2.0 * (b[0] + c[0]) + d[0]),
                yd + h6 * (a[1] + 2.0 * (b[1] + c[1]) + d[1]),
                zd + h6 * (a[2] + 2.0 * (b[2] + c[2]) + d[2]),
                phd + h6 * (a[3] + 2.0 * (b[3] + c[3]) + d[3]),
                thd + h6 * (a[4] + 2.0 * (b[4] + c[4]) + d[4]),
                psd + h6 * (a[5] + 2.0 * (b[5] + c[5]) + d[5]),
            )

        return rk4


def hover_thrust(p: PlantParams) -> float:
    """Thrust [N] that balances gravity with level attitude: m g."""
    return p.m * p.g
