"""What a SIGKILLed reader does to the realtime loop, per Fast DDS transport of the readers.

Runs ``--runs`` realtime SIL runs (plant + controller, the paper profile, ``--duration`` s).
In each, ``--readers`` extra processes read what the recorder reads (odom, /clock,
rotor_speeds, rotor_speeds/applied) and do nothing else; from 1 s on they are SIGKILLed one by
one, every 1.2 s.  Per run it prints the plant's longest tick period and the controller's
longest gap between arrivals: a reader that dies holding its shared-memory port has frozen
both loops for about 2 s.

``--transport shm``: the readers use the nodes' profile (config/fastdds_sil.xml: shared memory
and UDP, as every node but the recorder); ``udp``: the recorder's (config/fastdds_recorder.xml:
UDP readers only).  ``--busy N`` keeps N cores busy with plain busy loops.

    python benchmarks/bench_reader_kill.py --transport shm --busy 1 --runs 5
    python benchmarks/bench_reader_kill.py --transport udp --busy 1 --runs 8

Measured 2026-12-15 (2 cores, one busy): shm 2 of 5 runs froze 2.0 s; udp 0 of 8 (worst tick
period 48 ms).  Nothing is asserted: the figures are what they are.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]

READER = r"""
import rclpy
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from rclpy.experimental import EventsExecutor
rclpy.init()
n = rclpy.create_node("doomed_reader")
subs = [n.create_subscription(Odometry, "odom", lambda m: None, 10),
        n.create_subscription(Clock, "/clock", lambda m: None, 10)]
subs += [n.create_subscription(JointState, t, lambda m: None, 10) for t in ("rotor_speeds", "rotor_speeds/applied")]
ex = EventsExecutor()
ex.add_node(n)
while True:
    ex.spin_once(timeout_sec=0.1)
"""


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--transport", choices=("shm", "udp"), default="shm", help="the readers' profile (default shm)")
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--readers", type=int, default=8, help="readers per run, killed one by one (default 8)")
    ap.add_argument("--duration", type=float, default=12.0, help="seconds per run (default 12)")
    ap.add_argument("--busy", type=int, default=0, help="busy-loop processes meanwhile (default 0)")
    ap.add_argument("--out", type=Path, default=None, help="run folders (default: a temporary folder)")
    args = ap.parse_args(argv)
    sys.path.insert(0, str(REPO))
    from sim_node.rig.sil import ProcessSpec, SilConfig, run_sil

    profile = REPO / "config" / ("fastdds_sil.xml" if args.transport == "shm" else "fastdds_recorder.xml")
    out = args.out or Path(tempfile.mkdtemp(prefix="bench-reader-kill-"))
    busy = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(args.busy)]

    def killer(name: str):
        def act(children) -> None:  # noqa: ANN001
            p = children.procs[name]
            p.kill()
            p.wait(5)
        return act

    frozen = 0
    try:
        for r in range(args.runs):
            names = [f"reader{i}" for i in range(args.readers)]
            specs = [ProcessSpec(n, [sys.executable, "-c", READER], odom_subscriber=True,
                                 env={"FASTRTPS_DEFAULT_PROFILES_FILE": str(profile)}) for n in names]
            events = [(1.0 + 1.2 * i, killer(n)) for i, n in enumerate(names)]
            res = run_sil(SilConfig("paper", "proposed", args.duration, "realtime", out / f"run{r}",
                                    extra_processes=specs, events=events))
            rt = (res.summary or {}).get("realtime") or {}
            worst_ms = (rt.get("jitter_max_us") or float("nan")) / 1e3
            frozen += worst_ms > 1000.0
            print(f"run {r + 1}/{args.runs} ({args.transport}): longest tick period {worst_ms:.1f} ms, "
                  f"rate {rt.get('rate_hz') or 0:.0f} Hz, missed {(res.summary or {}).get('missed_commands')}",
                  flush=True)
    finally:
        for b in busy:
            b.kill()
    print(f"{args.transport}: {frozen} of {args.runs} runs froze for more than 1 s "
          f"({args.readers} readers SIGKILLed per run, {args.busy} busy loop(s)); folders in {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
