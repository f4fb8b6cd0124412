"""Intelligent PID with time-delay estimation (Eqs. 8, 29, doc/equations.md §8).

Per axis::

    u(t) = u(t-h) + M_bar [X_d_dd - a_est + kP e + kI ∫e + kD e_dot + extra]

``u(t-h) - M_bar a_est`` is the time-delay estimate (TDE) of everything the
model does not know (gravity, coupling, disturbances).  ``extra`` carries the
RBF output and the robust term.  Gains are acceleration-level (inside the
bracket).  The memory ``u(t-h)`` is set by the caller after saturation
(:meth:`IPID.commit`).  Units: u is N on z, N·m on attitude; M_bar is kg on
z, kg·m² on attitude.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

from quad_rbf_ipid.laws.axes import per_axis, second_difference
from quad_rbf_ipid.laws.interface import PER_AXIS, param

ACCEL_ESTIMATES = ("velocity_difference", "position_second_difference")
_AX = PER_AXIS


@dataclass(frozen=True)
class IPIDParams:
    """The I-PID's parameters (ROS ``ipid.*``), Table 2 of the paper; declared once here."""

    kp: tuple[float, ...] = param((8.0, 8.0, 8.0, 8.0), f"I-PID proportional gain, {_AX} (Eq. 29)", unit="1/s²",
                                  lo=0.0, hi=1e6)
    ki: tuple[float, ...] = param((0.002, 0.002, 0.002, 0.002), f"I-PID integral gain, {_AX} (Eq. 29)",
                                  unit="1/s³", lo=0.0, hi=1e6)
    kd: tuple[float, ...] = param((1.6, 1.6, 1.6, 1.6), f"I-PID derivative gain, {_AX} (Eq. 29)", unit="1/s",
                                  lo=0.0, hi=1e6)
    m_bar: tuple[float, ...] = param((0.4, 0.002, 0.002, 0.004), f"TDE input gain M_bar, {_AX} (Eq. 29)",
                                     unit="kg on z, kg·m² on attitude", lo=1e-9, hi=100.0)



class AccelerationEstimator:
    """Acceleration produced by u(t-h), from measured samples (doc/equations.md §8, §13).

    ``velocity_difference``: (X_dot(t) - X_dot(t-h)) / h, 0 at k = 0.
    ``position_second_difference``: (X(t) - 2 X(t-h) + X(t-2h)) / h², 0 at k = 0, 1.
    """

    def __init__(self, n_axes: int = 4, method: str = "velocity_difference", h: float = 0.001) -> None:
        if method not in ACCEL_ESTIMATES:
            raise ValueError(f"unknown acceleration estimate {method!r}; expected one of {', '.join(ACCEL_ESTIMATES)}")
        self.n, self.method, self.h = n_axes, method, h
        self.reset()

    def reset(self) -> None:
        self.k = 0
        self._gap = 1                       # periods between the two previous samples
        self._v1 = [0.0] * self.n
        self._x1 = [0.0] * self.n
        self._x2 = [0.0] * self.n

    def step(self, x: Sequence[float], x_dot: Sequence[float], samples: int = 1) -> list[float]:
        """Feed the current values and rates of every axis; returns a_est per axis.

        ``samples``: periods h since the previous sample (1 normally; more when
        a realtime controller missed samples), so the difference spans the
        real interval.
        """
        k, n, h = self.k, self.n, self.h
        if self.method == "velocity_difference":
            d = h * samples
            a = [0.0] * n if k == 0 else [(x_dot[i] - self._v1[i]) / d for i in range(n)]
        elif k < 2:
            a = [0.0] * n
        elif samples == 1 and self._gap == 1:
            hh = h * h
            a = [(x[i] - 2.0 * self._x1[i] + self._x2[i]) / hh for i in range(n)]
        else:                               # missed samples: non-uniform grid
            x1, x2, d2, d1 = self._x1, self._x2, h * samples, h * self._gap
            a = [second_difference(x[i], x1[i], x2[i], d2, d1) for i in range(n)]
        self._gap = samples
        self._v1 = list(x_dot)
        self._x2, self._x1 = self._x1, list(x)
        self.k = k + 1
        return a


class IPID:
    """Eq. 29 on every axis; ``step()`` then ``commit()`` once per sample."""

    def __init__(self, params: IPIDParams | None = None, n_axes: int = 4, h: float = 0.001) -> None:
        self.n, self.h = n_axes, h
        self.configure(params or IPIDParams())
        self.reset()

    def configure(self, params: IPIDParams) -> None:
        """Set gains and M_bar (a field may be a scalar for every axis); integrals and memory are kept."""
        n = self.n
        self.params = params
        self.kp, self.ki, self.kd = per_axis(params.kp, n), per_axis(params.ki, n), per_axis(params.kd, n)
        self.m_bar = per_axis(params.m_bar, n)

    def reset(self) -> None:
        self.integral = [0.0] * self.n       # ∫e dt (rectangle, current sample included)
        self.u_prev = [0.0] * self.n         # u(t-h), the TDE memory
        self.u = [0.0] * self.n              # unsaturated output of the last step

    def step(
        self,
        e: Sequence[float],
        e_dot: Sequence[float],
        xd_dd: Sequence[float],
        a_est: Sequence[float],
        extra: Sequence[float],
    ) -> list[float]:
        """Unsaturated u per axis for this sample (``extra`` = dH + eps_f)."""
        h = self.h
        ig = self.integral
        u = []
        for i in range(self.n):
            ig[i] += e[i] * h
            u.append(
                self.u_prev[i]
                + self.m_bar[i]
                * (xd_dd[i] - a_est[i] + self.kp[i] * e[i] + self.ki[i] * ig[i] + self.kd[i] * e_dot[i] + extra[i])
            )
        self.u = u
        return u

    def commit(self, u_memory: Sequence[float]) -> None:
        """Store u(t-h) for the next step (normally the applied, saturated input)."""
        self.u_prev = list(u_memory)
