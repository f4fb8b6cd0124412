"""Reference trajectories (Eq. 41 spiral, plus hover, step and figure-eight).

Every reference returns, for a time t [s], the 12-tuple::

    (x, y, z, x_dot, y_dot, z_dot, x_dd, y_dd, z_dd, psi, psi_dot, psi_dd)

in m, m/s, m/s², rad, rad/s, rad/s², with analytic derivatives (doc/equations.md §6).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

Ref = tuple[float, float, float, float, float, float, float, float, float, float, float, float]

TRAJECTORY_TYPES = ("spiral", "hover", "step", "figure_eight")


@dataclass(frozen=True)
class Spiral:
    """Eq. 41: x = (1 - e^(-a t)) R sin(w t), y = (1 - e^(-a t)) R cos(w t), z = z0 + c t, psi = psi_r.

    radius R [m], omega w [rad/s], decay a [1/s], climb_rate c [m/s], psi [rad].
    """

    radius: float = 1.0
    omega: float = 1.0
    decay: float = 0.5
    climb_rate: float = 0.1
    psi: float = 1.0
    center: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __call__(self, t: float) -> Ref:
        ex = math.exp(-self.decay * t)
        a = self.radius * (1.0 - ex)
        ad = self.radius * self.decay * ex
        add = -self.radius * self.decay * self.decay * ex
        w = self.omega
        s, c = math.sin(w * t), math.cos(w * t)
        cx, cy, cz = self.center
        return (
            cx + a * s,
            cy + a * c,
            cz + self.climb_rate * t,
            ad * s + a * w * c,
            ad * c - a * w * s,
            self.climb_rate,
            add * s + 2.0 * ad * w * c - a * w * w * s,
            add * c - 2.0 * ad * w * s - a * w * w * c,
            0.0,
            self.psi, 0.0, 0.0,
        )


@dataclass(frozen=True)
class Hover:
    """Hold a fixed point ``center`` [m] and yaw ``psi`` [rad]."""

    center: tuple[float, float, float] = (0.0, 0.0, 1.0)
    psi: float = 0.0

    def __call__(self, t: float) -> Ref:
        x, y, z = self.center
        return (x, y, z, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, self.psi, 0.0, 0.0)


@dataclass(frozen=True)
class Step:
    """Hover at ``center``/``psi`` and jump by ``step_size`` = (dx, dy, dz, dpsi) at ``step_time`` [s]."""

    center: tuple[float, float, float] = (0.0, 0.0, 0.0)
    psi: float = 0.0
    step_time: float = 1.0
    step_size: tuple[float, float, float, float] = (0.5, 0.5, 0.5, 0.5)

    def __call__(self, t: float) -> Ref:
        x, y, z = self.center
        p = self.psi
        if t >= self.step_time:
            dx, dy, dz, dp = self.step_size
            x, y, z, p = x + dx, y + dy, z + dz, p + dp
        return (x, y, z, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, p, 0.0, 0.0)


@dataclass(frozen=True)
class FigureEight:
    """Lemniscate: x = R sin(w t), y = (R/2) sin(2 w t), z = z0 + c t, psi fixed."""

    radius: float = 1.0
    omega: float = 1.0
    climb_rate: float = 0.0
    psi: float = 0.0
    center: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __call__(self, t: float) -> Ref:
        r, w = self.radius, self.omega
        s1, c1 = math.sin(w * t), math.cos(w * t)
        s2, c2 = math.sin(2 * w * t), math.cos(2 * w * t)
        cx, cy, cz = self.center
        return (
            cx + r * s1,
            cy + 0.5 * r * s2,
            cz + self.climb_rate * t,
            r * w * c1,
            r * w * c2,
            self.climb_rate,
            -r * w * w * s1,
            -2.0 * r * w * w * s2,
            0.0,
            self.psi, 0.0, 0.0,
        )


def make_reference(
    kind: str,
    *,
    radius: float = 1.0,
    omega: float = 1.0,
    decay: float = 0.5,
    climb_rate: float = 0.1,
    psi: float = 1.0,
    center: tuple[float, float, float] = (0.0, 0.0, 0.0),
    step_time: float = 1.0,
    step_size: tuple[float, float, float, float] = (0.5, 0.5, 0.5, 0.5),
):
    """Build a reference by name (``trajectory.type``); unused arguments are ignored."""
    center = tuple(float(v) for v in center)
    if kind == "spiral":
        return Spiral(radius, omega, decay, climb_rate, psi, center)
    if kind == "hover":
        return Hover(center, psi)
    if kind == "step":
        return Step(center, psi, step_time, tuple(float(v) for v in step_size))
    if kind == "figure_eight":
        return FigureEight(radius, omega, climb_rate, psi, center)
    raise ValueError(f"unknown trajectory type {kind!r}; expected one of {', '.join(TRAJECTORY_TYPES)}")
