"""``quadsil run``: plant and controller as ROS 2 nodes over DDS (two processes, or composed)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from quad_rbf_ipid.exit_codes import EXIT_DIVERGED, EXIT_OK, EXIT_USAGE
from quad_rbf_ipid.metrics import format_table
from sim_node.commands.common import (
    add_compare_option, add_live_options, add_run_options, compare_names, live_settings, number, out_dir,
    print_comparisons,
)


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "run", help="SIL run over ROS 2 (plant and controller nodes, Fast DDS)",
        description="Start the plant and controller nodes (separate processes, or one process with "
        "--composed) on an isolated ROS_DOMAIN_ID, run the scenario, stop everything and print the "
        "doc/equations.md §15 metrics table.  Every run is recorded (rosbag2, MCAP) and reported: the run folder "
        "(--out, default runs/<timestamp>-<controller>/) gets bag/, report/ (report.md, metrics.json, "
        "plots, from the bag alone), samples.npz, summary.json, metrics.json and logs/.")
    add_run_options(p)
    p.add_argument("--mode", choices=("lockstep", "realtime"), default="lockstep",
                   help="lockstep: deterministic, one step per command (default); realtime: wall-clock 1 kHz")
    p.add_argument("--composed", action="store_true", help="both nodes in one process on one EventsExecutor")
    p.add_argument("--domain-id", type=number(int, 0, 232), default=None,
                   help="ROS_DOMAIN_ID (default: $ROS_DOMAIN_ID, else a random one in 100-199, or in 'LO-HI' from "
                        "$QUADSIL_DOMAIN_RANGE, e.g. 200-216 for a second rig on this machine)")
    p.add_argument("--real-time-factor", type=number(float, 0.0, 1e3), default=None,
                   help="lockstep pacing: 1.0 = real time, 0 = as fast as possible (default: the profile's)")
    p.add_argument("--cpu-priority", type=number(int, 0, 99), default=None, metavar="P",
                   help="realtime: SCHED_FIFO priority 1-99 of plant and controller, 0 for normal scheduling "
                   "(default: 50, so the 1 kHz loop pre-empts the recorder and other work; the nodes say so if "
                   "the system refuses)")
    add_compare_option(p, "run (over DDS, one after the other)")
    p.add_argument("--quiet", action="store_true", help="print only the tables (no progress line either)")
    p.add_argument("--no-record", action="store_true", help="no bag (and so no report)")
    p.add_argument("--no-report", action="store_true", help="record, but do not write report/ (plots take ~5 s)")
    p.add_argument("--runs-dir", default="runs", help="where run folders go when --out is not given (default: runs)")
    add_live_options(p)
    p.set_defaults(func=main)


def main(args: argparse.Namespace) -> int:
    from sim_node.rig.sil import SilConfig, run_sil

    compare = compare_names(args)
    live = live_settings(args)
    names = compare or (args.controller,)
    if args.domain_id is not None and not 0 <= args.domain_id <= 232:
        print("quadsil run: error: --domain-id must be in 0..232", file=sys.stderr)
        return EXIT_USAGE
    if not args.out:                     # checked here, not as a type: argparse would check the default too
        try:
            out_dir(args.runs_dir)
        except argparse.ArgumentTypeError as exc:
            print(f"quadsil run: error: argument --runs-dir: {exc}", file=sys.stderr)
            return EXIT_USAGE
    prio = None if args.cpu_priority is None else {"cpu_priority": args.cpu_priority}
    say = (lambda s: None) if args.quiet else (lambda s: print(s, file=sys.stderr))
    from sim_node.bag.recorder import new_run_dir
    from sim_node.rig.progress import showing

    record = not args.no_record
    results = []
    reports = []
    for name in names:
        if args.out:
            out = Path(args.out) / (name or "run") if compare else Path(args.out)
        else:
            out = new_run_dir(args.runs_dir, name or _profile_variant(args.profile))
        with showing(not args.quiet, name or _profile_variant(args.profile)) as progress:
            r = run_sil(SilConfig(args.profile, name, args.duration, args.mode, out, composed=args.composed,
                                  domain_id=args.domain_id, real_time_factor=args.real_time_factor, log=say,
                                  record=record, controller_overrides=prio, plant_overrides=prio,
                                  progress=progress, **live))
        results.append(r)
        if r.bag is not None and r.bag.is_dir() and not args.no_report:
            reports.append(_report([r.bag], r.out_dir / "report", say))
        s = r.summary or {}
        if s:
            rate = s.get("steps_per_s")
            say(f"{r.controller}: {s.get('steps')}/{s.get('steps_planned')} samples in {s.get('wall_s', 0):.2f} s"
                + (f" ({rate:,.0f} steps/s)" if rate else "")
                + f", missed commands {s.get('missed_commands')}; output {r.out_dir}")
            rt = s.get("realtime")
            if rt and rt.get("rate_hz"):
                say(f"{r.controller}: realtime {rt['rate_hz']:.1f} Hz, period jitter p50 {rt['jitter_p50_us']:.0f} us, "
                    f"p99 {rt['jitter_p99_us']:.0f} us, max {rt['jitter_max_us']:.0f} us")
                a = s.get("answers") or {}
                at = a.get("answer_time") or {}
                if at.get("p50_us") is not None:
                    say(f"{r.controller}: samples answered in time {a['in_time']}, late {a['late']}, never "
                        f"{a['never']} (of {s.get('steps')}); answer time p50 {at['p50_us']:.0f} us, p99 "
                        f"{at['p99_us']:.0f} us, max {at['max_us']:.0f} us after the tick")
        if r.diverged:
            say(f"{r.controller}: DIVERGED ({s.get('divergence')}) at t = {s.get('divergence_time'):.3f} s; "
                f"kept {s.get('steps')} samples")
        if r.died:
            from sim_node.rig.sil import describe_death

            print(f"quadsil run: {r.controller}: {describe_death(r.died)}; stopped the others, kept what was "
                  f"recorded in {r.out_dir}; its last error lines ({r.died['log']}):\n"
                  + "\n".join(f"  {ln}" for ln in r.died["lines"]), file=sys.stderr)
        elif r.timed_out_s is not None:
            print(f"quadsil run: {r.controller}: the run did not finish within its wall-clock limit "
                  f"({r.timed_out_s:.0f} s; a very busy machine, or a stuck process); stopped it and kept "
                  f"{s.get('steps', 0)} of {s.get('steps_planned', '?')} samples in {r.out_dir}", file=sys.stderr)
        elif not r.ok:
            print(f"quadsil run: {r.controller}: process exit codes {r.exit_codes}; logs in {r.out_dir / 'logs'}",
                  file=sys.stderr)
            for log in r.logs.values():
                if log.is_file():
                    tail = log.read_text(errors="replace").splitlines()[-8:]
                    print(f"--- {log.name}\n" + "\n".join(tail), file=sys.stderr)
    for r in results:
        if r.metrics:
            print(format_table(r.metrics))
            print()
    if compare and all(r.metrics for r in results):
        print_comparisons([r.metrics for r in results], args.out)
    if compare and record and not args.no_report and all(r.bag is not None and r.bag.is_dir() for r in results):
        from sim_node.commands.report import default_out

        bags = [r.bag for r in results]
        reports.append(_report(bags, Path(args.out) / "compare" if args.out else default_out(bags), say))
    for r in results:
        print(f"run folder: {r.out_dir}" + (f"  (bag: {r.bag})" if r.bag is not None else ""), file=sys.stderr)
    for rep in reports:
        if rep is not None:
            print(f"report: {rep / 'report.md'}", file=sys.stderr)
    codes = [r.exit_code() for r in results]
    if any(c == EXIT_USAGE for c in codes):
        return EXIT_USAGE
    if any(c not in (EXIT_OK, EXIT_DIVERGED) for c in codes):
        return max(c for c in codes if c not in (EXIT_OK, EXIT_DIVERGED))
    return EXIT_DIVERGED if any(c == EXIT_DIVERGED for c in codes) else EXIT_OK


def _profile_variant(profile: str) -> str:
    from sim_node.plant.config import load

    return load(profile).controller().variant


def _report(bags: list[Path], out: Path, say) -> Path | None:
    """``quadsil report`` of the run's bag(s) into ``out``; None (and a note) if it failed."""
    from sim_node.bag.report import make_report

    try:
        rep = make_report(bags, out)
    except Exception as exc:  # noqa: BLE001 - the run itself succeeded; say why there is no report
        print(f"quadsil run: no report for {', '.join(map(str, bags))}: {exc}", file=sys.stderr)
        return None
    for note in rep.notes:      # a bag that lacks messages: its report's metrics cover less than the run
        print(f"quadsil run: warning: {note}", file=sys.stderr)
    say(f"report: {out}/ (report.md, metrics.json, plots)")
    return out
