"""Pure control laws (no ROS): PID, I-PID with TDE, RBF network, adaptive
robust term, reverse saturation filter, and the composed controller."""

from quad_rbf_ipid.laws.controller import VARIANTS, Controller, ControllerParams

__all__ = ["VARIANTS", "Controller", "ControllerParams"]
