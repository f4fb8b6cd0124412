"""The plant in the kernel: Eq. 5 (rotor speeds → forward mixer → RK4 with the Eq. 42 terms), the
attitude trigonometry an RK4 stage takes, and the divergence check.

Its reference is :class:`sim_node.plant.dynamics.QuadrotorDynamics` (the fused form, ``_build_fused``)
with :mod:`sim_node.plant.disturbances`; :func:`eq5_step` performs the same floating-point operations
in the same order (test_kernel holds it to the reference at 1e-9 per step).
"""

from __future__ import annotations

import math

from sim_node.experiments.kernel.build import compiled
from sim_node.experiments.kernel.layout import (
    CXY, CYZ, CZX, FA, FC, G, GI3, GI4, GI5, H, IX_INV, IY_INV, IZ_INV, JR, KD3, KD4, KD5, KDRAG, M_INV, PB, PD,
    PLB,
)
from sim_node.experiments.runner import ATTITUDE_LIMIT, POSITION_LIMIT


@compiled(cache=True, nogil=True, error_model="numpy")
def _diverged(s):
    """doc/equations.md §13: non-finite state, |phi| or |theta| > pi/2, or |position| > 100 m."""
    for i in range(12):
        if not math.isfinite(s[i]):
            return True
    if abs(s[3]) > ATTITUDE_LIMIT or abs(s[4]) > ATTITUDE_LIMIT:
        return True
    return math.sqrt(s[0] * s[0] + s[1] * s[1] + s[2] * s[2]) > POSITION_LIMIT


@compiled(cache=True, nogil=True, error_model="numpy")
def _attitude_trig(ph, th, ps):
    """``(sin, cos)`` of roll, pitch and yaw [rad], in that order: what one RK4 stage of Eq. 5 takes."""
    return math.sin(ph), math.cos(ph), math.sin(th), math.cos(th), math.sin(ps), math.cos(ps)


@compiled(cache=True, nogil=True, error_model="numpy")
def _sin_cos_at(s, c, a, b):
    """``(sin b, cos b)``, reusing ``s = sin a``, ``c = cos a`` when ``b == a`` (a measured angle without
    noise is the true one: one libm ``sincos`` fewer per sample, the same numbers)."""
    if b == a:
        return s, c
    return math.sin(b), math.cos(b)



