"""Linear active disturbance rejection control (LADRC) per axis: a peer baseline of I-PID/TDE.

Sources: Z. Gao, "Scaling and bandwidth-parameterization based controller
tuning", Proc. American Control Conference 2003, pp. 4989–4996 (the linear
ESO and the bandwidth parameterisation used here); J. Han, "From PID to
active disturbance rejection control", IEEE Trans. Ind. Electron. 56(3),
2009, pp. 900–906 (ADRC: the total disturbance as an extended state).

Each controlled axis y in (z, phi, theta, psi) is taken as
``y_dd = f + b0 u`` with everything unknown (gravity, coupling, the Eq. 42
disturbances, the b0 error) lumped in the total disturbance f.  The
third-order linear extended state observer of Gao 2003 estimates
(z1, z2, z3) ≈ (y, y_dot, f)::

    z1_dot = z2 + beta1 (y - z1)
    z2_dot = z3 + beta2 (y - z1) + b0 u
    z3_dot =      beta3 (y - z1)        beta = (3 w_o, 3 w_o², w_o³)

and the control law cancels f and applies a PD on the estimated state
(Gao 2003's PD on the estimated state, with the reference's second derivative fed
forward)::

    u0 = y_r_dd + kp (y_r - z1) + kd (y_r_dot - z2)     kp = w_c², kd = 2 w_c
    u  = (u0 - z3) / b0

so the nominal closed loop has both poles at -w_c and the observer all three
at -w_o.  ``b0 = b0_scale / M_bar`` per axis, from the same nominal input gain
the I-PID uses as M_bar in the ``paper`` profile (``model.m_bar`` = ``ipid.m_bar``
there: 0.8 x the nominal mass/inertia): the one model guess every law shares.

Discretisation (control period h, the applied input u(t-h) held over
[t - h, t]): explicit Euler prediction over the last period with u(t-h), then
a correction with the current measurement y(t) (a "current" estimator; cf.
Miklosovic, Radke & Gao, "Discrete implementation and generalization of the
extended state observer", ACC 2006)::

    zp = z(t-h) + h dt [z2, z3 + b0 u(t-h), 0]                     (prediction)
    z(t) = zp + h dt [beta1, beta2, beta3] (y(t) - zp1)            (correction)

with dt = ``samples`` periods.  Stable for w_o h dt well below 1 (w_o = 100
rad/s, h = 1 ms: 0.1).  At k = 0 the observer starts at the measured y, y_dot
and f = -g on z (a vehicle released in hover), 0 on attitude (no peaking).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

from quad_rbf_ipid.laws.interface import Law, Rig, Signal, param

Vec4 = tuple[float, float, float, float]
_AX = "per axis (z, phi, theta, psi)"


@dataclass(frozen=True)
class ADRCParams:
    """Bandwidth parameterisation (Gao 2003): two bandwidths and the input-gain scale per axis."""

    omega_c: Vec4 = param((4.0, 12.0, 12.0, 8.0), f"controller bandwidth w_c (kp = w_c², kd = 2 w_c), {_AX}",
                          unit="rad/s", lo=0.0, hi=1e4, lo_open=True)
    omega_o: Vec4 = param((40.0, 120.0, 120.0, 80.0), f"observer bandwidth w_o (ESO poles at -w_o), {_AX}",
                          unit="rad/s", lo=0.0, hi=1e4, lo_open=True)
    b0_scale: Vec4 = param((1.0, 1.0, 1.0, 1.0), f"b0 = b0_scale / M_bar (M_bar = model.m_bar), {_AX}",
                           unit="-", lo=1e-3, hi=1e3)
    hover_init: bool = param(True, "start the z observer's disturbance estimate at -g (released in hover); "
                             "false: at 0", live=False)

    def __post_init__(self) -> None:
        for i, (wc, wo) in enumerate(zip(self.omega_c, self.omega_o)):
            if wo < wc:
                raise ValueError(f"omega_o must be at least omega_c on every axis (axis {i}: "
                                 f"omega_o {wo:g} < omega_c {wc:g} rad/s); Gao 2003 suggests 3-10 x")


class ADRC(Law):
    """Linear ADRC on z, phi, theta, psi (see the module docstring)."""

    name = "adrc"
    description = "linear ADRC per axis: ESO + PD on the estimated state (Gao 2003, Han 2009)"
    Params = ADRCParams
    KERNEL_STEP = "adrc"            # the compiled kernel's _adrc_step performs this step's operations
    SIGNALS = (
        Signal("eso_y", "m (z), rad (attitude)", "ESO estimate z1 of the axis' value"),
        Signal("eso_v", "m/s (z), rad/s (attitude)", "ESO estimate z2 of the axis' rate"),
        Signal("eso_f", "m/s² (z), rad/s² (attitude)", "ESO estimate z3 of the total disturbance f"),
    )

    def __init__(self, params: ADRCParams, rig: Rig) -> None:
        self.configure(params, rig)
        self.reset()

    def configure(self, params: ADRCParams, rig: Rig) -> None:
        self.params, self.rig = params, rig
        self.h = rig.h
        wc, wo = params.omega_c, params.omega_o
        self.kp = [w * w for w in wc]
        self.kd = [2.0 * w for w in wc]
        self.beta = [(3.0 * w, 3.0 * w * w, w * w * w) for w in wo]
        self.b0 = [s / m for s, m in zip(params.b0_scale, rig.m_bar)]
        self.gravity = rig.gravity

    def reset(self) -> None:
        self.k = 0
        self.eso_y = [0.0] * 4
        self.eso_v = [0.0] * 4
        self.eso_f = [0.0] * 4

    def step(self, t: float, state: Sequence[float], x_d: Sequence[float], x_d_dot: Sequence[float],
             x_d_dd: Sequence[float], e: Sequence[float], e_dot: Sequence[float], u_prev: Sequence[float],
             samples: int) -> list[float]:
        y = (state[2], state[3], state[4], state[5])
        z1, z2, z3 = self.eso_y, self.eso_v, self.eso_f
        if self.k == 0:
            z1[:] = y
            z2[:] = (state[8], state[9], state[10], state[11])
            z3[:] = [(-self.gravity if self.params.hover_init else 0.0), 0.0, 0.0, 0.0]
        else:
            d = self.h * samples
            for i in range(4):
                b1, b2, b3 = self.beta[i]
                p1 = z1[i] + d * z2[i]                                  # prediction over [t-h, t]
                p2 = z2[i] + d * (z3[i] + self.b0[i] * u_prev[i])
                p3 = z3[i]
                eo = y[i] - p1                                          # correction with y(t)
                z1[i], z2[i], z3[i] = p1 + d * b1 * eo, p2 + d * b2 * eo, p3 + d * b3 * eo
        self.k += 1
        u = []
        for i in range(4):
            u0 = x_d_dd[i] + self.kp[i] * (x_d[i] - z1[i]) + self.kd[i] * (x_d_dot[i] - z2[i])
            u.append((u0 - z3[i]) / self.b0[i])
        return u
