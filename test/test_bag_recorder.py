"""The recorder node over DDS, against a fake plant/controller (test/bag_fake_publisher.py).

Domain ids 40-44 and 49 (this module), LOCALHOST discovery.
"""

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))

from conftest import DOMAIN_OFFSET, make_ros_env, starts_dds  # noqa: E402
from test_bag_storage import assert_readable_by_both, assert_same_in_both_readers  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
FAKE = ROOT / "test" / "bag_fake_publisher.py"
PROFILE = ROOT / "config" / "paper.yaml"
DATA_TOPICS = ("/odom", "/rotor_speeds", "/controller/reference", "/controller/internals", "/clock")


_PROCS: list = []


@pytest.fixture(autouse=True, scope="module")
def _reap():
    """Kill whatever a failed test left running (a stray recorder would join the next test's graph)."""
    yield
    for p in _PROCS:
        if p.poll() is None:
            p.kill()
            p.communicate()


def start_recorder(out: Path, domain: int, **params) -> subprocess.Popen:
    from sim_node.bag.recorder import recorder_process_spec

    params.setdefault("param_nodes", ["fake_plant"])
    argv, extra = recorder_process_spec(out, params.pop("profile_path", None), extra_params=params)
    p = subprocess.Popen(argv, env={**make_ros_env(DOMAIN_OFFSET + domain), **extra}, stdout=subprocess.PIPE,
                         stderr=subprocess.STDOUT, text=True)
    _PROCS.append(p)
    return p


