"""External disturbances of the paper's scenario (Eq. 42, doc/equations.md §4).

Each of the six axes gets::

    D_i(t, v_i) = scale * (-k_drag v_i + A_i sin(f_i t + p_i) + c_i)

with the Eq. 42 amplitudes A, frequencies f [rad/s], offsets c and zero
phases p by default.  They are accelerations (m/s² on x, y, z; rad/s² on
phi, theta, psi) added after the division by mass or inertia; with
``attitude_as_torque`` the three attitude terms are torques [N·m] instead
(the printed form of Eq. 5), divided by the inertia in the dynamics.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

AXES6 = ("x", "y", "z", "phi", "theta", "psi")


@dataclass(frozen=True)
class DisturbanceParams:
    """Eq. 42 coefficients, one entry per axis in AXES6 order."""

    amplitude: tuple[float, ...] = (2.0, 4.0, 3.0, 3.0, 3.0, 3.0)
    frequency: tuple[float, ...] = (1.5, 2.0, 3.0, 2.0, 3.0, 1.5)   # rad/s
    phase: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)       # rad
    offset: tuple[float, ...] = (0.8, 0.7, 1.5, 0.9, 0.7, 0.8)
    k_drag: float = 0.9                                              # 1/s
    scale: float = 1.0                                               # 0 = off
    attitude_as_torque: bool = False


@dataclass
class Disturbance:
    """Evaluates Eq. 42 at a time and a velocity (called in every RK4 stage)."""

    params: DisturbanceParams = field(default_factory=DisturbanceParams)

    def __post_init__(self) -> None:
        p = self.params
        s = p.scale
        # Pre-scaled coefficient tuples: (A, f, phase, c) per axis.
        self._terms = tuple(
            (s * p.amplitude[i], p.frequency[i], p.phase[i], s * p.offset[i]) for i in range(6)
        )
        self._drag = s * p.k_drag
        self.enabled = s != 0.0

    def __call__(self, t: float, v: tuple[float, ...]) -> tuple[float, ...]:
        """Disturbances for time ``t`` [s] and the six velocities ``v``."""
        if not self.enabled:
            return (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        kd = self._drag
        sin = math.sin
        return tuple(
            -kd * v[i] + a * sin(f * t + ph) + c for i, (a, f, ph, c) in enumerate(self._terms)
        )
