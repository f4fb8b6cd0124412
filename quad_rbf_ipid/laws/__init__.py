"""Pure control laws (no ROS): PID, I-PID with TDE, RBF network, adaptive
robust term, reverse saturation filter, the peer baselines (ADRC, PX4-style
cascade), the law interface and registry, and the composed controller (the rig)."""

from quad_rbf_ipid.laws.controller import VARIANTS, Controller, ControllerParams
from quad_rbf_ipid.laws.interface import Law, Rig, Signal, param

__all__ = ["VARIANTS", "Controller", "ControllerParams", "Law", "Rig", "Signal", "param"]
