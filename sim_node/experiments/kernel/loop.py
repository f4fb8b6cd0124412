"""The compiled loop: one run over a span of samples (doc/equations.md §13), and the entry points
that advance every run of a batch (one core or ``prange`` over the cores; quiet or with odometry noise).

:func:`_run_block` is the reference loop's step in order: measurement, reference and position loop,
errors and acceleration estimate, the law's step (:mod:`.laws`), saturation and TDE memory, inverse
mixer, actuation delay, the plant (:mod:`.plant`), metrics and, when asked, the series.  Loop state,
accumulators and status live in the run's arrays (:mod:`.layout`), so a call can stop and resume.
"""

from __future__ import annotations

import math

import numpy as np

from sim_node.experiments.kernel.build import compiled, prange
from sim_node.experiments.kernel.layout import (
    A_CHAT, A_COUNT, A_EFF, A_FIRSTGOOD, A_LASTBAD, A_MAXA, A_NAFTER, A_NCHAT, A_PSIMAX, A_PSIREF, A_SS, A_SSA,
    AFTER_T, CB, CD, CL, H, I_SENS, I_SL, I_AERO, I_CXFRAME, I_DIST, I_GROUND, I_PLANT, I_PXFRAME, I_TORQUE,
    I_WIND, PLANT_RIGID, WIND_DRYDEN, X_ARM, ZRB, I_APPLIED, I_DELAY, I_FGROUP, I_FILT, I_IPIDONLY, I_LAW, I_M,
    I_NOISY, I_PHYS,
    I_PID, I_RBF, I_RGROUP, I_ROB, I_VD, LAW_SIGNAL_WIDTH, MB, NOISE_CHUNK, NZ_FIXED, POS_FLOOR, POS_G, POS_KD,
    POS_KP, R_DH, R_E, R_ED, R_EPS, R_EPSF, R_LAW, R_REF, R_RHO, R_STATE, R_U, R_URAW, R_W, R_WTS, R_XD, R_XD1,
    R_XD2, T_ACTIVE, T_DIV, T_DONE, TOL, TOP, TQ, UZHI, UZLO, ZEXTRA, ZPHI1, ZPHI2, ZRHO, ZTH1, ZTH2, ZULAST,
    ZUP, ZV1, ZX1, ZX2,
)
from sim_node.experiments.kernel.laws import (
    LAW_ADRC, LAW_IPID, LAW_PX4, _adrc_step, _ipid_step, _pid_step, _px4_step,
)
from sim_node.experiments.kernel.noise import fill_noise
from sim_node.experiments.kernel.plant import _attitude_trig, _diverged, _sin_cos_at, eq5_step
from sim_node.experiments.kernel.rigid_body import rigid_step, wind_now
from sim_node.experiments.kernel.sensors import measure as sensor_measure, record as sensor_record


