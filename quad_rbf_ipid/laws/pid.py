"""PID baseline (doc/equations.md §12; not specified in the paper).

Per axis::

    U_i = kP e + kI ∫e + kD e_dot         (force [N] on z, torque [N·m] on attitude)

with the gains used directly as force/torque gains; the composed controller
adds the hover feed-forward on z: U_z = (m g + PID_z) / (cos phi cos theta).
"""

from __future__ import annotations

from typing import Sequence

from quad_rbf_ipid.laws.axes import per_axis



class PID:
    """Independent PID per axis (rectangle integral, current sample included)."""

    def __init__(self, n_axes: int = 4, kp=8.0, ki=0.002, kd=1.6, h: float = 0.001) -> None:
        self.n, self.h = n_axes, h
        self.configure(kp, ki, kd)
        self.reset()

    def configure(self, kp, ki, kd) -> None:
        """Set gains; integrals are kept."""
        n = self.n
        self.kp, self.ki, self.kd = per_axis(kp, n), per_axis(ki, n), per_axis(kd, n)

    def reset(self) -> None:
        self.integral = [0.0] * self.n
        self.u = [0.0] * self.n

    def step(self, e: Sequence[float], e_dot: Sequence[float]) -> list[float]:
        """PID output per axis for this sample."""
        h = self.h
        ig = self.integral
        u = []
        for i in range(self.n):
            ig[i] += e[i] * h
            u.append(self.kp[i] * e[i] + self.ki[i] * ig[i] + self.kd[i] * e_dot[i])
        self.u = u
        return u
