"""`quadsil soak` smoke test: back-to-back lockstep runs lose no step and leave no process;
the realtime part reports RSS curves.  (The 20-run / 5-minute figures are a benchmark.)"""

import json
import subprocess
import sys

import psutil
import pytest

from conftest import REPO, make_ros_env, next_domain_id


@pytest.mark.timeout(240)
def test_soak_smoke(tmp_path):
    env = make_ros_env(next_domain_id(90, 99))
    env.pop("ROS_DOMAIN_ID")                      # run_sil picks a fresh domain per run
    before = {p.pid for p in psutil.process_iter()}
    p = subprocess.run([sys.executable, "-m", "sim_node.cli", "soak", "--runs", "2", "--run-duration", "1",
                        "--realtime-duration", "6", "--out", str(tmp_path)],
                       env=env, capture_output=True, text=True, timeout=220, cwd=REPO)
    assert "soak:" in p.stdout, p.stderr[-2000:]
    r = json.loads((tmp_path / "soak.json").read_text())
    assert [x["steps"] for x in r["lockstep"]] == [1000, 1000]
    assert all(x["missed_commands"] == 0 and x["exit_code"] == 0 and not x["leftover_processes"]
               for x in r["lockstep"])
    rt = r["realtime"]
    assert rt["exit_code"] == 0 and not rt["leftover_processes"]
    assert rt["realtime"]["rate_hz"] > 900
    assert rt["rss"]["plant_node"]["start_mib"] > 10 and rt["rss"]["controller_node"]["end_mib"] > 10
    left = [q for q in psutil.process_iter(["pid", "cmdline"])
            if q.info["pid"] not in before and any("sim_node" in c or "quad_rbf_ipid" in c
                                                    for c in (q.info["cmdline"] or []))]
    assert not left, [q.info["cmdline"] for q in left]
