"""The odometry sensor in the kernel: noise, bias random walk and latency per signal group, on the
odometry's numbers, decoded into the 12-vector the controller reads.

Its reference is :class:`sim_node.plant.sensors.Sensors` (``record`` / ``measure``) and
``quad_rbf_ipid.messages.odom_fields_to_state``: :func:`measure` performs the same floating-point
operations in the same order, on the reference's random numbers (24 standard normals per measurement
from the sensor's own PCG64 stream, drawn by the kernel's ziggurat: ``noise.fill_noise``).  Only one
odometry per plant step (``sensors.rate`` 0) is compiled; other rates take the reference path.
"""

from __future__ import annotations

import math

from sim_node.experiments.kernel.build import compiled
from sim_node.experiments.kernel.layout import (
    I_SD, I_SL, NZ_FIXED, SN_NOISE, SN_WALK, ZBIAS, ZPSIS, ZPSISET, ZRB,
)
from sim_node.experiments.kernel.rigid_body import euler_rates, odometry_attitude


@compiled(cache=True, nogil=True, error_model="numpy")
def record(z, M, L, k):
    """Slot ``k % L`` of the history ring (from ``NZ_FIXED + 4 M``) = the true odometry fields of the flat
    state (``rigid_body.odometry_fields``: position, the unit quaternion, R^T v, body rates); at k = 0
    every slot (before t = 0 the sensor reports the initial value)."""
    at = NZ_FIXED + 4 * M
    s = ZRB
    x, y, zz, w, lu, lv, lw = odometry_attitude(z)
    o = at + 13 * (k % L)
    z[o] = z[s]
    z[o + 1] = z[s + 1]
    z[o + 2] = z[s + 2]
    z[o + 3] = x
    z[o + 4] = y
    z[o + 5] = zz
    z[o + 6] = w
    z[o + 7] = lu
    z[o + 8] = lv
    z[o + 9] = lw
    z[o + 10] = z[s + 10]
    z[o + 11] = z[s + 11]
    z[o + 12] = z[s + 12]
    if k == 0:
        for j in range(1, L):
            for i in range(13):
                z[at + 13 * j + i] = z[o + i]


@compiled(cache=True, nogil=True, error_model="numpy")
def measure(p, z, I, r, M, k, nrm, sm):  # noqa: C901 - one flat step
    """``sm`` = the 12-vector the controller decodes from this step's measurement (``Sensors.measure``, then
    ``odom_fields_to_state`` with the yaw unwrapped to the previous decoded one); the biases walk.
    ``nrm``: the measurement's 24 standard normals (noise of position, attitude, velocity, rates, then
    the bias increments)."""
    at = NZ_FIXED + 4 * M
    L = I[r, I_SL]
    op = at + 13 * ((k - I[r, I_SD]) % L)            # each group's record, its latency ago
    oa = at + 13 * ((k - I[r, I_SD + 1]) % L)
    ov = at + 13 * ((k - I[r, I_SD + 2]) % L)
    orr = at + 13 * ((k - I[r, I_SD + 3]) % L)
    n0 = p[SN_NOISE]
    n1 = p[SN_NOISE + 1]
    n2 = p[SN_NOISE + 2]
    n3 = p[SN_NOISE + 3]
    b = ZBIAS
    px = z[op] + z[b] + n0 * nrm[0]
    py = z[op + 1] + z[b + 1] + n0 * nrm[1]
    pz = z[op + 2] + z[b + 2] + n0 * nrm[2]
    d0 = z[b + 3] + n1 * nrm[3]
    d1 = z[b + 4] + n1 * nrm[4]
    d2 = z[b + 5] + n1 * nrm[5]
    qx = z[oa + 3]
    qy = z[oa + 4]
    qz = z[oa + 5]
    qw = z[oa + 6]
    a = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)        # q ⊗ exp(delta / 2) (sensors._rotate)
    if a != 0.0:
        sa = math.sin(0.5 * a) / a
        ex = d0 * sa
        ey = d1 * sa
        ez = d2 * sa
        ew = math.cos(0.5 * a)
        mx = qw * ex + qx * ew + qy * ez - qz * ey
        my = qw * ey - qx * ez + qy * ew + qz * ex
        mz = qw * ez + qx * ey - qy * ex + qz * ew
        mw = qw * ew - qx * ex - qy * ey - qz * ez
    else:
        mx = qx
        my = qy
        mz = qz
        mw = qw
    lu = z[ov + 7] + z[b + 6] + n2 * nrm[6]
    lv = z[ov + 8] + z[b + 7] + n2 * nrm[7]
    lw = z[ov + 9] + z[b + 8] + n2 * nrm[8]
    rp = z[orr + 10] + z[b + 9] + n3 * nrm[9]
    rq = z[orr + 11] + z[b + 10] + n3 * nrm[10]
    rr = z[orr + 12] + z[b + 11] + n3 * nrm[11]
    for g in range(4):                                 # the bias walk, after the measurement
        wg = p[SN_WALK + g]
        if wg != 0.0:
            for i in range(3):
                z[b + 3 * g + i] += wg * nrm[12 + 3 * g + i]
    # odom_fields_to_state
    ph = math.atan2(2.0 * (mw * mx + my * mz), 1.0 - 2.0 * (mx * mx + my * my))
    sn = 2.0 * (mw * my - mz * mx)
    th = math.asin(1.0 if sn > 1.0 else (-1.0 if sn < -1.0 else sn))
    ps = math.atan2(2.0 * (mw * mz + mx * my), 1.0 - 2.0 * (my * my + mz * mz))
    if z[ZPSISET] != 0.0:
        two_pi = 2.0 * math.pi
        m = round((z[ZPSIS] - ps) / two_pi)
        if m != 0:
            ps = ps + m * two_pi
    z[ZPSIS] = ps
    z[ZPSISET] = 1.0
    v0, v1, v2, e0, e1, e2 = euler_rates(ph, th, ps, lu, lv, lw, rp, rq, rr)[0:6]
    sm[0] = px
    sm[1] = py
    sm[2] = pz
    sm[3] = ph
    sm[4] = th
    sm[5] = ps
    sm[6] = v0
    sm[7] = v1
    sm[8] = v2
    sm[9] = e0
    sm[10] = e1
    sm[11] = e2
