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

from typing import Sequence

from quad_rbf_ipid.laws.axes import per_axis, second_difference

ACCEL_ESTIMATES = ("velocity_difference", "position_second_difference")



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

    def __init__(
        self,
        n_axes: int = 4,
        kp: Sequence[float] | float = 8.0,
        ki: Sequence[float] | float = 0.002,
        kd: Sequence[float] | float = 1.6,
        m_bar: Sequence[float] | float = 0.02,
        h: float = 0.001,
    ) -> None:
        self.n, self.h = n_axes, h
        self.configure(kp, ki, kd, m_bar)
        self.reset()

    def configure(self, kp, ki, kd, m_bar) -> None:
        """Set gains and M_bar; integrals and memory are kept."""
        n = self.n
        self.kp, self.ki, self.kd = per_axis(kp, n), per_axis(ki, n), per_axis(kd, n)
        self.m_bar = per_axis(m_bar, n)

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
