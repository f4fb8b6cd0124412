"""The ahead-of-time kernel compiled for this CPU against numba.pycc's generic target: one-run speed.

    PYTHONPATH=. python benchmarks/bench_aot_target.py [--rounds 8] [--calls 7]

Builds the kernel twice into temporary folders (``kernel_aot.build`` with ``cpu`` "host", what
``make venv`` builds, and "" for the generic architecture), then times one run of each case below in a
fresh process per build, the two alternated ``--rounds`` times (a process per figure: this VM's speed
comes in phases of seconds to minutes, so the two must take turns).  Prints each process's median of
``--calls`` timed calls and, per build, the median of those.  Nothing is asserted.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

CASES = (("hummingbird", "pid"), ("paper", "proposed"))
#: this folder: the timing processes take bench_kernel.one_run_rate from it
HERE = str(Path(__file__).resolve().parent)

BUILD = r'''
import sys
from pathlib import Path
from sim_node.experiments import kernel_aot
kernel_aot.build(Path(sys.argv[1]), quiet=True, cpu=sys.argv[2])
'''

TIME = r'''
import statistics, sys
from dataclasses import replace
from pathlib import Path
sys.path.insert(0, sys.argv[3])
from bench_kernel import one_run_rate
from sim_node.experiments import kernel, kernel_aot
from sim_node.plant.config import load, plant_from_profile
mod = kernel_aot.load(Path(sys.argv[1]))
assert mod is not None, "no build in " + sys.argv[1]
kernel._STATE["aot"] = mod
calls = int(sys.argv[2])
out = []
for name, variant in %r:
    prof = load(name)
    case = kernel.Case(plant_from_profile(prof), replace(prof.controller(), variant=variant))
    kernel.simulate_many([case], steps=10, parallel=False)
    assert kernel._serial() is mod.advance_serial
    out.append(statistics.median(one_run_rate(case) for _ in range(calls)))
print(" ".join(f"{x:.0f}" for x in out))
''' % (CASES,)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=8, help="processes per build, alternated (default 8)")
    ap.add_argument("--calls", type=int, default=7, help="timed one-run calls per process (default 7)")
    a = ap.parse_args()
    env = {**os.environ, "QUADSIL_KERNEL_AOT": "1"}
    with tempfile.TemporaryDirectory() as tmp:
        builds = {"this CPU": Path(tmp, "host"), "generic": Path(tmp, "generic")}
        for (label, where), cpu in zip(builds.items(), ("host", "")):
            print(f"building the kernel for {label} ...", file=sys.stderr, flush=True)
            subprocess.run([sys.executable, "-c", BUILD, str(where), cpu], check=True, env=env)
        got: dict[str, list[list[float]]] = {label: [] for label in builds}
        for i in range(a.rounds):
            for label, where in builds.items():
                p = subprocess.run([sys.executable, "-c", TIME, str(where), str(a.calls), HERE], check=True, env=env,
                                   capture_output=True, text=True)
                rates = [float(x) for x in p.stdout.split()]
                got[label].append(rates)
                print(f"round {i + 1} {label:<9} " + "  ".join(f"{n}/{v} {r:>11,.0f}" for (n, v), r in
                                                             zip(CASES, rates)) + " steps/s", flush=True)
        for label, rows in got.items():
            cols = list(zip(*rows))
            print(f"{label:<9} median of {len(rows)} processes: " + "  ".join(
                f"{n}/{v} {statistics.median(c):,.0f}" for (n, v), c in zip(CASES, cols)) + " steps/s")


if __name__ == "__main__":
    main()
