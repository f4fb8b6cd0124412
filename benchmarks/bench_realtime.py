"""Realtime loop figures: how many samples the controller answers in time, over recorded runs.

Runs ``quadsil run --mode realtime``'s scenario (plant, controller and bag
recorder as three processes over Fast DDS, the paper profile) ``--runs``
times and prints, per run and summarised, what the plant says happened to
each sample it published (see :mod:`sim_node.rig.plant_node`): answered in time
(before the next 1 kHz tick), late, or never; and the answer time (odometry
publish -> command receive) p50 / p99 / max.

Load options reproduce a busy machine: ``--busy N`` starts N plain busy-loop
processes, ``--odom-reader`` a second node that reads ``odom`` (RELIABLE,
like a user's node or ``ros2 topic hz``).  ``--cpu-priority P`` runs plant
and controller under SCHED_FIFO priority P (0: normal scheduling).

    python benchmarks/bench_realtime.py --runs 10 --duration 10
    python benchmarks/bench_realtime.py --runs 5 --busy 1 --odom-reader --json out.json

Nothing is asserted: the machine may be shared, the figures are what they are.
"""

from __future__ import annotations

import argparse
import json
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

READER = r"""
import sys, rclpy
from nav_msgs.msg import Odometry
from rclpy.experimental import EventsExecutor
rclpy.init()
n = rclpy.create_node("odom_reader")
count = [0]
n.create_subscription(Odometry, "odom", lambda m: count.__setitem__(0, count[0] + 1), 10)
ex = EventsExecutor(); ex.add_node(n)
try:
    while rclpy.ok():
        ex.spin_once(timeout_sec=0.1)
except KeyboardInterrupt:
    pass
print(count[0], file=sys.stderr)
"""


