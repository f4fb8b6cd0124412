"""The law steps of the kernel, and which law runs on which.

A law declares ``KERNEL_STEP`` (doc/laws.md, "Headless runs and the compiled kernel"); :data:`LAW_STEPS`
maps that name to the integer the loop switches on per run.  Each compiled step below performs its
Python class's floating-point operations in the same order, reads the numbers its ``configure`` made
(packed by the ``_pack_*`` function next to it) and keeps the class's state in the run's loop state:

* the I-PID family (:func:`_pid_step`: PID, doc/equations.md §12; :func:`_ipid_step`: I-PID/TDE,
  Eq. 29, with the RBF term, Eqs. 11-12 and 27, and the adaptive robust term, Eqs. 18-19 and 28, with
  or without the reverse-saturation filter, Eq. 26), switched by the law's ``KERNEL_TERMS``;
* linear ADRC (:func:`_adrc_step`; :class:`quad_rbf_ipid.laws.adrc.ADRC`);
* the PX4-style cascade (:func:`_px4_step`; :class:`quad_rbf_ipid.laws.px4_cascade.PX4Cascade`).
"""

from __future__ import annotations

import math
from typing import Any, Callable, NamedTuple

import numpy as np

from quad_rbf_ipid.laws.controller import ControllerParams, make_law
from quad_rbf_ipid.laws.interface import Signal
from quad_rbf_ipid.laws.registry import resolve
from quad_rbf_ipid.trajectory import kernel_code
from sim_node.experiments.kernel.build import compiled
from sim_node.experiments.kernel.layout import (
    AB0, AB1, AB2, AB3, AKD, AKP, AZ30, BETA, H, HG, HK, KDD, KI, KP, LAW_SIGNAL_WIDTH, MB, MG, MU1, MU2, NP_FIXED,
    NZ_FIXED, P12, P22, PKD, PKI, PKP, RK, SG, THR, XG, XGAIN, XILIM, XKANG, XKD, XKFF, XKI, XKP, XTAU, ZESO1,
    ZESO2, ZESO3, ZIG, ZIGP, ZPACC, ZPDRATE, ZPRATE1, ZRHO, ZUP,
)

#: The compiled law steps of the loop (``loop._run_block``) by the name a law declares (``Law.KERNEL_STEP``): the
#: one place a law's name meets the kernel's integer code (like a trajectory's ``KERNEL_CODE``).  A law
#: whose ``KERNEL_STEP`` is None or not in this table takes the reference path (said once).
LAW_IPID, LAW_ADRC, LAW_PX4 = 0, 1, 2
LAW_STEPS: dict[str, int] = {"ipid_family": LAW_IPID, "adrc": LAW_ADRC, "px4_cascade": LAW_PX4}


@compiled(cache=True, nogil=True, error_model="numpy")
def _pid_step(p, z, e, ed, ur, dh, eps, epsf, extra, cphm, cthm):
    """:class:`quad_rbf_ipid.laws.pid.PID` as the I-PID family runs it (doc/equations.md §12): per axis
    the PID on ``e``, ``ed`` with the rectangle integral ``z[ZIGP + i]`` over h = ``p[H]`` [s], and on z
    the hover feed-forward m g divided by ``cphm`` ``cthm`` (cos of the measured roll and pitch).
    ``ur`` [N, N·m]; the family's other signals (``dh``, ``eps``, ``epsf``, ``extra``) are 0."""
    h = p[H]
    for i in range(4):
        z[ZIGP + i] += e[i] * h
        ur[i] = p[PKP + i] * e[i] + p[PKI + i] * z[ZIGP + i] + p[PKD + i] * ed[i]
        dh[i] = 0.0
        eps[i] = 0.0
        epsf[i] = 0.0
        extra[i] = 0.0
    ur[0] = (p[MG] + ur[0]) / (cphm * cthm)


