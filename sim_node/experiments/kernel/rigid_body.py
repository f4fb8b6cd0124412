"""The rigid-body plant in the kernel: Newton–Euler with a quaternion, motor lag, RotorPy's aerodynamics,
wind (constant or Dryden), optional ground contact, and the rig's 12-vector read from it.

Its reference is :mod:`sim_node.plant.rigid_body` (``RigidBody.derivative`` / ``advance``,
``to_euler_state``; the equations are in its module docstring, after RotorPy 3.0.0's ``Multirotor``) and
:mod:`sim_node.plant.wind` (``DrydenWind``): every function below performs the same floating-point
operations in the same order (test_kernel holds the kernel to the reference at 1e-9 per step).

The flat state (17 floats: position, world velocity, quaternion x y z w, body rates, rotor speeds) sits
in the run's loop state from ``ZRB`` on; the 12-vector the loop reads (``z[0:12]``) is derived from it
after every step as ``RigidBodyDynamics.state`` derives it (through the odometry's numbers, the yaw
unwrapped along the run).
"""

from __future__ import annotations

import math

from sim_node.experiments.kernel.build import compiled
from sim_node.experiments.kernel.layout import (
    FA, FC, KDRAG, H, RB_BETA, RB_CDX, RB_CDY, RB_CDZ, RB_DIR, RB_G, RB_I, RB_IINV, RB_JR, RB_KD, RB_KDOWN,
    RB_KETA, RB_KFLAP, RB_KH, RB_KM, RB_KUP, RB_KZ, RB_M, RB_MINV, RB_R, RB_WMAX, RB_WMIN, WD_AU, WD_AX, WD_KU,
    WD_MEAN, WD_QU, WD_V, WD_W, ZRB, ZWIND,
)

#: RotorPy's on-ground test: z at or below this [m] (sim_node.plant.rigid_body.GROUND_Z)
GROUND_Z = 0.001
SQRT3 = math.sqrt(3.0)


@compiled(cache=True, nogil=True, error_model="numpy")
def _rotation(qx, qy, qz, qw):
    """The rotation matrix (body -> world) of a quaternion, normalised first (``rigid_body.rotation``), as
    nine scalars, row by row (R00, R01, R02, R10, ..., R22): no array, nothing allocated."""
    n = math.sqrt(qx * qx + qy * qy + qz * qz + qw * qw)
    x = qx / n
    y = qy / n
    z = qz / n
    w = qw / n
    return (1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - z * w), 2.0 * (x * z + y * w),
            2.0 * (x * y + z * w), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - x * w),
            2.0 * (x * z - y * w), 2.0 * (y * z + x * w), 1.0 - 2.0 * (x * x + y * y))


@compiled(cache=True, nogil=True, error_model="numpy")
def odometry_attitude(z):
    """The unit quaternion (x, y, z, w) of the flat state ``z[ZRB:ZRB + 17]`` and its body-frame velocity
    R^T v [m/s]: the attitude and velocity fields of ``rigid_body.odometry_fields`` (what the odometry
    sensor records and what :func:`_euler_state` decodes), as seven scalars."""
    s = ZRB
    qx = z[s + 6]
    qy = z[s + 7]
    qz = z[s + 8]
    qw = z[s + 9]
    n = math.sqrt(qx * qx + qy * qy + qz * qz + qw * qw)
    x = qx / n
    y = qy / n
    zz = qz / n
    w = qw / n
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = _rotation(x, y, zz, w)
    vx = z[s + 3]
    vy = z[s + 4]
    vz = z[s + 5]
    return (x, y, zz, w,
            r00 * vx + r10 * vy + r20 * vz,
            r01 * vx + r11 * vy + r21 * vz,
            r02 * vx + r12 * vy + r22 * vz)