@compiled(cache=True, nogil=True, error_model="numpy")
def _run_block(r, k0, k1, kt, n, P, I, Z, HIST, A, T, noise, gust, sens, SIN, REFT, REC, record):  # noqa: C901
    """Advance run ``r`` over samples ``k0 <= k < min(k1, n)`` (doc/equations.md §13); see the module docstring.

    ``SIN[g, k - kt]``: the 18 sines of Eq. 42 (six axes at t, t + h/2, t + h) of the runs of
    forcing group ``g`` (same frequencies, phases and h), computed once per call for all of them;
    ``REFT[g, k - kt]`` likewise the reference.  ``noise[k % noise.shape[0]]``: this run's odometry
    noise of sample ``k`` (read only when the run is noisy; :func:`_run_noisy` fills it); ``gust`` likewise
    the five standard normals of the Dryden wind's step ``k`` (a rigid body in Dryden wind), ``sens`` the 24 of
    the odometry sensor's measurement ``k`` (a rigid body with plant.sensors).
    """
    if T[r, T_ACTIVE] == 0:
        return
    p = P[r]
    z = Z[r]
    if k0 == 0 and n > 0 and _diverged(z):     # the initial state (sample 0)
        T[r, T_ACTIVE] = 0
        T[r, T_DIV] = 1
        return
    a = A[r]
    M = I[r, I_M]
    law = I[r, I_LAW]                      # the law's compiled step (LAW_STEPS)
    is_pid = I[r, I_PID] != 0
    use_rbf = I[r, I_RBF] != 0
    use_rob = I[r, I_ROB] != 0
    filtered = I[r, I_FILT] != 0
    ipid_only = I[r, I_IPIDONLY] != 0 and law == LAW_IPID    # the I-PID family's TDE memory only
    samples = 1                            # periods since the previous stepped sample: none is missed headless
    vd = I[r, I_VD] != 0
    phys = I[r, I_PHYS] != 0
    dsteps = I[r, I_DELAY]
    noisy = I[r, I_NOISY] != 0
    applied = I[r, I_APPLIED] != 0
    fgroup = I[r, I_FGROUP]
    rgroup = I[r, I_RGROUP]
    rigid = I[r, I_PLANT] == PLANT_RIGID
    aero = I[r, I_AERO] != 0
    ground = I[r, I_GROUND] != 0
    wind = I[r, I_WIND]
    dist = I[r, I_DIST] != 0
    torque = I[r, I_TORQUE] != 0
    cxframe = I[r, I_CXFRAME] != 0
    pxframe = I[r, I_PXFRAME] != 0
    sensing = I[r, I_SENS] != 0
    sl = I[r, I_SL]
    L = dsteps + 1
    h = p[H]
    hsq = h * h
    cb = p[CB]
    cl = p[CL]
    cd = p[CD]
    x = np.empty(4)
    v = np.empty(4)
    xd = np.empty(4)
    xd1 = np.empty(4)
    xd2 = np.empty(4)
    e = np.empty(4)
    ed = np.empty(4)
    ae = np.empty(4)
    ur = np.empty(4)
    u = np.empty(4)
    dh = np.zeros(4)
    eps = np.zeros(4)
    epsf = np.zeros(4)
    extra = np.zeros(4)
    epb = np.zeros(4)
    sig = np.zeros(LAW_SIGNAL_WIDTH)       # a law's declared signals of this step (not the I-PID family)
    W = np.zeros(3)                        # the rigid body's wind of this step [m/s, world]
    w = np.empty(4)
    sm = np.empty(12)
    ref = np.empty(12)
    kend = min(k1, n)
    nrows = noise.shape[0]
    jn = k0 % nrows                        # noise row of sample k (k % nrows), and the delay FIFO's slot
    slot = k0 % L                          # (k % L), both counted up: no integer division per step
    trig = False                           # sin/cos of z's attitude known from the plant's step (nsph ...)
    nsph = ncph = nsth = ncth = nsps = ncps = 0.0
    for k in range(k0, kend):
        t = k * h
        # 1. measurement (true state + odometry noise, or the odometry sensor's, decoded)
        if sensing:
            sensor_record(z, M, sl, k)
            sensor_measure(p, z, I, r, M, k, sens[jn], sm)
        elif noisy:
            for i in range(12):
                sm[i] = z[i] + noise[jn, i]
        else:
            for i in range(12):
                sm[i] = z[i]
        # 2. reference (quad_rbf_ipid.trajectory, a table shared by the runs) and position loop (Eqs. 43-44)
        j = k - kt
        for i in range(12):               # this run's trajectory group at t_k (fill_refs)
            ref[i] = REFT[rgroup, j, i]
        pkp = p[POS_KP]
        pkd = p[POS_KD]
        xe = ref[6] + pkp * (ref[0] - sm[0]) + pkd * (ref[3] - sm[6])
        ye = ref[7] + pkp * (ref[1] - sm[1]) + pkd * (ref[4] - sm[7])
        ze = ref[8] + pkp * (ref[2] - sm[2]) + pkd * (ref[5] - sm[8])
        az = ze + p[POS_G]
        if az < p[POS_FLOOR]:
            az = p[POS_FLOOR]
        ve = math.sqrt(xe * xe + ye * ye + az * az)
        # sines and cosines of the true attitude at t_k: RK4's first stage, and the measured angles' when
        # they are the true ones (no odometry noise)
        ph = z[3]
        th = z[4]
        ps = z[5]
        if trig:                          # the rigid body's step left them (the same libm calls on the same angles)
            sph1, cph1, sth1, cth1, sps1, cps1 = nsph, ncph, nsth, ncth, nsps, ncps
        else:
            sph1, cph1, sth1, cth1, sps1, cps1 = _attitude_trig(ph, th, ps)
        sp, cp = _sin_cos_at(sps1, cps1, ps, sm[5])
        phi = (xe * sp - ye * cp) / ve
        theta = (xe * cp + ye * sp) / az
        if k == 0:
            phid = 0.0
            phidd = 0.0
            thd = 0.0
            thdd = 0.0
        else:
            phid = (phi - z[ZPHI1]) / h
            thd = (theta - z[ZTH1]) / h
            if k == 1:
                phidd = 0.0
                thdd = 0.0
            else:
                phidd = (phi - 2.0 * z[ZPHI1] + z[ZPHI2]) / hsq
                thdd = (theta - 2.0 * z[ZTH1] + z[ZTH2]) / hsq
        z[ZPHI2] = z[ZPHI1]
        z[ZPHI1] = phi
        z[ZTH2] = z[ZTH1]
        z[ZTH1] = theta
        xd[0] = ref[2]
        xd[1] = phi
        xd[2] = theta
        xd[3] = ref[9]
        xd1[0] = ref[5]
        xd1[1] = phid
        xd1[2] = thd
        xd1[3] = ref[10]
        xd2[0] = ref[8]
        xd2[1] = phidd
        xd2[2] = thdd
        xd2[3] = ref[11]
        # 3. errors, acceleration estimate (doc/equations.md §8), the law
        for i in range(4):
            x[i] = sm[2 + i]
            v[i] = sm[8 + i]
            e[i] = xd[i] - x[i]
            ed[i] = xd1[i] - v[i]
        if vd:
            for i in range(4):
                ae[i] = 0.0 if k == 0 else (v[i] - z[ZV1 + i]) / h
        else:
            for i in range(4):
                ae[i] = 0.0 if k < 2 else (x[i] - 2.0 * z[ZX1 + i] + z[ZX2 + i]) / hsq
        for i in range(4):
            z[ZV1 + i] = v[i]
            z[ZX2 + i] = z[ZX1 + i]
            z[ZX1 + i] = x[i]
        if law == LAW_ADRC:                                       # linear ADRC (Gao 2003)
            _adrc_step(p, z, k, h, samples, x, v, xd, xd1, xd2, ur, sig)
        elif law == LAW_PX4:                                      # PX4 cascade (Controller Diagrams)
            _px4_step(p, z, k, h, samples, sm, e, xd1, xd2, ur, sig)
        elif is_pid:                                              # the I-PID family: PID (doc/equations.md §12)
            cphm = _sin_cos_at(sph1, cph1, ph, sm[3])[1]          # cos of the measured roll, pitch
            cthm = _sin_cos_at(sth1, cth1, th, sm[4])[1]
            _pid_step(p, z, e, ed, ur, dh, eps, epsf, extra, cphm, cthm)
        else:                                                     # I-PID/TDE (+ RBF, + robust term)
            _ipid_step(p, z, M, use_rbf, use_rob, filtered, e, ed, ae, xd2, ur, dh, eps, epsf, extra, epb)
        # 4. saturation (doc/equations.md §5) and the TDE memory
        lo = p[UZLO]
        hi = p[UZHI]
        uz = ur[0]
        u[0] = lo if uz < lo else (hi if uz > hi else uz)
        for i in range(1, 4):
            tq = p[TQ + i - 1]
            ui = ur[i]
            u[i] = -tq if ui < -tq else (tq if ui > tq else ui)
        for i in range(4):
            z[ZEXTRA + i] = extra[i]
            if ipid_only and not is_pid:
                z[ZUP + i] = u[i] - p[MB + i] * extra[i]
            else:
                z[ZUP + i] = u[i]
        # 6. inverse mixer (Eq. 40, controller's coefficients)
        ss_ = u[0] / cb
        yy = u[3] / cd
        if cxframe:                        # RotorPy's x layout (quad_rbf_ipid.mixer, frame "x")
            ab = X_ARM * cl * cb
            pp = u[1] / ab
            qq = u[2] / ab
            q1 = 0.25 * (ss_ + yy + pp - qq)
            q2 = 0.25 * (ss_ - yy - pp - qq)
            q3 = 0.25 * (ss_ + yy - pp + qq)
            q4 = 0.25 * (ss_ - yy + pp + qq)
        else:
            pp = u[1] / (cl * cb)
            qq = u[2] / (cl * cb)
            a13 = 0.5 * (ss_ - yy)
            a24 = 0.5 * (ss_ + yy)
            q1 = 0.5 * (a13 + pp)
            q3 = 0.5 * (a13 - pp)
            q4 = 0.5 * (a24 + qq)
            q2 = 0.5 * (a24 - qq)
        if phys:
            top = p[TOP]
            q1 = 0.0 if q1 < 0.0 else (top if q1 > top else q1)
            q2 = 0.0 if q2 < 0.0 else (top if q2 > top else q2)
            q3 = 0.0 if q3 < 0.0 else (top if q3 > top else q3)
            q4 = 0.0 if q4 < 0.0 else (top if q4 > top else q4)
            w[0] = math.sqrt(q1)
            w[1] = math.sqrt(q2)
            w[2] = math.sqrt(q3)
            w[3] = math.sqrt(q4)
        else:
            w[0] = math.sqrt(q1) if q1 >= 0.0 else -math.sqrt(-q1)
            w[1] = math.sqrt(q2) if q2 >= 0.0 else -math.sqrt(-q2)
            w[2] = math.sqrt(q3) if q3 >= 0.0 else -math.sqrt(-q3)
            w[3] = math.sqrt(q4) if q4 >= 0.0 else -math.sqrt(-q4)
        # log sample k: metrics (true state) and, if asked, the series
        es0 = ref[0] - z[0]
        es1 = ref[1] - z[1]
        es2 = ref[2] - z[2]
        es3 = phi - z[3]
        es4 = theta - z[4]
        es5 = ref[9] - z[5]
        after = t >= p[AFTER_T]
        tol = p[TOL]
        for i in range(6):
            ev = es0
            if i == 1:
                ev = es1
            elif i == 2:
                ev = es2
            elif i == 3:
                ev = es3
            elif i == 4:
                ev = es4
            elif i == 5:
                ev = es5
            e2 = ev * ev
            a[A_SS + i] += e2
            av = abs(ev)
            if after:
                a[A_SSA + i] += e2
                if av > a[A_MAXA + i]:
                    a[A_MAXA + i] = av
            if av >= tol:
                a[A_LASTBAD + i] = k
            if av < tol and a[A_FIRSTGOOD + i] < 0.0:
                a[A_FIRSTGOOD + i] = k
        if after:
            a[A_NAFTER] += 1.0
        if z[5] > a[A_PSIMAX]:
            a[A_PSIMAX] = z[5]
        a[A_PSIREF] = ref[9]
        for i in range(4):
            a[A_EFF + i] += abs(u[i])
            if after and k >= 1:
                a[A_CHAT + i] += abs(u[i] - z[ZULAST + i])
            z[ZULAST + i] = u[i]
        if after and k >= 1:
            a[A_NCHAT] += 1.0
        a[A_COUNT] += 1.0
        if record:
            for i in range(12):
                REC[r, k, R_STATE + i] = z[i]
                REC[r, k, R_REF + i] = ref[i]
            for i in range(4):
                REC[r, k, R_XD + i] = xd[i]
                REC[r, k, R_XD1 + i] = xd1[i]
                REC[r, k, R_XD2 + i] = xd2[i]
                REC[r, k, R_E + i] = e[i]
                REC[r, k, R_ED + i] = ed[i]
                REC[r, k, R_U + i] = u[i]
                REC[r, k, R_URAW + i] = ur[i]
                REC[r, k, R_W + i] = w[i]
            if law == LAW_IPID:                # the I-PID family's signals: dH, eps, eps_f, rho, W
                for i in range(4):
                    REC[r, k, R_DH + i] = dh[i]
                    REC[r, k, R_EPS + i] = eps[i]
                    REC[r, k, R_EPSF + i] = epsf[i]
                    REC[r, k, R_RHO + i] = z[ZRHO + i]
                for i in range(4 * M):
                    REC[r, k, R_WTS + i] = z[NZ_FIXED + i]
            else:                              # another law's declared signals, in order
                for i in range(LAW_SIGNAL_WIDTH):
                    REC[r, k, R_LAW + i] = sig[i]
        T[r, T_DONE] = k + 1
        # actuation delay: the command of step k reaches the plant at step k + d
        if dsteps > 0:
            for i in range(4):
                HIST[r, slot, i] = w[i]
            old = slot + 1 if slot + 1 < L else 0      # (k - dsteps) % L, as L = dsteps + 1
            for i in range(4):
                w[i] = HIST[r, old, i]
            slot = old
        jw = jn                            # this sample's row of the noise buffers
        jn = jn + 1 if jn + 1 < nrows else 0
        # 7. the plant over [t_k, t_k+1]: Eq. 5 by RK4 with Eq. 42 (plant.eq5_step), or the rigid body
        # under this step's wind (rigid_body.rigid_step)
        if rigid:
            wind_now(p, z, wind, gust, jw, W)
            nsph, ncph, nsth, ncth, nsps, ncps = rigid_step(p, z, w, W, aero, ground, dist, torque, SIN, fgroup, j)
            trig = True
            for i in range(4):             # what the plant applied: the rotor speeds after the motor lag
                w[i] = z[ZRB + 13 + i]
        if applied and not is_pid:     # u(t-h) := what the controller's mixer makes of the applied speeds
            # (PID and the PX4 cascade do not read it; ADRC's ESO and the I-PID's TDE do)
            _feedback(p, z, w, cxframe, ipid_only, extra)
        if not rigid:
            eq5_step(p, z, w, pxframe, SIN, fgroup, j, sph1, cph1, sth1, cth1, sps1, cps1)
        # divergence (doc/equations.md §14) of the state at t_{k+1}, checked there by the reference loop
        if k + 1 < n and _diverged(z):
            T[r, T_ACTIVE] = 0
            T[r, T_DIV] = 1
            return


