"""Template of a control law for the quad_rbf_ipid rig (copy this file; doc/laws.md).

In the spirit of RotorPy's ``*_template.py``: every piece a law needs, each
explained, and a law that runs as it is (a PD on every axis with the hover
thrust on z).  Try it without installing anything::

    quadsil sim --controller quad_rbf_ipid.laws.law_template:TemplateLaw

To make it a registered law of your own package, add to its pyproject.toml::

    [project.entry-points."quad_rbf_ipid.laws"]
    my_law = "my_package.my_law:MyLaw"

(examples/quad_law_example is such a package).  Rules of the project: the
law is pure (no ROS imports, numbers in and out), units are in the names or
the docstrings, and equations cite their source.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

from quad_rbf_ipid.laws.interface import Law, Rig, Signal, param

_AX = "per axis (z, phi, theta, psi)"


# 1. Parameters: one frozen dataclass, one `param(...)` per parameter.  From it the rig derives the
#    ROS parameters `template.kp`, ... (descriptor, range, read-only flag), the profile keys
#    (controller: ros__parameters: template: kp: [...]), their validation, live `ros2 param set`
#    with rejection and reason, and the names a `quadsil tune` search space may use.
@dataclass(frozen=True)
class TemplateParams:
    kp: tuple = param((9.0, 100.0, 100.0, 40.0), f"proportional gain, {_AX}", unit="1/s²", lo=0.0, hi=1e5)
    kd: tuple = param((6.0, 20.0, 20.0, 12.0), f"derivative gain, {_AX}", unit="1/s", lo=0.0, hi=1e4)
    # live=False: read-only on the node (a change needs a restart); use it for what matters at reset only
    feed_forward: bool = param(True, "add the reference's second derivative x_d_dd", live=False)

    def __post_init__(self) -> None:
        # cross-field rules: a ValueError here refuses the profile / rejects the live set, with this text
        if any(k < 0.0 for k in self.kp + self.kd):
            raise ValueError("gains must be non-negative")


class TemplateLaw(Law):
    """PD with hover feed-forward: U_i = M_bar_i (x_d_dd + kp e + kd e_dot), U_z + m g on z."""

    # 2. The parameter prefix (an identifier) and a one-line description.
    name = "template"
    description = "template law: PD on every axis with hover feed-forward"
    Params = TemplateParams
    # 3. Internal signals: published on controller/internals (labels acc_cmd_z ... acc_cmd_psi), kept in
    #    the headless series (series["acc_cmd"], N x 4), the bag and the plant's sample log.
    #    Signal(name, unit, description, columns=M) declares a 4 x M matrix (labels acc_cmd_z_0 ...).
    SIGNALS = (Signal("acc_cmd", "m/s² (z), rad/s² (attitude)", "commanded acceleration"),)
    # 4. KERNEL_STEP stays None: headless runs of this law take the pure-Python reference loop.

    def __init__(self, params: TemplateParams, rig: Rig) -> None:
        # `rig` tells the nominal model every law shares: h [s], gravity [m/s²], mass [kg] (model.mass),
        # m_bar (model.m_bar: kg on z, kg m² on attitude), the saturation bounds.
        self.configure(params, rig)
        self.reset()

    def configure(self, params: TemplateParams, rig: Rig) -> None:
        """Live change between two steps: take the new values, keep the state."""
        self.params, self.rig = params, rig

    def reset(self) -> None:
        """Back to k = 0 (a new run, or the node resetting after the stamps went back)."""
        self.acc_cmd = [0.0, 0.0, 0.0, 0.0]

    def step(self, t: float, state: Sequence[float], x_d: Sequence[float], x_d_dot: Sequence[float],
             x_d_dd: Sequence[float], e: Sequence[float], e_dot: Sequence[float], u_prev: Sequence[float],
             samples: int) -> list[float]:
        """One sample.

        t [s]; state: x y z [m], phi theta psi [rad], then their rates; x_d, x_d_dot, x_d_dd: targets of
        (z, phi, theta, psi) from the rig's reference and position loop; e = x_d - x, e_dot likewise;
        u_prev: (U_z [N], U_phi, U_theta, U_psi [N·m]) applied over [t - h, t]; samples: periods since
        the previous sample.  Returns the unsaturated U; the rig saturates and mixes it.
        """
        p, mb = self.params, self.rig.m_bar
        ff = x_d_dd if p.feed_forward else (0.0, 0.0, 0.0, 0.0)
        acc = [ff[i] + p.kp[i] * e[i] + p.kd[i] * e_dot[i] for i in range(4)]
        self.acc_cmd = acc
        u = [mb[i] * acc[i] for i in range(4)]
        m, g = self.rig.mass, self.rig.gravity
        u[0] = m * (g + acc[0]) / (math.cos(state[3]) * math.cos(state[4]))
        return u