@compiled(cache=True, nogil=True, error_model="numpy")
def _derivative(p, pz, vx, vy, vz, qx, qy, qz, qw, wx, wy, wz, o1, o2, o3, o4, c1, c2, c3, c4, w0, w1, w2,  # noqa: C901
                aero, flap, ground, dist, torque, SIN, fgroup, j, col):
    """d/dt of the flat state (z of position ``pz``, world velocity, quaternion x y z w, body rates, rotor
    speeds ``o1..o4``) for rotor commands ``c1..c4`` [rad/s] and wind ``w0..w2`` [m/s, world]
    (``RigidBody.derivative``), as 17 scalars in the flat state's order (the first three are the velocity).
    ``flap``: the flapping moment is on (``aero`` and k_flap != 0; with k_flap = 0 its terms are
    (+-)0 and are skipped).  ``dist``: the Eq. 42 terms on (their sines ``SIN[fgroup, j, col:col + 6]``:
    the stage's time), as torques inside the moment when ``torque``."""
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = _rotation(qx, qy, qz, qw)
    ax = vx - w0                                     # body airspeed va = R^T (v - W)
    ay = vy - w1
    az = vz - w2
    bx = r00 * ax + r10 * ay + r20 * az
    by = r01 * ax + r11 * ay + r21 * az
    bz = r02 * ax + r12 * ay + r22 * az
    k_eta = p[RB_KETA]
    k_m = p[RB_KM]
    k_h = p[RB_KH]
    k_d = p[RB_KD]
    k_z = p[RB_KZ]
    k_flap = p[RB_KFLAP]
    fx = 0.0
    fy = 0.0
    fz = 0.0
    mx = 0.0
    my = 0.0
    mz = 0.0
    for i in range(4):
        rx = p[RB_R + 3 * i]
        ry = p[RB_R + 3 * i + 1]
        rz = p[RB_R + 3 * i + 2]
        o = o1 if i == 0 else (o2 if i == 1 else (o3 if i == 2 else o4))
        oo = o * o
        th = k_eta * oo
        hx = 0.0
        hy = 0.0
        hz = 0.0
        if aero:
            lx = bx + (wy * rz - wz * ry)            # local airspeed v_i = va + w x r_i
            ly = by + (wz * rx - wx * rz)
            lz = bz + (wx * ry - wy * rx)
            hx = -o * k_d * lx
            hy = -o * k_d * ly
            hz = -o * k_z * lz
            th += k_h * (lx * lx + ly * ly)
            if flap:
                mx += -k_flap * o * ly               # flapping: -k_flap Omega_i (v_i x e_z)
                my += k_flap * o * lx
        gx = hx
        gy = hy
        gz = th + hz
        fx += gx
        fy += gy
        fz += gz
        mx += ry * gz - rz * gy
        my += rz * gx - rx * gz
        mz += rx * gy - ry * gx + p[RB_DIR + i] * k_m * oo
    if aero:
        nb = math.sqrt(bx * bx + by * by + bz * bz)
        fx -= nb * p[RB_CDX] * bx
        fy -= nb * p[RB_CDY] * by
        fz -= nb * p[RB_CDZ] * bz
    jr = p[RB_JR]
    if jr != 0.0:
        h_rot = jr * (p[RB_DIR] * o1 + p[RB_DIR + 1] * o2 + p[RB_DIR + 2] * o3 + p[RB_DIR + 3] * o4)
        mx += h_rot * wy
        my -= h_rot * wx
    gfx = r00 * fx + r01 * fy + r02 * fz
    gfy = r10 * fx + r11 * fy + r12 * fz
    gfz = r20 * fx + r21 * fy + r22 * fz - p[RB_M] * p[RB_G]
    if ground and pz <= GROUND_Z and gfz < 0.0:
        gfz = 0.0
    m_inv = p[RB_MINV]
    dv0 = 0.0
    dv1 = 0.0
    dv2 = 0.0
    dw0 = 0.0
    dw1 = 0.0
    dw2 = 0.0
    if dist:                                         # Eq. 42: -k v + A sin(f t + p) + c (Disturbance)
        kd = p[KDRAG]
        dv0 = -kd * vx + p[FA] * SIN[fgroup, j, col] + p[FC]
        dv1 = -kd * vy + p[FA + 1] * SIN[fgroup, j, col + 1] + p[FC + 1]
        dv2 = -kd * vz + p[FA + 2] * SIN[fgroup, j, col + 2] + p[FC + 2]
        d3 = -kd * wx + p[FA + 3] * SIN[fgroup, j, col + 3] + p[FC + 3]
        d4 = -kd * wy + p[FA + 4] * SIN[fgroup, j, col + 4] + p[FC + 4]
        d5 = -kd * wz + p[FA + 5] * SIN[fgroup, j, col + 5] + p[FC + 5]
        if torque:
            mx = mx + d3
            my = my + d4
            mz = mz + d5
        else:
            dw0 = d3
            dw1 = d4
            dw2 = d5
    iwx = p[RB_I] * wx + p[RB_I + 1] * wy + p[RB_I + 2] * wz     # w_dot = I^-1 (M - w x I w)
    iwy = p[RB_I + 3] * wx + p[RB_I + 4] * wy + p[RB_I + 5] * wz
    iwz = p[RB_I + 6] * wx + p[RB_I + 7] * wy + p[RB_I + 8] * wz
    ex = mx - (wy * iwz - wz * iwy)
    ey = my - (wz * iwx - wx * iwz)
    ez = mz - (wx * iwy - wy * iwx)
    up = p[RB_KUP]                                   # motor lag: (1/tau) (cmd - Omega), tau up or down
    down = p[RB_KDOWN]
    return (vx, vy, vz,
            gfx * m_inv + dv0, gfy * m_inv + dv1, gfz * m_inv + dv2,
            0.5 * (qw * wx - qz * wy + qy * wz),
            0.5 * (qz * wx + qw * wy - qx * wz),
            0.5 * (-qy * wx + qx * wy + qw * wz),
            0.5 * (-qx * wx - qy * wy - qz * wz),
            p[RB_IINV] * ex + p[RB_IINV + 1] * ey + p[RB_IINV + 2] * ez + dw0,
            p[RB_IINV + 3] * ex + p[RB_IINV + 4] * ey + p[RB_IINV + 5] * ez + dw1,
            p[RB_IINV + 6] * ex + p[RB_IINV + 7] * ey + p[RB_IINV + 8] * ez + dw2,
            (up if c1 >= o1 else down) * (c1 - o1),
            (up if c2 >= o2 else down) * (c2 - o2),
            (up if c3 >= o3 else down) * (c3 - o3),
            (up if c4 >= o4 else down) * (c4 - o4))


