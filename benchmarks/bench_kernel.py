"""Compiled kernel figures: loop, whole process, batch, writing, optional sweep/tune wall times.

    PYTHONPATH=. python benchmarks/bench_kernel.py [--runs 512] [--duration 2] \
        [--rotorpy-python /path/to/venv-with-rotorpy/bin/python] [--sweep-runs 5000] [--tune-trials 400]

Prints each figure beside its goal and a ratio (to the reference loop, to
RotorPy 3.0.0 run in the same benchmark, ...).  Nothing is asserted: the
machine may be shared, timings are noisy; the kernel's goals are

* one headless run in the loop >= 500 000 steps/s on one core;
* whole process ``quadsil sim`` (20 s paper run, warm cache) <= 0.5 s and
  >= 100x RotorPy 3.0.0 (its own 20 s, 1 kHz circular-trajectory run);
* batch >= 5 000 000 run-steps/s on this machine (all cores);
* the rigid body (``--rigid-profile``, default hummingbird: aerodynamics on): one run >= 1 000 000
  steps/s in the loop, a batch (Dryden wind, the sweep's variations) >= 3 000 000 run-steps/s on 2 cores,
  printed as ratios to these goals (``--only-rigid``: just these figures), each beside a phase probe
  (a fixed Eq. 5 run timed before each call: a shared VM's speed comes in phases), then the batch's
  ceiling: the plant's step alone and the batch's random numbers alone, on the same threads;
* a 10 000-run sweep <= 1 minute; ``quadsil tune --trials 400`` for two
  controllers <= 2 minutes (``--robust 32``: <= 10 minutes).

RotorPy is not a dependency of this project: give ``--rotorpy-python`` an
interpreter that has ``rotorpy==3.0.0`` (e.g. a scratch venv) to measure it.
"""

from __future__ import annotations

import argparse
import csv
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

ROTORPY_SCRIPT = r'''
import time
t0 = time.perf_counter()
import numpy as np
from rotorpy.environments import Environment
from rotorpy.vehicles.multirotor import Multirotor
from rotorpy.vehicles.crazyflie_params import quad_params
from rotorpy.controllers.quadrotor_control import SE3Control
from rotorpy.trajectories.circular_traj import ThreeDCircularTraj
env = Environment(vehicle=Multirotor(quad_params), controller=SE3Control(quad_params),
                  trajectory=ThreeDCircularTraj(radius=np.array([1.0, 1.0, 0.0])), sim_rate=1000)
t1 = time.perf_counter()
res = env.run(t_final=20, plot=False, animate_bool=False, verbose=False)
t2 = time.perf_counter()
print(len(res["time"]), t2 - t1)
'''


def line(label: str, value: str, goal: str = "", ratio: str = "") -> None:
    print(f"{label:<58} {value:>16}  {goal:<22} {ratio}", flush=True)


def wall(cmd: list[str], env: dict[str, str] | None = None) -> float:
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env)
    return time.perf_counter() - t0


def one_run_rate(case: object) -> float:
    """One timed call of ``case`` alone on one core (the kernel's one-core build) [steps/s]."""
    from sim_node.experiments import kernel

    t0 = time.perf_counter()
    (r,) = kernel.simulate_many([case], parallel=False)
    return r.steps / (time.perf_counter() - t0)


class PhaseProbe:
    """A fixed one-core workload timed right before each call of a figure: the paper profile's proposed
    law, one 2 s run in the loop, best of 3 [steps/s].  A shared VM's speed comes in phases (on the
    development VM two, about 2x apart, lasting seconds to minutes: doc/results/speed.md); each call's
    figure over the probe just before it is comparable across phases and machines."""

    def __init__(self) -> None:
        from sim_node.experiments import kernel
        from sim_node.plant.config import load, plant_from_profile

        prof = load("paper")
        self._case = kernel.Case(replace(plant_from_profile(prof), duration=2.0), prof.controller())
        kernel.simulate_many([self._case], steps=10, parallel=False)
        self.rates: list[float] = []
        self.ratios: list[float] = []

    def __call__(self) -> None:
        self.rates.append(max(one_run_rate(self._case) for _ in range(3)))

    def after(self, figure: float) -> None:
        """The call just timed gave ``figure``: its ratio to the probe taken before it."""
        self.ratios.append(figure / self.rates[-1])

    def line(self) -> None:
        line("  phase probe before each call: Eq. 5 paper run, one core [steps/s]",
             f"{statistics.median(self.rates):,.0f}", "",
             f"range {min(self.rates):,.0f}-{max(self.rates):,.0f}; figure / probe per call: median "
             f"{statistics.median(self.ratios):.2f}, range {min(self.ratios):.2f}-{max(self.ratios):.2f}")


