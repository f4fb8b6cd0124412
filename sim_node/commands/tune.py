"""``quadsil tune``: fair Optuna tuning of the controllers on the headless paper scenario."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from quad_rbf_ipid.exit_codes import EXIT_OK, EXIT_USAGE
from sim_node.commands.common import MAX_DURATION_S, add_force, duration, number


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "tune", help="tune controller gains with Optuna (one study per controller, same budget)",
        description="Tune each controller's parameters on the profile's scenario (default: paper) with Optuna "
        "TPE: the same --trials, seed policy, objective and stress constraints for every controller; search "
        "spaces in config/search_spaces.yaml; a law that file does not name is searched over a space derived from "
        "its declared parameters (doc/laws.md, \"Tuning a law\"). The studies live in OUT/study.db "
        "(sqlite; running again with "
        "the same --out resumes and adds --trials trials). Writes OUT/best_<controller>.yaml and, when both "
        "proposed and pid have a study, the merged OUT/tuned.yaml (or --write-tuned PATH). "
        "--heldout evaluates the merged profile on cases the tuner never saw; --heldout-only does just that "
        "for --profile.")
    p.add_argument("--controller", default="proposed,pid",
                   help="comma-separated controllers to tune: keys of the search-space file, or any law (registered or "
                   "module:Class; its space derived from its declared parameters); default: proposed,pid")
    p.add_argument("--trials", type=number(int, 1, 1_000_000), default=100,
                   help="trials per controller in this invocation (default: 100)")
    p.add_argument("--objective", default="rmse_sum", choices=("rmse_sum", "rmse_after_3s_sum", "log_rmse_sum"),
                   help="rmse_sum: sum over the six axes of RMSE / scale (scales in the search-space file)")
    p.add_argument("--profile", default="paper",
                   help="base profile: scenario, plant and untuned values (default: paper)")
    p.add_argument("--space", default=None, help="search-space YAML (default: config/search_spaces.yaml); its "
                   "spaces override the derived ones")
    p.add_argument("--seed", type=number(int, 0, 2**63 - 1), default=0, help="sampler seed (default: 0)")
    p.add_argument("--out", default="runs/tune", help="output folder, holds study.db (default: runs/tune)")
    p.add_argument("--duration", type=duration, default=None, help="scored run length [s] (default: the profile's)")
    p.add_argument("--batch", type=number(int, 1, 100_000), default=None,
                   help="trials per round (default: the search-space file's)")
    p.add_argument("--robust", type=number(int, 0, 100_000), default=0, metavar="N",
                   help="score each trial on N varied runs (the sweep's variations; every controller sees the "
                   "same draws, see --robust-draws): mean normalised RMSE sum, a diverged run counting "
                   "robust.failure_penalty of the search-space file; 0 = the nominal run (default)")
    p.add_argument("--robust-draws", choices=("per-trial", "same"), default="same",
                   help="with --robust: per-trial = trial t scored on its own N draws (the same for every "
                   "controller); same = every trial on the same N draws (common random numbers: the best trial "
                   "is not picked by drawing easy conditions; config/tuned_robust.yaml shows the difference). "
                   "Default: same")
    p.add_argument("--engine", choices=("kernel", "python"), default=None,
                   help="headless runs on the compiled kernel (default when available) or the reference loop")
    p.add_argument("--workers", type=number(int, 1, 4096), default=None,
                   help="local processes (default: all cores; 1 = in-process)")
    p.add_argument("--ray", default=None, metavar="ADDRESS",
                   help="evaluate trials on a Ray cluster (auto, host:port, ray://..., or 'local')")
    p.add_argument("--write-tuned", default=None, metavar="PATH",
                   help="where the merged proposed+pid profile goes (default: OUT/tuned.yaml)")
    p.add_argument("--notes", default=None, metavar="FILE", help="text file whose lines go into the profile header")
    p.add_argument("--heldout", action="store_true", help="after tuning, run the merged profile on the held-out cases")
    p.add_argument("--heldout-only", action="store_true",
                   help="no tuning: run --profile's proposed and pid on the held-out cases")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    add_force(p, ("duration", MAX_DURATION_S))
    p.set_defaults(func=main)


def main(args: argparse.Namespace) -> int:
    from sim_node.experiments.parallel import make_backend
    from sim_node.experiments import tuning as T
    from sim_node.experiments import search_space as S

    if args.trials < 0 or args.robust < 0:
        print("quadsil tune: error: --trials and --robust must be >= 0", file=sys.stderr)
        return EXIT_USAGE
    try:
        backend = make_backend(args.workers, args.ray)
    except RuntimeError as exc:
        print(f"quadsil tune: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    out = Path(args.out)
    with backend:
        if args.heldout_only:
            _write_heldout(out, T.heldout(args.profile, backend, duration=args.duration))
            return EXIT_OK
        controllers = tuple(x.strip() for x in args.controller.split(",") if x.strip())
        cfg = T.TuneConfig(controllers=controllers, trials=args.trials, objective=args.objective,
                           profile=args.profile, space=args.space, seed=args.seed, out=str(out),
                           duration=args.duration, batch=args.batch, robust=args.robust, engine=args.engine,
                           robust_draws=args.robust_draws)
        summary = T.tune(cfg, backend, progress=not args.quiet)
        spaces, settings = S.load_search_spaces(args.space)
        base = T.load(args.profile)
        base_vals = base.values("controller", T.CONTROLLER_SCHEMA)
        notes = Path(args.notes).read_text().splitlines() if args.notes else []
        scales = ', '.join(f'{a} {s:g}' for a, s in zip(T.METRIC_AXES, settings.scales))
        constraints = ', '.join(c.get('name', '?') for c in settings.constraints) or 'none'
        header_common = [
            f"Tuned with `quadsil tune` (sim_node/experiments/tuning.py): Optuna TPE, objective {args.objective} "
            f"(sum over x y z phi theta psi of RMSE / scale; scales {scales}),",
            f"base profile {base.name}, scenario {summary['duration_s']:g} s, seed {args.seed}, search spaces "
            f"{'config/search_spaces.yaml' if not args.space else args.space} (a law it does not name: derived from "
            f"its declared parameters); stress constraints: {constraints}.",
            "Keys marked 'tuned' differ from the base profile; everything else is the base profile's value.",
        ]
        if args.robust:
            header_common.insert(2, (
                f"Robust scoring (--robust {args.robust}): each trial = mean over {args.robust} varied runs (sweep "
                "variations, draws " + ("of trial 0 for every trial" if args.robust_draws == "same"
                                        else "seeded per trial index")
                + f", robust seed {settings.robust_seed}) of the score, a "
                f"diverged run counting {settings.robust_failure_penalty:g}."))
        tuned: dict[str, dict] = {}
        for cname in controllers:
            s = summary["controllers"][cname]
            if s.get("best_trial") is None:
                continue
            space = S.space_for(cname, spaces)
            ov, bt = T.best_overrides(summary["storage"], cname, args.objective, space,
                                      base_vals if cname in spaces else T._values_for_base(base, cname),
                                      args.robust, args.robust_draws)
            tuned[cname] = ov
            path = out / f"best_{cname.replace(':', '_')}.yaml"
            T.write_profile(path, base, ov, header=[
                f"Profile: best {cname} of study {T.study_name(cname, args.objective, args.robust, args.robust_draws)} "
                f"in {out / 'study.db'}",
                f"(trial #{bt.number} of {s['n_trials']}, score {bt.value:.6g}).", *header_common], notes=notes)
            print(f"wrote {path}", file=sys.stderr)
        # merged profile: needs a study for both (this run or an earlier one on the same storage)
        have = {}
        for cname in ("proposed", "pid"):
            if cname in tuned:
                have[cname] = tuned[cname]
                continue
            try:
                have[cname], _ = T.best_overrides(summary["storage"], cname, args.objective, spaces[cname], base_vals,
                                                  args.robust, args.robust_draws)
            except (KeyError, ValueError):
                pass
        laws = {}                                  # plug-in laws' studies (adrc, px4_cascade, ...)
        for cname, space in spaces.items():
            if cname in ("proposed", "pid") or not all(p.param.startswith(_law_prefix(space.variant))
                                                       for p in space.params):
                continue
            try:
                laws[space.variant] = tuned[cname] if cname in tuned else T.best_overrides(
                    summary["storage"], cname, args.objective, space, base_vals, args.robust, args.robust_draws)[0]
            except (KeyError, ValueError):
                pass
        merged_path = None
        if len(have) == 2:
            merged = T.merge_overrides(have["proposed"], have["pid"], laws)
            merged_path = Path(args.write_tuned) if args.write_tuned else out / "tuned.yaml"
            T.write_profile(merged_path, base, merged, header=[
                f"Profile `{merged_path.stem}`, tuned on profile `{args.profile}`: each controller with its own",
                f"tuned values, so that `quadsil sim --compare --profile {merged_path}` runs tuned proposed",
                "against tuned pid:",
                "ipid.* / rbf.* / robust.* from the best trial of the `proposed` study (they are used by the",
                "I-PID family only) and pid.* from the best trial of the `pid` study (used by variant pid only);",
                "the position loop and everything else are shared and equal (the base profile's)."
                + (" Plug-in laws' own parameters (" + ", ".join(f"{_law_prefix(v)}*" for v in laws)
                   + ") from the best trial of their studies (each used by that law only)." if laws else ""),
                f"Studies: {out / 'study.db'} ("
                + ", ".join(f"{c}: {T.study_name(c, args.objective, args.robust, args.robust_draws)}"
                            for c in have) + ").",
                *header_common], notes=notes)
            print(f"wrote {merged_path}", file=sys.stderr)
        for cname, s in summary["controllers"].items():
            print(f"{cname}: best score {s['best_value']:.5g} (trial #{s['best_trial']} of {s['n_trials']}; "
                  f"base profile score {s['base_value'] if s['base_value'] is None else round(s['base_value'], 5)}); "
                  f"trial states {s['states']}")
            if s.get("best_rmse"):
                print("   rmse " + " ".join(f"{a} {v:.5g}" for a, v in zip(T.METRIC_AXES, s["best_rmse"])))
        if args.heldout and merged_path is not None:
            _write_heldout(out, T.heldout(str(merged_path), backend))
    return EXIT_OK


def _write_heldout(out: Path, h: dict) -> None:
    """OUT/heldout.json and heldout.txt, and the table on stdout."""
    from sim_node.experiments import tuning as T

    out.mkdir(parents=True, exist_ok=True)
    (out / "heldout.json").write_text(json.dumps(h, indent=2) + "\n")
    text = T.format_heldout(h)
    (out / "heldout.txt").write_text(text + "\n")
    print(text)


def _law_prefix(variant: str) -> str:
    """``adrc.``: the parameter prefix of a plug-in law (``builtin.`` for the built-in variants)."""
    from quad_rbf_ipid.laws.registry import resolve

    return resolve(variant).name + "."