@compiled(cache=True, nogil=True, error_model="numpy")
def wind_now(p, z, kind, gust, jn, W):
    """``W`` = this step's wind [m/s, world] (``kind`` 0 none, 1 constant, 2 Dryden), then the Dryden
    filters (``z[ZWIND:ZWIND + 5]``: u, v1, v2, w1, w2) advance by one step on the five standard normals
    ``gust[jn]`` (``DrydenWind.__call__``: the gust of the current filter state, then the draw)."""
    if kind == 0:
        W[0] = 0.0
        W[1] = 0.0
        W[2] = 0.0
        return
    if kind == 1:
        W[0] = p[WD_MEAN]
        W[1] = p[WD_MEAN + 1]
        W[2] = p[WD_MEAN + 2]
        return
    xu = z[ZWIND]
    xv1 = z[ZWIND + 1]
    xv2 = z[ZWIND + 2]
    xw1 = z[ZWIND + 3]
    xw2 = z[ZWIND + 4]
    u = p[WD_KU] * xu
    v = p[WD_V + 8] * (SQRT3 * xv1 + (1.0 - SQRT3) * xv2)
    w = p[WD_W + 8] * (SQRT3 * xw1 + (1.0 - SQRT3) * xw2)
    W[0] = p[WD_MEAN] + u * p[WD_AX] + v * p[WD_AX + 2]
    W[1] = p[WD_MEAN + 1] + u * p[WD_AX + 1] + v * p[WD_AX + 3]
    W[2] = p[WD_MEAN + 2] + w
    z[ZWIND] = p[WD_AU] * xu + p[WD_QU] * gust[jn, 0]
    z[ZWIND + 1] = p[WD_V] * xv1 + p[WD_V + 2] * gust[jn, 1]
    z[ZWIND + 2] = p[WD_V + 1] * xv1 + p[WD_V] * xv2 + p[WD_V + 3] * gust[jn, 1] + p[WD_V + 4] * gust[jn, 2]
    z[ZWIND + 3] = p[WD_W] * xw1 + p[WD_W + 2] * gust[jn, 3]
    z[ZWIND + 4] = p[WD_W + 1] * xw1 + p[WD_W] * xw2 + p[WD_W + 3] * gust[jn, 3] + p[WD_W + 4] * gust[jn, 4]


