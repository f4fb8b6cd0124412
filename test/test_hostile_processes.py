"""Children of `quadsil run` end when it dies, even by SIGKILL, and the bag stays
readable.  A real `quadsil run` (plant, controller, recorder over Fast DDS) is killed mid-run."""

from __future__ import annotations

import subprocess
import sys
import time

import pytest

from conftest import REPO, make_ros_env, next_domain_id, wait_for_text

#: every test here starts DDS participants or processes (conftest.py: the tiers)
pytestmark = pytest.mark.dds

psutil = pytest.importorskip("psutil")


def _ended(p: "psutil.Process") -> bool:
    """Gone, or a zombie nobody reaped yet (it runs no code any more)."""
    try:
        return p.status() == psutil.STATUS_ZOMBIE
    except psutil.NoSuchProcess:
        return True


def test_sigkill_of_quadsil_run_ends_every_child_and_keeps_the_bag(tmp_path):
    from sim_node.bag.reader import read_run
    from sim_node.bag.recover import damage, needs_recovery

    dom = next_domain_id(60, 70)
    out = tmp_path / "run"
    log = open(tmp_path / "quadsil.log", "wb")
    p = subprocess.Popen([sys.executable, "-m", "sim_node.cli", "run", "--duration", "60", "--real-time-factor",
                          "1.0", "--out", str(out), "--no-report", "--domain-id", str(dom)],
                         env=make_ros_env(dom), stdout=log, stderr=subprocess.STDOUT, cwd=REPO,
                         stdin=subprocess.DEVNULL)
    kids: list = []
    try:
        wait_for_text(out / "logs" / "plant.log", "peers matched", timeout=90)
        from sim_node.rig.progress import read_progress

        deadline = time.monotonic() + 90                    # 1.5 s of sim time recorded (not of wall time:
        while time.monotonic() < deadline:                  # on a busy machine the loop runs slower)
            pr = read_progress(out / "progress.json")
            if pr is not None and pr.sim_s >= 1.5:
                break
            time.sleep(0.1)
        kids = psutil.Process(p.pid).children(recursive=True)
        names = {" ".join(k.cmdline()) for k in kids}
        for module in ("sim_node.rig.plant_node", "quad_rbf_ipid.controller_node", "sim_node.bag.recorder"):
            assert any(module in n for n in names), names
        p.kill()                                            # SIGKILL: quadsil cannot stop them itself
        p.wait(10)
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline and not all(_ended(k) for k in kids):
            time.sleep(0.2)
        alive = [" ".join(k.cmdline()) for k in kids if not _ended(k)]
        assert not alive, alive
    finally:
        log.close()
        for k in kids:                                      # never leave anything behind, pass or fail
            try:
                k.kill()
            except psutil.Error:
                pass
        if p.poll() is None:
            p.kill()
            p.wait()
    bag = out / "bag"
    # the recorder got SIGINT and closed its bag: complete and intact, no recovery needed
    assert needs_recovery(bag) is None and damage(bag) is None
    run = read_run(bag, recover=False)
    assert run.steps > 500 and not run.recovered          # > 0.5 s of the 1.5+ s of sim time


def test_parent_watch_refuses_to_start_when_the_parent_is_gone():
    """The fork/prctl race: a wrapper whose stated parent is not its parent does not run the command."""
    r = subprocess.run([sys.executable, "-m", "sim_node.rig.parent_watch", "--parent", "1", "--", sys.executable,
                        "-c", "print('ran')"], capture_output=True, text=True, timeout=30, cwd=REPO)
    assert r.returncode == 1 and "ran" not in r.stdout and "is gone" in r.stderr


def test_parent_watch_execs_the_command():
    """With the right parent the wrapper is replaced by the command (same pid, its exit code)."""
    import os

    code = "import os, sys; print(os.getpid()); sys.exit(7)"
    p = subprocess.Popen([sys.executable, "-m", "sim_node.rig.parent_watch", "--parent", str(os.getpid()), "--",
                          sys.executable, "-c", code], stdout=subprocess.PIPE, text=True, cwd=REPO)
    out, _ = p.communicate(timeout=30)
    assert p.returncode == 7 and int(out.strip()) == p.pid


def test_a_run_that_outlives_its_wall_clock_limit_is_a_failure_that_keeps_what_was_recorded(tmp_path):
    """The rig's wall-clock limit (SilConfig.timeout; by default generous, from the duration and pace) ends
    a run that would not finish: stopped in order, exit code 1 (not 0 with a truncated run), sil.json
    says so, the samples so far are kept."""
    import json

    from sim_node.rig.sil import SilConfig, run_sil

    out = tmp_path / "run"
    r = run_sil(SilConfig("paper", "proposed", 60.0, "lockstep", out, domain_id=next_domain_id(60, 70),
                          real_time_factor=1.0, timeout=4.0, record=False))
    assert r.timed_out_s == 4.0 and r.exit_code() == 1 and not r.ok
    assert r.exit_codes["plant"] == 0 and r.summary is not None and 0 < r.summary["steps"] < 60_000
    assert json.loads((out / "sil.json").read_text())["timed_out_s"] == 4.0
    assert (out / "samples.npz").is_file()
