"""PID baseline (doc/equations.md §12; not specified in the paper).

Per axis::

    U_i = kP e + kI ∫e + kD e_dot         (force [N] on z, torque [N·m] on attitude)

with the gains used directly as force/torque gains; the composed controller
adds the hover feed-forward on z: U_z = (m g + PID_z) / (cos phi cos theta).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

from quad_rbf_ipid.laws.axes import per_axis
from quad_rbf_ipid.laws.interface import PER_AXIS, param

_AX = PER_AXIS


@dataclass(frozen=True)
class PIDParams:
    """The PID baseline's gains (ROS ``pid.*``; doc/equations.md §12: Table 2's values used as force/torque
    gains); declared once here."""

    kp: tuple[float, ...] = param((8.0, 8.0, 8.0, 8.0), f"PID baseline proportional gain, {_AX}",
                                  unit="N/m on z, N·m/rad on attitude", lo=0.0, hi=1e6)
    ki: tuple[float, ...] = param((0.002, 0.002, 0.002, 0.002), f"PID baseline integral gain, {_AX}",
                                  unit="N/(m·s) on z, N·m/(rad·s) on attitude", lo=0.0, hi=1e6)
    kd: tuple[float, ...] = param((1.6, 1.6, 1.6, 1.6), f"PID baseline derivative gain, {_AX}",
                                  unit="N·s/m on z, N·m·s/rad on attitude", lo=0.0, hi=1e6)


class PID:
    """Independent PID per axis (rectangle integral, current sample included)."""

    def __init__(self, params: PIDParams | None = None, n_axes: int = 4, h: float = 0.001) -> None:
        self.n, self.h = n_axes, h
        self.configure(params or PIDParams())
        self.reset()

    def configure(self, params: PIDParams) -> None:
        """Set gains (a field may be a scalar for every axis); integrals are kept."""
        n = self.n
        self.params = params
        self.kp, self.ki, self.kd = per_axis(params.kp, n), per_axis(params.ki, n), per_axis(params.kd, n)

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
