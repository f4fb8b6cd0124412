"""``quadsil soak``: load and soak checks (back-to-back lockstep runs, a long realtime run).

Measures what a long test campaign relies on: every lockstep run records every
step (no missed commands), memory of the node processes does not grow (RSS
sampled once a second with psutil), and no process is left behind after a run.
Prints the figures and writes ``soak.json``.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

from quad_rbf_ipid.exit_codes import EXIT_FAIL, EXIT_OK, EXIT_USAGE
from sim_node.commands.common import ABS_MAX_DURATION_S, MAX_DURATION_S, add_force, duration, number, out_dir


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("soak", help="back-to-back lockstep runs and a long realtime run: memory, losses, leftovers",
                       description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--profile", default="paper")
    p.add_argument("--controller", default="proposed")
    p.add_argument("--runs", type=number(int, 0, 10_000), default=20,
                   help="lockstep runs back to back (default 20; 0 = none, only the realtime run)")
    p.add_argument("--run-duration", type=duration, default=3.0, help="sim seconds per lockstep run (default 3)")
    p.add_argument("--realtime-duration", type=number(float, 0.0, ABS_MAX_DURATION_S), default=300.0,
                   help="realtime run length [s] (default 300; 0 = no realtime run)")
    p.add_argument("--out", type=out_dir, default=None,
                   help="folder for the runs and soak.json (default: a temp folder)")
    p.add_argument("--quiet", action="store_true", help="no progress line while a run goes")
    add_force(p, ("run_duration", MAX_DURATION_S), ("realtime_duration", MAX_DURATION_S))
    p.set_defaults(func=main)


class RssSampler:
    """Samples the RSS [MiB] of this process' children (the nodes) once per ``period`` seconds.
    :meth:`mark_stepping` notes when the run began stepping (:attr:`stepping_s`, on the samples' clock):
    samples before it may be of a node still importing its modules."""

    def __init__(self, period: float = 1.0) -> None:
        import psutil

        self._psutil, self.period = psutil, period
        self.samples: list[tuple[float, dict[str, float]]] = []
        self.stepping_s: float | None = None
        self._stop = threading.Event()
        self._t0 = time.monotonic()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def mark_stepping(self) -> None:
        """The run is stepping now (its first progress report past step 0); only the first call counts."""
        if self.stepping_s is None:
            self.stepping_s = time.monotonic() - self._t0

    def _run(self) -> None:
        me = self._psutil.Process()
        while not self._stop.wait(self.period):
            row: dict[str, float] = {}
            for c in me.children(recursive=True):
                try:
                    cmd = " ".join(c.cmdline())
                    name = next((n for n in ("plant_node", "controller_node", "recorder") if n in cmd), None)
                    if name:
                        row[name] = row.get(name, 0.0) + c.memory_info().rss / 2**20
                except (self._psutil.NoSuchProcess, self._psutil.AccessDenied):
                    continue
            if row:
                self.samples.append((time.monotonic() - self._t0, row))

    def __enter__(self) -> "RssSampler":
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self._thread.join()

    def curve(self, name: str) -> list[tuple[float, float]]:
        return [(t, r[name]) for t, r in self.samples if name in r]


def leftover_processes() -> list[str]:
    import psutil

    return [" ".join(c.cmdline()) for c in psutil.Process().children(recursive=True) if c.is_running()]


def growth(curve: list[tuple[float, float]], skip_s: float = 5.0, tail_s: float = 3.0,
           stepping_s: float | None = None) -> dict[str, float | None]:
    """RSS start (first sample after ``skip_s`` of warm-up), end (last sample before the final
    ``tail_s``, i.e. before shutdown), and end/start - 1.  ``stepping_s``: when the run began stepping
    (:meth:`RssSampler.mark_stepping`): the warm-up counts from there, and a run too short for the window
    takes its samples from there on, never one of a node still starting (a sample 1 s after the start
    found the plant at 8.6 MiB, importing, with a core busy: a +600 % "growth")."""
    t_end = curve[-1][0] if curve else 0.0
    t0 = stepping_s or 0.0
    pts = ([v for t, v in curve if t0 + skip_s <= t <= t_end - tail_s]
           or [v for t, v in curve if t >= t0] or [v for _, v in curve])
    if not pts:
        return {"start_mib": None, "end_mib": None, "growth": None}
    return {"start_mib": pts[0], "end_mib": pts[-1], "growth": pts[-1] / pts[0] - 1.0}


def main(args: argparse.Namespace) -> int:
    from sim_node.rig.progress import showing
    from sim_node.rig.sil import SilConfig, run_sil

    say = lambda s: print(s, file=sys.stderr)  # noqa: E731
    if args.runs == 0 and args.realtime_duration == 0:
        say("quadsil soak: error: nothing to run (--runs 0 and --realtime-duration 0); give one of them a value")
        return EXIT_USAGE
    out = Path(args.out) if args.out else Path(tempfile.mkdtemp(prefix="quadsil-soak-"))
    result: dict = {"lockstep": [], "realtime": None}
    ok = True
    parent = __import__("psutil").Process()
    rss0 = None                 # measured after the first run (imports and caches settle)
    for i in range(args.runs):
        with showing(not args.quiet, f"soak: lockstep {i + 1}/{args.runs}") as pr:
            r = run_sil(SilConfig(args.profile, args.controller, args.run_duration, "lockstep",
                                  out / f"lockstep-{i:02d}", record=True, progress=pr))
        s = r.summary or {}
        left = leftover_processes()
        row = {"run": i, "exit_code": r.exit_code(), "steps": s.get("steps"), "steps_planned": s.get("steps_planned"),
               "missed_commands": s.get("missed_commands"), "steps_per_s": s.get("steps_per_s"),
               "leftover_processes": left, "quadsil_rss_mib": parent.memory_info().rss / 2**20}
        result["lockstep"].append(row)
        if rss0 is None:
            rss0 = parent.memory_info().rss
        ok &= (row["exit_code"] == EXIT_OK and row["missed_commands"] == 0 and row["steps"] == row["steps_planned"]
               and not left)
        say(f"soak: lockstep {i + 1}/{args.runs}: {row['steps']}/{row['steps_planned']} steps, missed "
            f"{row['missed_commands']}, {row['steps_per_s'] or 0:,.0f} steps/s, leftovers {len(left)}")
    result["quadsil_rss_growth"] = parent.memory_info().rss / rss0 - 1.0 if rss0 else 0.0
    if args.realtime_duration > 0:
        with RssSampler() as rss, showing(not args.quiet, "soak: realtime") as pr:
            def progress(p: Any) -> None:
                if p.k > 0:
                    rss.mark_stepping()
                if pr is not None:
                    pr(p)

            # no in-memory sample log (it grows by design); the recorder keeps the data on disk
            r = run_sil(SilConfig(args.profile, args.controller, args.realtime_duration, "realtime",
                                  out / "realtime", record=True, sample_log=False,
                                  timeout=args.realtime_duration + 120.0, progress=progress))
        s = r.summary or {}
        rt = {"exit_code": r.exit_code(), "realtime": s.get("realtime"), "steps": s.get("steps"),
              "leftover_processes": leftover_processes(),
              "rss": {n: growth(rss.curve(n), stepping_s=rss.stepping_s)
                      for n in ("plant_node", "controller_node", "recorder")},
              "rss_curve": rss.samples[:: max(1, len(rss.samples) // 30)]}
        result["realtime"] = rt
        ok &= rt["exit_code"] == 0 and not rt["leftover_processes"] and all(
            g["growth"] is None or g["growth"] <= 0.10 for g in rt["rss"].values())
    (out / "soak.json").write_text(json.dumps(result, indent=2) + "\n")
    ls = result["lockstep"]
    print(f"soak: {len(ls)} lockstep runs: missed commands {sum(r['missed_commands'] or 0 for r in ls)}, "
          f"steps {sum(r['steps'] or 0 for r in ls)}/{sum(r['steps_planned'] or 0 for r in ls)}, "
          f"leftover processes {sum(len(r['leftover_processes']) for r in ls)}, "
          f"quadsil RSS growth {result['quadsil_rss_growth'] * 100:+.1f} %")
    if result["realtime"]:
        rt = result["realtime"]
        rate = (rt["realtime"] or {}).get("rate_hz")
        print(f"soak: realtime {args.realtime_duration:g} s: exit {rt['exit_code']}, rate {rate} Hz, "
              f"leftovers {len(rt['leftover_processes'])}")
        for n, g in rt["rss"].items():
            if g["start_mib"] is not None:
                print(f"  RSS {n}: {g['start_mib']:.1f} MiB -> {g['end_mib']:.1f} MiB ({g['growth'] * 100:+.1f} %)")
    print(f"soak: {'OK' if ok else 'PROBLEMS'}; details in {out}/soak.json")
    return EXIT_OK if ok else EXIT_FAIL
