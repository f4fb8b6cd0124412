"""End to end: plant + controller + recorder in lockstep over DDS (domain ids 47-48).

The recorder is started through :func:`sim_node.bag.recorder.recorder_process_spec`
(as ``quadsil run`` does), the plant with ``wait_for_subscribers = 2``.  The live
run's series is the plant's sample log (``log_path``: its own state, the commands it
applied and the controller signals it received).
"""

import json
import signal
import subprocess
import sys
import threading
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))

from conftest import DOMAIN_OFFSET, ParamSetter, make_ros_env, starts_dds  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
PROFILE = ROOT / "config" / "paper.yaml"
TOPICS = ("/odom", "/rotor_speeds", "/controller/reference", "/controller/internals", "/clock")


def stop_recorder(proc: subprocess.Popen, bag: Path | None = None, timeout: float = 30.0) -> int:
    """SIGINT the recorder, wait for it to close the bag; escalate (SIGTERM, SIGKILL + recovery) if it hangs.

    Returns the recorder's exit code (-9 if it had to be killed; the bag is then recovered).
    """
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            proc.send_signal(signal.SIGTERM)
            try:
                proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
    code = proc.returncode
    if bag is not None and code != 0:
        from sim_node.bag.recover import RecoverError, needs_recovery, recover

        if Path(bag).is_dir() and needs_recovery(bag):
            try:
                print(f"recorder: {recover(bag).describe()}", file=sys.stderr)
            except RecoverError as exc:
                print(f"recorder: bag not recoverable: {exc}", file=sys.stderr)
    return code


