"""A plant or controller started by hand gets the scheduling ``quadsil run`` gives it (issue #23 #6).

Pure: :func:`quad_rbf_ipid.scheduling.resolve_auto` against what ``sim_node.rig.sil`` sets explicitly for
a run (the reference), and the parameter defaults being the "auto" values."""

from __future__ import annotations

import pytest

from quad_rbf_ipid.profile import SCHEDULING_SPECS
from quad_rbf_ipid.scheduling import AUTO, REALTIME_CPU_PRIORITY, resolve_auto

DEFAULTS = {s.name: s.default for s in SCHEDULING_SPECS}


def test_the_defaults_are_the_auto_values():
    assert DEFAULTS == AUTO


def _what_quadsil_sets(mode: str, cores: list[int], monkeypatch, tmp_path) -> tuple[dict, dict]:
    """sim_node.rig.sil's plan for a run (not composed): the plant's and the controller's cpu_* parameters."""
    from sim_node.rig import sil

    monkeypatch.setattr(sil.os, "sched_getaffinity", lambda pid: set(cores))
    plan = sil._build(sil.SilConfig("paper", None, 0.01, mode, tmp_path, record=False))
    pick = lambda params: {k: params.get(k, DEFAULTS[k]) for k in AUTO}  # noqa: E731
    return pick(plan.plant_params), pick(plan.ctl_params)


@pytest.mark.parametrize("mode", ["realtime", "lockstep"])
@pytest.mark.parametrize("cores", [[0, 1], [2, 3, 5], [4]])
def test_by_hand_defaults_equal_what_quadsil_run_sets(mode, cores, monkeypatch, tmp_path):
    plant = resolve_auto(DEFAULTS, mode=mode, role="plant", cores=cores)
    ctl = resolve_auto(DEFAULTS, mode=mode, role="controller", cores=cores)
    q_plant, q_ctl = _what_quadsil_sets(mode, cores, monkeypatch, tmp_path)
    assert resolve_auto(q_plant, mode=mode, role=None) == plant         # quadsil's explicit values = by hand's
    assert resolve_auto(q_ctl, mode=mode, role=None) == ctl
    prio = REALTIME_CPU_PRIORITY if mode == "realtime" else 0
    assert plant["cpu_priority"] == ctl["cpu_priority"] == prio
    assert plant["cpu_latency_us"] == ctl["cpu_latency_us"] == 0
    if len(cores) >= 2:
        assert (plant["cpu_core"], ctl["cpu_core"]) == (cores[0], cores[1])
    else:
        assert plant["cpu_core"] == ctl["cpu_core"] == -1


def test_a_node_sharing_its_process_changes_nothing_by_default():
    assert resolve_auto(DEFAULTS, mode="realtime", role=None, cores=[0, 1]) == {
        "cpu_priority": 0, "cpu_core": -1, "cpu_latency_us": -1}


def test_values_the_user_set_are_kept():
    given = {"cpu_priority": 0, "cpu_core": -1, "cpu_latency_us": -1}
    assert resolve_auto(given, mode="realtime", role="plant", cores=[0, 1]) == given
    given = {"cpu_priority": 20, "cpu_core": 1, "cpu_latency_us": 5}
    assert resolve_auto(given, mode="lockstep", role="controller", cores=[0, 1]) == given


# -- the middleware's threads under SCHED_FIFO ----------------------------------------------------

def test_housekeeping_threads_are_told_from_the_loops():
    from quad_rbf_ipid.scheduling import is_housekeeping_thread, user_data_ports

    d = 23
    meta, user = 7400 + 250 * d + 10 + 2 * 3, 7400 + 250 * d + 11 + 2 * 3      # participant 3's ports
    assert user in user_data_ports(d) and meta not in user_data_ports(d)
    assert not is_housekeeping_thread(f"dds.udp.{user}", d)          # delivers the loop's samples
    for name in (f"dds.udp.{meta}", f"dds.udp.{7400 + 250 * d}", "dds.udp.7001", "dds.ev.0", "dds.asyn.0.0"):
        assert is_housekeeping_thread(name, d), name
    assert is_housekeeping_thread(f"dds.udp.{user}", d + 1)          # another domain's user port is not ours
    for name in ("python", "python3", "controller_node", "progress", "dds"):
        assert not is_housekeeping_thread(name, d), name


def _policies(pid: int) -> dict[str, set[int]]:
    """Thread name -> the SCHED_FIFO priorities (0: not FIFO) of the threads of that name in ``pid``."""
    import os
    from pathlib import Path

    out: dict[str, set[int]] = {}
    for task in Path(f"/proc/{pid}/task").iterdir():
        try:
            name = (task / "comm").read_text().strip()
            tid = int(task.name)
            prio = os.sched_getparam(tid).sched_priority if os.sched_getscheduler(tid) == os.SCHED_FIFO else 0
        except (OSError, ValueError):
            continue
        out.setdefault(name, set()).add(prio)
    return out


@pytest.mark.dds
@pytest.mark.timeout(120)
def test_a_realtime_node_runs_discovery_below_its_loop(ros_env, tmp_path):
    """The controller started by hand in realtime: its loop's threads (the main one, the user-data
    receiver) at SCHED_FIFO 50, discovery and the event thread 10 below, so a ``ros2`` CLI call's
    discovery waits for the loop instead of delaying an answer."""
    from conftest import REPO, start_module, stop_process, wait_for_text
    from quad_rbf_ipid.scheduling import HOUSEKEEPING_PRIORITY_DROP, user_data_ports

    log = tmp_path / "controller.log"
    p = start_module("quad_rbf_ipid.controller_node", "--ros-args", "--params-file",
                     str(REPO / "config" / "paper.yaml"), "-p", "mode:=realtime", "-p", "use_sim_time:=false",
                     env=ros_env, log=log)
    try:
        wait_for_text(log, "controller ready")
        if "cannot set SCHED_FIFO" in log.read_text():
            pytest.skip("this system refuses SCHED_FIFO (no CAP_SYS_NICE)")
        got = _policies(p.pid)
    finally:
        stop_process(p)
    low = REALTIME_CPU_PRIORITY - HOUSEKEEPING_PRIORITY_DROP
    assert 0 < low < REALTIME_CPU_PRIORITY                          # below the loop, above all normal work
    d = int(ros_env["ROS_DOMAIN_ID"])
    receivers = {n: v for n, v in got.items() if n.startswith("dds.udp.")}
    user = [n for n in receivers if int(n.split(".")[2]) in user_data_ports(d)]
    assert len(user) == 1 and receivers.pop(user[0]) == {REALTIME_CPU_PRIORITY}, got
    assert receivers and all(v == {low} for v in receivers.values()), got
    assert got["dds.ev.0"] == {low}, got
    rest = {n: v for n, v in got.items() if not n.startswith("dds.")}    # the main thread, rclpy's: the loop's
    assert rest and all(v == {REALTIME_CPU_PRIORITY} for v in rest.values()), got
