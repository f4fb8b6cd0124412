"""Layering rules: the controller side never imports the simulator; laws and models are ROS-free;
the rooms of ``sim_node`` import only downwards (plant < experiments < bag < rig < commands, cli)."""

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
ROS_MODULES = ("rclpy", "nav_msgs", "sensor_msgs", "std_msgs", "geometry_msgs", "rosgraph_msgs", "rcl_interfaces")
PURE = [
    "quad_rbf_ipid/laws", "quad_rbf_ipid/mixer.py", "quad_rbf_ipid/trajectory.py",
    "quad_rbf_ipid/position_loop.py", "quad_rbf_ipid/metrics.py", "quad_rbf_ipid/profile.py",
    "quad_rbf_ipid/convergence.py", "sim_node/plant", "sim_node/experiments", "sim_node/rig/faults.py",
    "sim_node/bag/through_law.py",
]
#: room -> the sim_node rooms its modules may import (each README.md says the same in words)
ROOMS = {
    "plant": {"plant"},
    "experiments": {"plant", "experiments"},
    "bag": {"plant", "experiments", "bag"},
    "rig": {"plant", "experiments", "bag", "rig"},
    "commands": {"plant", "experiments", "bag", "rig", "commands", "cli"},
    "cli": {"plant", "experiments", "bag", "rig", "commands", "cli"},
}
#: (importing file, imported module) pairs allowed against the direction, and why
EXCEPTIONS = {
    # the `replay` executable and `quadsil replay` share one parser, whose numbers are checked
    # like every other quadsil option
    ("sim_node/bag/replay.py", "sim_node.commands.common"),
}


def imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(), str(path))
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            out.add(node.module)
            if node.module == "sim_node":       # from sim_node import room
                out |= {f"sim_node.{a.name}" for a in node.names}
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


def room(path: Path) -> str:
    """The room of a file under sim_node/ (``cli`` for sim_node/cli.py)."""
    parts = path.relative_to(ROOT / "sim_node").parts
    return parts[0] if len(parts) > 1 else Path(parts[0]).stem


ROOM_FILES = [f for f in files("sim_node") if f.parent != ROOT / "sim_node" or f.name != "__init__.py"]


@pytest.mark.parametrize("path", ROOM_FILES, ids=lambda p: str(p.relative_to(ROOT)))
def test_sim_node_rooms_import_only_downwards(path):
    here = room(path)
    rel = str(path.relative_to(ROOT))
    bad = []
    for m in imports(path):
        parts = m.split(".")
        if parts[0] != "sim_node" or len(parts) == 1:
            continue
        target = parts[1]
        assert target in ROOMS, f"{m}: sim_node has no room {target!r} (rooms: {', '.join(ROOMS)})"
        if target not in ROOMS[here] and (rel, ".".join(parts[:3])) not in EXCEPTIONS:
            bad.append(m)
    assert not bad, f"{rel} (room {here}) may import only {sorted(ROOMS[here])}, not {bad}"


def test_every_room_says_what_lives_there():
    for name in ROOMS:
        if name != "cli":
            text = (ROOT / "sim_node" / name / "README.md").read_text()
            assert "May import" in text, name