@compiled(cache=True, nogil=True, error_model="numpy", inline="always")
def eq5_step(p, z, w, xframe, SIN, fgroup, j, sph1, cph1, sth1, cth1, sps1, cps1):  # noqa: C901 - one flat step
    """Advance the true state ``z[0:12]`` by one step h = ``p[H]`` [s] under rotor speeds ``w`` [rad/s].

    The forward mixer with the plant's coefficients (Eq. 40: b ω|ω| per rotor, l b, d; or with ``xframe``
    RotorPy's x layout, ``p[PLB]`` = X_ARM l b: quad_rbf_ipid.mixer.forward) gives U and the
    rotor-speed sum Ω; then RK4 of Eq. 5 (doc/equations.md §3-4) with the Eq. 42 disturbances in every
    stage: ``SIN[fgroup, j]`` holds their 18 sines at t, t + h/2 and t + h (:func:`fill_sines`).
    ``sph1 ... cps1``: sin and cos of roll, pitch and yaw [rad] of ``z`` (the first stage's; the loop
    has them already).  Plant constants per run in ``p`` (:mod:`..layout`, packed by ``_pack_runs``).
    """
    h = p[H]
    hh = 0.5 * h
    h6 = h / 6.0
    # plant constants (sim_node.plant.dynamics.QuadrotorDynamics._build_fused)
    m_inv = p[M_INV]
    g = p[G]
    ix_inv = p[IX_INV]
    iy_inv = p[IY_INV]
    iz_inv = p[IZ_INV]
    cyz = p[CYZ]
    czx = p[CZX]
    cxy = p[CXY]
    jr = p[JR]
    kd = p[KDRAG]
    kd3 = p[KD3]
    kd4 = p[KD4]
    kd5 = p[KD5]
    gi3 = p[GI3]
    gi4 = p[GI4]
    gi5 = p[GI5]
    a0 = p[FA]
    a1 = p[FA + 1]
    a2 = p[FA + 2]
    a3 = p[FA + 3]
    a4 = p[FA + 4]
    a5 = p[FA + 5]
    c0 = p[FC]
    c1 = p[FC + 1]
    c2 = p[FC + 2]
    c3 = p[FC + 3]
    c4 = p[FC + 4]
    c5 = p[FC + 5]
    pb = p[PB]
    plb = p[PLB]
    pd = p[PD]
    # forward mixer (plant's coefficients, Eq. 40)
    w1 = w[0]
    w2 = w[1]
    w3 = w[2]
    w4 = w[3]
    b1 = w1 * abs(w1)
    b2 = w2 * abs(w2)
    b3 = w3 * abs(w3)
    b4 = w4 * abs(w4)
    uz = pb * (b1 + b2 + b3 + b4)
    if xframe:
        uph = plb * (b1 - b2 - b3 + b4)
        uth = plb * (-b1 - b2 + b3 + b4)
        ups = pd * (b1 - b2 + b3 - b4)
        om = -w1 + w2 - w3 + w4
    else:
        uph = plb * (b1 - b3)
        uth = plb * (b4 - b2)
        ups = pd * (-b1 + b2 - b3 + b4)
        om = w1 - w2 + w3 - w4
    # RK4 of Eq. 5 with Eq. 42 in every stage (sim_node.plant.dynamics, fused form)
    f = uz * m_inv
    jo = jr * om
    fo0 = a0 * SIN[fgroup, j, 0] + c0
    fo1 = a1 * SIN[fgroup, j, 1] + c1
    fo2 = a2 * SIN[fgroup, j, 2] + c2
    fo3 = gi3 * (a3 * SIN[fgroup, j, 3] + c3)
    fo4 = gi4 * (a4 * SIN[fgroup, j, 4] + c4)
    fo5 = gi5 * (a5 * SIN[fgroup, j, 5] + c5)
    fm0 = a0 * SIN[fgroup, j, 6] + c0
    fm1 = a1 * SIN[fgroup, j, 7] + c1
    fm2 = a2 * SIN[fgroup, j, 8] + c2
    fm3 = gi3 * (a3 * SIN[fgroup, j, 9] + c3)
    fm4 = gi4 * (a4 * SIN[fgroup, j, 10] + c4)
    fm5 = gi5 * (a5 * SIN[fgroup, j, 11] + c5)
    fe0 = a0 * SIN[fgroup, j, 12] + c0
    fe1 = a1 * SIN[fgroup, j, 13] + c1
    fe2 = a2 * SIN[fgroup, j, 14] + c2
    fe3 = gi3 * (a3 * SIN[fgroup, j, 15] + c3)
    fe4 = gi4 * (a4 * SIN[fgroup, j, 16] + c4)
    fe5 = gi5 * (a5 * SIN[fgroup, j, 17] + c5)
    X = z[0]
    Y = z[1]
    Zp = z[2]
    xdv = z[6]
    ydv = z[7]
    zdv = z[8]
    phd = z[9]
    thd_ = z[10]
    psd = z[11]
    ph = z[3]
    th = z[4]
    ps = z[5]
    # stage 1 (the attitude's sines and cosines of t_k, taken above)
    ka0 = (cph1 * sth1 * cps1 + sph1 * sps1) * f + fo0 - kd * xdv
    ka1 = (cph1 * sth1 * sps1 - sph1 * cps1) * f + fo1 - kd * ydv
    ka2 = cph1 * cth1 * f - g + fo2 - kd * zdv
    ka3 = (thd_ * psd * cyz - jo * thd_ + uph) * ix_inv + fo3 - kd3 * phd
    ka4 = (phd * psd * czx + jo * phd + uth) * iy_inv + fo4 - kd4 * thd_
    ka5 = (thd_ * phd * cxy + ups) * iz_inv + fo5 - kd5 * psd
    xd2_ = xdv + hh * ka0
    yd2 = ydv + hh * ka1
    zd2 = zdv + hh * ka2
    phd2 = phd + hh * ka3
    thd2 = thd_ + hh * ka4
    psd2 = psd + hh * ka5
    # stage 2
    ph_ = ph + hh * phd
    th_ = th + hh * thd_
    ps_ = ps + hh * psd
    sph, cph, sth, cth, sps, cps = _attitude_trig(ph_, th_, ps_)
    kb0 = (cph * sth * cps + sph * sps) * f + fm0 - kd * xd2_
    kb1 = (cph * sth * sps - sph * cps) * f + fm1 - kd * yd2
    kb2 = cph * cth * f - g + fm2 - kd * zd2
    kb3 = (thd2 * psd2 * cyz - jo * thd2 + uph) * ix_inv + fm3 - kd3 * phd2
    kb4 = (phd2 * psd2 * czx + jo * phd2 + uth) * iy_inv + fm4 - kd4 * thd2
    kb5 = (thd2 * phd2 * cxy + ups) * iz_inv + fm5 - kd5 * psd2
    xd3 = xdv + hh * kb0
    yd3 = ydv + hh * kb1
    zd3 = zdv + hh * kb2
    phd3 = phd + hh * kb3
    thd3 = thd_ + hh * kb4
    psd3 = psd + hh * kb5
    # stage 3
    ph_ = ph + hh * phd2
    th_ = th + hh * thd2
    ps_ = ps + hh * psd2
    sph, cph, sth, cth, sps, cps = _attitude_trig(ph_, th_, ps_)
    kc0 = (cph * sth * cps + sph * sps) * f + fm0 - kd * xd3
    kc1 = (cph * sth * sps - sph * cps) * f + fm1 - kd * yd3
    kc2 = cph * cth * f - g + fm2 - kd * zd3
    kc3 = (thd3 * psd3 * cyz - jo * thd3 + uph) * ix_inv + fm3 - kd3 * phd3
    kc4 = (phd3 * psd3 * czx + jo * phd3 + uth) * iy_inv + fm4 - kd4 * thd3
    kc5 = (thd3 * phd3 * cxy + ups) * iz_inv + fm5 - kd5 * psd3
    xd4 = xdv + h * kc0
    yd4 = ydv + h * kc1
    zd4 = zdv + h * kc2
    phd4 = phd + h * kc3
    thd4 = thd_ + h * kc4
    psd4 = psd + h * kc5
    # stage 4
    ph_ = ph + h * phd3
    th_ = th + h * thd3
    ps_ = ps + h * psd3
    sph, cph, sth, cth, sps, cps = _attitude_trig(ph_, th_, ps_)
    kq0 = (cph * sth * cps + sph * sps) * f + fe0 - kd * xd4
    kq1 = (cph * sth * sps - sph * cps) * f + fe1 - kd * yd4
    kq2 = cph * cth * f - g + fe2 - kd * zd4
    kq3 = (thd4 * psd4 * cyz - jo * thd4 + uph) * ix_inv + fe3 - kd3 * phd4
    kq4 = (phd4 * psd4 * czx + jo * phd4 + uth) * iy_inv + fe4 - kd4 * thd4
    kq5 = (thd4 * phd4 * cxy + ups) * iz_inv + fe5 - kd5 * psd4
    z[0] = X + h6 * (xdv + 2.0 * (xd2_ + xd3) + xd4)
    z[1] = Y + h6 * (ydv + 2.0 * (yd2 + yd3) + yd4)
    z[2] = Zp + h6 * (zdv + 2.0 * (zd2 + zd3) + zd4)
    z[3] = ph + h6 * (phd + 2.0 * (phd2 + phd3) + phd4)
    z[4] = th + h6 * (thd_ + 2.0 * (thd2 + thd3) + thd4)
    z[5] = ps + h6 * (psd + 2.0 * (psd2 + psd3) + psd4)
    z[6] = xdv + h6 * (ka0 + 2.0 * (kb0 + kc0) + kq0)
    z[7] = ydv + h6 * (ka1 + 2.0 * (kb1 + kc1) + kq1)
    z[8] = zdv + h6 * (ka2 + 2.0 * (kb2 + kc2) + kq2)
    z[9] = phd + h6 * (ka3 + 2.0 * (kb3 + kc3) + kq3)
    z[10] = thd_ + h6 * (ka4 + 2.0 * (kb4 + kc4) + kq4)
    z[11] = psd + h6 * (ka5 + 2.0 * (kb5 + kc5) + kq5)
