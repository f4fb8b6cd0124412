"""`quadsil soak` smoke test: back-to-back lockstep runs lose no step and leave no process;
the realtime part reports RSS curves.  (The 20-run / 5-minute figures are a benchmark.)"""

import json
import subprocess
import sys
import uuid

import psutil
import pytest

from conftest import REPO, make_ros_env, next_domain_id

#: every test here starts DDS participants or processes (conftest.py: the tiers)
pytestmark = pytest.mark.dds


@pytest.mark.timeout(240)
def test_soak_smoke(tmp_path):
    env = make_ros_env(next_domain_id(90, 99))
    env.pop("ROS_DOMAIN_ID")                      # run_sil picks a fresh domain per run
    tag = f"soak-{uuid.uuid4().hex}"              # inherited by every process the soak starts
    env["QUADSIL_TEST_TAG"] = tag
    before = {p.pid for p in psutil.process_iter()}
    p = subprocess.run([sys.executable, "-m", "sim_node.cli", "soak", "--runs", "2", "--run-duration", "1",
                        "--realtime-duration", "4", "--out", str(tmp_path)],
                       env=env, capture_output=True, text=True, timeout=220, cwd=REPO)
    assert "soak:" in p.stdout, p.stderr[-2000:]
    r = json.loads((tmp_path / "soak.json").read_text())
    assert [x["steps"] for x in r["lockstep"]] == [1000, 1000]
    assert all(x["missed_commands"] == 0 and x["exit_code"] == 0 and not x["leftover_processes"]
               for x in r["lockstep"])
    rt = r["realtime"]
    assert rt["exit_code"] == 0 and not rt["leftover_processes"]
    assert rt["steps"] == 4000 and rt["realtime"]["rate_hz"] > 0     # every sample (the rate is a benchmark)
    assert rt["rss"]["plant_node"]["start_mib"] > 10 and rt["rss"]["controller_node"]["end_mib"] > 10
    left = [q for q in psutil.process_iter(["pid", "cmdline"]) if q.info["pid"] not in before and _tagged(q, tag)]
    assert not left, [q.info["cmdline"] for q in left]


def _tagged(proc: psutil.Process, tag: str) -> bool:
    """Started (directly or not) by this test's soak: it carries the tag in its environment
    (other work on the machine, e.g. a second checkout's tests, is not this test's leftover)."""
    try:
        return proc.environ().get("QUADSIL_TEST_TAG") == tag
    except (psutil.AccessDenied, psutil.NoSuchProcess, psutil.ZombieProcess):
        return False
