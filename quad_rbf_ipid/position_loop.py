"""Outer position loop (Eqs. 43–44, doc/equations.md §7).

Turns the position reference into desired roll and pitch::

    x_e = x_r_dd + kp (x_r - x) + kd (x_r_dot - x_dot)       (same for y_e, z_e)  [m/s²]
    a_z = max(z_e + g, min_thrust_ratio * g)                  (guard)
    v_e = sqrt(x_e² + y_e² + a_z²)
    phi_d   = (x_e sin psi - y_e cos psi) / v_e               [rad]
    theta_d = (x_e cos psi + y_e sin psi) / a_z               [rad]

psi is the measured yaw.  The derivatives of phi_d and theta_d are backward
differences: the first is 0 at k = 0, the second 0 at k = 0 and k = 1.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from quad_rbf_ipid.laws.axes import second_difference


@dataclass
class PositionLoop:
    """Eqs. 43–44 with backward-difference derivatives of (phi_d, theta_d)."""

    kp: float = 9.0                  # 1/s²
    kd: float = 6.0                  # 1/s
    g: float = 9.81                  # m/s²
    min_thrust_ratio: float = 0.2    # guard on z_e + g, fraction of g
    h: float = 0.001                 # s

    def __post_init__(self) -> None:
        self.reset()

    def reset(self) -> None:
        """Forget the derivative history (next step is k = 0)."""
        self._n = 0
        self._gap = 1                      # periods h between the last two samples
        self._phi1 = self._phi2 = 0.0      # phi_d at k-1, k-2
        self._theta1 = self._theta2 = 0.0

    def step(self, ref: tuple[float, ...], state: tuple[float, ...],
             samples: int = 1) -> tuple[float, float, float, float, float, float]:
        """Return ``(phi_d, phi_d_dot, phi_d_dd, theta_d, theta_d_dot, theta_d_dd)`` for one sample.

        ``samples``: periods h since the previous call (1 normally; more when a
        realtime controller missed samples), so the differences span the real
        interval.
        """
        kp, kd = self.kp, self.kd
        xe = ref[6] + kp * (ref[0] - state[0]) + kd * (ref[3] - state[6])
        ye = ref[7] + kp * (ref[1] - state[1]) + kd * (ref[4] - state[7])
        ze = ref[8] + kp * (ref[2] - state[2]) + kd * (ref[5] - state[8])
        az = ze + self.g
        floor = self.min_thrust_ratio * self.g
        if az < floor:
            az = floor
        ve = math.sqrt(xe * xe + ye * ye + az * az)
        psi = state[5]
        sp, cp = math.sin(psi), math.cos(psi)
        phi = (xe * sp - ye * cp) / ve
        theta = (xe * cp + ye * sp) / az
        n = self._n
        h = self.h
        g1 = self._gap                      # periods between the two previous samples
        if n == 0:
            phid = phidd = thd = thdd = 0.0
        elif samples == 1 and g1 == 1:      # uniform samples: doc/equations.md §7's backward differences
            phid = (phi - self._phi1) / h
            thd = (theta - self._theta1) / h
            if n == 1:
                phidd = thdd = 0.0
            else:
                hh = h * h
                phidd = (phi - 2.0 * self._phi1 + self._phi2) / hh
                thdd = (theta - 2.0 * self._theta1 + self._theta2) / hh
        else:                               # missed samples: the same differences on a non-uniform grid
            d2, d1 = samples * h, g1 * h
            phid = (phi - self._phi1) / d2
            thd = (theta - self._theta1) / d2
            if n == 1:
                phidd = thdd = 0.0
            else:
                phidd = second_difference(phi, self._phi1, self._phi2, d2, d1)
                thdd = second_difference(theta, self._theta1, self._theta2, d2, d1)
        self._gap = samples
        self._phi2, self._phi1 = self._phi1, phi
        self._theta2, self._theta1 = self._theta1, theta
        self._n = n + 1
        return (phi, phid, phidd, theta, thd, thdd)