def rigid_figures(a: argparse.Namespace, cores: int) -> None:
    """Section 4b: the rigid-body figures against issue 25 §6's goals (1 M steps/s one run, 3 M batch)."""
    from sim_node.experiments import kernel
    from sim_node.experiments.variations import VariationSpec, draw_variation
    from sim_node.plant.config import load, plant_from_profile

    # What it measures: the profile's vehicle as configured (hummingbird: quaternion Newton-Euler, motor lag,
    # RotorPy's aerodynamics on), the pid law; the batch adds Dryden wind (2 m/s mean, W20 5 m/s, a seed per
    # run) and the sweep's variations, each run --rigid-durations long.  "stepping only" leaves out the
    # per-run packing done in Python (about 0.04 ms a run: benchmarks/bench_packing.py).
    spec = VariationSpec()
    if not a.rigid_profile:
        return
    from sim_node.plant.wind import WindParams

    rprof = load(a.rigid_profile)
    rplant, rcp = plant_from_profile(rprof), rprof.controller()
    rpid = replace(rcp, variant="pid")               # one controller for every run (packed once)
    rcase = kernel.Case(rplant, rpid)
    kernel.simulate_many([rcase], steps=100, parallel=False)
    one = []
    probe = PhaseProbe()
    for _ in range(a.rigid_reps):
        probe()
        one.append(one_run_rate(rcase))
        probe.after(one[-1])
    aero = "aero on" if rplant.rigid_body.aero else "aero off"
    build = "numba's JIT" if kernel.engines._one_core_build() is None else "AOT build"
    line(f"rigid body: one run in the loop, {rprof.name} ({aero}) {rplant.duration:g} s pid, {build} [steps/s]",
         f"{statistics.median(one):,.0f}", ">= 1,000,000",
         f"{statistics.median(one) / 1e6:.2f}x the goal; median of {len(one)}, best {max(one):,.0f}")
    probe.line()
    gust = WindParams(type="dryden", velocity=(2.0, 0.0, 0.0), w20=5.0)
    kernel.set_threads(cores)
    ceiling_cases: list = []         # the first duration's batch
    for duration in dict.fromkeys(float(d) for d in a.rigid_durations.split(",") if d.strip()):
        rpl = replace(rplant, duration=duration)
        rcases = [kernel.Case(replace(rpl, wind=replace(gust, seed=i)), rpid, draw_variation(spec, 0, i))
                  for i in range(a.runs)]
        kernel.simulate_many(rcases[:4], steps=10)
        rates, stepping = [], []
        probe = PhaseProbe()
        for _ in range(a.batch_reps):
            probe()
            t0 = time.perf_counter()
            res = kernel.simulate_many(rcases)
            steps = sum(r.steps for r in res)
            rates.append(steps / (time.perf_counter() - t0))
            probe.after(rates[-1])
            stepping.append(steps / (res[0].wall_s * len(res)))     # wall_s: the stepping's share per run
        line(f"rigid body: batch {a.runs} x {duration:g} s {rprof.name} pid, Dryden, variations, {cores} threads "
             "[run-steps/s]", f"{statistics.median(rates):,.0f}", ">= 3,000,000",
             f"{statistics.median(rates) / 3e6:.2f}x the goal; median of {len(rates)}, best {max(rates):,.0f}; "
             f"{sum(r.diverged for r in res)} diverged")
        line("  same, stepping only (no per-run packing) [run-steps/s]", f"{statistics.median(stepping):,.0f}",
             ">= 3,000,000", f"{statistics.median(stepping) / 3e6:.2f}x the goal; best {max(stepping):,.0f}")
        probe.line()
        ceiling_cases = ceiling_cases or rcases
    if ceiling_cases:
        rigid_ceiling(a, cores, ceiling_cases)


