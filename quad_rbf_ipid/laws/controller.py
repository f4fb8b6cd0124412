"""The composed attitude-level controller and its variants (doc/equations.md §7–§12, §13).

One :class:`Controller` per vehicle.  Each step (doc/equations.md §13, steps 2–6):

1. reference (Eq. 41 or another) and the position loop (Eqs. 43–44) give
   ``X_d = (z_r, phi_d, theta_d, psi_r)`` and its first two derivatives;
2. per axis ``e = X_d - X``, ``e_dot``; the selected law gives an
   unsaturated input (N on z, N·m on attitude);
3. saturation (doc/equations.md §5) gives the applied U; the TDE memory u(t-h) becomes the
   applied U (``memory = total``) or the applied U minus M_bar (dH + eps_f)
   (``ipid_only``);
4. the RBF weights (Eq. 27) and rho (Eq. 28) adapt on this step's errors
   (after dH and eps_f were read from the weights before the update);
5. the inverse mixer (Eq. 40) turns U into rotor speeds [rad/s].

Under a loop delay (realtime over a network) the law's own last output is no
longer the input that produced the measured acceleration; ``step(...,
u_prev=...)`` then takes the input the plant really applied over
[t - h, t] (plant time of the measurement), so Eq. 29 pairs a_est with the
u(t-h) that caused it (``tde_feedback``, doc/equations.md §8 note in the README).

Variants: ``pid`` (baseline, doc/equations.md §12), ``ipid`` (Eq. 29 alone), ``ipid_rbf``
(+ RBF), ``robust_unfiltered`` (+ RBF + eps, no filter), ``proposed``
(+ RBF + reverse-saturated eps).  Every internal signal is a plain attribute
so nodes, the headless runner and tests log the same values.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

from quad_rbf_ipid import mixer as mix
from quad_rbf_ipid.laws.ipid import ACCEL_ESTIMATES, IPID, AccelerationEstimator
from quad_rbf_ipid.laws.pid import PID
from quad_rbf_ipid.laws.rbf import RBFNetworks
from quad_rbf_ipid.laws.robust_term import AdaptiveRobustTerms
from quad_rbf_ipid.position_loop import PositionLoop
from quad_rbf_ipid.trajectory import make_reference

VARIANTS = ("proposed", "pid", "ipid", "ipid_rbf", "robust_unfiltered")
MEMORIES = ("total", "ipid_only")
#: Where Eq. 29's u(t-h) comes from: ``command`` = the law's own last applied
#: output (doc/equations.md §13, exact when the loop has no extra delay); ``applied`` = the
#: input the plant reports it applied over [t-h, t] (falls back to ``command``
#: when that report is missing); ``auto`` = ``applied`` in realtime, else ``command``.
TDE_FEEDBACKS = ("auto", "command", "applied")
#: (uses RBF, uses robust term, robust term filtered) per I-PID variant.
_VARIANT_TERMS = {
    "ipid": (False, False, True),
    "ipid_rbf": (True, False, True),
    "robust_unfiltered": (True, True, False),
    "proposed": (True, True, True),
}

Vec4 = tuple[float, float, float, float]


@dataclass(frozen=True)
class ControllerParams:
    """Everything the controller needs; per-axis tuples are in (z, phi, theta, psi) order."""

    variant: str = "proposed"
    memory: str = "total"
    accel_estimate: str = "velocity_difference"
    tde_feedback: str = "auto"
    h: float = 0.001                                   # control period [s]
    # reference (doc/equations.md §6)
    trajectory_type: str = "spiral"
    trajectory_radius: float = 1.0
    trajectory_omega: float = 1.0
    trajectory_decay: float = 0.5
    trajectory_climb_rate: float = 0.1
    trajectory_psi: float = 1.0
    trajectory_center: tuple[float, float, float] = (0.0, 0.0, 0.0)
    trajectory_step_time: float = 1.0
    trajectory_step_size: Vec4 = (0.5, 0.5, 0.5, 0.5)
    # position loop (doc/equations.md §7)
    pos_kp: float = 9.0
    pos_kd: float = 6.0
    pos_min_thrust_ratio: float = 0.2
    gravity: float = 9.81
    # I-PID (Table 2, doc/equations.md §8)
    ipid_kp: Vec4 = (8.0, 8.0, 8.0, 8.0)
    ipid_ki: Vec4 = (0.002, 0.002, 0.002, 0.002)
    ipid_kd: Vec4 = (1.6, 1.6, 1.6, 1.6)
    m_bar: Vec4 = (0.4, 0.002, 0.002, 0.004)
    # RBF (Eqs. 11, 27)
    rbf_centers: tuple[float, ...] = (-1.0, -0.5, 0.0, 0.5, 1.0)
    rbf_center_scale: Vec4 = (1.0, 1.0, 1.0, 1.0)
    rbf_width: Vec4 = (15.0, 15.0, 15.0, 15.0)
    rbf_w0: tuple[float, ...] = (0.1, 0.01, 0.1, 0.01, 0.1)
    rbf_gamma: Vec4 = (0.7, 0.7, 0.7, 0.7)
    rbf_sigma: Vec4 = (0.2, 0.2, 0.2, 0.2)
    # robust term (Eqs. 18–20, 26, 28)
    mu1: Vec4 = (0.5, 0.5, 0.5, 0.5)
    mu2: Vec4 = (0.2, 0.2, 0.2, 0.2)
    kappa: Vec4 = (0.01, 0.01, 0.01, 0.01)
    beta: Vec4 = (0.001, 0.001, 0.001, 0.001)
    threshold: Vec4 = (0.1, 0.1, 0.1, 0.1)
    rho0: Vec4 = (0.0, 0.0, 0.0, 0.0)
    # Lyapunov matrix entries used in E^T P B (P = [[P11, P12], [P12, P22]])
    p12: float = 0.5
    p22: float = 28.5
    # PID baseline (doc/equations.md §12)
    pid_kp: Vec4 = (8.0, 8.0, 8.0, 8.0)
    pid_ki: Vec4 = (0.002, 0.002, 0.002, 0.002)
    pid_kd: Vec4 = (1.6, 1.6, 1.6, 1.6)
    mass: float = 0.5                                  # kg, PID hover feed-forward only
    # actuators (doc/equations.md §5)
    mixer_b: float = 1.8e-4
    mixer_l: float = 0.17
    mixer_d: float = 0.024 * 1.8e-4
    u_z_min: float = 0.0
    u_z_max: float = 10.0
    torque_max: tuple[float, float, float] = (10.0, 10.0, 10.0)
    physical_rotors: bool = False
    w_max: float = 0.0                                 # rad/s; 0 = hover-limit speed

    def __post_init__(self) -> None:
        if self.variant not in VARIANTS:
            raise ValueError(f"unknown variant {self.variant!r}; expected one of {', '.join(VARIANTS)}")
        if self.memory not in MEMORIES:
            raise ValueError(f"unknown memory {self.memory!r}; expected one of {', '.join(MEMORIES)}")
        if self.tde_feedback not in TDE_FEEDBACKS:
            raise ValueError(f"unknown tde_feedback {self.tde_feedback!r}; expected one of {', '.join(TDE_FEEDBACKS)}")
        if self.accel_estimate not in ACCEL_ESTIMATES:
            raise ValueError(f"unknown accel_estimate {self.accel_estimate!r}; "
                             f"expected one of {', '.join(ACCEL_ESTIMATES)}")


class Controller:
    """Composes position loop, per-axis laws, saturation and inverse mixer."""

    def __init__(self, params: ControllerParams | None = None) -> None:
        p = self.params = params or ControllerParams()
        h = p.h
        self.position_loop = PositionLoop(h=h)
        self.ipid = IPID(4, h=h)
        self.pid = PID(4, h=h)
        self.rbf = RBFNetworks(4, centers=p.rbf_centers, w0=p.rbf_w0, h=h)
        self.robust = AdaptiveRobustTerms(4, h=h)
        self.accel = AccelerationEstimator(4, p.accel_estimate, h)
        self._configure(p)
        self.reset()

    # -- configuration -------------------------------------------------
    def _configure(self, p: ControllerParams) -> None:
        """Push parameters into the parts without touching their adaptive state."""
        self.reference = make_reference(
            p.trajectory_type, radius=p.trajectory_radius, omega=p.trajectory_omega,
            decay=p.trajectory_decay, climb_rate=p.trajectory_climb_rate, psi=p.trajectory_psi,
            center=p.trajectory_center, step_time=p.trajectory_step_time, step_size=p.trajectory_step_size,
        )
        pl = self.position_loop
        pl.kp, pl.kd, pl.g, pl.min_thrust_ratio = p.pos_kp, p.pos_kd, p.gravity, p.pos_min_thrust_ratio
        self.ipid.configure(p.ipid_kp, p.ipid_ki, p.ipid_kd, p.m_bar)
        self.pid.configure(p.pid_kp, p.pid_ki, p.pid_kd)
        self.rbf.configure(p.rbf_centers, p.rbf_width, p.rbf_w0, p.rbf_gamma, p.rbf_sigma, p.rbf_center_scale)
        use_rbf, use_robust, filtered = _VARIANT_TERMS.get(p.variant, (False, False, True))
        self.robust.configure(p.mu1, p.mu2, p.kappa, p.beta, p.threshold, p.rho0, filtered)
        if self.accel.method != p.accel_estimate:
            self.accel = AccelerationEstimator(4, p.accel_estimate, p.h)
        self._pid = p.variant == "pid"
        self._use_rbf, self._use_robust = use_rbf, use_robust
        self._ipid_only = p.memory == "ipid_only"
        self._mg = p.mass * p.gravity
        self._mixer = mix.MixerParams(p.mixer_b, p.mixer_l, p.mixer_d)
        self._sat = mix.Saturation(p.u_z_min, p.u_z_max, tuple(p.torque_max))
        self._w_max = p.w_max if p.w_max > 0.0 else mix.hover_w_max(self._mixer, p.u_z_max)
        #: the realtime watchdog's safe output: level hover thrust m g, no torque [rad/s]
        self.safe_rotor_speeds = mix.inverse(self._mixer, self._sat.apply((self._mg, 0.0, 0.0, 0.0)),
                                             p.physical_rotors, self._w_max)
        self._p12, self._p22 = p.p12, p.p22

    def set_params(self, params: ControllerParams) -> None:
        """Apply new parameters between steps; adaptive state and memories are kept.

        ``h``, ``rbf_w0``, ``rho0`` and the number of centres only matter at
        :meth:`reset` (read-only on the node).
        """
        if len(params.rbf_centers) != len(self.params.rbf_centers):
            raise ValueError("the number of RBF centres cannot change while running")
        if params.h != self.params.h:
            raise ValueError("the control period h cannot change while running")
        self._configure(params)
        self.params = params

    def reset(self) -> None:
        """Back to k = 0: memories, integrals, weights and rho to their initial values."""
        for part in (self.position_loop, self.ipid, self.pid, self.rbf, self.robust, self.accel):
            part.reset()
        self.k = 0
        z4 = [0.0] * 4
        self.ref: tuple[float, ...] = (0.0,) * 12
        self.x_d = self.x_d_dot = self.x_d_dd = self.e = self.e_dot = tuple(z4)
        self.u_raw: list[float] = list(z4)
        self.u: Vec4 = (0.0, 0.0, 0.0, 0.0)
        self.dH: list[float] = list(z4)
        self.eps: list[float] = list(z4)
        self.eps_f: list[float] = list(z4)
        self._extra: list[float] = list(z4)
        self.rotor_speeds: Vec4 = (0.0, 0.0, 0.0, 0.0)

    # -- the step ----------------------------------------------------------
    def step(self, t: float, state: tuple[float, ...], u_prev: Vec4 | None = None, samples: int = 1) -> Vec4:
        """One control step for the state at ``t`` [s]; returns rotor speeds w1..w4 [rad/s].

        ``u_prev``: the input (U_z [N], U_phi, U_theta, U_psi [N·m]) the plant
        applied over [t - h, t], when known; it replaces the TDE memory u(t-h)
        for this step (``ipid_only``: minus M_bar (dH + eps_f) of the previous
        step).  ``None``: the law's own memory (doc/equations.md §13).  ``samples``:
        periods h since the previous stepped sample (> 1 when samples were
        missed), used by the finite differences.
        """
        if u_prev is not None and not self._pid:
            self._commit_memory(u_prev, self._extra)
        ref = self.reference(t)
        self.ref = ref
        phi_d, phi_d1, phi_d2, th_d, th_d1, th_d2 = self.position_loop.step(ref, state, samples)
        xd = (ref[2], phi_d, th_d, ref[9])
        xd1 = (ref[5], phi_d1, th_d1, ref[10])
        xd2 = (ref[8], phi_d2, th_d2, ref[11])
        x = (state[2], state[3], state[4], state[5])
        v = (state[8], state[9], state[10], state[11])
        e = (xd[0] - x[0], xd[1] - x[1], xd[2] - x[2], xd[3] - x[3])
        ed = (xd1[0] - v[0], xd1[1] - v[1], xd1[2] - v[2], xd1[3] - v[3])
        self.x_d, self.x_d_dot, self.x_d_dd, self.e, self.e_dot = xd, xd1, xd2, e, ed
        a_est = self.accel.step(x, v, samples)
        zero = [0.0, 0.0, 0.0, 0.0]
        if self._pid:
            u_raw = self.pid.step(e, ed)
            u_raw[0] = (self._mg + u_raw[0]) / (math.cos(state[3]) * math.cos(state[4]))
            dh = eps = epsf = extra = zero
        else:
            if self._use_rbf or self._use_robust:
                p12, p22 = self._p12, self._p22
                epb = [p12 * e[0] + p22 * ed[0], p12 * e[1] + p22 * ed[1],
                       p12 * e[2] + p22 * ed[2], p12 * e[3] + p22 * ed[3]]
            dh = self.rbf.step(e, ed, epb) if self._use_rbf else zero
            if self._use_robust:
                epsf = self.robust.step(e, ed, epb)
                eps = self.robust.eps
                extra = [dh[0] + epsf[0], dh[1] + epsf[1], dh[2] + epsf[2], dh[3] + epsf[3]]
            else:
                eps = epsf = zero
                extra = dh
            u_raw = self.ipid.step(e, ed, xd2, a_est, extra)
        self.u_raw, self.dH, self.eps, self.eps_f = u_raw, dh, eps, epsf
        self._extra = extra
        u = self.u = self._sat.apply((u_raw[0], u_raw[1], u_raw[2], u_raw[3]))
        self._commit_memory(u, extra)
        self.k += 1
        p = self.params
        self.rotor_speeds = w = mix.inverse(self._mixer, u, p.physical_rotors, self._w_max)
        return w

    def _commit_memory(self, u: Sequence[float], extra: Sequence[float]) -> None:
        """TDE memory u(t-h) := the applied input ``u``, or only its I-PID part (``ipid_only``)."""
        if self._ipid_only and not self._pid:
            mb = self.ipid.m_bar
            self.ipid.commit([u[i] - mb[i] * extra[i] for i in range(4)])
        else:
            self.ipid.commit(u)

    def input_of(self, w: Sequence[float]) -> Vec4:
        """The input (U_z [N], U_phi, U_theta, U_psi [N·m]) rotor speeds ``w`` [rad/s] make,
        by this controller's own mixer model (Eq. 40): how it reads the plant's applied speeds."""
        return mix.forward(self._mixer, w)[:4]

    # -- logging helpers -------------------------------------------------
    @property
    def rho(self) -> list[float]:
        """Adaptive robust gain per axis."""
        return self.robust.rho

    @property
    def weights(self) -> list[list[float]]:
        """RBF weights W per axis."""
        return self.rbf.W