@compiled(cache=True, nogil=True, error_model="numpy")
def euler_rates(ph, th, ps, lu, lv, lw, pr, qr, rr):
    """The rest of ``odom_fields_to_state`` once the ZYX angles [rad] are known: the body-frame velocity
    ``lu, lv, lw`` [m/s] rotated to the world by the angles' matrix, the body rates ``pr, qr, rr`` [rad/s] as
    Euler rates; then sin and cos of roll, pitch and yaw (12 scalars: the three velocities, the three rates,
    sph, cph, sth, cth, sps, cps).  Shared by the plant's 12-vector (:func:`_euler_state`) and the odometry
    sensor's measurement (``sensors.measure``)."""
    cph = math.cos(ph)                                                               # rotation_matrix
    sph = math.sin(ph)
    cth = math.cos(th)
    sth = math.sin(th)
    cps = math.cos(ps)
    sps = math.sin(ps)
    a = qr * sph + rr * cph                                                          # body_rates_to_euler_rates
    return (cps * cth * lu + (cps * sth * sph - sps * cph) * lv + (cps * sth * cph + sps * sph) * lw,
            sps * cth * lu + (sps * sth * sph + cps * cph) * lv + (sps * sth * cph - cps * sph) * lw,
            -sth * lu + cth * sph * lv + cth * cph * lw,
            pr + a * math.tan(th),
            qr * cph - rr * sph,
            a / cth,
            sph, cph, sth, cth, sps, cps)


@compiled(cache=True, nogil=True, error_model="numpy")
def _euler_state(z):
    """``z[0:12]`` = the rig's 12-vector of the flat state ``z[ZRB:ZRB + 17]``, the yaw unwrapped to the one
    closest to the previous ``z[5]``: what a controller decodes from the state's odometry
    (``rigid_body.to_euler_state`` = ``odometry_fields`` then ``quad_rbf_ipid.messages.odom_fields_to_state``:
    the unit quaternion, the body-frame velocity R^T v, ZYX angles, the velocity rotated back by the
    angles' matrix, Euler rates from body rates).  Returns sin and cos of the new roll, pitch and yaw
    ``z[3:6]`` (what the loop's next sample takes: ``plant._attitude_trig`` of the same angles)."""
    s = ZRB
    x, y, zz, w, lu, lv, lw = odometry_attitude(z)                                  # odometry_fields
    ph = math.atan2(2.0 * (w * x + y * zz), 1.0 - 2.0 * (x * x + y * y))          # quaternion_to_euler
    sn = 2.0 * (w * y - zz * x)
    th = math.asin(1.0 if sn > 1.0 else (-1.0 if sn < -1.0 else sn))
    ps = math.atan2(2.0 * (w * zz + x * y), 1.0 - 2.0 * (y * y + zz * zz))
    two_pi = 2.0 * math.pi                                                           # unwrap_angle
    m = round((z[5] - ps) / two_pi)
    if m != 0:
        ps = ps + m * two_pi
    v0, v1, v2, e0, e1, e2, sph, cph, sth, cth, sps, cps = euler_rates(ph, th, ps, lu, lv, lw, z[s + 10],
                                                                       z[s + 11], z[s + 12])
    z[0] = z[s]
    z[1] = z[s + 1]
    z[2] = z[s + 2]
    z[3] = ph
    z[4] = th
    z[5] = ps
    z[6] = v0
    z[7] = v1
    z[8] = v2
    z[9] = e0
    z[10] = e1
    z[11] = e2
    return sph, cph, sth, cth, sps, cps