def start_fake(domain: int, *args) -> subprocess.Popen:
    p = subprocess.Popen([sys.executable, str(FAKE), *map(str, args)], env=make_ros_env(DOMAIN_OFFSET + domain),
                         stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    _PROCS.append(p)
    return p


def wait_line(proc: subprocess.Popen, prefix: str, timeout: float = 60.0) -> str:
    end = time.monotonic() + timeout
    lines = []
    while time.monotonic() < end:
        line = proc.stdout.readline()
        if not line:
            break
        lines.append(line)
        if line.startswith(prefix):
            return line
    raise AssertionError(f"no line {prefix!r}; got: {''.join(lines)[-2000:]}")


def finish(proc: subprocess.Popen, timeout: float = 30.0) -> tuple[int, str]:
    try:
        out, _ = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, _ = proc.communicate()
        raise AssertionError(f"{proc.args[:3]} did not finish in {timeout} s: {out[-2000:]}") from None
    return proc.returncode, out


def odom_stamps(bag: Path) -> list[int]:
    from sim_node.bag.reader import topic_messages
    from sim_node.bag.storage import cdr_stamp_ns

    return [cdr_stamp_ns(raw) for _t, _ts, raw in topic_messages(bag, ["/odom"])]


@pytest.fixture(scope="module")
@starts_dds
def recorded(tmp_path_factory):
    """One lockstep-paced run of 1500 steps at full speed, a parameter change at step 700."""
    d = tmp_path_factory.mktemp("rec")
    bag = d / "run" / "bag"
    rec = start_recorder(bag, 40, profile_path=PROFILE)
    wait_line(rec, "recorder: recording to")
    truth = d / "truth.json"
    fake = start_fake(40, "--steps", 1500, "--rate", 0, "--wait-subs", 1,
                      "--set-param-at", 700, "--truth", truth)
    code, out = finish(fake, 90)
    assert code == 0, out
    rec.send_signal(signal.SIGINT)
    rcode, rout = finish(rec)
    assert rcode == 0, rout
    return bag, json.loads(truth.read_text()), rout


@pytest.mark.timeout(120)
def test_every_step_recorded_and_both_readers_agree(recorded):
    bag, truth, log = recorded
    counts = assert_same_in_both_readers(bag)
    for t in DATA_TOPICS:
        assert counts[t] == truth["steps"], (t, counts)
    stamps = odom_stamps(bag)
    assert stamps == [k * 1_000_000 for k in range(truth["steps"])]
    assert "recorder: wrote" in log


@pytest.mark.timeout(120)
def test_metrics_from_the_bag_equal_the_published_runs(recorded):
    from sim_node.bag.reader import read_run

    from test_bag_report import assert_metrics_equal

    bag, truth, _ = recorded
    assert_metrics_equal(read_run(bag).metrics(), truth["metrics"])


@pytest.mark.timeout(120)
def test_profile_parameters_and_changes_are_in_the_bag(recorded):
    from sim_node.bag.reader import parameters_at, run_config

    bag, truth, _ = recorded
    cfg = run_config(bag)
    assert cfg["profile_yaml"] == PROFILE.read_text()
    assert cfg["parameters"]["/fake_plant"]["gain"] == 1.0
    changes = [c for c in cfg["changes"] if c["name"] == "gain"]
    assert len(changes) == 1 and changes[0]["value"] == 2.0 and changes[0]["node"] == "/fake_plant"
    # at full speed only roughly placed (see test_signal_mid_run_... for its timing at 1 kHz): under
    # load it landed before 0.5 s of the run's 1.5 s once, so the old value is asked for just before it
    assert 0 < changes[0]["stamp_ns"] < truth["steps"] * 1_000_000, changes
    at = changes[0]["t"]                                     # [s] of sim time
    assert parameters_at(cfg, "/fake_plant", at - 1e-6)["gain"] == 1.0
    assert parameters_at(cfg, "/fake_plant", at + 1e-6)["gain"] == 2.0
    assert parameters_at(cfg, "/fake_plant")["gain"] == 2.0
    import yaml

    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["custom_data"]["quadsil.profile_yaml"] == PROFILE.read_text()
    assert "/fake_plant" in json.loads(meta["custom_data"]["quadsil.parameters"])


@pytest.mark.dds
@pytest.mark.timeout(120)
@pytest.mark.parametrize("sig,domain", [(signal.SIGINT, 41), (signal.SIGTERM, 42)], ids=["SIGINT", "SIGTERM"])
def test_signal_mid_run_leaves_a_readable_bag(tmp_path, sig, domain):
    bag = tmp_path / "bag"
    rec = start_recorder(bag, domain, drain_timeout=0.5)
    wait_line(rec, "recorder: recording to")
    fake = start_fake(domain, "--steps", 2500, "--rate", 1000, "--wait-subs", 1, "--progress",
                      "--set-param-at", 500)
    line = wait_line(fake, "step 1000")
    kill_step = int(line.split()[1])
    rec.send_signal(sig)
    rcode, rout = finish(rec)
    fake.kill()
    fake.communicate()
    assert rcode == 0, rout
    assert_readable_by_both(bag)
    stamps = odom_stamps(bag)
    assert stamps == [k * 1_000_000 for k in range(len(stamps))]          # nothing missing
    last = len(stamps) - 1
    assert last >= kill_step - 5, (last, kill_step)
    assert last <= kill_step + 1500, (last, kill_step)                   # stopped (drain <= 0.5 s)
    # the parameter change at step 500, stamped with the sim time at which it happened
    from sim_node.bag.reader import run_config

    ch = [c for c in run_config(bag)["changes"] if c["name"] == "gain"]
    assert len(ch) == 1 and ch[0]["value"] == 2.0
    assert abs(ch[0]["stamp_ns"] - 500_000_000) <= 50_000_000, ch


@pytest.mark.dds
@pytest.mark.timeout(120)
def test_a_declaration_while_a_node_starts_is_not_a_change(tmp_path):
    """A node that declares a parameter once the recorder's /parameter_events reader has matched it (what a
    loaded machine does at random: the fake's main thread was late, discovery was not) has that value in its
    start set, not among the run's changes: the one change is the set at step 500 (issue #23 #3)."""
    from sim_node.bag.reader import parameters_at, run_config

    bag = tmp_path / "bag"
    rec = start_recorder(bag, 49)
    wait_line(rec, "recorder: recording to")
    fake = start_fake(49, "--steps", 1000, "--rate", 0, "--wait-subs", 1, "--set-param-at", 500,
                      "--declare-when-heard")
    code, out = finish(fake, 90)
    assert code == 0, out
    rec.send_signal(signal.SIGINT)
    rcode, rout = finish(rec)
    assert rcode == 0, rout
    cfg = run_config(bag)
    ch = [c for c in cfg["changes"] if c["name"] == "gain"]
    assert [(c["kind"], c["value"]) for c in ch] == [("changed", 2.0)], ch
    assert cfg["parameters"]["/fake_plant"]["gain"] == 1.0
    assert parameters_at(cfg, "/fake_plant", ch[0]["t"] - 1e-6)["gain"] == 1.0


@pytest.mark.dds
@pytest.mark.timeout(120)
def test_sigkill_loses_at_most_the_last_flush(tmp_path):
    from sim_node.bag.recover import needs_recovery

    bag = tmp_path / "bag"
    rec = start_recorder(bag, 43, profile_path=PROFILE)
    wait_line(rec, "recorder: recording to")
    fake = start_fake(43, "--steps", 2500, "--rate", 1000, "--wait-subs", 1, "--progress")
    line = wait_line(fake, "step 1500")
    kill_step = int(line.split()[1])
    rec.send_signal(signal.SIGKILL)
    rec.communicate()
    fake.kill()
    fake.communicate()
    assert needs_recovery(bag)
    r = subprocess.run([sys.executable, "-m", "sim_node.cli", "bag-recover", str(bag)],
                       env=make_ros_env(DOMAIN_OFFSET + 43), capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert needs_recovery(bag) is None
    counts = assert_readable_by_both(bag)
    stamps = odom_stamps(bag)
    assert stamps == [k * 1_000_000 for k in range(len(stamps))]
    lost_s = (kill_step - (len(stamps) - 1)) * 1e-3
    assert lost_s <= 1.0, (lost_s, counts)
    from sim_node.bag.reader import run_config

    assert run_config(bag)["profile_yaml"] == PROFILE.read_text()     # custom data rebuilt from topics
    print(f"SIGKILL at step {kill_step}: kept {len(stamps)} steps, lost {lost_s * 1000:.0f} ms")


@pytest.mark.dds
@pytest.mark.timeout(120)
@pytest.mark.parametrize("case", ["parent_is_a_file", "exists", "no_space"])
def test_unusable_output_dir_is_exit_2(tmp_path, case):
    from sim_node.bag.recorder import recorder_process_spec

    params = {}
    if case == "parent_is_a_file":
        f = tmp_path / "file"
        f.write_text("x")
        out = f / "bag"
    elif case == "exists":
        out = tmp_path / "bag"
        out.mkdir()
    else:
        out = tmp_path / "bag"
        params["min_free_mb"] = 10**12
    argv, extra = recorder_process_spec(out, extra_params=params)
    r = subprocess.run(argv, env={**make_ros_env(DOMAIN_OFFSET + 44), **extra}, capture_output=True, text=True,
                       timeout=60)
    assert r.returncode == 2, (r.returncode, r.stderr)
    assert str(out) in r.stderr and "recorder: error:" in r.stderr
    if case != "exists":
        assert not out.exists()


@pytest.mark.dds
@pytest.mark.timeout(120)
def test_a_stalled_recorder_says_what_the_bag_lacks(tmp_path):
    """A recorder stopped (SIGSTOP) for 4 s while realtime-style KEEP_LAST writers go on: what the writers
    no longer held is lost; the recorder counts it (the middleware's "message lost" event), says so
    at exit, stores it in the bag, and the report marks its metrics partial.  Every message is either
    in the bag or counted lost."""
    import os

    from sim_node.bag.reader import lost_messages, read_run
    from sim_node.bag.report import make_report

    bag = tmp_path / "bag"
    rec = start_recorder(bag, 49)
    wait_line(rec, "recorder: recording to")
    fake = start_fake(49, "--steps", 7000, "--rate", 1000, "--wait-subs", 1, "--progress", "--history-depth", 50)
    wait_line(fake, "step 1000")
    os.kill(rec.pid, signal.SIGSTOP)          # beyond the 4 MiB socket buffer and the writers' 50 samples
    time.sleep(4.0)
    os.kill(rec.pid, signal.SIGCONT)
    code, out = finish(fake, 60)
    assert code == 0, out
    time.sleep(0.5)
    rec.send_signal(signal.SIGINT)
    rcode, rout = finish(rec)
    assert rcode == 0, rout
    assert_readable_by_both(bag)
    lost = lost_messages(bag)
    stamps = odom_stamps(bag)
    assert lost.get("/odom", 0) > 0, (lost, rout[-1500:])
    assert len(stamps) + lost["/odom"] == 7000, (len(stamps), lost)
    assert "the bag lacks" in rout and "/odom" in rout
    run = read_run(bag)
    assert run.lost == lost and run.missing_steps
    rep = make_report([bag], tmp_path / "report", plots=False)
    assert "the recorder lost" in rep.metrics[0]["partial"] and rep.notes
    assert "Partial data" in (tmp_path / "report" / "report.md").read_text()