# ---------------------------------------------------------------------------
# odometry noise: numpy's default_rng(seed).standard_normal, compiled
# ---------------------------------------------------------------------------
# The reference (NoiseStream) draws with np.random.default_rng(seed): SeedSequence(seed) hashed into a
# PCG64 state, then Generator.standard_normal (numpy's ziggurat).  The kernel runs the same three
# algorithms on each run's 128-bit PCG64 state, kept as four uint64 (state high, low, increment high,
# low; :func:`seed_streams` makes it from the seed), so a run's sample k reads the reference's numbers


@compiled(cache=True, nogil=True, error_model="numpy")
def _feedback(p, z, w, xframe, ipid_only, extra):
    """u(t-h) := the input the controller's own mixer (``Controller.input_of``: Eq. 40, or the x frame)
    makes of the rotor speeds ``w`` [rad/s] the plant applied (``tde_feedback: applied``); with the
    ``ipid_only`` memory minus M_bar times this step's extra terms."""
    cb = p[CB]
    cl = p[CL]
    cd = p[CD]
    b1 = w[0] * abs(w[0])
    b2 = w[1] * abs(w[1])
    b3 = w[2] * abs(w[2])
    b4 = w[3] * abs(w[3])
    if xframe:
        ab = X_ARM * cl * cb
        f0 = cb * (b1 + b2 + b3 + b4)
        f1 = ab * (b1 - b2 - b3 + b4)
        f2 = ab * (-b1 - b2 + b3 + b4)
        f3 = cd * (b1 - b2 + b3 - b4)
    else:
        clb = cl * cb
        f0 = cb * (b1 + b2 + b3 + b4)
        f1 = clb * (b1 - b3)
        f2 = clb * (b4 - b2)
        f3 = cd * (-b1 + b2 - b3 + b4)
    for i in range(4):
        fb = f0 if i == 0 else (f1 if i == 1 else (f2 if i == 2 else f3))
        if ipid_only:
            z[ZUP + i] = fb - p[MB + i] * extra[i]
        else:
            z[ZUP + i] = fb