def _ceiling_kernels() -> tuple[object, object]:
    """Two batch loops over the cores made of the kernel's own parts, nothing else: the rigid body's step
    (``rigid_body.rigid_step``: motor lag, aerodynamics, RK4 and the 12-vector decode) under fixed rotor
    commands and wind, and the noisy entry points' draws (``noise.fill_noise``: a run's odometry normals
    and its Dryden wind's five a step, from its streams as ``loop._run_noisy`` reads them).  Compiled
    here, not cached: a benchmark's own loops."""
    from sim_node.experiments import kernel
    from sim_node.experiments.kernel import noise, rigid_body

    nb = kernel.numba
    step = rigid_body.rigid_step
    fill = noise.fill_noise

    @nb.njit(parallel=True, nogil=True)
    def plant_only(P, Z, C, W, SIN, n, aero, ground):
        for r in nb.prange(P.shape[0]):
            z = Z[r].copy()
            for _ in range(n):
                step(P[r], z, C[r], W, aero, ground, False, False, SIN, 0, 0)
            Z[r, 0] = z[0]

    @nb.njit(parallel=True, nogil=True)
    def normals_only(ST, STD, n):
        for r in nb.prange(ST.shape[0]):
            odo = np.zeros((64, 12))
            gust = np.zeros((64, 5))
            so = ST[r, 0:4].copy()
            sw = ST[r, 4:8].copy()
            ones = np.ones(5)
            k = 0
            while k < n:
                fill(so, STD[r], odo, 0, 64)
                fill(sw, ones, gust, 0, 64)
                k += 64
            ST[r, 0] = so[0]

    return plant_only, normals_only


def rigid_ceiling(a: argparse.Namespace, cores: int, cases: list) -> None:
    """Section 4c: what two parts of the rigid-body batch ``cases`` give alone on ``cores`` threads, the
    rest of the loop (position loop, law, mixer, wind filter, metrics) left out: the plant's step (the
    runs as packed, under their start's rotor speeds + 1 rad/s and their mean wind), and the 17 normals a
    step (the runs' own streams and noise levels).  Both are held to the reference bit for bit (libm's
    trigonometry and numpy's ziggurat on PCG64: test_kernel), so the batch's figure cannot pass the rate of
    the two together."""
    from sim_node.experiments.kernel import packing
    from sim_node.experiments.kernel.api import run_streams
    from sim_node.experiments.kernel.layout import I_AERO, I_GROUND, ZRB
    from sim_node.experiments.variations import NOMINAL

    plant = cases[0].plant
    n = int(round(plant.duration / plant.h))
    arr = packing._alloc(cases, n, False)
    P, I, Z = arr["P"], arr["I"], arr["Z"]
    aero, ground = bool(I[0, I_AERO]), bool(I[0, I_GROUND])      # as the profile has them
    C = Z[:, ZRB + 13:ZRB + 17] + 1.0                             # just above the start's rotor speeds [rad/s]
    W = np.asarray(plant.wind.velocity, dtype=float)             # the batch's mean wind [m/s, world]
    ST, STD = run_streams([c.variation or NOMINAL for c in cases], arr["WS"])
    SIN = np.zeros((1, 2, 18))
    plant_only, normals_only = _ceiling_kernels()
    plant_only(P[:2], Z[:2].copy(), C[:2], W, SIN, 10, aero, ground)
    normals_only(ST[:2].copy(), STD, 64)
    plant_r, rand, both = [], [], []
    for _ in range(a.batch_reps):
        t0 = time.perf_counter()
        plant_only(P, Z.copy(), C, W, SIN, n, aero, ground)
        plant_r.append(len(cases) * n / (time.perf_counter() - t0))
        t0 = time.perf_counter()
        normals_only(ST.copy(), STD, n)
        rand.append(len(cases) * n / (time.perf_counter() - t0))
        both.append(1.0 / (1.0 / plant_r[-1] + 1.0 / rand[-1]))
    line(f"  ceiling: the plant's step alone, {len(cases)} runs x {n} steps, {cores} threads [run-steps/s]",
         f"{statistics.median(plant_r):,.0f}", "", f"best {max(plant_r):,.0f}")
    line("  ceiling: the 17 normals a step alone [run-steps/s]", f"{statistics.median(rand):,.0f}", "",
         f"best {max(rand):,.0f}")
    line("  ceiling: both, nothing else of the loop [run-steps/s]", f"{statistics.median(both):,.0f}",
         ">= 3,000,000", f"{statistics.median(both) / 3e6:.2f}x the goal; best {max(both):,.0f}")


