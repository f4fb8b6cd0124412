"""``quadsil faults``: inject link faults over ROS 2 and tabulate what the rig did.

Each scenario runs the paper scenario in ``realtime`` mode (wall-clock 1 kHz,
the controller uses the latest odometry) with a fault relay
(:mod:`sim_node.fault_relay`) between the plant's ``odom`` and the
controller, and reports: messages lost or duplicated on the link, the plant's
late/missed commands, whether the loop stayed bounded, and the tracking
error against the fault-free baseline.
"""

from __future__ import annotations

import argparse
import json
import signal
import sys
import tempfile
from pathlib import Path

from quad_rbf_ipid import METRIC_AXES

#: name -> (drop probability, delay [s], duplicate probability)
SCENARIOS = {
    "baseline (relay, no faults)": (0.0, 0.0, 0.0),
    "5 % drops": (0.05, 0.0, 0.0),
    "2 ms delay": (0.0, 0.002, 0.0),
    "5 % drops + 2 ms delay": (0.05, 0.002, 0.0),
    "5 % duplicates": (0.0, 0.0, 0.05),
    "5 % malformed (truncated)": (0.0, 0.0, 0.0, 0.05),
}


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("faults", help="link faults (drops, delay, duplicates) over ROS 2: a table",
                       description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--profile", default="paper")
    p.add_argument("--controller", default="proposed")
    p.add_argument("--duration", type=float, default=10.0, help="seconds per scenario (default 10)")
    p.add_argument("--out", default=None, help="folder for runs and faults.json (default: a temp folder)")
    p.add_argument("--seed", type=int, default=0)
    p.set_defaults(func=main)


def relay_spec(out: Path, drop: float, delay: float, duplicate: float, seed: int, corrupt: float = 0.0):
    from sim_node.sil import ProcessSpec, python_module

    return ProcessSpec(
        name="fault_relay",
        argv=python_module("sim_node.fault_relay", "--ros-args", "-p", "input:=odom", "-p", "output:=odom_faulty",
                           "-p", f"drop:={drop}", "-p", f"delay:={delay}", "-p", f"duplicate:={duplicate}",
                           "-p", f"corrupt:={corrupt}", "-p", f"seed:={seed}",
                           "-p", f"summary_path:={out / 'relay.json'}"),
        odom_subscriber=False)   # it stands in for the controller on `odom`


def run_scenarios(profile: str, controller: str, duration: float, out: Path, seed: int = 0, say=print) -> list[dict]:
    from sim_node.sil import run_sil

    rows = []
    for name, (drop, delay, dup, *rest) in SCENARIOS.items():
        corrupt = rest[0] if rest else 0.0
        d = out / name.split(" (")[0].replace(" ", "_").replace("%", "pct").replace("+", "and")
        d.mkdir(parents=True, exist_ok=True)
        say(f"faults: {name} ...")
        r = run_sil(profile, controller, duration, "realtime", d, extra_processes=[relay_spec(d, drop, delay, dup, seed, corrupt)],
                    controller_remaps=["odom:=odom_faulty"], record=False)
        relay = json.loads((d / "relay.json").read_text()) if (d / "relay.json").is_file() else {}
        s = r.summary or {}
        m = r.metrics or {}
        rows.append({
            "fault": name, "drop": drop, "delay_s": delay, "duplicate": dup,
            "odom_sent": relay.get("received"), "odom_dropped": relay.get("dropped"),
            "odom_duplicated": relay.get("duplicated"), "odom_corrupted": relay.get("corrupted"),
            "late_commands": s.get("late_commands"), "missed_commands": s.get("missed_commands"),
            "rate_hz": (s.get("realtime") or {}).get("rate_hz"),
            "bounded": bool(m) and not m.get("diverged", True),
            "rmse": {ax: m["axes"][ax]["rmse"] for ax in METRIC_AXES} if m else None,
            "rmse_after_3s": {ax: m["axes"][ax]["rmse_after_3s"] for ax in METRIC_AXES} if m else None,
            "exit_codes": r.exit_codes,
        })
    return rows


def _kill_controller(children) -> None:
    children.procs["controller"].kill()          # SIGKILL: no chance to say goodbye
    children.procs["controller"].wait(10)


def _pause_plant(children) -> None:
    children.procs["plant"].send_signal(signal.SIGSTOP)


def _resume_plant(children) -> None:
    children.procs["plant"].send_signal(signal.SIGCONT)


#: name -> (mode, events (seconds after the plant starts, action)) for process faults
PROCESS_SCENARIOS = {
    "controller SIGKILL + restart": ("lockstep", [(1.5, _kill_controller), (2.0, lambda c: c.restart("controller"))]),
    "plant paused 0.3 s (stale odom)": ("realtime", [(1.5, _pause_plant), (1.8, _resume_plant)]),
}


def run_process_scenarios(profile: str, controller: str, duration: float, out: Path, say=print) -> list[dict]:
    """Process faults: what the plant counted, whether the run finished, tracking after 3 s."""
    from sim_node.sil import run_sil

    rows = []
    for name, (mode, events) in PROCESS_SCENARIOS.items():
        d = out / name.split(" (")[0].replace(" ", "_").replace("+", "and").replace(".", "")
        d.mkdir(parents=True, exist_ok=True)
        say(f"faults: {name} ...")
        plant_overrides = {"command_timeout": 0.02} if mode == "lockstep" else None
        r = run_sil(profile, controller, duration, mode, d, events=events, record=False,
                    real_time_factor=1.0 if mode == "lockstep" else None, plant_overrides=plant_overrides)
        s = r.summary or {}
        m = r.metrics or {}
        rows.append({
            "fault": name, "mode": mode, "missed_commands": s.get("missed_commands"),
            "late_commands": s.get("late_commands"), "steps": s.get("steps"), "steps_planned": s.get("steps_planned"),
            "bounded": bool(m) and not m.get("diverged", True),
            "rmse_after_3s": {ax: m["axes"][ax]["rmse_after_3s"] for ax in METRIC_AXES} if m else None,
            "exit_codes": r.exit_codes,
        })
    return rows


def format_process_faults(rows: list[dict]) -> str:
    lines = [f"{'fault':<34} {'mode':<9} {'steps':>11} {'missed':>7} {'bounded':>8} "
             + " ".join(f"{'e_' + ax:>9}" for ax in ("x", "y", "z", "psi"))]
    for r in rows:
        e = r["rmse_after_3s"] or {}
        lines.append(f"{r['fault']:<34} {r['mode']:<9} {r['steps']}/{r['steps_planned']:<5} "
                     f"{r['missed_commands'] if r['missed_commands'] is not None else '-':>7} {str(r['bounded']):>8} "
                     + " ".join("-".rjust(9) if e.get(ax) is None else f"{e[ax]:9.4f}" for ax in ("x", "y", "z", "psi")))
    return "\n".join(lines)


def format_faults(rows: list[dict]) -> str:
    base = rows[0]["rmse_after_3s"] or {}
    head = (f"{'fault':<28} {'lost':>6} {'dup':>5} {'bad':>5} {'rate Hz':>8} {'bounded':>8} "
            + " ".join(f"{'e_' + ax + ' (x base)':>16}" for ax in ("x", "y", "z", "psi")))
    lines = ["tracking: RMSE after 3 s, and its ratio to the fault-free baseline", head]
    for r in rows:
        e = r["rmse_after_3s"] or {}
        cells = []
        for ax in ("x", "y", "z", "psi"):
            v, b = e.get(ax), base.get(ax)
            cells.append("-".rjust(16) if v is None else f"{v:9.4f} ({v / b:4.2f})".rjust(16) if b else f"{v:16.4f}")
        rate = r["rate_hz"]
        lines.append(f"{r['fault']:<28} {r['odom_dropped'] if r['odom_dropped'] is not None else '-':>6} "
                     f"{r['odom_duplicated'] if r['odom_duplicated'] is not None else '-':>5} "
                     f"{r['odom_corrupted'] if r['odom_corrupted'] is not None else '-':>5} "
                     f"{rate if rate is None else f'{rate:.1f}':>8} {str(r['bounded']):>8} " + " ".join(cells))
    return "\n".join(lines)


def main(args: argparse.Namespace) -> int:
    out = Path(args.out) if args.out else Path(tempfile.mkdtemp(prefix="quadsil-faults-"))
    rows = run_scenarios(args.profile, args.controller, args.duration, out, args.seed,
                         say=lambda s: print(s, file=sys.stderr))
    print(format_faults(rows))
    prows = run_process_scenarios(args.profile, args.controller, args.duration, out,
                                  say=lambda s: print(s, file=sys.stderr))
    print()
    print("process faults (RMSE after 3 s):")
    print(format_process_faults(prows))
    (out / "faults.json").write_text(json.dumps({"link": rows, "process": prows}, indent=2, default=str) + "\n")
    print(f"faults: details in {out}/faults.json", file=sys.stderr)
    return 0 if all(r["bounded"] for r in rows + prows) else 1
