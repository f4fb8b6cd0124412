"""Template for a reference trajectory of your own: copy this file, rename, fill in (doc/laws.md).

A trajectory is a frozen dataclass.  Its fields are taken, by name, from the shared
``trajectory.*`` parameters (radius, omega, decay, climb_rate, psi, center, step_time,
step_size; ``quad_rbf_ipid.trajectory.SHARED_PARAMETERS``), so it needs no parameter
declarations of its own and ``ros2 param set /controller trajectory.radius 2.0`` works as for
the built-in ones.  Select it with ``trajectory.type: my_package.my_module:Circle`` (profile,
``-p trajectory.type:=...``), or register it in your package's pyproject.toml::

    [project.entry-points."quad_rbf_ipid.trajectories"]
    circle = "my_package.my_module:Circle"

and say ``trajectory.type: circle``.  Headless runs of a trajectory without ``KERNEL_CODE`` take
the pure-Python reference path (said once); the nodes always run the class itself.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

from quad_rbf_ipid.trajectory import Ref


@dataclass(frozen=True)
class Circle:
    """A horizontal circle: x = cx + R sin(w t), y = cy + R cos(w t), z = cz, psi fixed.

    radius R [m], omega w [rad/s], center (cx, cy, cz) [m], psi [rad].
    """

    name: ClassVar[str] = "circle"

    radius: float = 1.0
    omega: float = 1.0
    psi: float = 0.0
    center: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __call__(self, t: float) -> Ref:
        """(x, y, z, x_dot, y_dot, z_dot, x_dd, y_dd, z_dd, psi, psi_dot, psi_dd) at ``t`` [s]: analytic."""
        r, w = self.radius, self.omega
        s, c = math.sin(w * t), math.cos(w * t)
        cx, cy, cz = self.center
        return (cx + r * s, cy + r * c, cz,
                r * w * c, -r * w * s, 0.0,
                -r * w * w * s, -r * w * w * c, 0.0,
                self.psi, 0.0, 0.0)