def run_sil(d: Path, domain: int, duration: float, *plant_params: str, during=None) -> dict:
    """plant + controller + recorder; returns paths, exit codes and logs.

    ``during(ready)`` runs in a thread started before the plant, which waits (<= 60 s) until
    it sets ``ready``."""
    from sim_node.bag.recorder import recorder_process_spec, wait_recorder_started

    bag = d / "bag"
    argv, extra = recorder_process_spec(bag, PROFILE, run_info={"controller": "proposed", "profile": "paper",
                                                                "duration_s": duration})
    e = make_ros_env(domain)
    procs = []
    try:
        rec = subprocess.Popen(argv, env={**e, **extra}, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        procs.append(rec)
        assert wait_recorder_started(rec, bag) is None, rec.communicate()[0]
        ctl = subprocess.Popen([sys.executable, "-m", "quad_rbf_ipid.controller_node", "--ros-args",
                                "--params-file", str(PROFILE)], env=e, stdout=subprocess.PIPE,
                               stderr=subprocess.STDOUT, text=True)
        procs.append(ctl)
        th = None
        if during is not None:                 # started (and ready) before the plant
            ready = threading.Event()
            th = threading.Thread(target=during, args=(ready,), daemon=True)
            th.start()
            ready.wait(60)
        plant = subprocess.Popen([sys.executable, "-m", "sim_node.rig.plant_node", "--ros-args", "--params-file",
                                  str(PROFILE), "-p", f"duration:={duration}", "-p", "wait_for_subscribers:=2",
                                  "-p", f"log_path:={d / 'plant.npz'}", "-p", f"summary_path:={d / 'summary.json'}",
                                  *plant_params], env=e, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        procs.append(plant)
        plant_out, _ = plant.communicate(timeout=100)
        if th is not None:
            th.join(20)
        rec_code = stop_recorder(rec, bag)                 # before the controller: it may still resend
        rec_out = rec.communicate()[0]
        ctl.send_signal(signal.SIGINT)
        ctl_out, _ = ctl.communicate(timeout=30)
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
                p.communicate()
    return {"bag": bag, "plant_code": plant.returncode, "plant_out": plant_out, "rec_code": rec_code,
            "rec_out": rec_out, "ctl_code": ctl.returncode, "ctl_out": ctl_out,
            "summary": json.loads((d / "summary.json").read_text()), "log": dict(np.load(d / "plant.npz"))}


@pytest.fixture(scope="module")
@starts_dds
def sil(tmp_path_factory):
    """2 s of sim time at full lockstep speed; a live controller parameter change once /clock passes 0.5 s."""
    d = tmp_path_factory.mktemp("sil")
    changed = {}

    def change_gain(ready):
        try:
            with ParamSetter(DOMAIN_OFFSET + 47) as ps:
                if not ps.wait_for_services(30.0):
                    return
                ready.set()                    # now the plant starts (and we are in the graph already)
                changed["at_ns"] = ps.wait_sim_time(500_000_000, 60.0)
                res = ps.set("robust.threshold", [0.2, 0.2, 0.2, 0.2])
                changed["ok"] = res is not None and all(r.successful for r in res)
        finally:
            ready.set()

    return run_sil(d, DOMAIN_OFFSET + 47, 2.0, during=change_gain), changed


@pytest.mark.timeout(120)
def test_sil_run_is_fully_recorded(sil):
    res, _ = sil
    assert res["plant_code"] == 0, res["plant_out"][-2000:]
    assert res["rec_code"] == 0, res["rec_out"][-2000:]
    steps = res["summary"]["steps"]
    assert steps == 2000
    from test_bag_storage import assert_same_in_both_readers

    counts = assert_same_in_both_readers(res["bag"])
    for t in TOPICS:
        assert counts[t] == steps, (t, counts)


@pytest.mark.timeout(120)
def test_bag_metrics_equal_the_live_runs(sil):
    from sim_node.bag.reader import read_run, state_as_received as as_received
    from sim_node.experiments.runner import metrics_from_series

    res, _ = sil
    run = read_run(res["bag"])
    live = res["log"]
    kw = dict(h=0.001, controller="proposed", profile="paper", duration_s=2.0)
    for k in ("t", "ref", "x_d", "x_d_dot", "x_d_dd", "u", "u_raw", "e", "e_dot", "dH", "eps", "eps_f", "rho", "W",
              "rotor_speeds"):
        assert np.array_equal(run.series[k], live[k]), k
    # the state is what the controller saw (exact), the plant's own to ~1e-16
    assert np.array_equal(run.series["state"], as_received(live["state"]))
    np.testing.assert_allclose(run.series["state"], live["state"], rtol=0, atol=1e-12)
    m_bag = run.metrics()
    assert m_bag == metrics_from_series({**live, "state": as_received(live["state"])}, **kw)
    from test_bag_report import assert_metrics_equal

    assert_metrics_equal(m_bag, metrics_from_series(live, **kw))


@pytest.mark.timeout(120)
def test_configuration_and_parameter_change_in_the_bag(sil):
    from sim_node.bag.reader import parameters_at, run_config

    res, changed = sil
    assert changed.get("ok"), "parameter change was not accepted"
    cfg = run_config(res["bag"])
    assert cfg["profile_yaml"] == PROFILE.read_text()
    ctl = cfg["parameters"]["/controller"]
    assert ctl["variant"] == "proposed" and list(ctl["robust.threshold"]) == [0.1, 0.1, 0.1, 0.1]
    assert cfg["parameters"]["/plant"]["duration"] == 2.0
    ch = [c for c in cfg["changes"] if c["node"] == "/controller" and c["name"] == "robust.threshold"
          and c["kind"] == "changed"]
    assert len(ch) == 1 and ch[0]["value"] == [0.2, 0.2, 0.2, 0.2]
    # stamped with the sim time of the change: set once /clock had passed 0.5 s (and the run lasts 2 s)
    assert changed["at_ns"] / 1e9 - 0.01 <= ch[0]["t"] <= 2.0, (ch, changed)
    assert parameters_at(cfg, "/controller")["robust.threshold"] == [0.2] * 4
    assert parameters_at(cfg, "/controller", 0.1)["robust.threshold"] == [0.1] * 4


@pytest.mark.timeout(120)
def test_report_of_a_sil_bag(sil, tmp_path):
    from sim_node.bag.report import make_report

    res, _ = sil
    rep = make_report([res["bag"]], tmp_path / "rep", plots=False)
    m = json.loads((tmp_path / "rep" / "metrics.json").read_text())
    assert m["steps"] == 2000 and m["controller"] == "proposed" and m["profile"] == "paper"
    assert "robust.threshold" in (tmp_path / "rep" / "report.md").read_text()
    assert rep.metrics[0]["axes"]["z"]["rmse"] is not None


@pytest.mark.dds
@pytest.mark.timeout(120)
def test_diverged_run_is_diverged_in_the_bag_too(tmp_path):
    """The plant stops before publishing a diverged sample: the bag knows from the plant's /rosout line."""
    from sim_node.bag.reader import read_run, state_as_received
    from sim_node.experiments.runner import metrics_from_series

    res = run_sil(tmp_path, DOMAIN_OFFSET + 48, 1.0, "-p", "inertia:=[5.0e-05, 5.0e-05, 1.0e-04]")
    assert res["plant_code"] == 3, res["plant_out"][-2000:]
    s = res["summary"]
    run = read_run(res["bag"])
    assert run.diverged and run.steps == s["steps"] == len(res["log"]["t"])
    live = metrics_from_series({**res["log"], "state": state_as_received(res["log"]["state"])}, h=0.001,
                               controller="proposed", profile="paper", duration_s=1.0, diverged=True,
                               divergence=f"{s['divergence']} at t = {s['divergence_time']:.3f} s")
    assert run.metrics() == live
