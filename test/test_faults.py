"""Bad input over real DDS: malformed odometry and rotor commands are counted, skipped, and the
last valid command is held; the law's adaptive state is not touched by a bad sample."""

from __future__ import annotations

import json
import re
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from conftest import make_ros_env, next_domain_id
from quad_rbf_ipid.laws.controller import Controller
from quad_rbf_ipid.messages import OdometryCodec
from sim_node.plant.config import load
from sim_node.experiments.runner import run_profile

REPO = Path(__file__).resolve().parents[1]
PAPER = str(REPO / "config" / "paper.yaml")
PEER = str(REPO / "test" / "fault_peer.py")
N = 300
BAD_ODOM = {50: 1, 120: 2, 200: 3}          # NaN position, zero quaternion, truncated bytes
BAD_CMD = {40: 1, 90: 2, 150: 3}            # NaN speed, beyond the limit, wrong names
#: every test here starts DDS participants or processes (conftest.py: the tiers)
pytestmark = [pytest.mark.dds, pytest.mark.timeout(180)]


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


def _controller_against_peer(tmp_path: Path, env: dict, role: str, *params: str) -> str:
    """Run the controller node (paper profile, ``params`` overrides) against ``fault_peer.py ROLE``
    (in.npz -> out.npz in tmp_path); both must exit 0; returns the controller's log."""
    extra = [a for p in ("publish_internals:=false", *params) for a in ("-p", p)]
    ctl = subprocess.Popen(
        [sys.executable, "-m", "quad_rbf_ipid.controller_node", "--ros-args", "--params-file", PAPER, *extra],
        env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, stdin=subprocess.DEVNULL)
    try:
        peer = subprocess.run([sys.executable, PEER, role, str(tmp_path / "in.npz"), str(tmp_path / "out.npz")],
                              env=env, capture_output=True, text=True, timeout=120)
    finally:
        code, log = _stop(ctl)
    assert peer.returncode == 0, peer.stderr[-2000:]
    assert code == 0, log[-2000:]
    assert "Traceback" not in log and "Exception in" not in log, log[-2000:]   # SIGINT is a clean stop
    return log


def _expected_commands(states: np.ndarray, skipped: set[int]) -> np.ndarray:
    """The commands the controller node must send for odometry ``states`` (N×12), samples ``skipped``
    answered with the held command: the law sees only the others (decoded as the node decodes them),
    with t = k h; after a skipped sample its differences span the periods since the last valid one."""
    law = Controller(load("paper").controller())
    codec = OdometryCodec()
    expect = np.full((len(states), 4), np.nan)
    last, last_k = None, None
    for k in range(len(states)):
        if k in skipped:
            expect[k] = last
            continue
        _, s = codec.decode(codec.encode(k * 1_000_000, tuple(states[k])))
        last = law.step(k * 0.001, s, None, 1 if last_k is None else k - last_k)
        last_k = k
        expect[k] = last
    return expect


def test_controller_skips_malformed_odometry_and_holds_its_command(tmp_path, headless):
    env = _env()
    states = headless.series["state"]
    corrupt = np.zeros(N, dtype=int)
    for k, c in BAD_ODOM.items():
        corrupt[k] = c
    np.savez(tmp_path / "in.npz", state=states, corrupt=corrupt)
    log = _controller_against_peer(tmp_path, env, "plant")
    w = np.load(tmp_path / "out.npz")["w"]

    # held where the sample was malformed (the stamp is still readable in all three)
    np.testing.assert_allclose(w, _expected_commands(states, set(BAD_ODOM)), rtol=1e-7, atol=1e-6)
    for k in BAD_ODOM:
        np.testing.assert_array_equal(w[k], w[k - 1])
    assert "malformed odometry" in log
    assert "3 malformed odometry samples skipped" in log


