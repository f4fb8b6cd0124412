"""Bad input over real DDS: malformed odometry and rotor commands are counted, skipped, and the
last valid command is held; the law's adaptive state is not touched by a bad sample."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from conftest import make_ros_env, next_domain_id
from quad_rbf_ipid.laws.controller import Controller
from quad_rbf_ipid.messages import OdometryCodec
from sim_node.plant_config import load
from sim_node.runner import run_profile

REPO = Path(__file__).resolve().parents[1]
PAPER = str(REPO / "config" / "paper.yaml")
PEER = str(REPO / "test" / "fault_peer.py")
N = 300
BAD_ODOM = {50: 1, 120: 2, 200: 3}          # NaN position, zero quaternion, truncated bytes
BAD_CMD = {40: 1, 90: 2, 150: 3}            # NaN speed, beyond the limit, wrong names
pytestmark = pytest.mark.timeout(180)


@pytest.fixture(scope="module")
def headless():
    return run_profile("paper", "proposed", duration=N * 0.001)


def _env():
    return make_ros_env(next_domain_id(70, 90))


def _stop(proc: subprocess.Popen) -> tuple[int, str]:
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
    try:
        out, _ = proc.communicate(timeout=20)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, _ = proc.communicate()
    return proc.returncode, out


def test_controller_skips_malformed_odometry_and_holds_its_command(tmp_path, headless):
    env = _env()
    states = headless.series["state"]
    corrupt = np.zeros(N, dtype=int)
    for k, c in BAD_ODOM.items():
        corrupt[k] = c
    np.savez(tmp_path / "in.npz", state=states, corrupt=corrupt)
    ctl = subprocess.Popen(
        [sys.executable, "-m", "quad_rbf_ipid.controller_node", "--ros-args", "--params-file", PAPER,
         "-p", "publish_internals:=false"],
        env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, stdin=subprocess.DEVNULL)
    try:
        peer = subprocess.run([sys.executable, PEER, "plant", str(tmp_path / "in.npz"), str(tmp_path / "out.npz")],
                              env=env, capture_output=True, text=True, timeout=120)
    finally:
        code, log = _stop(ctl)
    assert peer.returncode == 0, peer.stderr[-2000:]
    assert code == 0, log[-2000:]
    w = np.load(tmp_path / "out.npz")["w"]

    # The law sees only the valid samples (decoded as the node decodes them), with t = k h.
    law = Controller(load("paper").controller())
    codec = OdometryCodec()
    expect = np.full((N, 4), np.nan)
    last = None
    for k in range(N):
        if k in BAD_ODOM:
            expect[k] = last                  # held (the stamp is still readable in all three)
            continue
        _, s = codec.decode(codec.encode(k * 1_000_000, tuple(states[k])))
        last = law.step(k * 0.001, s)
        expect[k] = last
    np.testing.assert_allclose(w, expect, rtol=1e-7, atol=1e-6)
    for k in BAD_ODOM:
        np.testing.assert_array_equal(w[k], w[k - 1])
    assert "malformed odometry" in log
    assert "3 malformed odometry samples skipped" in log


def test_plant_rejects_malformed_commands_and_holds_the_last_valid_one(tmp_path, headless):
    env = _env()
    w = headless.series["rotor_speeds"]
    corrupt = np.zeros(N, dtype=int)
    for k, c in BAD_CMD.items():
        corrupt[k] = c
    np.savez(tmp_path / "in.npz", w=w, corrupt=corrupt)
    peer = subprocess.Popen([sys.executable, PEER, "controller", str(tmp_path / "in.npz"), str(tmp_path / "out.npz")],
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    summary, samples = tmp_path / "summary.json", tmp_path / "samples.npz"
    try:
        plant = subprocess.run(
            [sys.executable, "-m", "sim_node.plant_node", "--ros-args", "--params-file", PAPER,
             "-p", f"duration:={N * 0.001}", "-p", f"summary_path:={summary}", "-p", f"log_path:={samples}",
             "-p", "command_timeout:=5.0"],
            env=env, capture_output=True, text=True, timeout=120)
    finally:
        _stop(peer)
    assert plant.returncode == 0, plant.stderr[-2000:]
    s = json.loads(summary.read_text())
    assert s["rejected_commands"] == 3
    assert s["missed_commands"] == 0                  # a rejected answer releases the step at once
    assert s["steps"] == N
    used = np.load(samples)["rotor_speeds"]
    for k in BAD_CMD:
        np.testing.assert_array_equal(used[k], used[k - 1])
    good = [k for k in range(N) if k not in BAD_CMD]
    np.testing.assert_array_equal(used[good], w[good])
    assert np.all(np.isfinite(np.load(samples)["state"]))
    assert "rejecting rotor command" in plant.stderr + plant.stdout
