"""Recorder throughput, CPU and bag size; SIGKILL loss.

    PYTHONPATH=. python benchmarks/bench_recorder.py [--steps 5000] [--realtime-s 20] [--kills 3] [--domain 60]

1. full speed: the fake run (test/bag_fake_publisher.py: 5 topics per step,
   published as pre-serialized bytes as fast as DDS takes them) into the
   recorder; prints messages/s and MB/s the recorder sustained, its CPU %
   (psutil, user+system over the publishing window) and whether every message
   made it;
2. real time: ``--realtime-s`` seconds at 1 kHz (odom, rotor_speeds, reference,
   internals + /clock), the recorder's CPU % and the bag size (zstd and none);
3. ``--kills`` SIGKILLs at a random step of a 1 kHz run, then recovery: the sim
   time lost between the step published last and the last step kept.

No assertions (shared, noisy machine).
"""

from __future__ import annotations

import argparse
import json
import random
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from sim_node.rig.sil import child_env

ROOT = Path(__file__).resolve().parent.parent
FAKE = ROOT / "test" / "bag_fake_publisher.py"


def recorder(out: Path, domain: int, **params) -> subprocess.Popen:
    from sim_node.bag.recorder import recorder_process_spec

    params.setdefault("param_nodes", ["fake_plant"])
    argv, extra = recorder_process_spec(out, extra_params=params)
    p = subprocess.Popen(argv, env={**child_env(domain), **extra}, stdout=subprocess.PIPE,
                         stderr=subprocess.STDOUT, text=True)
    # the "recording to" line, not wait_recorder_started (the bag file): it comes after the subscriptions exist
    while "recording to" not in (p.stdout.readline() or "recording to"):
        pass
    return p


def fake(domain: int, *args) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, str(FAKE), "--wait-subs", "1", *map(str, args)], env=child_env(domain),
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def cpu_of(pid: int):
    import psutil

    return psutil.Process(pid)


def wait_publishing(f: subprocess.Popen) -> None:
    """Block until the fake starts publishing (it prints 'step 0' with --progress)."""
    while True:
        line = f.stdout.readline()
        if not line or line.startswith("step 0"):
            return


def full_speed(steps: int, domain: int, tmp: Path, compression: str) -> dict:
    bag = tmp / f"full-{compression}"
    rec = recorder(bag, domain, compression=compression)
    proc = cpu_of(rec.pid)
    truth = tmp / f"truth-{compression}.json"
    f = fake(domain, "--steps", steps, "--rate", 0, "--progress", "--truth", truth)
    wait_publishing(f)
    c0, t0 = proc.cpu_times(), time.monotonic()
    f.communicate()
    c1, t1 = proc.cpu_times(), time.monotonic()
    rec.send_signal(signal.SIGINT)
    out, _ = rec.communicate()
    tr = json.loads(truth.read_text())
    from sim_node.bag.reader import topic_messages

    msgs = topic_messages(bag)
    data = [m for m in msgs if not m[0].startswith("/quadsil") and m[0] != "/parameter_events"]
    n = len(data)
    payload = sum(len(m[2]) for m in data)
    cpu = (c1.user + c1.system - c0.user - c0.system)
    wall = tr["wall_s"]
    return {"compression": compression, "steps": steps, "messages": n, "expected": 5 * steps,
            "publish_wall_s": wall, "msgs_per_s": n / wall, "MB_per_s": payload / wall / 1e6,
            "recorder_cpu_pct": 100 * cpu / max(t1 - t0, 1e-9), "publish_retries": tr.get("publish_retries"),
            "bag_MB": sum(p.stat().st_size for p in bag.iterdir()) / 1e6}


def realtime(seconds: float, domain: int, tmp: Path, compression: str) -> dict:
    steps = int(seconds * 1000)
    bag = tmp / f"rt-{compression}"
    rec = recorder(bag, domain, compression=compression)
    proc = cpu_of(rec.pid)
    f = fake(domain, "--steps", steps, "--rate", 1000, "--progress")
    wait_publishing(f)
    c0, t0 = proc.cpu_times(), time.monotonic()
    f.communicate()
    c1, t1 = proc.cpu_times(), time.monotonic()
    rec.send_signal(signal.SIGINT)
    rec.communicate()
    mcap = next(bag.glob("*.mcap"))
    cpu = (c1.user + c1.system - c0.user - c0.system)
    return {"compression": compression, "sim_s": seconds, "recorder_cpu_pct": 100 * cpu / max(t1 - t0, 1e-9),
            "mcap_MB": mcap.stat().st_size / 1e6}


def kill_loss(domain: int, tmp: Path, i: int, rng: random.Random) -> dict:
    from sim_node.bag.recover import recover
    from sim_node.bag.reader import topic_messages
    from sim_node.bag.storage import cdr_stamp_ns

    bag = tmp / f"kill{i}"
    rec = recorder(bag, domain)
    at = rng.randrange(300, 2500, 100)
    f = fake(domain, "--steps", 3000, "--rate", 1000, "--progress")
    while True:
        line = f.stdout.readline()
        if not line or line.startswith(f"step {at}"):
            break
    rec.send_signal(signal.SIGKILL)
    rec.communicate()
    f.kill()
    f.communicate()
    res = recover(bag)
    odom = [cdr_stamp_ns(raw) for _t, _ts, raw in topic_messages(bag, ["/odom"])]
    last = (odom[-1] / 1e6) if odom else -1
    return {"killed_at_step": at, "kept_steps": len(odom), "lost_ms": at - last, "status": res.status}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=5000)
    ap.add_argument("--realtime-s", type=float, default=20.0)
    ap.add_argument("--kills", type=int, default=3)
    ap.add_argument("--domain", type=int, default=60)
    args = ap.parse_args()
    rng = random.Random(0)
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        for comp in ("zstd", "none"):
            r = full_speed(args.steps, args.domain, tmp, comp)
            print(f"full speed ({comp}): {r['messages']}/{r['expected']} messages, {r['msgs_per_s']:,.0f} msgs/s, "
                  f"{r['MB_per_s']:.1f} MB/s, recorder CPU {r['recorder_cpu_pct']:.0f} %, "
                  f"publish retries {r['publish_retries']}, bag {r['bag_MB']:.1f} MB", flush=True)
        if args.realtime_s > 0:
            for comp in ("zstd", "none"):
                r = realtime(args.realtime_s, args.domain, tmp, comp)
                print(f"real time {r['sim_s']:g} s at 1 kHz ({comp}): recorder CPU {r['recorder_cpu_pct']:.0f} %, "
                      f"bag {r['mcap_MB']:.1f} MB", flush=True)
        for i in range(args.kills):
            r = kill_loss(args.domain, tmp, i, rng)
            print(f"SIGKILL at step {r['killed_at_step']}: kept {r['kept_steps']} steps, lost {r['lost_ms']:.0f} ms "
                  f"of sim time ({r['status']})", flush=True)


if __name__ == "__main__":
    main()
