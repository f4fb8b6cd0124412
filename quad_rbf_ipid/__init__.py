"""quad_rbf_ipid: model-free RBF-network intelligent-PID quadrotor control.

Controller side of the package (deployable without the simulator): control
laws, the position loop, references, the mixer, profiles, message
conversions, metrics and the ROS 2 controller node.  Nothing here imports
``sim_node``.

Reference: S.-J. Kim, J.-H. Suh, "Model-Free RBF Neural Network
Intelligent-PID Control Applying Adaptive Robust Term for Quadrotor System",
Drones 2024, 8(5), 179.  Equation numbers in docstrings refer to that paper;
``doc/equations.md §n`` to the sections of the repository's resolved equations.
"""

__version__ = "0.1.0"

#: Controlled axes of the attitude-level controller, in order (X in doc/equations.md §1).
CONTROL_AXES: tuple[str, ...] = ("z", "phi", "theta", "psi")
#: Axes reported by the metrics (doc/equations.md §15).
METRIC_AXES: tuple[str, ...] = ("x", "y", "z", "phi", "theta", "psi")
#: Names of the 12 state entries (doc/equations.md §2).
STATE_NAMES: tuple[str, ...] = (
    "x", "y", "z", "phi", "theta", "psi",
    "x_dot", "y_dot", "z_dot", "phi_dot", "theta_dot", "psi_dot",
)