@compiled(cache=True, nogil=True, error_model="numpy")
def _run_noisy(r, k0, k1, n, P, I, Z, HIST, A, T, st, std, SIN, REFT, REC, record):
    """Run ``r`` over samples [k0, k1), drawing its odometry noise and its Dryden wind's normals as it goes.

    ``st``: the run's three PCG64 states (:func:`seed_streams`): ``st[0:4]`` its odometry noise's, ``st[4:8]``
    its Dryden wind's (the state ``DrydenWind`` has after drawing its start), ``st[8:12]`` its odometry
    sensor's; ``std`` its 12 noise
    standard deviations: sample ``k`` gets the reference's row ``k`` of ``standard_normal((block, 12)) *
    std``, number for number (:func:`fill_noise`), and the wind its five normals of step ``k``.  Rows are
    drawn :data:`NOISE_CHUNK` samples at a time into buffers that stay in the core's cache, just before
    the samples that read them; ``st`` keeps the streams' places between calls.  A run that diverges
    draws at most one chunk more than it uses.
    """
    noisy = I[r, I_NOISY] != 0
    gusty = I[r, I_PLANT] == PLANT_RIGID and I[r, I_WIND] == WIND_DRYDEN
    sensing = I[r, I_SENS] != 0
    if not noisy and not gusty and not sensing:
        _run_block(r, k0, k1, k0, n, P, I, Z, HIST, A, T, np.zeros((1, 12)), np.zeros((1, 5)), np.zeros((1, 24)),
                   SIN, REFT, REC, record)
        return
    buf = np.zeros((NOISE_CHUNK, 12))
    gbuf = np.zeros((NOISE_CHUNK, 5))
    sbuf = np.zeros((NOISE_CHUNK, 24))
    ones = np.ones(24)
    so = st[0:4]
    sw = st[4:8]
    ss = st[8:12]
    kend = min(k1, n)
    k = k0
    while k < kend and T[r, T_ACTIVE] != 0:
        kc = min(kend, (k // NOISE_CHUNK + 1) * NOISE_CHUNK)
        j0 = k % NOISE_CHUNK
        if noisy:
            fill_noise(so, std, buf, j0, j0 + (kc - k))
        if gusty:
            fill_noise(sw, ones, gbuf, j0, j0 + (kc - k))
        if sensing:
            fill_noise(ss, ones, sbuf, j0, j0 + (kc - k))
        _run_block(r, k, kc, k0, n, P, I, Z, HIST, A, T, buf, gbuf, sbuf, SIN, REFT, REC, record)
        k = kc


@compiled(cache=True, nogil=True, error_model="numpy")
def advance_serial(k0, k1, n, P, I, Z, HIST, A, T, SIN, REFT, REC, record):
    """Every run over samples [k0, k1), one after the other (one core; no run noisy)."""
    quiet = np.zeros((1, 12))
    still = np.zeros((1, 5))
    blind = np.zeros((1, 24))
    for r in range(P.shape[0]):
        _run_block(r, k0, k1, k0, n, P, I, Z, HIST, A, T, quiet, still, blind, SIN, REFT, REC, record)


@compiled(cache=True, nogil=True, error_model="numpy", parallel=True)
def advance_parallel(k0, k1, n, P, I, Z, HIST, A, T, SIN, REFT, REC, record):
    """Every run over samples [k0, k1), runs spread over the cores (``prange``; no run noisy)."""
    quiet = np.zeros((1, 12))
    still = np.zeros((1, 5))
    blind = np.zeros((1, 24))
    for r in prange(P.shape[0]):
        _run_block(r, k0, k1, k0, n, P, I, Z, HIST, A, T, quiet, still, blind, SIN, REFT, REC, record)


@compiled(cache=True, nogil=True, error_model="numpy")
def advance_serial_noisy(k0, k1, n, P, I, Z, HIST, A, T, ST, STD, SIN, REFT, REC, record):
    """As :func:`advance_serial`, with random streams (odometry noise, Dryden wind): run ``r`` draws from
    ``ST[r]`` (odometry noise times ``STD[r]``, wind)."""
    for r in range(P.shape[0]):
        _run_noisy(r, k0, k1, n, P, I, Z, HIST, A, T, ST[r], STD[r], SIN, REFT, REC, record)


@compiled(cache=True, nogil=True, error_model="numpy", parallel=True)
def advance_parallel_noisy(k0, k1, n, P, I, Z, HIST, A, T, ST, STD, SIN, REFT, REC, record):
    """As :func:`advance_parallel`, with odometry noise (each run its own stream: no run waits on another)."""
    for r in prange(P.shape[0]):
        _run_noisy(r, k0, k1, n, P, I, Z, HIST, A, T, ST[r], STD[r], SIN, REFT, REC, record)
