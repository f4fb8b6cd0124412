"""``quadsil replay BAG --through LAW`` (issue 14): a lockstep bag recorded by ``quadsil run`` replays
through the same law to the exact commands; a changed parameter shows where and by how much.
DDS: domain ids DOMAIN_OFFSET + 51, 52."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))

from conftest import DOMAIN_OFFSET, ParamSetter, make_ros_env, starts_dds  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent


def _quadsil(*args, env=None, check=True):
    r = subprocess.run([sys.executable, "-m", "sim_node.cli", *args], capture_output=True, text=True,
                       timeout=300, env=env, cwd=ROOT)
    if check:
        assert r.returncode == 0, r.stderr[-2000:]
    return r


@pytest.fixture(scope="module")
@starts_dds
def lockstep_bag(tmp_path_factory):
    """A 0.3 s lockstep run of the proposed controller on `paper`, recorded by quadsil run."""
    out = tmp_path_factory.mktemp("run") / "proposed"
    dom = DOMAIN_OFFSET + 51
    _quadsil("run", "--controller", "proposed", "--duration", "0.3", "--no-report", "--quiet",
             "--domain-id", str(dom), "--out", str(out), env=make_ros_env(dom))
    return out / "bag"


def test_same_law_same_parameters_reproduce_the_commands_exactly(lockstep_bag):
    from sim_node.bag.through_law import replay_through

    d = replay_through(lockstep_bag, "proposed")
    assert d.k.tolist() == list(range(300)) and d.compared == 300
    assert d.identical and d.first_difference() is None
    assert set(d.max_abs("w").values()) == {0.0} and set(d.max_abs("u").values()) == {0.0}
    assert np.array_equal(d.replayed_w, d.recorded_w)


def test_a_changed_gain_is_found_at_the_sample_it_first_matters(lockstep_bag, tmp_path):
    """robust.threshold N (Eq. 26) filters eps out while |eps| <= N: lowered to 1e-3, the command first
    changes at the first recorded sample whose |eps| on some axis exceeds 1e-3 (rho starts at 0)."""
    from sim_node.bag.reader import read_run

    eps = np.abs(read_run(lockstep_bag).series["eps"])
    expected = int(np.nonzero((eps > 1e-3).any(axis=1))[0][0])
    assert expected > 0
    out = tmp_path / "rep"
    r = _quadsil("replay", str(lockstep_bag), "--through", "proposed", "--set",
                 "robust.threshold=[0.001, 0.001, 0.001, 0.001]", "--out", str(out), check=False)
    assert r.returncode == 1, r.stderr
    assert f"first difference: sample k = {expected} " in r.stdout
    doc = json.loads((out / "replay.json").read_text())
    assert doc["first_difference"]["k"] == expected and not doc["identical"]
    assert doc["overrides"] == {"robust.threshold": [0.001, 0.001, 0.001, 0.001]}
    assert max(v for v in doc["max_abs_rotor_speeds"].values()) > 0
    assert (out / "replay.png").stat().st_size > 10_000


def test_replay_command_same_law_exits_0_and_another_law_differs_from_sample_0(lockstep_bag, tmp_path):
    r = _quadsil("replay", str(lockstep_bag), "--through", "proposed", "--out", str(tmp_path / "a"), "--no-plot")
    assert "identical: every command within 0 rad/s" in r.stdout
    assert "rotor_1                             0 rad/s" in r.stdout
    r = _quadsil("replay", str(lockstep_bag), "--through", "ipid", "--out", str(tmp_path / "b"), "--no-plot",
                 check=False)
    assert r.returncode == 1 and "first difference: sample k = 0 " in r.stdout   # the RBF term acts from k = 0
    r = _quadsil("replay", str(lockstep_bag), "--through", "ipid", "--tolerance", "1e6", "--no-plot",
                 "--out", str(tmp_path / "c"))
    assert "identical" in r.stdout


@pytest.mark.dds
@pytest.mark.timeout(180)
def test_over_dds_the_controller_node_reproduces_the_bag_and_a_changed_gain_differs_where_headless_says(
        lockstep_bag, tmp_path):
    """--over-dds: the law runs in a controller node process (Fast DDS, lockstep, this process playing
    the plant with the recorded odometry bytes). Same law and parameters: the recorded commands exactly;
    a lowered robust threshold: the same first difference, to the bit, as the headless replay."""
    dom = str(DOMAIN_OFFSET + 54)
    r = _quadsil("replay", str(lockstep_bag), "--through", "proposed", "--over-dds", "--domain-id", dom,
                 "--out", str(tmp_path / "same"), "--no-plot", env=make_ros_env(int(dom)))
    assert "identical: every command within 0 rad/s" in r.stdout and "over DDS" in r.stdout
    doc = json.loads((tmp_path / "same" / "replay.json").read_text())
    assert doc["compared"] == 300 and set(doc["max_abs_u"].values()) == {0.0}   # U from controller/internals
    assert (tmp_path / "same" / "controller.log").is_file()
    change = ["--set", "robust.threshold=[0.001, 0.001, 0.001, 0.001]", "--no-plot"]
    r = _quadsil("replay", str(lockstep_bag), "--through", "proposed", *change, "--over-dds", "--domain-id", dom,
                 "--out", str(tmp_path / "dds"), env=make_ros_env(int(dom)), check=False)
    assert r.returncode == 1, r.stderr[-2000:]
    r = _quadsil("replay", str(lockstep_bag), "--through", "proposed", *change, "--out", str(tmp_path / "headless"),
                 check=False)
    assert r.returncode == 1
    dds, headless = (json.loads((tmp_path / d / "replay.json").read_text()) for d in ("dds", "headless"))
    assert dds["first_difference"] == headless["first_difference"] is not None
    assert dds["max_abs_rotor_speeds"] == headless["max_abs_rotor_speeds"]


def test_replay_through_refuses_bad_input(lockstep_bag, tmp_path):
    r = _quadsil("replay", str(lockstep_bag), "--through", "adrc_typo", check=False)
    assert r.returncode == 2 and "unknown law 'adrc_typo'; known: proposed, pid" in r.stderr
    r = _quadsil("replay", str(lockstep_bag), "--through", "pid", "--set", "ipid.kq=[1.0]", check=False)
    assert r.returncode == 2 and "did you mean ipid.kp?" in r.stderr
    r = _quadsil("replay", str(lockstep_bag), "--through", "pid", "--set", "variant=ipid", check=False)
    assert r.returncode == 2 and "--through" in r.stderr
    r = _quadsil("replay", str(lockstep_bag), "--set", "ipid.kp=[1.0, 1.0, 1.0, 1.0]", check=False)
    assert r.returncode == 2 and "go with --through" in r.stderr
    r = _quadsil("replay", str(tmp_path / "nothing"), "--through", "pid", check=False)
    assert r.returncode == 2 and "no such bag directory" in r.stderr


def test_change_schedule_uses_the_nodes_applied_step_else_the_log_time():
    from sim_node.bag.through_law import _applied_steps, change_schedule

    config = {"parameters_stamp_ns": {"/controller": 0}, "changes": [
        {"node": "/controller", "kind": "changed", "name": "ipid.kp", "value": [9.0] * 4, "t": 0.1004,
         "stamp_ns": 100400000},
        {"node": "/controller", "kind": "changed", "name": "rbf.gamma", "value": [1.0] * 4, "t": 0.2,
         "stamp_ns": 200000000},
        {"node": "/controller", "kind": "new", "name": "variant", "value": "pid", "t": 0.0, "stamp_ns": 0},
        {"node": "/plant", "kind": "changed", "name": "duration", "value": 3.0, "t": 0.1, "stamp_ns": 100000000},
    ]}
    rosout = [("controller", "parameters applied at step k = 103 (t = 0.103 s): ipid.kp = [9.0, 9.0, 9.0, 9.0]"),
              ("plant", "parameters applied at step k = 5")]
    assert _applied_steps(rosout) == [(103, rosout[0][1])]
    sched = change_schedule(config, "/controller", 0.001, _applied_steps(rosout))
    assert sched == {103: {"ipid.kp": [9.0] * 4}, 200: {"rbf.gamma": [1.0] * 4}}


@pytest.mark.dds
@pytest.mark.timeout(180)
def test_a_live_parameter_change_is_replayed_at_the_step_the_node_applied_it(tmp_path, monkeypatch):
    """A lockstep run whose robust threshold is lowered live (ros2 param set) at ~0.3 s: the change
    matters at once (|eps| > 1e-3 by then), so the replay is identical only if the change is applied
    before the very step the controller applied it."""

    from test_bag_e2e import run_sil

    dom = DOMAIN_OFFSET + 52
    changed = {}

    def lower_threshold(ready):
        try:
            with ParamSetter(dom) as ps:
                if not ps.wait_for_services(30.0):
                    return
                ready.set()
                ps.wait_sim_time(300_000_000, 60.0)
                res = ps.set("robust.threshold", [0.001] * 4)
                changed["ok"] = res is not None and all(r.successful for r in res)
        finally:
            ready.set()

    res = run_sil(tmp_path, dom, 1.5, "-p", "real_time_factor:=1.0", during=lower_threshold)
    assert res["plant_code"] == 0 and changed.get("ok"), res["plant_out"][-2000:]
    from sim_node.bag.through_law import replay_through

    d = replay_through(res["bag"], "proposed")
    assert any("robust.threshold" in n for n in d.notes), d.notes        # the change was found and scheduled
    assert d.identical, d.format()
    # over DDS the recorded change is set on the node (its parameter service) before that sample
    from sim_node.rig.through_node import replay_over_dds

    d_dds = replay_over_dds(res["bag"], "proposed", domain_id=DOMAIN_OFFSET + 55, log_dir=tmp_path / "dds")
    assert d_dds.identical and d_dds.compared == d.compared, d_dds.format()
    # without the change the commands differ from the step the node applied it at
    import sim_node.bag.through_law as tl

    k_applied = int(next(n for n in d.notes if "robust.threshold" in n).split("k = ")[1].split()[0])
    monkeypatch.setattr(tl, "change_schedule", lambda *a, **k: {})
    d0 = tl.replay_through(res["bag"], "proposed")
    assert not d0.identical and d0.first_difference()["k"] == k_applied
