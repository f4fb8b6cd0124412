"""Isolation of output paths: nothing a node is told to write may leave the run directory."""

import subprocess
import sys
from pathlib import Path

import pytest

from conftest import make_ros_env, next_domain_id
from sim_node.bag.paths import check_inside

REPO = Path(__file__).resolve().parents[1]


def test_check_inside(tmp_path):
    run = tmp_path / "run"
    run.mkdir()
    assert check_inside(run / "bag", run) == run / "bag"
    assert check_inside(tmp_path / "elsewhere", "") == tmp_path / "elsewhere"     # unrestricted
    for bad in (tmp_path / "other", run / ".." / "escape", Path("/etc/passwd")):
        with pytest.raises(ValueError, match="outside the run directory"):
            check_inside(bad, run)
    (run / "link").symlink_to(tmp_path)
    with pytest.raises(ValueError, match="outside"):
        check_inside(run / "link" / "x", run)


@pytest.mark.dds
@pytest.mark.timeout(120)
@pytest.mark.parametrize("module, args", [
    ("sim_node.rig.plant_node", ["-p", "summary_path:={out}/../escape.json"]),
    ("sim_node.bag.recorder", ["-p", "output_dir:={out}/../escape_bag"]),
])
def test_nodes_refuse_output_paths_outside_run_dir(tmp_path, module, args):
    run = tmp_path / "run"
    run.mkdir()
    argv = [a.replace("{out}", str(run)) for a in args]
    env = make_ros_env(next_domain_id(90, 99))
    p = subprocess.run([sys.executable, "-m", module, "--ros-args", "-p", f"run_dir:={run}", *argv],
                       env=env, capture_output=True, text=True, timeout=60, cwd=REPO)
    assert p.returncode == 2, p.stderr[-1500:]
    assert "outside the run directory" in p.stderr
    assert not (tmp_path / "escape.json").exists() and not (tmp_path / "escape_bag").exists()