def _plant_against_controller_peer(tmp_path: Path, w: np.ndarray, bad: dict[int, int]):
    """The plant node (lockstep, paper profile, N samples, sample log) against ``fault_peer.py controller``
    answering with the speeds ``w``, malformed as ``bad`` (sample -> code) says; the plant must exit 0.
    Returns (completed plant process, run summary, sample-log path)."""
    env = _env()
    corrupt = np.zeros(N, dtype=int)
    for k, c in bad.items():
        corrupt[k] = c
    np.savez(tmp_path / "in.npz", w=w, corrupt=corrupt)
    peer = subprocess.Popen([sys.executable, PEER, "controller", str(tmp_path / "in.npz"), str(tmp_path / "out.npz")],
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    summary, samples = tmp_path / "summary.json", tmp_path / "samples.npz"
    try:
        plant = subprocess.run(
            [sys.executable, "-m", "sim_node.rig.plant_node", "--ros-args", "--params-file", PAPER,
             "-p", f"duration:={N * 0.001}", "-p", f"summary_path:={summary}", "-p", f"log_path:={samples}",
             "-p", "command_timeout:=5.0"],
            env=env, capture_output=True, text=True, timeout=120)
    finally:
        _stop(peer)
    assert plant.returncode == 0, plant.stderr[-2000:]
    return plant, json.loads(summary.read_text()), samples


def test_plant_rejects_malformed_commands_and_holds_the_last_valid_one(tmp_path, headless):
    w = headless.series["rotor_speeds"]
    plant, s, samples = _plant_against_controller_peer(tmp_path, w, BAD_CMD)
    assert s["rejected_commands"] == 3
    assert s["missed_commands"] == 0, plant.stderr[-3000:]   # a rejected answer releases the step at once
    assert s["steps"] == N
    used = np.load(samples)["rotor_speeds"]
    for k in BAD_CMD:
        np.testing.assert_array_equal(used[k], used[k - 1])
    good = [k for k in range(N) if k not in BAD_CMD]
    np.testing.assert_array_equal(used[good], w[good])
    assert np.all(np.isfinite(np.load(samples)["state"]))
    assert "rejecting rotor command" in plant.stderr + plant.stdout


def test_realtime_watchdog_switches_to_safe_output_and_recovers(tmp_path, headless):
    """Stale odometry in realtime mode: after watchdog_timeout the controller publishes the safe
    output (hover thrust, no torque: four equal rotor speeds), and steps again when odometry returns."""
    env = _env()
    np.savez(tmp_path / "in.npz", state=headless.series["state"], gap=np.array([100, 200]))
    log = _controller_against_peer(tmp_path, env, "stale", "mode:=realtime", "watchdog_timeout:=0.02")
    rows = np.load(tmp_path / "out.npz")["rows"]
    t_rx, stamp, w = rows[:, 0], rows[:, 1], rows[:, 2:]
    equal = np.ptp(w, axis=1) < 1e-9
    hover = np.sqrt(0.5 * 9.81 / (4 * 1.8e-4))
    # during the gap (after the watchdog fired): the safe output, stamped with the last sample answered
    safe = equal & (np.abs(w[:, 0] - hover) < 1e-6) & (t_rx < 0.29)   # (the stream ends at 0.3 s)
    # repeated every watchdog_timeout / 4 = 5 ms over the ~80 ms left: about 16 idle; how many depends
    # on how often a loaded machine runs the timer (the same count fell to 5 in the test below)
    assert safe.sum() >= 2
    assert np.all(stamp[safe] < 0.1)
    assert np.all((t_rx[safe] > 0.1) & (t_rx[safe] < 0.26))
    # afterwards: the law again, on the new samples
    after = (stamp >= 0.2) & (t_rx < 0.29)
    assert after.sum() >= 50 and not safe[after].any()
    assert "publishing the safe output" in log and "odometry is back" in log


def test_bad_configuration_fails_at_start_with_exit_2(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("controller:\n  ros__parameters:\n    ipid:\n      kp: [8.0, 8.0]\n")
    env = _env()
    node = subprocess.run([sys.executable, "-m", "quad_rbf_ipid.controller_node", "--ros-args", "--params-file",
                           str(bad)], env=env, capture_output=True, text=True, timeout=60)
    assert node.returncode == 2
    assert "ipid.kp" in node.stderr + node.stdout and "wrong length" in node.stderr + node.stdout
    run = subprocess.run([sys.executable, "-m", "sim_node.cli", "run", "--profile", str(bad), "--duration", "1",
                          "--out", str(tmp_path / "run")], env=env, capture_output=True, text=True, timeout=60)
    assert run.returncode == 2
    assert str(bad) in run.stderr and "controller.ipid.kp" in run.stderr and "expected" in run.stderr
    assert not (tmp_path / "run" / "logs").exists()          # no node was started


def test_link_faults_keep_the_realtime_loop_bounded(tmp_path):
    """Issue #5: in realtime mode, on the paper scenario (paper profile), the loop stays bounded at
    5 % dropped odometry plus 2 ms delay (fault relay) at little tracking cost; the TDE's u(t-h) is
    the plant's applied input on (nearly) every step (tde_feedback auto)."""
    from sim_node.commands.faults import run_scenarios

    rows = run_scenarios("paper", "proposed", 5.0, tmp_path, say=lambda s: None, scenarios={
        "baseline (relay, no faults)": {}, "5 % drops + 2 ms delay": {"drop": 0.05, "delay": 0.002}})
    base, faulty = rows
    assert base["bounded"] and faulty["bounded"], (base["exit_codes"], faulty["exit_codes"])
    assert base["odom_dropped"] == 0 and faulty["odom_dropped"] > 100
    for r in rows:
        assert r["tde_applied_steps"] > 0.95 * r["controller_steps"], r
    for ax in ("x", "y", "z", "psi"):      # the tracking cost of the faults is small
        assert faulty["rmse_after_3s"][ax] < 1.5 * base["rmse_after_3s"][ax] + 0.01, ax


def test_sigkilled_recorder_neither_stalls_the_realtime_loop_nor_loses_the_bag(tmp_path):
    """Recorder SIGKILLed 2 s into a realtime run: the loop does not stall (with Fast DDS's default
    20 s participant lease, writers to the dead reader blocked for 2 s at a time: config/fastdds_sil.xml;
    with the 2 s lease, once in 12-36 runs with a core busy, from its shared-memory port:
    config/fastdds_recorder.xml),
    and the bag, recovered, opens in both readers with at most the last second lost."""
    from sim_node.commands import faults

    (row,) = faults.run_process_scenarios("paper", "proposed", 9.0, tmp_path, say=lambda s: None, scenarios={
        "recorder SIGKILL": ("realtime", [(2.0, faults._kill_recorder)], True)})
    assert row["bounded"] and row["steps"] == row["steps_planned"]
    bag = row["bag"]
    assert bag["readable"] and bag["readers_agree"] and bag["odom_gap_free"], bag
    assert 0.0 <= bag["lost_s"] <= 1.0 and bag["odom_messages"] > 1000, bag
    summary = json.loads((tmp_path / "recorder_SIGKILL" / "summary.json").read_text())
    # no 2 s stalls (what the default 20 s lease gave); how fast the loop runs is for the benchmarks
    assert summary["realtime"]["jitter_max_us"] < 1_000_000, summary["realtime"]


def _shm_ports_of_a_lone_recorder(tmp_path: Path, env: dict[str, str]) -> set[str]:
    """The Fast DDS shared-memory ports a recorder (recorder_spec's command and environment) maps
    while it is the only participant of its domain: its own, if it opened any."""
    import time

    from conftest import stop_process, wait_for_text
    from sim_node.rig.sil import recorder_spec

    tmp_path.mkdir(parents=True)
    spec = recorder_spec(tmp_path / "bag")
    log = tmp_path / "recorder.log"
    with open(log, "wb") as f:
        p = subprocess.Popen(spec.argv, env={**env, **(spec.env or {})}, stdout=f, stderr=subprocess.STDOUT,
                             stdin=subprocess.DEVNULL)
    try:
        wait_for_text(log, "recording to", 60)
        time.sleep(0.5)
        maps = Path(f"/proc/{p.pid}/maps").read_text()
    finally:
        stop_process(p)
    return {line.split()[-1] for line in maps.splitlines() if "/dev/shm/fastrtps_port" in line}


def test_the_recorder_offers_the_loop_no_shared_memory_port(tmp_path, monkeypatch):
    """A reader SIGKILLed while the loop's writers push to its Fast DDS shared-memory port blocked
    them about 2 s (plant and controller at once): 2 of 5 realtime runs with 8 such readers killed
    and a core busy, 0 of 8 with UDP readers; 1 in 12-36 runs of the recorder SIGKILL test above.
    So the recorder (config/fastdds_recorder.xml) opens no shared-memory port: its readers take
    UDP.  The control, the nodes' profile (a profile of the user's own wins), opens one: the check
    sees a port when there is one."""
    env = _env()
    assert not _shm_ports_of_a_lone_recorder(tmp_path / "recorder_profile", env)
    own = tmp_path / "own_profile.xml"
    own.write_text((REPO / "config" / "fastdds_sil.xml").read_text())
    monkeypatch.setenv("FASTRTPS_DEFAULT_PROFILES_FILE", str(own))
    env["FASTRTPS_DEFAULT_PROFILES_FILE"] = str(own)
    assert _shm_ports_of_a_lone_recorder(tmp_path / "own_profile", env)


@pytest.mark.parametrize("kill_after_s", [0.6, 1.3, 2.1])
def test_controller_killed_and_restarted_mid_run(tmp_path, kill_after_s):
    """Lockstep: the plant waits (command_timeout), counts the missed steps and holds the last
    command; a restarted controller picks up bumplessly (its first u(t-h) is the input the plant
    holds, from rotor_speeds/applied) and the run completes, whenever the kill comes."""
    import time

    from conftest import start_module, stop_process, wait_for_text

    env = _env()
    # the controllers' readers over UDP (config/fastdds_recorder.xml): a SIGKILLed shared-memory reader
    # can block the plant's publishes ~2 s (test_the_recorder_offers_the_loop_no_shared_memory_port),
    # which once shrank the gap to 3 steps; this test is about the plant's wait/hold and the bumpless
    # pick-up, not about Fast DDS's shared-memory transport
    env_ctl = {**env, "FASTRTPS_DEFAULT_PROFILES_FILE": str(REPO / "config" / "fastdds_recorder.xml")}
    plog, clog1, clog2 = tmp_path / "plant.log", tmp_path / "ctl1.log", tmp_path / "ctl2.log"
    summary, samples = tmp_path / "summary.json", tmp_path / "samples.npz"
    ctl = start_module("quad_rbf_ipid.controller_node", "--ros-args", "--params-file", PAPER, env=env_ctl,
                       log=clog1)
    plant = start_module("sim_node.rig.plant_node", "--ros-args", "--params-file", PAPER, "-p", "duration:=4.0",
                         "-p", "real_time_factor:=1.0", "-p", "command_timeout:=0.02", "-p", f"summary_path:={summary}",
                         "-p", f"log_path:={samples}", env=env, log=plog)
    ctl2 = None
    try:
        wait_for_text(plog, "peers matched", 60)
        time.sleep(kill_after_s)
        ctl.kill()                       # SIGKILL: no goodbye
        ctl.wait(10)
        time.sleep(0.3)
        ctl2 = start_module("quad_rbf_ipid.controller_node", "--ros-args", "--params-file", PAPER, env=env_ctl,
                            log=clog2)
        assert plant.wait(90) == 0
    finally:
        stop_process(plant)
        stop_process(ctl)
        if ctl2 is not None:
            stop_process(ctl2)
    s = json.loads(summary.read_text())
    assert s["steps"] == s["steps_planned"] and not s["diverged"]
    logs = "\n".join(f"--- {p.name}\n{p.read_text()[-2500:]}" for p in (plog, clog1, clog2) if p.is_file())
    assert s["missed_commands"] > 10, logs                 # the gap, waited for and counted
    z = np.load(samples)
    k = z["command_k"]
    held = np.nonzero(k != np.arange(k.size))[0]           # steps integrated with a held command
    assert held.size == s["missed_commands"]
    runs = np.split(held, np.nonzero(np.diff(held) != 1)[0] + 1)
    gap = max(runs, key=len)                               # the kill: one contiguous gap after it
    assert gap[0] > 300 and gap.size > 10
    assert np.all(k[gap] == gap[0] - 1)                    # the last command before the kill, held
    for late in runs:                                      # a loaded machine may stall an answer past the
        assert np.all(k[late] == late[0] - 1)              # 20 ms command_timeout: counted, held, resumed
    assert sum(r.size for r in runs if r is not gap) < 0.02 * k.size
    after = np.arange(gap[-1] + 1, k.size)
    assert after.size > 500
    assert np.mean(k[after] == after) > 0.98               # the restarted controller answers the steps
    log2 = clog2.read_text()
    assert "controller ready" in log2 and "= the input the plant holds" in log2
    assert "no command for k" in plog.read_text()
    # bumpless: the restarted law takes the held input as its u(t-h).  Replayed here: a fresh law
    # stepped on the recorded samples from the one it joined at, with that u(t-h), gives the first
    # command the plant applied, to 1e-6 rad/s.  (How far that command is from the held one is the
    # law's answer to the drift during the gap, which grows with the gap, i.e. with how loaded the
    # machine is: 1.33 N once, after 241 steps, where this test asked < 1 N.)  A law starting from
    # u(-h) = 0 on its own memory commands something else.
    from quad_rbf_ipid import mixer as mix

    cp = load(PAPER).controller()
    k0 = int(after[0])
    w_held = tuple(float(w) for w in z["rotor_speeds"][k0 - 1])
    u_held = mix.forward(mix.MixerParams(cp.mixer_b, cp.mixer_l, cp.mixer_d), w_held)[:4]
    k_join = int(re.search(r"joining at k = (\d+)", log2).group(1))
    assert gap[0] <= k_join <= k0, (gap[0], k_join, k0)

    def replay(u_prev: tuple | None) -> np.ndarray:   # the restarted law from the sample it joined at to k0
        law = Controller(cp)
        for k in range(k_join, k0 + 1):
            w = law.step(k * cp.h, tuple(float(v) for v in z["state"][k]), u_prev=u_prev)
        return np.array(w)

    w_bumpless, w_cold = replay(u_held), replay(None)   # None: its own memory, from u(-h) = 0
    b = cp.mixer_b
    thrust = b * np.sum(z["rotor_speeds"] ** 2, axis=1)
    print(f"kill at {kill_after_s} s: gap {gap.size} steps, thrust held {thrust[k0 - 1]:.3f} N, first after "
          f"{thrust[k0]:.3f} N (replayed: {b * np.sum(w_bumpless ** 2):.3f} N; from u(-h) = 0, k {k_join}..{k0}: "
          f"{b * np.sum(w_cold ** 2):.3f} N)")
    np.testing.assert_allclose(z["rotor_speeds"][k0], w_bumpless, rtol=0, atol=1e-6)
    # the replay tells the two starts apart (the cold start catches up within tens of steps, so by k0
    # it may be close, never equal)
    assert np.max(np.abs(w_cold - z["rotor_speeds"][k0])) > 1e-3
    # and the restarted controller brings the vehicle back near its reference (within 5 cm over the
    # run's last 0.2 s; the drift it inherits grows with the gap: 8 cm after a 241-step gap)
    ez = np.abs(z["state"][after, 2] - z["ref"][after, 2])
    assert ez[-200:].max() < 0.05, (ez[0], ez.max(), ez[-200:].max())


def test_controller_says_when_the_plant_steps_at_another_period(tmp_path):
    """plant step_size 2 ms, controller control_period 1 ms: the run goes on (lockstep answers every
    sample) but the controller logs, once, that the periods differ."""
    from sim_node.rig.sil import SilConfig, run_sil

    r = run_sil(SilConfig("paper", "proposed", 0.1, "lockstep", tmp_path, plant_overrides={"step_size": 0.002},
                          sample_log=False))
    log = r.logs["controller"].read_text()
    assert "is the plant's step_size different from the controller's control_period" in log
    assert log.count("is the plant's step_size different") == 1


# -- hostile input over DDS: stamps, absurd values, rotor names --------------------------------

HOSTILE_EXTRA = {60: 1, 110: 2, 160: 3, 210: 4}     # nanosec >= 1e9, negative s, 10 s ahead, 2^31 - 1 s


def test_lockstep_controller_skips_hostile_stamps_and_absurd_values_without_reset(tmp_path, headless):
    """Extra odometry samples with impossible or implausible stamps are counted and skipped (no
    answer, no reset, no effect on the law); a finite but absurd sample (1e300 m) is malformed:
    skipped and answered with the held command.  Every other command equals the law's."""
    env = _env()
    states = headless.series["state"]
    corrupt, extra = np.zeros(N, dtype=int), np.zeros(N, dtype=int)
    corrupt[250] = 4
    for k, c in HOSTILE_EXTRA.items():
        extra[k] = c
    np.savez(tmp_path / "in.npz", state=states, corrupt=corrupt, extra=extra)
    log = _controller_against_peer(tmp_path, env, "plant")
    w = np.load(tmp_path / "out.npz")["w"]
    np.testing.assert_allclose(w, _expected_commands(states, {250}), rtol=1e-7, atol=1e-6)
    assert "3 malformed odometry samples skipped, 2 implausible stamps skipped" in log
    # (warnings are throttled to one a second: the first of each kind is logged)
    assert "stamp nanosec 1500000000 is not below 1e9" in log and "samples ahead of the last one" in log
    assert "resetting" not in log


def test_realtime_controller_keeps_answering_after_a_future_stamp(tmp_path, headless):
    """Realtime: one sample stamped 10 s ahead (and one at 2^31 - 1 s, one with nanosec >= 1e9)
    must not silence the controller: every later sample is still answered, no safe output."""
    env = _env()
    extra = np.zeros(N, dtype=int)
    extra[100], extra[150], extra[200] = 3, 4, 1
    np.savez(tmp_path / "in.npz", state=headless.series["state"], gap=np.array([0, 0]), extra=extra)
    log = _controller_against_peer(tmp_path, env, "stale", "mode:=realtime", "watchdog_timeout:=0.02")
    rows = np.load(tmp_path / "out.npz")["rows"]
    k = np.round(rows[:, 1] * 1000).astype(int)
    assert k.max() < N                                   # nothing answered at a hostile stamp
    answered = set(k.tolist())
    assert len(answered & set(range(101, N))) >= 0.95 * (N - 101)
    hover = np.sqrt(0.5 * 9.81 / (4 * 1.8e-4))
    safe = (np.ptp(rows[:, 2:], axis=1) < 1e-9) & (np.abs(rows[:, 2] - hover) < 1e-6)
    assert not safe[rows[:, 0] < 0.29].any()             # no safe output while the stream runs
    assert "2 implausible stamps skipped" in log and "1 malformed odometry samples skipped" in log


@pytest.mark.parametrize("gap_code", [1, 5])
def test_realtime_watchdog_cannot_be_bypassed_by_stamps(tmp_path, headless, gap_code):
    """Realtime: odometry keeps arriving but every sample in the gap has an unusable stamp
    (nanosec >= 1e9, or 10 / 20 s ahead by turns, never agreeing on a timeline): the law cannot
    step, so after watchdog_timeout the safe output goes out, saying why, and the law takes over
    again after the gap."""
    env = _env()
    np.savez(tmp_path / "in.npz", state=headless.series["state"], gap=np.array([100, 200]),
             gap_code=np.array(gap_code))
    log = _controller_against_peer(tmp_path, env, "stale", "mode:=realtime", "watchdog_timeout:=0.02")
    rows = np.load(tmp_path / "out.npz")["rows"]
    t_rx, stamp, w = rows[:, 0], rows[:, 1], rows[:, 2:]
    hover = np.sqrt(0.5 * 9.81 / (4 * 1.8e-4))
    safe = (np.ptp(w, axis=1) < 1e-9) & (np.abs(w[:, 0] - hover) < 1e-6) & (t_rx < 0.29)
    # how many go out depends on how often the 5 ms watchdog timer gets the CPU (about 16 in the
    # 80 ms idle; 5 once with a busy suite beside it, where this asked >= 8): at least one, and
    # only in the gap (stamped with the last good sample)
    assert safe.sum() >= 1 and np.all(stamp[safe] < 0.1)
    assert "publishing the safe output" in log and "odometry is back" in log
    assert ("malformed" if gap_code == 1 else "implausible stamps") in log.split("publishing the safe output")[0]
    after = (stamp >= 0.2) & (t_rx < 0.29)
    assert after.sum() >= 50 and not safe[after].any()


BAD_NAMES = {40: 4, 90: 5, 150: 6, 200: 7}   # duplicate name, five names, five speeds, 5000 rad/s


def test_plant_rejects_bad_rotor_names_and_speeds_beyond_the_vehicle_limit(tmp_path, headless):
    """rotor_speeds must name rotor_1..rotor_4 once each with one speed each; the default limit is
    20 hover speeds (1650 rad/s here), so 5000 rad/s (accepted by the old fixed 10 000) is refused."""
    plant, s, samples = _plant_against_controller_peer(tmp_path, headless.series["rotor_speeds"], BAD_NAMES)
    out = plant.stderr + plant.stdout
    assert s["rejected_commands"] == 4, out[-3000:]
    assert abs(s["rotor_speed_limit"] - 20 * np.sqrt(0.5 * 9.81 / (4 * 1.8e-4))) < 1e-6
    used = np.load(samples)["rotor_speeds"]
    for k in BAD_NAMES:
        np.testing.assert_array_equal(used[k], used[k - 1])
    assert "more than once" in out           # the first one (warnings are throttled to one a second)


HOSTILE_COMMAND = r"""
import sys, time, rclpy
from rclpy.experimental import EventsExecutor
from nav_msgs.msg import Odometry
from sensor_msgs.msg import JointState
from quad_rbf_ipid.ros_runtime import lockstep_qos
from quad_rbf_ipid.messages import RotorSpeedsCodec, decode_stamp
rclpy.init()
n = rclpy.create_node("hostile_commander")
seen = []
n.create_subscription(Odometry, "odom", lambda b: seen.append(decode_stamp(b)), lockstep_qos(), raw=True)
pub = n.create_publisher(JointState, "rotor_speeds", lockstep_qos())
ex = EventsExecutor(); ex.add_node(n)
end = time.monotonic() + 60
while (not seen or seen[-1] < 500_000_000) and time.monotonic() < end:
    ex.spin_once(timeout_sec=0.01)
pub.publish(RotorSpeedsCodec().encode_speeds(seen[-1] + 10_000_000_000, (90.0, 90.0, 90.0, 90.0)))
t = time.monotonic() + 0.5
while time.monotonic() < t:
    ex.spin_once(timeout_sec=0.01)
print("sent", file=sys.stderr)
"""


@pytest.mark.timeout(120)
def test_realtime_plant_does_not_latch_on_a_future_command(tmp_path):
    """Realtime: one valid rotor_speeds stamped 10 s ahead is refused (stamped after the newest
    published sample); the plant keeps applying the controller's commands and the run stays bounded."""
    from sim_node.rig.sil import ProcessSpec, SilConfig, run_sil

    hostile = ProcessSpec("hostile", [sys.executable, "-c", HOSTILE_COMMAND], odom_subscriber=True)
    r = run_sil(SilConfig("paper", "proposed", 2.0, "realtime", tmp_path / "run", sample_log=False,
                          extra_processes=[hostile]))
    s = r.summary
    assert r.exit_codes["plant"] == 0 and not s["diverged"], r.exit_codes
    a = s["answers"]
    assert a["implausible_stamps"] == 1
    assert a["in_time"] + a["late"] >= 0.9 * s["steps"]          # still answered and applied
    assert "after the newest published sample" in r.logs["plant"].read_text()