@compiled(cache=True, nogil=True, error_model="numpy", inline="always")
def _ipid_step(p, z, M, use_rbf, use_rob, filtered, e, ed, ae, xd2, ur, dh, eps, epsf, extra, epb):
    """I-PID/TDE (Eq. 29) with the RBF term (Eqs. 11-12, weights adapted by Eq. 27) and the adaptive
    robust term (Eqs. 18-19, rho adapted by Eq. 28; Eq. 26's filter when ``filtered``), per
    :class:`quad_rbf_ipid.laws.controller.Controller`: ``ur[i]`` = u(t-h) + M_bar (x_d_dd - ``ae`` +
    K_P e + K_I ∫e + K_D e_dot + dH + eps_f) [N, N·m].  ``M`` centres per axis (their ``p`` and
    weights' ``z`` slots from ``NP_FIXED`` / ``NZ_FIXED``); ``epb`` is scratch (e^T P b)."""
    h = p[H]
    cen_at = NP_FIXED + M
    zw = NZ_FIXED
    if use_rbf or use_rob:
        for i in range(4):
            epb[i] = p[P12] * e[i] + p[P22] * ed[i]
    for i in range(4):
        if use_rbf:                                       # Eqs. 11-12, then Eq. 27
            ei = e[i]
            di = ed[i]
            kk = p[RK + i]
            q = epb[i]
            hg = p[HG + i]
            sg = p[SG + i]
            acc = 0.0
            for jj in range(M):
                c = p[cen_at + i * M + jj]
                wv = z[zw + i * M + jj]
                aa = ei - c
                bb = di - c
                gg = math.exp(kk * (aa * aa + bb * bb))
                acc += wv * gg
                z[zw + i * M + jj] = wv + hg * (q * gg - sg * wv)
            dh[i] = acc
        else:
            dh[i] = 0.0
        if use_rob:                                       # Eqs. 18-19, 26, then Eq. 28
            si = p[MU1 + i] * e[i] + p[MU2 + i] * ed[i]
            rr = z[ZRHO + i]
            vv = rr * si
            eps[i] = vv
            if filtered:
                thr = p[THR + i]
                epsf[i] = vv if (vv > thr or vv < -thr) else 0.0
            else:
                epsf[i] = vv
            z[ZRHO + i] = rr + p[HK + i] * (epb[i] * si - p[BETA + i] * rr)
            extra[i] = dh[i] + epsf[i]
        else:
            eps[i] = 0.0
            epsf[i] = 0.0
            extra[i] = dh[i]
        z[ZIG + i] += e[i] * h                            # Eq. 29
        ur[i] = z[ZUP + i] + p[MB + i] * (
            xd2[i] - ae[i] + p[KP + i] * e[i] + p[KI + i] * z[ZIG + i] + p[KDD + i] * ed[i] + extra[i])


@compiled(cache=True, nogil=True, error_model="numpy")
def _adrc_step(p, z, k, h, samples, x, v, xd, xd1, xd2, ur, sig):
    """:meth:`quad_rbf_ipid.laws.adrc.ADRC.step`, the same operations in the same order.

    Linear ADRC per axis y in (z, phi, theta, psi) (Gao 2003, bandwidth parameterisation; Han 2009):
    the third-order ESO (z1, z2, z3) ≈ (y, y_dot, f) in ``z[ZESO1/2/3 + i]`` starts at k = 0 at the
    measured ``x`` [m, rad], ``v`` [m/s, rad/s] and ``p[AZ30]`` (f = -g on z with hover_init, 0 on
    attitude); afterwards an explicit Euler prediction over d = h·``samples`` [s] with the applied
    u(t - h) = ``z[ZUP + i]`` [N, N·m], then the correction with y(t) (a "current" estimator;
    Miklosovic, Radke & Gao, ACC 2006).  The PD on the estimated state with the reference's second
    derivative fed forward, u0 = y_d_dd + kp (y_d - z1) + kd (y_d_dot - z2), cancels z3:
    ``ur[i]`` = (u0 - z3) / b0 [N on z, N·m on attitude].  ``sig``: eso_y, eso_v, eso_f (ADRC.SIGNALS).
    """
    if k == 0:
        for i in range(4):
            z[ZESO1 + i] = x[i]
            z[ZESO2 + i] = v[i]
            z[ZESO3 + i] = 0.0
        z[ZESO3] = p[AZ30]
    else:
        d = h * samples
        for i in range(4):
            z1 = z[ZESO1 + i]
            z2 = z[ZESO2 + i]
            z3 = z[ZESO3 + i]
            p1 = z1 + d * z2                                           # prediction over [t-h, t]
            p2 = z2 + d * (z3 + p[AB0 + i] * z[ZUP + i])
            p3 = z3
            eo = x[i] - p1                                             # correction with y(t)
            z[ZESO1 + i] = p1 + d * p[AB1 + i] * eo
            z[ZESO2 + i] = p2 + d * p[AB2 + i] * eo
            z[ZESO3 + i] = p3 + d * p[AB3 + i] * eo
    for i in range(4):
        z1 = z[ZESO1 + i]
        z2 = z[ZESO2 + i]
        z3 = z[ZESO3 + i]
        u0 = xd2[i] + p[AKP + i] * (xd[i] - z1) + p[AKD + i] * (xd1[i] - z2)
        ur[i] = (u0 - z3) / p[AB0 + i]
        sig[i] = z1
        sig[4 + i] = z2
        sig[8 + i] = z3


