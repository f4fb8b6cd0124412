"""The five built-in variants as laws (doc/equations.md §8–7): PID baseline and the I-PID/TDE family.

One implementation, :class:`BuiltinLaw`, composes the parts (Eq. 29 I-PID
with TDE, Eqs. 11–12/27 RBF networks, Eqs. 18–20/26/28 robust term, doc/equations.md §12
PID); the five registered classes only say which parts act:

=====================  ===========================================
``proposed``           I-PID + RBF + reverse-saturated robust term
``pid``                PID with hover feed-forward (doc/equations.md §12)
``ipid``               Eq. 29 alone
``ipid_rbf``           I-PID + RBF
``robust_unfiltered``  I-PID + RBF + robust term, no Eq. 26 filter
=====================  ===========================================

Their parameters are shared by all five: the parts' declared dataclasses
(:class:`~quad_rbf_ipid.laws.ipid.IPIDParams` ``ipid.*``,
:class:`~quad_rbf_ipid.laws.rbf.RBFParams` ``rbf.*``,
:class:`~quad_rbf_ipid.laws.robust_term.RobustParams` ``robust.*``,
:class:`~quad_rbf_ipid.laws.lyapunov.LyapunovParams` ``lyapunov.*``,
:class:`~quad_rbf_ipid.laws.pid.PIDParams` ``pid.*``; each parameter written
once, in the module of the code that uses it), held by
:class:`~quad_rbf_ipid.laws.controller.ControllerParams` (``PARTS``) with the
family's switches ``memory``, ``accel_estimate`` and ``model.mass``; the
compiled kernel (``sim_node.experiments.kernel``) implements
them (``KERNEL_STEP = "ipid_family"`` with their ``KERNEL_TERMS``).  Switching live keeps the adaptive
state (:meth:`BuiltinLaw.take_state_from`), as one composed controller did.

Per step (doc/equations.md §13): u(t-h) := the applied input ``u_prev`` (``ipid_only``:
minus M_bar (dH + eps_f) of the previous step); then dH and eps_f from the
weights and rho before this step's update; Eq. 29; adaptation.
"""

from __future__ import annotations

import math
from typing import Any, Sequence

from quad_rbf_ipid.laws.interface import Law, Rig, Signal
from quad_rbf_ipid.laws.ipid import IPID, AccelerationEstimator
from quad_rbf_ipid.laws.lyapunov import etpb
from quad_rbf_ipid.laws.pid import PID
from quad_rbf_ipid.laws.rbf import RBFNetworks
from quad_rbf_ipid.laws.robust_term import AdaptiveRobustTerms


