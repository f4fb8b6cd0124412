"""Layering rules: the controller side never imports the simulator; laws and models are ROS-free."""

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
ROS_MODULES = ("rclpy", "nav_msgs", "sensor_msgs", "std_msgs", "geometry_msgs", "rosgraph_msgs", "rcl_interfaces")
PURE = [
    "quad_rbf_ipid/laws", "quad_rbf_ipid/mixer.py", "quad_rbf_ipid/trajectory.py",
    "quad_rbf_ipid/position_loop.py", "quad_rbf_ipid/metrics.py", "quad_rbf_ipid/profile.py",
    "sim_node/plant/dynamics.py", "sim_node/plant/disturbances.py", "sim_node/plant/integrator.py", "sim_node/experiments/runner.py",
]


def imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(), str(path))
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            out.add(node.module)
    return out


def files(rel: str) -> list[Path]:
    p = ROOT / rel
    return sorted(p.rglob("*.py")) if p.is_dir() else [p]


@pytest.mark.parametrize("path", files("quad_rbf_ipid"), ids=lambda p: str(p.relative_to(ROOT)))
def test_controller_side_never_imports_sim_node(path):
    assert not any(m == "sim_node" or m.startswith("sim_node.") for m in imports(path))


@pytest.mark.parametrize("path", [f for rel in PURE for f in files(rel)], ids=lambda p: str(p.relative_to(ROOT)))
def test_laws_and_models_have_no_ros_imports(path):
    bad = [m for m in imports(path) if m.split(".")[0] in ROS_MODULES]
    assert not bad, bad