@compiled(cache=True, nogil=True, error_model="numpy")
def _px4_step(p, z, k, h, samples, sm, e, xd1, xd2, ur, sig):
    """:meth:`quad_rbf_ipid.laws.px4_cascade.PX4Cascade.step`, the same operations in the same order.

    PX4's multicopter cascade (PX4 User Guide, "Controller Diagrams"), per axis i in (z, phi, theta,
    psi) on the measured state ``sm``: the outer P gives the rate setpoint r_sp = K_ang e + x_d_dot
    (velocity [m/s] on z, Euler rate [rad/s] on attitude); the rate PID on e_r = r_sp - rate, with a
    rectangle integral over dt = h·``samples`` [s] clamped to ±int_lim / K_I (``z[ZPACC + i]``), the D
    term on the measured rate, a backward difference low-passed with a = dt / (dt + tau)
    (``z[ZPDRATE + i]``, 0 at k = 0; ``z[ZPRATE1 + i]``: the previous rate), and the rate feed-forward
    K_FF r_sp plus x_d_dd gives an acceleration, times the gain (mass on z, M_bar on attitude);
    on z the hover thrust m g is added and the sum divided by cos(phi) cos(theta).  ``ur`` [N, N·m];
    ``sig``: rate_sp, integral (PX4Cascade.SIGNALS).
    """
    dt = h * samples
    a = dt / (dt + p[XTAU])
    for i in range(4):
        rate = sm[8 + i]
        r_sp = p[XKANG + i] * e[i] + xd1[i]
        er = r_sp - rate
        ki = p[XKI + i]
        if ki > 0.0:
            lim = p[XILIM + i] / ki
            acc = z[ZPACC + i] + er * dt                   # min(max(acc, -lim), lim), as Python's min/max
            if -lim > acc:
                acc = -lim
            if lim < acc:
                acc = lim
            z[ZPACC + i] = acc
        integ = ki * z[ZPACC + i]
        if k > 0:
            z[ZPDRATE + i] += a * ((rate - z[ZPRATE1 + i]) / dt - z[ZPDRATE + i])
        z[ZPRATE1 + i] = rate
        accel = p[XKP + i] * er + integ - p[XKD + i] * z[ZPDRATE + i] + p[XKFF + i] * r_sp + xd2[i]
        sig[i] = r_sp
        sig[4 + i] = integ
        ur[i] = p[XGAIN + i] * accel
    c = math.cos(sm[3]) * math.cos(sm[4])
    ur[0] = (p[XGAIN] * p[XG] + ur[0]) / c



def _pack_adrc(law: Any, P: np.ndarray) -> None:
    """:class:`quad_rbf_ipid.laws.adrc.ADRC`'s numbers as its ``configure`` made them (Gao 2003's
    bandwidth parameterisation: kp = w_c², kd = 2 w_c, beta = (3 w_o, 3 w_o², w_o³); b0 = b0_scale /
    M_bar) and the z observer's initial disturbance estimate (-g with ``hover_init``) → ``P``."""
    P[AKP:AKP + 4] = law.kp
    P[AKD:AKD + 4] = law.kd
    P[AB1:AB1 + 4] = [b[0] for b in law.beta]
    P[AB2:AB2 + 4] = [b[1] for b in law.beta]
    P[AB3:AB3 + 4] = [b[2] for b in law.beta]
    P[AB0:AB0 + 4] = law.b0
    P[AZ30] = -law.gravity if law.params.hover_init else 0.0


