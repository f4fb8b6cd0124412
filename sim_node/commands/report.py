"""``quadsil report BAG [BAG_B] [--out DIR]``: doc/equations.md §15 metrics and the paper's figures from bags."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from quad_rbf_ipid.exit_codes import EXIT_FAIL, EXIT_OK, EXIT_USAGE


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "report", help="metrics table and plots from a recorded bag (or several, compared)",
        description="Read a run's bag (rosbag2, MCAP) and compute the doc/equations.md §15 metrics exactly as "
        "the live run did; write metrics.json, the paper's figures (PNG) and report.md into --out.  With two bags "
        "(e.g. proposed and pid) print the ratio tables; with more, one table per metric with the best per "
        "axis marked; every figure overlays all runs (one colour per run, the same in every figure).  A bag "
        "left by a killed recorder is recovered first (see `quadsil bag-recover`).  A damaged bag (checksums, "
        "metadata.yaml) is refused with one error line and exit 1, no numbers; after `quadsil bag-recover` "
        "its report covers the intact part and says so (PARTIAL DATA).")
    p.add_argument("bags", nargs="+", metavar="BAG", help="bag directory (one, or several to compare)")
    p.add_argument("--out", default=None,
                   help="output folder (default: BAG/../report; for bags runs/<A>/bag, runs/<B>/bag, ...: "
                   "runs/compare-<A>-vs-<B>[-vs-...])")
    p.add_argument("--labels", nargs="+", default=None, metavar="NAME",
                   help="run names for a comparison, one per bag (default: each bag's controller)")
    p.add_argument("--no-plots", action="store_true", help="tables and metrics.json only")
    p.add_argument("--no-claims", action="store_true",
                   help="leave out report.md's side-by-side table of the paper's claims over the committed profiles "
                   "(headless runs; the claims measured on the bags stay)")
    p.set_defaults(func=main)


def default_out(bags: list[Path]) -> Path:
    if len(bags) == 1:
        return bags[0].resolve().parent / "report"
    run = lambda p: p.parent if p.name == "bag" else p  # noqa: E731  (runs/<run>/bag -> runs/<run>)
    dirs = [run(x.resolve()) for x in bags]
    return dirs[0].parent / ("compare-" + "-vs-".join(d.name for d in dirs))


def main(args: argparse.Namespace) -> int:
    from sim_node.bag.recover import RecoverError
    from sim_node.bag.report import make_report, tables

    bags = [Path(b) for b in args.bags]
    from sim_node.bag.report import MAX_RUNS

    if len(bags) > MAX_RUNS:
        print(f"quadsil report: error: give one bag, or up to {MAX_RUNS} to compare", file=sys.stderr)
        return EXIT_USAGE
    if args.labels is not None and len(args.labels) != len(bags):
        print(f"quadsil report: error: --labels: {len(args.labels)} names for {len(bags)} bags", file=sys.stderr)
        return EXIT_USAGE
    for b in bags:
        if not b.is_dir():
            print(f"quadsil report: error: {b}: no such bag directory", file=sys.stderr)
            return EXIT_USAGE
    out = Path(args.out) if args.out else default_out(bags)
    try:
        rep = make_report(bags, out, labels=args.labels, plots=not args.no_plots,
                          claims_profiles=not args.no_claims)
    except (RecoverError, ValueError) as exc:     # BagError included: one line, no numbers
        print(f"quadsil report: error: {exc}", file=sys.stderr)
        return EXIT_FAIL
    for note in rep.notes:
        print(f"quadsil report: note: {note}", file=sys.stderr)
    print(tables(rep.metrics, rep.labels if len(rep.metrics) > 2 else None))
    print(f"\nwrote {out}/ (report.md, metrics.json" + (f", {len(rep.figures)} figures" if rep.figures else "")
          + ")", file=sys.stderr)
    return EXIT_OK
