"""Per-run packing of a rigid-body batch: the Python part of ``simulate_many`` before the kernel steps.

    PYTHONPATH=. python benchmarks/bench_packing.py [--runs 512] [--reps 5] [--profile-calls]

Packs (``kernel.packing._alloc``) the batch ``bench_kernel.py`` times for its rigid-body batch figure:
the hummingbird profile, the pid law, Dryden wind (2 m/s mean, W20 5 m/s, a seed per run) and the sweep's
variations, 2 s per run.  Prints the median and best wall time of ``--reps`` calls, per call and per run,
beside issue 25 §6's budget (the whole 512 x 2 s batch in 0.34 s at 3 M run-steps/s: packing <= 60 ms).
``--readable``: time the readable path (``_alloc(..., readable=True)``: the reference's objects per run).
``--profile-calls``: also print cProfile's top functions of one call.  Nothing is asserted (the machine
may be shared).
"""

from __future__ import annotations

import argparse
import cProfile
import pstats
import statistics
import time
from dataclasses import replace


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=512)
    ap.add_argument("--duration", type=float, default=2.0)
    ap.add_argument("--reps", type=int, default=5)
    ap.add_argument("--readable", action="store_true", help="time the readable (reference) packing path")
    ap.add_argument("--profile-calls", action="store_true", help="also cProfile one call")
    a = ap.parse_args()

    from sim_node.experiments import kernel
    from sim_node.experiments.kernel import packing
    from sim_node.experiments.variations import VariationSpec, draw_variation
    from sim_node.plant.config import load, plant_from_profile
    from sim_node.plant.wind import WindParams

    prof = load("hummingbird")
    plant, cp = plant_from_profile(prof), replace(prof.controller(), variant="pid")
    plant = replace(plant, duration=a.duration)
    gust = WindParams(type="dryden", velocity=(2.0, 0.0, 0.0), w20=5.0)
    spec = VariationSpec()
    cases = [packing.Case(replace(plant, wind=replace(gust, seed=i)), cp, draw_variation(spec, 0, i))
             for i in range(a.runs)]
    n = plant.steps
    loaded = kernel.kernel_available()             # as simulate_many finds it before packing (seeding)
    opts = {"readable": True} if a.readable else {}      # (none: also runs against a tree without the option)
    packing._alloc(cases[:4], n, False, **opts)          # imports, first calls
    times = []
    for _ in range(a.reps):
        t0 = time.perf_counter()
        packing._alloc(cases, n, False, **opts)
        times.append(time.perf_counter() - t0)
    med, best = statistics.median(times), min(times)
    path = "readable" if a.readable else "default"
    print(f"bench_packing: _alloc of {a.runs} x {a.duration:g} s hummingbird pid, Dryden, variations ({path} path; "
          f"kernel {'loaded' if loaded else 'unavailable'})")
    print(f"  per call [ms]: median {med * 1e3:.1f}, best {best * 1e3:.1f} (of {a.reps}); goal <= 60 for 512 runs")
    print(f"  per run  [ms]: median {med * 1e3 / a.runs:.4f}, best {best * 1e3 / a.runs:.4f}")
    if a.profile_calls:
        pr = cProfile.Profile()
        pr.enable()
        packing._alloc(cases, n, False, **opts)
        pr.disable()
        pstats.Stats(pr).sort_stats("cumulative").print_stats(25)


if __name__ == "__main__":
    main()
