"""``quadsil bench``: speed figures of the rig (printed with their targets; nothing is asserted).

Figures (bench.json keys):

* ``headless_steps_per_s``: :func:`sim_node.experiments.runner.simulate` (no middleware);
* ``lockstep_steps_per_s``: plant and controller in two processes over Fast DDS
  (no sample log; ``lockstep_with_sample_log_steps_per_s``: with the plant's
  sample log, i.e. also receiving ``controller/reference`` and ``/internals``);
* ``composed_lockstep_steps_per_s``: both nodes in one process, one EventsExecutor;
* ``realtime_rate_hz`` and ``realtime_jitter_{p50,p99,max}_us``: the plant's
  wall-clock 1 kHz timer (period jitter |dt - 1 ms|);
* ``latency_p50_us`` / ``latency_p99_us``: odometry publish -> command receive,
  measured in the plant (two-process lockstep run);
* ``realtime_answered_{in_time,late,never}``, ``realtime_late_or_never_pct``,
  ``realtime_answer_p99_us``: what happened to each sample of the realtime run
  (see :mod:`sim_node.rig.plant_node`; ``benchmarks/bench_realtime.py`` runs the
  recorded ten-run version);
* ``controller_step_us``: per variant, the pure :class:`Controller` step;
* ``*_ratio_to_headless``: each rate divided by ``headless_steps_per_s``;
* ``kernel_steps_per_s.<law>`` / ``kernel_ratio_to_reference.<law>``:
  the compiled kernel's loop per registered law with a compiled step (the
  built-in variants, ``adrc``, ``px4_cascade``) and its ratio to the
  reference loop (:func:`kernel_figures`).

Rates are steps per wall second of the stepping loop (start-up, discovery and
shutdown excluded).  The machine may be shared: figures are noisy.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from quad_rbf_ipid.exit_codes import EXIT_FAIL, EXIT_OK
from sim_node.commands.common import number

TARGETS = {
    "lockstep_steps_per_s": (">=", 4000.0),
    "composed_lockstep_steps_per_s": (">=", 10000.0),
    "realtime_late_or_never_pct": ("<=", 0.2),
    "realtime_answer_p99_us": ("<=", 700.0),
    "realtime_rate_hz": (">=", 999.0),
    "realtime_jitter_p99_us": ("<=", 300.0),
    "controller_step_us.proposed": ("<=", 15.0),
    "kernel_steps_per_s.proposed": (">=", 500000.0),
}


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("bench", help="speed figures: headless, lockstep over DDS, composed, realtime jitter",
                       description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--steps", type=number(int, 1, 10_000_000), default=5000,
                   help="samples per run (default 5000 = 5 s of sim time)")
    p.add_argument("--profile", default="paper", help="profile name or YAML path (default: paper)")
    p.add_argument("--out", default="bench.json", help="where to write the figures (default: bench.json)")
    p.add_argument("--domain-id", type=number(int, 0, 232), default=None, help="ROS_DOMAIN_ID for the DDS runs")
    p.set_defaults(func=main)


def controller_step_us(profile: str, steps: int) -> dict[str, float]:
    """Median-of-3 time of one Controller.step per variant, fed with a recorded closed-loop trajectory."""
    from dataclasses import replace

    from quad_rbf_ipid.laws.controller import VARIANTS, Controller
    from sim_node.plant.config import load, plant_from_profile
    from sim_node.experiments.runner import simulate

    prof = load(profile)
    base = prof.controller()
    plant = plant_from_profile(prof)
    out = {}
    for v in VARIANTS:
        p = replace(base, variant=v)
        run = simulate(plant, p, steps=steps)
        states = [tuple(r) for r in run.series["state"].tolist()]
        h = p.h
        times = []
        for _ in range(3):
            ctl = Controller(p)
            step = ctl.step
            t0 = time.perf_counter()
            for k, s in enumerate(states):
                step(k * h, s)
            times.append((time.perf_counter() - t0) / max(len(states), 1) * 1e6)
        out[v] = sorted(times)[1]
    return out


def kernel_figures(profile: str, steps: int) -> dict[str, float]:
    """Compiled kernel (sim_node.experiments.kernel) against the reference loop, per law with a compiled step.

    ``kernel_steps_per_s.<law>``: one run's loop (law + Eq. 5 plant, no
    series kept), best of 3; ``kernel_ratio_to_reference.<law>``: that
    divided by :func:`sim_node.experiments.runner.simulate` on the same run.  Laws: the
    built-in variants, then every other registered law whose ``KERNEL_STEP`` the kernel
    has (``adrc``, ``px4_cascade``).  Empty when the kernel is unavailable (the
    reference path is then all there is).
    """
    from dataclasses import replace

    from quad_rbf_ipid.laws.controller import VARIANTS
    from quad_rbf_ipid.laws.registry import names
    from sim_node.experiments import kernel
    from sim_node.plant.config import load, plant_from_profile
    from sim_node.experiments.runner import simulate

    if kernel.engine() != "kernel":
        return {}
    prof = load(profile)
    plant, base = plant_from_profile(prof), prof.controller()
    out: dict[str, float] = {}
    laws = [*VARIANTS, *(n for n in names() if n not in VARIANTS)]
    for v in laws:
        if kernel.compiled_terms(replace(base, variant=v)) is None:      # reference path only: no kernel row
            continue
        case = kernel.Case(plant, replace(base, variant=v))
        best = 0.0
        for _ in range(3):
            t0 = time.perf_counter()
            (r,) = kernel.simulate_many([case], steps=steps, parallel=False)
            best = max(best, r.steps / (time.perf_counter() - t0))
        ref = simulate(plant, case.cparams, steps=min(steps, 2000)).steps_per_s
        out[f"kernel_steps_per_s.{v}"] = best
        out[f"kernel_ratio_to_reference.{v}"] = best / ref
    return out


def _fmt_target(key: str, value: Any) -> str:
    t = TARGETS.get(key)
    if t is None or value is None:
        return ""
    op, x = t
    ok = value >= x if op == ">=" else value <= x
    return f"   (target {op} {x:g}: {'met' if ok else 'NOT met'})"


def main(args: argparse.Namespace) -> int:
    from sim_node.plant.config import load, plant_from_profile
    from sim_node.experiments.runner import simulate
    from sim_node.rig.sil import SilConfig, pick_domain_id, run_sil

    prof = load(args.profile)
    plant = plant_from_profile(prof)
    h = plant.h
    steps = int(args.steps)
    duration = steps * h
    dom = pick_domain_id(args.domain_id)
    say = lambda s: print(s, file=sys.stderr, flush=True)  # noqa: E731
    res: dict[str, Any] = {"profile": prof.name, "steps": steps, "domain_id": dom}

    say(f"bench: headless runner, {steps} steps")
    r = simulate(plant, prof.controller(), steps=steps)
    res["headless_steps_per_s"] = r.steps_per_s

    failures = []
    with tempfile.TemporaryDirectory(prefix="quadsil-bench-") as tmp:
        runs = {"lockstep": dict(mode="lockstep", sample_log=False),
                "composed": dict(mode="lockstep", composed=True, sample_log=False),
                "realtime": dict(mode="realtime", sample_log=False),
                "lockstep_logged": dict(mode="lockstep")}
        summaries: dict[str, dict[str, Any]] = {}
        for name, kw in runs.items():
            say(f"bench: {name}, {steps} steps")
            sr = run_sil(SilConfig(args.profile, None, duration, out_dir=Path(tmp) / name, domain_id=dom,
                         real_time_factor=0.0, **kw))
            if not sr.ok or not sr.summary:
                failures.append(f"{name}: exit codes {sr.exit_codes}")
                summaries[name] = {}
                continue
            summaries[name] = sr.summary
        ls, cs, rs = summaries["lockstep"], summaries["composed"], summaries["realtime"]
        res["lockstep_with_sample_log_steps_per_s"] = summaries["lockstep_logged"].get("steps_per_s")
        res["lockstep_steps_per_s"] = ls.get("steps_per_s")
        res["latency_p50_us"] = (ls.get("latency") or {}).get("p50_us")
        res["latency_p99_us"] = (ls.get("latency") or {}).get("p99_us")
        res["lockstep_missed_commands"] = ls.get("missed_commands")
        res["composed_lockstep_steps_per_s"] = cs.get("steps_per_s")
        rt = rs.get("realtime") or {}
        res["realtime_rate_hz"] = rt.get("rate_hz")
        res["realtime_jitter_p50_us"] = rt.get("jitter_p50_us")
        res["realtime_jitter_p99_us"] = rt.get("jitter_p99_us")
        res["realtime_jitter_max_us"] = rt.get("jitter_max_us")
        res["realtime_missed_commands"] = rs.get("missed_commands")
        res["realtime_latency_p50_us"] = (rs.get("latency") or {}).get("p50_us")
        answers = rs.get("answers") or {}
        for key in ("in_time", "late", "never"):
            res[f"realtime_answered_{key}"] = answers.get(key)
        res["realtime_answer_p99_us"] = (answers.get("answer_time") or {}).get("p99_us")
        n = rs.get("steps") or 0
        res["realtime_late_or_never_pct"] = (100.0 * ((answers.get("late") or 0) + (answers.get("never") or 0)) / n
                                             if n and answers else None)

    say("bench: controller step per variant")
    res["controller_step_us"] = controller_step_us(args.profile, min(steps, 5000))
    res.update(kernel_figures(args.profile, steps))
    head = res["headless_steps_per_s"]
    for key, ratio_key in (("lockstep_steps_per_s", "lockstep_ratio_to_headless"),
                           ("composed_lockstep_steps_per_s", "composed_lockstep_ratio_to_headless"),
                           ("realtime_rate_hz", "realtime_ratio_to_headless")):
        v = res.get(key)
        res[ratio_key] = (v / head) if (v and head) else None
    if failures:
        res["failures"] = failures

    lines = []
    for k, v in res.items():
        if k == "controller_step_us":
            for var, us in v.items():
                lines.append(f"  controller_step_us.{var:<18} {us:10.2f}{_fmt_target('controller_step_us.' + var, us)}")
        elif isinstance(v, float):
            lines.append(f"  {k:<37} {v:10.2f}{_fmt_target(k, v)}")
        else:
            lines.append(f"  {k:<37} {v}")
    print("quadsil bench (" + time.strftime("%Y-%m-%d %H:%M:%S") + ")\n" + "\n".join(lines))
    Path(args.out).write_text(json.dumps(res, indent=2) + "\n")
    print(f"wrote {args.out}", file=sys.stderr)
    return EXIT_FAIL if failures else EXIT_OK
