"""Sweep throughput: runs per second of the reference loop and the compiled kernel, 1 process and all cores.

    PYTHONPATH=. python benchmarks/bench_sweep.py [--runs 32] [--duration 2] [--profile tuned]

Every figure is also given as a ratio to one plain headless run
(``sim_node.experiments.runner.simulate``) measured in the same process, so machines of
different speed can be compared.  No assertions: timings on a shared machine
are noisy.  The sweep variations (mass/inertia, disturbance, noise, delay,
initial state) are the default ones of ``quadsil sweep``.
"""

from __future__ import annotations

import argparse
import time
from dataclasses import replace

from sim_node.experiments.parallel import LocalBackend, SerialBackend, local_cores
from sim_node.plant.config import load, plant_from_profile
from sim_node.experiments.runner import simulate
from sim_node.experiments.sweep import SweepConfig, run_sweep


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=32, help="runs per measurement (default 32)")
    ap.add_argument("--duration", type=float, default=2.0, help="simulated seconds per run (default 2)")
    ap.add_argument("--profile", default="tuned",
                    help="default tuned: its runs rarely diverge (diverged runs end early and would inflate runs/s)")
    ap.add_argument("--controller", default="proposed")
    ap.add_argument("--workers", type=int, default=None, help="local processes (default: all cores)")
    a = ap.parse_args()
    prof = load(a.profile)
    plant = replace(plant_from_profile(prof), duration=a.duration)
    cp = replace(prof.controller(), variant=a.controller)
    simulate(plant, cp, steps=200)                    # warm-up
    reps = 3
    t0 = time.perf_counter()
    for _ in range(reps):
        simulate(plant, cp)
    one = reps / (time.perf_counter() - t0)           # plain headless runs per second
    workers = a.workers or local_cores()
    print(f"profile {prof.name}, controller {a.controller}, {a.duration:g} s per run ({plant.steps} steps), "
          f"{a.runs} runs per line, {workers} local cores")
    print(f"{'mode':<44} {'runs/s':>9} {'x one run':>10}")
    print(f"{'one headless run (runner.simulate)':<44} {one:9.3f} {1.0:10.2f}")

    def measure(label: str, backend, engine: str, chunk: int | None = None) -> None:
        cfg = SweepConfig(profile=a.profile, runs=a.runs, controllers=(a.controller,), seed=0,
                          duration=a.duration, engine=engine, chunk=chunk)
        t = time.perf_counter()
        run_sweep(cfg, backend, progress=False)
        rate = a.runs / (time.perf_counter() - t)
        print(f"{label:<44} {rate:9.3f} {rate / one:10.2f}", flush=True)

    measure("sweep, reference loop, 1 process", SerialBackend(), "python")
    with LocalBackend(workers) as be:
        be.map(abs, list(range(workers)))             # start the pool outside the timing
        measure(f"sweep, reference loop, {workers} processes", be, "python")
        measure(f"sweep, kernel, {workers} processes", be, "kernel", chunk=-(-a.runs // workers))
    measure(f"sweep, kernel, 1 process, prange ({a.runs} runs at once)", SerialBackend(), "kernel", chunk=a.runs)


if __name__ == "__main__":
    main()