def main() -> None:  # noqa: C901 - a flat script
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--profile", default="paper")
    ap.add_argument("--runs", type=int, default=512, help="runs of the batch figure (default 512)")
    ap.add_argument("--batch-profile", default="tuned",
                    help="profile of the batch figure (default tuned: its varied runs rarely diverge, and a "
                    "run that diverges early would count only its few steps)")
    ap.add_argument("--duration", type=float, default=2.0, help="sim seconds per batch run (default 2)")
    ap.add_argument("--long-duration", type=float, default=20.0,
                    help="also time the batch with runs this long (the paper's 20 s; 0: skip)")
    ap.add_argument("--batch-reps", type=int, default=5, help="calls per batch figure (median and best)")
    ap.add_argument("--rotorpy-python", default=None, help="interpreter with rotorpy 3.0.0 installed")
    ap.add_argument("--process-reps", type=int, default=5, help="whole-process repetitions (median)")
    ap.add_argument("--sweep-runs", type=int, default=0, help="also time `quadsil sweep` with this many runs")
    ap.add_argument("--sweep-controllers", default="proposed,pid",
                    help="controllers of the sweep timing (--sweep-runs each; default proposed,pid)")
    ap.add_argument("--sweep-profile", default="tuned_robust",
                    help="profile of the sweep timing (default tuned_robust: tuned on the sweep's variations, its "
                         "runs rarely diverge, so nearly every run goes the whole 20 s; under the paper's gains, and "
                         "under tuned's PID, most varied runs diverge early)")
    ap.add_argument("--tune-trials", type=int, default=0, help="also time `quadsil tune` (proposed,pid)")
    ap.add_argument("--tune-robust", type=int, default=0, help="--robust N for the tune timing")
    ap.add_argument("--rigid-profile", default="hummingbird",
                    help="vehicle profile of the rigid-body figures (plant.model rigid_body; '' to skip)")
    ap.add_argument("--rigid-reps", type=int, default=5, help="calls per rigid-body one-run figure (median and best)")
    ap.add_argument("--rigid-durations", default="2,20",
                    help="sim seconds per run of the rigid-body batch figures, comma-separated (default 2,20)")
    ap.add_argument("--only-rigid", action="store_true", help="only the rigid-body figures (section 4b)")
    a = ap.parse_args()

    from sim_node.experiments import kernel
    from sim_node.experiments.parallel import local_cores
    from sim_node.plant.config import load, plant_from_profile
    from sim_node.experiments.runner import simulate, write_run
    from sim_node.experiments.variations import VariationSpec, draw_variation

    if kernel.engine() != "kernel":
        print(f"kernel unavailable ({kernel._STATE['error']}): nothing to measure", file=sys.stderr)
        sys.exit(1)
    prof = load(a.profile)
    plant, cp = plant_from_profile(prof), prof.controller()
    cores = local_cores()
    kernel._jit()
    aot = kernel._aot()
    print(f"bench_kernel: profile {prof.name}, {cores} cores, numba threads {kernel.numba.get_num_threads()}, "
          f"load average {os.getloadavg()[0]:.2f} at start; single runs on "
          + (f"the ahead-of-time build ({Path(aot.__file__).name}), one-core batches after the first "
             "parallel one on numba's JIT" if aot else "numba's JIT (no kernel_aot build)"))
    line("figure", "value", "goal", "ratio")
    if a.only_rigid:
        rigid_figures(a, cores)
        return

    # 1. one run in the loop (law + plant; no series kept), and the reference loop on the same run
    case = kernel.Case(plant, cp)
    kernel.simulate_many([case], steps=100, parallel=False)
    best = max(one_run_rate(case) for _ in range(5))
    ref = simulate(plant, cp)
    line(f"one run in the loop, {prof.name} {plant.duration:g} s, kernel [steps/s]", f"{best:,.0f}", ">= 500,000",
         f"{best / ref.steps_per_s:.0f}x reference ({ref.steps_per_s:,.0f} steps/s)")
    t0 = time.perf_counter()
    rr = kernel.simulate(plant, cp)
    t_rec = time.perf_counter() - t0
    line("same, recorded series + metrics.json dict [s]", f"{t_rec:.3f}", "", f"{rr.steps / t_rec:,.0f} steps/s")

    # 2. writing one run's time series
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        write_run(rr, Path(tmp) / "w")
        t_w = time.perf_counter() - t0
        t0 = time.perf_counter()
        np.savez_compressed(Path(tmp) / "c.npz", **rr.series)
        t_c = time.perf_counter() - t0
    line("write_run (timeseries.npz uncompressed, json) [s]", f"{t_w:.3f}", "not dominant",
         f"savez_compressed would take {t_c:.3f} s")

    # 3. whole process: quadsil sim, warm cache
    exe = str(Path(sys.executable).with_name("quadsil"))
    cmd = [exe] if Path(exe).exists() else [sys.executable, "-m", "sim_node.cli"]
    with tempfile.TemporaryDirectory() as tmp:
        base = cmd + ["sim", "--profile", a.profile, "--out", str(Path(tmp) / "s"), "--quiet"]
        wall(base)                                               # warm the cache
        times = [wall(base) for _ in range(a.process_reps)]
        t_proc = statistics.median(times)
        t_py = wall(base + ["--engine", "python"])
        jit_env = {**os.environ, "QUADSIL_KERNEL_AOT": "0"}
        wall(base, jit_env)
        t_jit = statistics.median([wall(base, jit_env) for _ in range(a.process_reps)])
    rp = None
    if a.rotorpy_python:
        t0 = time.perf_counter()
        out = subprocess.run([a.rotorpy_python, "-c", ROTORPY_SCRIPT], capture_output=True, text=True, check=True)
        rp = time.perf_counter() - t0
        rp_steps, rp_loop = out.stdout.split()
    ratio = f"{rp / t_proc:.0f}x RotorPy 3.0.0 ({rp:.1f} s whole process)" if rp else "(--rotorpy-python: ratio)"
    line(f"`quadsil sim` whole process, {plant.duration:g} s run, median of {a.process_reps} [s]", f"{t_proc:.3f}",
         "<= 0.5; >= 100x RotorPy", ratio)
    line("same with --engine python [s]", f"{t_py:.3f}", "", f"{t_py / t_proc:.1f}x the kernel process")
    line("same on numba's JIT (QUADSIL_KERNEL_AOT=0), median [s]", f"{t_jit:.3f}", "",
         f"{t_jit / t_proc:.1f}x the process above" + (f"; {rp / t_jit:.0f}x RotorPy" if rp else ""))
    if rp:
        line("RotorPy 3.0.0, its loop only [steps/s]", f"{int(rp_steps) / float(rp_loop):,.0f}", "",
             f"kernel loop {best / (int(rp_steps) / float(rp_loop)):,.0f}x")

    # 4. batch: the sweep's variations, all cores and one core (median and best of --batch-reps calls)
    bprof = load(a.batch_profile)
    bcp = bprof.controller()
    spec = VariationSpec()
    for duration in dict.fromkeys((a.duration, a.long_duration)):
        if not duration:
            continue
        pl = replace(plant_from_profile(bprof), duration=duration)
        cases = [kernel.Case(pl, bcp, draw_variation(spec, 0, i)) for i in range(a.runs)]
        for threads in sorted({cores, 1}, reverse=True):
            if threads == 1 and duration != a.duration:
                continue
            kernel.set_threads(threads)
            kernel.simulate_many(cases[:4], steps=10, parallel=threads > 1)      # this entry point compiled
            rates = []
            for _ in range(a.batch_reps if threads > 1 else 1):
                t0 = time.perf_counter()
                res = kernel.simulate_many(cases, parallel=threads > 1)
                rates.append(sum(r.steps for r in res) / (time.perf_counter() - t0))
            med = statistics.median(rates)
            line(f"batch {a.runs} x {duration:g} s {bprof.name}, sweep variations, {threads} thread(s) [run-steps/s]",
                 f"{med:,.0f}", ">= 5,000,000" if threads == cores else "",
                 (f"median of {len(rates)}, best {max(rates):,.0f}; " if len(rates) > 1 else "") +
                 f"{sum(r.diverged for r in res)} diverged; {med / ref.steps_per_s:.0f}x reference")
    pl = replace(plant_from_profile(bprof), duration=a.duration)
    kernel.set_threads(cores)
    nominal = [kernel.Case(pl, bcp)] * a.runs
    kernel.simulate_many(nominal[:4], steps=10)
    rates = []
    for _ in range(a.batch_reps):
        t0 = time.perf_counter()
        res = kernel.simulate_many(nominal)
        rates.append(sum(r.steps for r in res) / (time.perf_counter() - t0))
    line(f"batch {a.runs} x {a.duration:g} s nominal runs (no variation), {cores} threads [run-steps/s]",
         f"{statistics.median(rates):,.0f}", "", f"median of {len(rates)}, best {max(rates):,.0f}")
    line("peak RSS of this process [MB]", f"{resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f}", "",
         f"{kernel.state_bytes(cases, steps=pl.steps) / 1e6:.1f} MB kernel arrays for the batch")

    rigid_figures(a, cores)

    # 5. optional: whole sweep and tune commands
    env = {**os.environ}
    if a.sweep_runs:
        sprof = load(a.sweep_profile)
        splant = plant_from_profile(sprof)
        with tempfile.TemporaryDirectory() as tmp:
            sw = cmd + ["sweep", "--profile", a.sweep_profile, "--runs", str(a.sweep_runs), "--controllers",
                        a.sweep_controllers, "--out", str(Path(tmp) / "sw"), "--quiet", "--no-plot", "--workers", "1"]
            t = wall(sw, env)
            with open(Path(tmp) / "sw" / "runs.csv", newline="") as f:
                rows = list(csv.DictReader(f))
        steps = sum(round(float(r["divergence_time"]) / splant.h) if r["divergence_time"] else splant.steps
                    for r in rows)
        failed = sum(r["diverged"] == "1" for r in rows)
        line(f"`quadsil sweep` {len(rows)} runs x {splant.duration:g} s {sprof.name}, whole command [s]", f"{t:.1f}",
             "<= 60 for 10,000 runs", f"{steps / t:,.0f} run-steps/s; {failed} runs diverged")
    if a.tune_trials:
        with tempfile.TemporaryDirectory() as tmp:
            tu = cmd + ["tune", "--controller", "proposed,pid", "--trials", str(a.tune_trials), "--out",
                        str(Path(tmp) / "tu"), "--quiet", "--workers", "1"]
            if a.tune_robust:
                tu += ["--robust", str(a.tune_robust)]
            t = wall(tu, env)
        line(f"`quadsil tune --trials {a.tune_trials}`"
             + (f" --robust {a.tune_robust}" if a.tune_robust else "") + " proposed,pid [s]", f"{t:.1f}",
             "<= 600" if a.tune_robust else "<= 120")


if __name__ == "__main__":
    main()