def one_run(out: Path, profile: str, duration: float, domain_id: int, cpu_priority: int | None,
            odom_reader: bool) -> dict[str, Any]:
    from sim_node.rig.sil import child_env, SilConfig, run_sil

    reader = None
    if odom_reader:
        reader = subprocess.Popen([sys.executable, "-c", READER], env=child_env(domain_id),
                                  stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    over = None if cpu_priority is None else (
        {"cpu_priority": cpu_priority} if cpu_priority else {"cpu_priority": 0, "cpu_core": -1, "cpu_latency_us": -1})
    try:
        r = run_sil(SilConfig(profile, None, duration, "realtime", out, domain_id=domain_id, record=True,
                    controller_overrides=over, plant_overrides=over))
    finally:
        if reader is not None:
            reader.send_signal(2)
            try:
                reader.wait(10)
            except subprocess.TimeoutExpired:
                reader.kill()
    s = r.summary or {}
    n = s.get("steps") or 0
    a = s.get("answers")
    if a is None:       # a plant from before the answer accounting: missed = not there by the next tick
        a = {"in_time": n - s.get("missed_commands", 0), "late": s.get("missed_commands"), "never": None,
             "answer_time": s.get("latency")}
    at = a.get("answer_time") or {}
    bad = (a.get("late", 0) or 0) + (a.get("never", 0) or 0)
    return {"exit_codes": r.exit_codes, "published": n, "in_time": a.get("in_time"), "late": a.get("late"),
            "never": a.get("never"), "late_or_never_pct": 100.0 * bad / n if n else None,
            "answer_p50_us": at.get("p50_us"), "answer_p99_us": at.get("p99_us"), "answer_max_us": at.get("max_us"),
            "tick_jitter_p99_us": (s.get("realtime") or {}).get("jitter_p99_us"),
            "rate_hz": (s.get("realtime") or {}).get("rate_hz")}


class _Kept:
    """A folder that stays (``--keep``), used like a TemporaryDirectory."""

    def __init__(self, path: str) -> None:
        self.path = path

    def __enter__(self) -> str:
        Path(self.path).mkdir(parents=True, exist_ok=True)
        return self.path

    def __exit__(self, *exc: object) -> None:
        pass


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--runs", type=int, default=10)
    ap.add_argument("--duration", type=float, default=10.0, help="sim seconds per run (default 10)")
    ap.add_argument("--profile", default="paper")
    ap.add_argument("--busy", type=int, default=0, help="busy-loop processes to run alongside (default 0)")
    ap.add_argument("--odom-reader", action="store_true", help="a second node reading odom at 1 kHz")
    ap.add_argument("--cpu-priority", type=int, default=None,
                    help="SCHED_FIFO priority of plant and controller (default: run_sil's realtime settings: "
                    "priority 50, one core each, CPU wake-up latency request 0; 0 = normal scheduling, "
                    "unpinned, no latency request)")
    ap.add_argument("--domain-id", type=int, default=141)
    ap.add_argument("--json", default=None, help="also write the rows here")
    ap.add_argument("--keep", default=None, help="keep the run folders (bags, logs) under this folder")
    args = ap.parse_args(argv)

    busy = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(args.busy)]
    rows = []
    try:
        with (tempfile.TemporaryDirectory() if args.keep is None else _Kept(args.keep)) as tmp:
            for i in range(args.runs):
                t0 = time.monotonic()
                row = one_run(Path(tmp) / f"run{i}", args.profile, args.duration, args.domain_id,
                              args.cpu_priority, args.odom_reader)
                row["wall_s"] = time.monotonic() - t0
                rows.append(row)
                if row["late_or_never_pct"] is None:         # the run did not finish: keep what it left
                    kept = Path(tempfile.mkdtemp(prefix="bench-realtime-failed-"))
                    shutil.copytree(Path(tmp) / f"run{i}", kept / f"run{i}", dirs_exist_ok=True)
                    row["kept"] = str(kept)
                    print(f"run {i + 1}/{args.runs}: FAILED, exit codes {row['exit_codes']}; folder kept in {kept}",
                          file=sys.stderr, flush=True)
                    continue
                print(f"run {i + 1}/{args.runs}: {row['in_time']} in time, {row['late']} late, {row['never']} never "
                      f"of {row['published']} ({row['late_or_never_pct']:.2f} %); answer p50 "
                      f"{row['answer_p50_us']:.0f} us p99 {row['answer_p99_us']:.0f} us "
                      f"max {row['answer_max_us']:.0f} us; "
                      f"exit {row['exit_codes']}", file=sys.stderr, flush=True)
    finally:
        for p in busy:
            p.kill()
            p.wait()
    load = (f"{args.busy} busy loop(s)" if args.busy else "idle") + (" + odom reader" if args.odom_reader else "")
    print(f"\nrealtime, profile {args.profile}, {args.runs} recorded runs of {args.duration:g} s, {load}, "
          + ("run_sil's realtime scheduling (FIFO 50, pinned, latency request 0)" if args.cpu_priority is None
             else f"cpu_priority {args.cpu_priority}") + "\n")
    print("| run | in time | late | never | late or never | answer p50 / p99 / max [us] | tick jitter p99 [us] |")
    print("|---|---|---|---|---|---|---|")
    for i, r in enumerate(rows):
        if r["late_or_never_pct"] is None:
            print(f"| {i + 1} | FAILED: exit codes {r['exit_codes']} (folder {r.get('kept')}) | | | | | |")
            continue
        print(f"| {i + 1} | {r['in_time']} | {r['late']} | {r['never']} | {r['late_or_never_pct']:.2f} % | "
              f"{r['answer_p50_us']:.0f} / {r['answer_p99_us']:.0f} / {r['answer_max_us']:.0f} | "
              f"{r['tick_jitter_p99_us']:.0f} |")
    done = [r for r in rows if r["late_or_never_pct"] is not None]
    if len(done) < len(rows):
        print(f"\n{len(rows) - len(done)} of {len(rows)} runs FAILED (not in the figures below)")
    if not done:
        return 1
    pct = [r["late_or_never_pct"] for r in done]
    p99 = [r["answer_p99_us"] for r in done]
    print(f"\nlate or never: median {statistics.median(pct):.2f} %, worst {max(pct):.2f} %; "
          f"answer p99: median {statistics.median(p99):.0f} us, worst {max(p99):.0f} us")
    if args.json:
        Path(args.json).write_text(json.dumps({"args": vars(args), "rows": rows}, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