@compiled(cache=True, nogil=True, error_model="numpy")
def rigid_step(p, z, cmd, W, aero, ground, dist, torque, SIN, fgroup, j):  # noqa: C901 - one flat step
    """Advance the flat state ``z[ZRB:ZRB + 17]`` by h = ``p[H]`` under rotor commands ``cmd`` [rad/s] and
    the wind ``W`` held over the step (``RigidBody.advance``): commands clipped to the speed limits, RK4
    (stages at t, t + h/2, t + h/2, t + h: Eq. 42's sines in ``SIN[fgroup, j]`` columns 0, 6, 6, 12), the
    quaternion renormalised, ground contact, rotor speeds clipped; then the 12-vector ``z[0:12]``.
    Every stage in scalars (no scratch array, no view: nothing allocated or reference-counted per step).
    Returns sin and cos of the new roll, pitch and yaw (:func:`_euler_state`)."""
    h = p[H]
    hh = 0.5 * h
    lo = p[RB_WMIN]
    hi = p[RB_WMAX]
    flap = aero and p[RB_KFLAP] != 0.0
    ci = cmd[0]
    c1 = lo if ci < lo else (hi if ci > hi else ci)
    ci = cmd[1]
    c2 = lo if ci < lo else (hi if ci > hi else ci)
    ci = cmd[2]
    c3 = lo if ci < lo else (hi if ci > hi else ci)
    ci = cmd[3]
    c4 = lo if ci < lo else (hi if ci > hi else ci)
    w0 = W[0]
    w1 = W[1]
    w2 = W[2]
    b = ZRB
    s0, s1, s2, s3, s4, s5, s6, s7, s8 = z[b], z[b + 1], z[b + 2], z[b + 3], z[b + 4], z[b + 5], z[b + 6], \
        z[b + 7], z[b + 8]
    s9, s10, s11, s12, s13, s14, s15, s16 = z[b + 9], z[b + 10], z[b + 11], z[b + 12], z[b + 13], z[b + 14], \
        z[b + 15], z[b + 16]
    a0, a1, a2, a3, a4, a5, a6, a7, a8, a9, a10, a11, a12, a13, a14, a15, a16 = _derivative(
        p, s2, s3, s4, s5, s6, s7, s8, s9, s10, s11, s12, s13, s14, s15, s16, c1, c2, c3, c4, w0, w1, w2,
        aero, flap, ground, dist, torque, SIN, fgroup, j, 0)
    b0, b1, b2, b3, b4, b5, b6, b7, b8, b9, b10, b11, b12, b13, b14, b15, b16 = _derivative(
        p, s2 + hh * a2, s3 + hh * a3, s4 + hh * a4, s5 + hh * a5, s6 + hh * a6, s7 + hh * a7, s8 + hh * a8,
        s9 + hh * a9, s10 + hh * a10, s11 + hh * a11, s12 + hh * a12, s13 + hh * a13, s14 + hh * a14,
        s15 + hh * a15, s16 + hh * a16, c1, c2, c3, c4, w0, w1, w2, aero, flap, ground, dist, torque, SIN, fgroup,
        j, 6)
    d0, d1, d2, d3, d4, d5, d6, d7, d8, d9, d10, d11, d12, d13, d14, d15, d16 = _derivative(
        p, s2 + hh * b2, s3 + hh * b3, s4 + hh * b4, s5 + hh * b5, s6 + hh * b6, s7 + hh * b7, s8 + hh * b8,
        s9 + hh * b9, s10 + hh * b10, s11 + hh * b11, s12 + hh * b12, s13 + hh * b13, s14 + hh * b14,
        s15 + hh * b15, s16 + hh * b16, c1, c2, c3, c4, w0, w1, w2, aero, flap, ground, dist, torque, SIN, fgroup,
        j, 6)
    e0, e1, e2, e3, e4, e5, e6, e7, e8, e9, e10, e11, e12, e13, e14, e15, e16 = _derivative(
        p, s2 + h * d2, s3 + h * d3, s4 + h * d4, s5 + h * d5, s6 + h * d6, s7 + h * d7, s8 + h * d8,
        s9 + h * d9, s10 + h * d10, s11 + h * d11, s12 + h * d12, s13 + h * d13, s14 + h * d14,
        s15 + h * d15, s16 + h * d16, c1, c2, c3, c4, w0, w1, w2, aero, flap, ground, dist, torque, SIN, fgroup,
        j, 12)
    h6 = h / 6.0
    s0 = s0 + h6 * (a0 + 2.0 * (b0 + d0) + e0)
    s1 = s1 + h6 * (a1 + 2.0 * (b1 + d1) + e1)
    s2 = s2 + h6 * (a2 + 2.0 * (b2 + d2) + e2)
    s3 = s3 + h6 * (a3 + 2.0 * (b3 + d3) + e3)
    s4 = s4 + h6 * (a4 + 2.0 * (b4 + d4) + e4)
    s5 = s5 + h6 * (a5 + 2.0 * (b5 + d5) + e5)
    s6 = s6 + h6 * (a6 + 2.0 * (b6 + d6) + e6)
    s7 = s7 + h6 * (a7 + 2.0 * (b7 + d7) + e7)
    s8 = s8 + h6 * (a8 + 2.0 * (b8 + d8) + e8)
    s9 = s9 + h6 * (a9 + 2.0 * (b9 + d9) + e9)
    s10 = s10 + h6 * (a10 + 2.0 * (b10 + d10) + e10)
    s11 = s11 + h6 * (a11 + 2.0 * (b11 + d11) + e11)
    s12 = s12 + h6 * (a12 + 2.0 * (b12 + d12) + e12)
    s13 = s13 + h6 * (a13 + 2.0 * (b13 + d13) + e13)
    s14 = s14 + h6 * (a14 + 2.0 * (b14 + d14) + e14)
    s15 = s15 + h6 * (a15 + 2.0 * (b15 + d15) + e15)
    s16 = s16 + h6 * (a16 + 2.0 * (b16 + d16) + e16)
    qn = math.sqrt(s6 * s6 + s7 * s7 + s8 * s8 + s9 * s9)
    s6 = s6 / qn
    s7 = s7 / qn
    s8 = s8 / qn
    s9 = s9 / qn
    if ground and s2 <= GROUND_Z:                    # rigid_body.ground_contact
        beta = p[RB_BETA]
        s2 = 0.0
        if s5 < 0.0:
            s5 = 0.0
        s3 *= 1.0 - beta
        s4 *= 1.0 - beta
        s10 = 0.0
        s11 = 0.0
        s12 = 0.0
        r00, r01 = _rotation(s6, s7, s8, s9)[0:2]
        heading = math.atan2(-r01, r00)
        s6 = 0.0
        s7 = 0.0
        s8 = math.sin(0.5 * heading)
        s9 = math.cos(0.5 * heading)
    z[b] = s0
    z[b + 1] = s1
    z[b + 2] = s2
    z[b + 3] = s3
    z[b + 4] = s4
    z[b + 5] = s5
    z[b + 6] = s6
    z[b + 7] = s7
    z[b + 8] = s8
    z[b + 9] = s9
    z[b + 10] = s10
    z[b + 11] = s11
    z[b + 12] = s12
    z[b + 13] = lo if s13 < lo else (hi if s13 > hi else s13)
    z[b + 14] = lo if s14 < lo else (hi if s14 > hi else s14)
    z[b + 15] = lo if s15 < lo else (hi if s15 > hi else s15)
    z[b + 16] = lo if s16 < lo else (hi if s16 > hi else s16)
    return _euler_state(z)