class BuiltinLaw(Law):
    """PID or I-PID (+ RBF, + robust term) per ``KERNEL_TERMS`` = (pid, rbf, robust, filtered)."""

    name = "builtin"
    Params = None
    KERNEL_STEP = "ipid_family"
    KERNEL_TERMS: tuple[bool, bool, bool, bool] = (False, True, True, True)
    SIGNALS_PER_AXIS = (
        Signal("dH", "m/s² (z), rad/s² (attitude)", "RBF network output (Eq. 12)"),
        Signal("eps", "m/s² (z), rad/s² (attitude)", "adaptive robust term (Eq. 19)"),
        Signal("eps_f", "m/s² (z), rad/s² (attitude)", "reverse-saturated robust term (Eq. 26)"),
        Signal("rho", "-", "adaptive robust gain (Eq. 28)"),
    )

    def __init__(self, params: Any, rig: Rig) -> None:
        p = rig.controller
        h = p.h
        self.ipid = IPID(p.ipid, h=h)
        self.pid = PID(p.pid, h=h)
        self.rbf = RBFNetworks(p.rbf, h=h)
        self.robust = AdaptiveRobustTerms(p.robust, h=h)
        self.accel = AccelerationEstimator(4, p.accel_estimate, h)
        self.configure(params, rig)
        self.reset()

    def configure(self, params: Any, rig: Rig) -> None:
        """Push the shared gains into the parts without touching their adaptive state."""
        p = rig.controller
        self.params, self.rig = params, rig
        self.ipid.configure(p.ipid)
        self.pid.configure(p.pid)
        self.rbf.configure(p.rbf)
        is_pid, use_rbf, use_robust, filtered = self.KERNEL_TERMS
        self.robust.configure(p.robust, filtered)
        if self.accel.method != p.accel_estimate:
            self.accel = AccelerationEstimator(4, p.accel_estimate, p.h)
        self._pid, self._use_rbf, self._use_robust = is_pid, use_rbf, use_robust
        self._ipid_only = p.memory == "ipid_only"
        self._mg = p.mass * p.gravity
        self._lyapunov = p.lyapunov
        self._signals = self.SIGNALS_PER_AXIS + (
            Signal("W", "-", "RBF weights after this step's update (Eq. 27)", len(p.rbf.centers)),)

    def reset(self) -> None:
        for part in (self.ipid, self.pid, self.rbf, self.robust, self.accel):
            part.reset()
        z4 = [0.0] * 4
        self.dH: list[float] = list(z4)
        self.eps: list[float] = list(z4)
        self.eps_f: list[float] = list(z4)
        self._extra: list[float] = list(z4)

    def take_state_from(self, other: Any) -> None:
        """A live switch between built-in variants keeps every part's state (one composed controller)."""
        if isinstance(other, BuiltinLaw):
            self.ipid, self.pid, self.rbf, self.robust, self.accel = (
                other.ipid, other.pid, other.rbf, other.robust, other.accel)
            self.dH, self.eps, self.eps_f, self._extra = other.dH, other.eps, other.eps_f, other._extra
            self.configure(self.params, self.rig)

    # signals: dH, eps, eps_f, rho per axis, W per axis x centre
    def signals(self) -> tuple[Signal, ...]:
        return self._signals

    @property
    def rho(self) -> list[float]:
        return self.robust.rho

    @property
    def W(self) -> list[list[float]]:
        return self.rbf.W

    def signal_values(self) -> list[float]:
        out = [*self.dH, *self.eps, *self.eps_f, *self.robust.rho]
        for w in self.rbf.W:
            out.extend(w)
        return out

    def step(self, t: float, state: Sequence[float], x_d: Sequence[float], x_d_dot: Sequence[float],
             x_d_dd: Sequence[float], e: Sequence[float], e_dot: Sequence[float], u_prev: Sequence[float],
             samples: int) -> list[float]:
        ed = e_dot
        if not self._pid:
            if self._ipid_only:
                mb, extra = self.ipid.m_bar, self._extra
                self.ipid.commit([u_prev[i] - mb[i] * extra[i] for i in range(4)])
            else:
                self.ipid.commit(u_prev)
        x = (state[2], state[3], state[4], state[5])
        v = (state[8], state[9], state[10], state[11])
        a_est = self.accel.step(x, v, samples)
        zero = [0.0, 0.0, 0.0, 0.0]
        if self._pid:
            u_raw = self.pid.step(e, ed)
            u_raw[0] = (self._mg + u_raw[0]) / (math.cos(state[3]) * math.cos(state[4]))
            dh = eps = epsf = extra = zero
        else:
            if self._use_rbf or self._use_robust:
                epb = etpb(self._lyapunov, e, ed)
            dh = self.rbf.step(e, ed, epb) if self._use_rbf else zero
            if self._use_robust:
                epsf = self.robust.step(e, ed, epb)
                eps = self.robust.eps
                extra = [dh[0] + epsf[0], dh[1] + epsf[1], dh[2] + epsf[2], dh[3] + epsf[3]]
            else:
                eps = epsf = zero
                extra = dh
            u_raw = self.ipid.step(e, ed, x_d_dd, a_est, extra)
        self.dH, self.eps, self.eps_f = dh, eps, epsf
        self._extra = extra
        return u_raw


class Proposed(BuiltinLaw):
    """I-PID with TDE + RBF networks + reverse-saturated adaptive robust term (the paper's controller)."""

    description = "the paper's controller: I-PID/TDE + RBF + reverse-saturated adaptive robust term"
    KERNEL_TERMS = (False, True, True, True)


class PIDBaseline(BuiltinLaw):
    """PID baseline with hover feed-forward on z (doc/equations.md §12)."""

    description = "PID baseline, force/torque gains, hover feed-forward (doc/equations.md §12)"
    KERNEL_TERMS = (True, False, False, True)


class IPIDOnly(BuiltinLaw):
    """Eq. 29 alone (I-PID with TDE)."""

    description = "I-PID with time-delay estimation alone (Eq. 29)"
    KERNEL_TERMS = (False, False, False, True)


class IPIDRBF(BuiltinLaw):
    """I-PID + RBF networks."""

    description = "I-PID/TDE + RBF networks"
    KERNEL_TERMS = (False, True, False, True)


class RobustUnfiltered(BuiltinLaw):
    """I-PID + RBF + robust term without the reverse-saturation filter (ablation)."""

    description = "I-PID/TDE + RBF + robust term without the Eq. 26 filter (ablation)"
    KERNEL_TERMS = (False, True, True, False)