def _pack_px4(law: Any, P: np.ndarray) -> None:
    """:class:`quad_rbf_ipid.laws.px4_cascade.PX4Cascade`'s gains per axis (z, phi, theta, psi) as its
    ``configure`` made them (PX4 parameter names in its Params), g and the D-term filter's tau [s] → ``P``."""
    P[XKANG:XKANG + 4] = law.kang
    P[XKP:XKP + 4] = law.kp
    P[XKI:XKI + 4] = law.ki
    P[XKD:XKD + 4] = law.kd
    P[XKFF:XKFF + 4] = law.kff
    P[XILIM:XILIM + 4] = law.ilim
    P[XGAIN:XGAIN + 4] = law.gain
    P[XG] = law.g
    P[XTAU] = law.tau


#: packers of the laws whose compiled step has parameters outside the fixed built-in slots, by code
_LAW_PACKERS: dict[int, Callable[[Any, np.ndarray], None]] = {LAW_ADRC: _pack_adrc, LAW_PX4: _pack_px4}


class KernelLaw(NamedTuple):
    """What the kernel runs for a law: its step's code (:data:`LAW_STEPS`) and, for the I-PID family,
    the ``KERNEL_TERMS`` switches (all False for another step)."""

    step: int
    pid: bool = False
    rbf: bool = False
    robust: bool = False
    filtered: bool = False


def _law_step(law_cls: type) -> int | None:
    """The kernel's code of a law class's ``KERNEL_STEP`` (:data:`LAW_STEPS`), or None: not compiled
    (None, a name this kernel does not have, a step that is not the law's own (the law contract,
    :func:`quad_rbf_ipid.laws.contract.compiled_step`), or the I-PID family without ``KERNEL_TERMS``)."""
    from quad_rbf_ipid.laws.contract import compiled_step

    name = compiled_step(law_cls)
    code = LAW_STEPS.get(name) if isinstance(name, str) else None
    if code == LAW_IPID and getattr(law_cls, "KERNEL_TERMS", None) is None:
        return None
    return code


def _not_compiled(cp: ControllerParams) -> str | None:
    """What of ``cp`` has no compiled step ("law 'x'" whose ``KERNEL_STEP`` is None or unknown to
    :data:`LAW_STEPS`, "trajectory 'y'" without ``KERNEL_CODE``), or None: the kernel runs it."""
    cls = resolve(cp.variant)
    if _law_step(cls) is None:
        from quad_rbf_ipid.laws.contract import not_own_step

        name, why = getattr(cls, "KERNEL_STEP", None), not_own_step(cls)
        if why is not None:
            return f"law {cp.variant!r} ({why})"
        return f"law {cp.variant!r}" if name is None else f"law {cp.variant!r} (KERNEL_STEP {name!r})"
    if kernel_code(cp.trajectory_type) is None:
        return f"trajectory {cp.trajectory_type!r}"
    return None


def compiled_terms(cp: ControllerParams) -> KernelLaw | None:
    """What the kernel runs for ``cp.variant``'s law (:class:`KernelLaw`: its ``KERNEL_STEP``'s code and,
    for the I-PID family, its ``KERNEL_TERMS``), or None: the law, or the trajectory (no ``KERNEL_CODE``),
    has no compiled step and the run takes the reference path."""
    if _not_compiled(cp) is not None:
        return None
    cls = resolve(cp.variant)
    step = _law_step(cls)
    if step == LAW_IPID:
        return KernelLaw(step, *(bool(x) for x in cls.KERNEL_TERMS))
    return KernelLaw(step)



def _recorded_signals(cp: ControllerParams) -> tuple[Signal, ...] | None:
    """The signals a compiled run of ``cp`` records from ``R_LAW`` on (the law's own, in order), or
    None for the I-PID family (its dH, eps, eps_f, rho and W columns)."""
    if compiled_terms(cp).step == LAW_IPID:
        return None
    signals = tuple(make_law(cp).signals())
    if sum(s.width for s in signals) > LAW_SIGNAL_WIDTH:
        raise ValueError(f"law {cp.variant!r}: its signals exceed the kernel's {LAW_SIGNAL_WIDTH} columns")
    return signals
