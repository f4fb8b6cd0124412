"""``pd_hover``: a model-based PD law with hover feed-forward, the smallest useful law.

Per axis (z, phi, theta, psi), with the rig's nominal input gain M_bar (``model.m_bar``)::

    U_i = M_bar_i (x_d_dd + kp_i e + kd_i e_dot)          (+ m g / (cos phi cos theta) on z)

Gains are acceleration-level (kp [1/s²], kd [1/s]).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from quad_rbf_ipid.laws.interface import Law, Signal, param

_AX = "per axis (z, phi, theta, psi)"


@dataclass(frozen=True)
class PDHoverParams:
    kp: tuple = param((9.0, 100.0, 100.0, 40.0), f"proportional gain, {_AX}", unit="1/s²", lo=0.0, hi=1e5)
    kd: tuple = param((6.0, 20.0, 20.0, 12.0), f"derivative gain, {_AX}", unit="1/s", lo=0.0, hi=1e4)
    hover: bool = param(True, "add the hover thrust m g on z", live=False)


class PDHover(Law):
    name = "pd_hover"
    description = "PD with hover feed-forward (example law outside the package)"
    Params = PDHoverParams
    SIGNALS = (Signal("acc_cmd", "m/s² (z), rad/s² (attitude)", "commanded acceleration"),)

    def __init__(self, params, rig):
        self.configure(params, rig)
        self.reset()

    def configure(self, params, rig):
        self.params, self.rig = params, rig

    def reset(self):
        self.acc_cmd = [0.0] * 4

    def step(self, t, state, x_d, x_d_dot, x_d_dd, e, e_dot, u_prev, samples):
        p, mb = self.params, self.rig.m_bar
        acc = [x_d_dd[i] + p.kp[i] * e[i] + p.kd[i] * e_dot[i] for i in range(4)]
        self.acc_cmd = acc
        u = [mb[i] * acc[i] for i in range(4)]
        if p.hover:
            u[0] = (self.rig.mass * self.rig.gravity + self.rig.mass * acc[0]) / (math.cos(state[3]) * math.cos(state[4]))
        return u
