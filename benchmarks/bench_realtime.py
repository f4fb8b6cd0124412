"""Realtime loop figures: how many samples the controller answers in time, over recorded runs.

Runs ``quadsil run --mode realtime``'s scenario (plant, controller and bag
recorder as three processes over Fast DDS, the paper profile) ``--runs``
times and prints, per run and summarised, what the plant says happened to
each sample it published (see :mod:`sim_node.rig.plant_node`): answered in time
(before the next 1 kHz tick), late, or never; and the answer time (odometry
publish -> command receive) p50 / p99 / max.

``--how`` picks how the three processes are started: ``quadsil`` (``run_sil``, as ``quadsil run``),
``by-hand`` (the installed ``<prefix>/lib/quad_rbf_ipid`` executables started as ``ros2 run`` starts
them, with only the parameters a user gives: profile, mode, duration; nothing about scheduling and no
quadsil DDS profile), or ``both`` (default: alternating, one row each per run).  ``--poke-every S``
(default 1 s; 0: off) runs a client process beside either that, every S seconds, joins the graph as a
new participant (as each ``ros2`` CLI call does), lists the nodes and sets a controller parameter to
its current value through SetParameters (``ros2 param set``).  "Worst tick" is the largest deviation
of a plant tick interval from the 1 ms period (how late a tick came after the one before).  Both ways,
the nodes come up on the rig's UDP-only Fast DDS transport (:mod:`quad_rbf_ipid.dds_transport`);
``--shm`` gives every process a profile "of the user's own" instead, so they keep Fast DDS's shared
memory (the state before issue #23's fix, for comparison).

Load options reproduce a busy machine: ``--busy N`` starts N plain busy-loop
processes, ``--odom-reader`` a second node that reads ``odom`` (RELIABLE,
like a user's node or ``ros2 topic hz``).  ``--cpu-priority P`` runs plant
and controller under SCHED_FIFO priority P (0: normal scheduling).

    python benchmarks/bench_realtime.py                   # 10 x 10 s, quadsil and by hand, poked each second
    python benchmarks/bench_realtime.py --runs 10 --duration 10 --how quadsil --poke-every 0
    python benchmarks/bench_realtime.py --runs 5 --busy 1 --odom-reader --json out.json
    python benchmarks/bench_realtime.py --shm             # the nodes on shared memory, as before issue #23's fix
    python benchmarks/bench_realtime.py --noise-probe     # + how many late samples fell in a stall of the machine

``--noise-probe`` asks how much of the lateness is the machine's own.  Beside each run, one probe process
per core (pinned, SCHED_FIFO 99, above everything of the rig) does nothing but sleep to a 1 ms
grid and note each wake-up more than 100 us late (what cyclictest measures).  Nothing in user space can
delay it, so a late wake-up is time the core was taken away (the hypervisor's other guests, the
kernel).  Each late sample (from the plant's sample log: the command held over [t_k, t_k+1) does not
answer sample k) is then matched against those stalls: "during a stall" if a probe on either core lost
>= 200 us within [t_k - 0.2 ms, t_k + 1.2 ms] (tick times from the bag's odometry: t_k = origin + k h,
origin the 1st percentile of receive time - k h).  The probe costs each core a few us a millisecond;
by hand, the plant then also writes its sample log (``log_path``).  The same sample log is also held
against the live sets (the controller's "parameters applied at step k" lines): how many sets had a late
sample within 3 steps, and how many late samples were that near a set.

Nothing is asserted: the machine may be shared, the figures are what they are.
"""

from __future__ import annotations

import argparse
import json
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

READER = r"""
import sys, rclpy
from nav_msgs.msg import Odometry
from rclpy.experimental import EventsExecutor
rclpy.init()
n = rclpy.create_node("odom_reader")
count = [0]
n.create_subscription(Odometry, "odom", lambda m: count.__setitem__(0, count[0] + 1), 10)
ex = EventsExecutor(); ex.add_node(n)
try:
    while rclpy.ok():
        ex.spin_once(timeout_sec=0.1)
except KeyboardInterrupt:
    pass
print(count[0], file=sys.stderr)
"""


#: the noise probe (``--noise-probe``): one core, SCHED_FIFO 99, a 1 ms sleep grid; on SIGTERM it writes
#: ``[[wall_ns, late_ns], ...]`` of every wake-up more than ``THRESHOLD`` ns late (CLOCK_REALTIME, as the bag's
#: receive times) to the file named by argv[2]
PROBE = r"""
import gc, json, os, signal, sys, time
core, path, threshold = int(sys.argv[1]), sys.argv[2], int(sys.argv[3])
os.sched_setaffinity(0, {core})
os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(99))
gc.disable()
stop = []
signal.signal(signal.SIGTERM, lambda *a: stop.append(1))
ev, h = [], 1_000_000
nxt = time.monotonic_ns() + h
wakes = 0
while not stop:
    d = nxt - time.monotonic_ns()
    if d > 0:
        time.sleep(d / 1e9)
    now = time.monotonic_ns()
    wakes += 1
    if now - nxt > threshold:
        ev.append((time.time_ns(), now - nxt))
    nxt += h
    if nxt < now:                      # a stall longer than the grid: re-grid instead of bursting
        nxt = now + h
open(path, "w").write(json.dumps({"wakes": wakes, "events": ev}))
"""

PROBE_THRESHOLD_NS = 100_000        # a wake-up later than this is noted
STALL_NS = 200_000                  # ... and counted as a stall of the core from this


def kernel_preemption() -> str:
    """The running kernel's preemption model, as far as this process can read it: the active mode of
    ``/sys/kernel/debug/sched/preempt`` (PREEMPT_DYNAMIC kernels), else ``preempt=`` on the kernel command
    line, else the build (``uname -v``, ``/proc/config.gz``)."""
    import gzip
    import os
    import re

    for path, pattern, source in (("/sys/kernel/debug/sched/preempt", r"\((\w+)\)", "sched/preempt"),
                                  ("/proc/cmdline", r"\bpreempt=(\w+)", "kernel command line")):
        try:
            m = re.search(pattern, Path(path).read_text())
        except OSError:
            continue
        if m:
            return f"{m.group(1)} ({source})"
    version = os.uname().version
    if "PREEMPT_RT" in version:
        return "rt (PREEMPT_RT build)"
    try:
        config = gzip.decompress(Path("/proc/config.gz").read_bytes()).decode()
        for key, mode in (("CONFIG_PREEMPT_NONE=y", "none"), ("CONFIG_PREEMPT_VOLUNTARY=y", "voluntary"),
                          ("CONFIG_PREEMPT=y", "full"), ("CONFIG_PREEMPT_LAZY=y", "lazy")):
            if key in config.splitlines():
                dyn = ", PREEMPT_DYNAMIC" if "PREEMPT_DYNAMIC" in version else ""
                return f"{mode} (the build's {key[:-2]}{dyn}, no preempt= at boot)"
    except (OSError, EOFError):
        pass
    return "unknown (" + " ".join(w for w in version.split() if "PREEMPT" in w) + ")"


def _start_probes(out: Path) -> list[tuple[subprocess.Popen, Path]]:
    """One :data:`PROBE` per core of this process's affinity."""
    import os

    out.mkdir(parents=True, exist_ok=True)
    return [(subprocess.Popen([sys.executable, "-c", PROBE, str(c), str(out / f"probe{c}.json"),
                               str(PROBE_THRESHOLD_NS)]), out / f"probe{c}.json")
            for c in sorted(os.sched_getaffinity(0))]


def _stop_probes(probes: list[tuple[subprocess.Popen, Path]]) -> list[tuple[int, int]]:
    """Stop the probes; their stalls (wall ns at the wake-up, ns lost), all cores."""
    ev: list[tuple[int, int]] = []
    for p, path in probes:
        p.terminate()
        try:
            p.wait(5)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()
        if path.is_file():
            ev += [(int(w), int(d)) for w, d in json.loads(path.read_text())["events"]]
    return ev


def _late_in_stalls(out: Path, stalls: list[tuple[int, int]], first_tick_wall_ns: int | None,
                    h_ns: int = 1_000_000) -> dict[str, Any]:
    """Match the run's late samples (``out/samples.npz``) against the probes' stalls during the run (see the
    module docstring); sample k went out at ``first_tick_wall_ns + k h`` (the plant's summary)."""
    import numpy as np

    res: dict[str, Any] = {"stalls": None, "stall_worst_us": None, "late_samples": None, "late_in_stall": None,
                           "chance_pct": None}
    samples = out / "samples.npz"
    if not samples.is_file() or first_tick_wall_ns is None:
        return res
    ck = np.load(samples)["command_k"]
    t0, t1 = first_tick_wall_ns, first_tick_wall_ns + len(ck) * h_ns
    run = [(w - d, w) for w, d in stalls if w > t0 and w - d < t1]          # stalls while the loop ran
    big = np.asarray([(a, b) for a, b in run if b - a >= STALL_NS], float).reshape(-1, 2)

    def during(ks: np.ndarray) -> np.ndarray:
        lo = t0 + ks * h_ns - 200_000
        hi = t0 + (ks + 1) * h_ns + 200_000
        return ((big[None, :, 0] < hi[:, None]) & (big[None, :, 1] > lo[:, None])).any(axis=1)

    late = np.flatnonzero(ck != np.arange(len(ck)))          # the command held over [t_k, t_k+1) does not answer k
    res.update(stalls=len(big), stall_worst_us=max((w - s for s, w in run), default=0) / 1e3,
               late_samples=int(len(late)), late_in_stall=int(during(late).sum()),
               chance_pct=100.0 * float(during(np.arange(len(ck))).mean()) if len(ck) else 0.0)
    return res


#: ``ros2 node list`` + ``ros2 param set /controller NAME VALUE`` every PERIOD s, each from a new participant
POKER = r"""
import sys, time, rclpy
from rclpy.executors import SingleThreadedExecutor
from rcl_interfaces.msg import Parameter
from rcl_interfaces.srv import GetParameters, SetParameters
period, name = float(sys.argv[1]), sys.argv[2]
calls = fails = 0
def call(ex, cli, req):
    if not cli.wait_for_service(timeout_sec=2.0):
        return None
    fut = cli.call_async(req)
    ex.spin_until_future_complete(fut, timeout_sec=2.0)
    return fut.result() if fut.done() else None
nxt = time.monotonic()
try:
    while True:
        nxt += period
        ctx = rclpy.Context(); ctx.init()
        node = rclpy.create_node(f"poker_{calls}", context=ctx)
        ex = SingleThreadedExecutor(context=ctx); ex.add_node(node)
        try:
            node.get_node_names_and_namespaces()
            got = call(ex, node.create_client(GetParameters, "/controller/get_parameters"),
                       GetParameters.Request(names=[name]))
            ok = False
            if got is not None and got.values:
                res = call(ex, node.create_client(SetParameters, "/controller/set_parameters"),
                           SetParameters.Request(parameters=[Parameter(name=name, value=got.values[0])]))
                ok = res is not None and all(r.successful for r in res.results)
            calls += 1; fails += not ok
        finally:
            ex.shutdown(); node.destroy_node(); ctx.try_shutdown()
        time.sleep(max(0.0, nxt - time.monotonic()))
except KeyboardInterrupt:
    pass
print(f"poker: {calls} calls, {fails} without a successful set", file=sys.stderr)
"""
POKED_PARAMETER = "position_loop.kp"


def _stop(p: subprocess.Popen | None, timeout: float = 10.0) -> int | None:
    if p is None:
        return None
    if p.poll() is None:
        p.send_signal(2)
        try:
            p.wait(timeout)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()
    return p.returncode


def _by_hand_env(domain_id: int) -> dict[str, str]:
    """What a shell that sourced the install has: the domain, localhost discovery, the ament prefix; not
    quadsil's additions (its Fast DDS profile, its scheduling parameters)."""
    import os

    env = dict(os.environ)
    env.update({"ROS_DOMAIN_ID": str(domain_id), "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
                "AMENT_PREFIX_PATH": sys.prefix, "PYTHONUNBUFFERED": "1", "RCUTILS_COLORIZED_OUTPUT": "0"})
    env.pop("PYTHONPATH", None)
    return env


def by_hand(out: Path, profile: str, duration: float, domain_id: int,
            extra: tuple[str, ...] = (), sample_log: bool = False) -> tuple[dict[str, int | None], dict]:
    """recorder, controller and plant as ``ros2 run quad_rbf_ipid ...`` starts them (this environment's
    installed executables), the plant waiting for the controller and the recorder; the plant's summary.
    ``extra``: more ``NAME:=VALUE`` parameters for plant and controller; ``sample_log``: the plant also
    writes ``out/samples.npz``."""
    more = [a for kv in extra for a in ("-p", kv)]
    log = ["-p", f"log_path:={out / 'samples.npz'}"] if sample_log else []
    from quad_rbf_ipid.profile import resolve_profile_path

    lib = Path(sys.prefix) / "lib" / "quad_rbf_ipid"
    prof = str(resolve_profile_path(profile))
    env = _by_hand_env(domain_id)
    out.mkdir(parents=True, exist_ok=True)
    logs = {n: open(out / f"{n}.log", "wb") for n in ("recorder", "controller", "plant")}
    procs: dict[str, subprocess.Popen] = {}
    try:
        procs["recorder"] = subprocess.Popen([str(lib / "recorder"), "--ros-args", "-p", f"output_dir:={out / 'bag'}",
                                              "-p", f"profile_path:={prof}"], env=env, stdout=logs["recorder"],
                                             stderr=subprocess.STDOUT, cwd=out)
        procs["controller"] = subprocess.Popen([str(lib / "controller"), "--ros-args", "--params-file", prof,
                                                "-p", "mode:=realtime", "-p", "use_sim_time:=false", *more], env=env,
                                               stdout=logs["controller"], stderr=subprocess.STDOUT, cwd=out)
        procs["plant"] = subprocess.Popen([str(lib / "plant"), "--ros-args", "--params-file", prof,
                                           "-p", "mode:=realtime", "-p", f"duration:={duration}",
                                           "-p", "wait_for_subscribers:=2", "-p", "wait_for_nodes:=recorder",
                                           "-p", f"summary_path:={out / 'summary.json'}", *log, *more], env=env,
                                          stdout=logs["plant"], stderr=subprocess.STDOUT, cwd=out)
        try:
            procs["plant"].wait(120 + 3 * duration)
        except subprocess.TimeoutExpired:
            pass
    finally:
        codes = {n: _stop(procs.get(n)) for n in ("plant", "controller", "recorder")}
        for f in logs.values():
            f.close()
    summary = out / "summary.json"
    return codes, (json.loads(summary.read_text()) if summary.is_file() else {})


def one_run(out: Path, profile: str, duration: float, domain_id: int, cpu_priority: int | None,
            odom_reader: bool, how: str = "quadsil", poke_every: float = 0.0,
            by_hand_params: tuple[str, ...] = (), noise_probe: bool = False) -> dict[str, Any]:
    from sim_node.rig.sil import child_env, SilConfig, run_sil

    env = child_env(domain_id) if how == "quadsil" else _by_hand_env(domain_id)
    reader = poker = None
    if odom_reader:
        reader = subprocess.Popen([sys.executable, "-c", READER], env=env,
                                  stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    if poke_every > 0:
        out.mkdir(parents=True, exist_ok=True)
        poker = subprocess.Popen([sys.executable, "-c", POKER, str(poke_every), POKED_PARAMETER], env=env,
                                 stdout=subprocess.DEVNULL, stderr=open(out / "poker.log", "wb"))
    probes = _start_probes(out) if noise_probe else []
    over = None if cpu_priority is None else (
        {"cpu_priority": cpu_priority} if cpu_priority else {"cpu_priority": 0, "cpu_core": -1, "cpu_latency_us": -1})
    try:
        if how == "quadsil":
            r = run_sil(SilConfig(profile, None, duration, "realtime", out, domain_id=domain_id, record=True,
                        controller_overrides=over, plant_overrides=over))
            codes, s = r.exit_codes, (r.summary or {})
        else:
            codes, s = by_hand(out, profile, duration, domain_id, by_hand_params, sample_log=noise_probe)
    finally:
        _stop(reader)
        _stop(poker)
        stalls = _stop_probes(probes)
    n = s.get("steps") or 0
    a = s.get("answers")
    if a is None:       # a plant from before the answer accounting: missed = not there by the next tick
        a = {"in_time": n - s.get("missed_commands", 0), "late": s.get("missed_commands"), "never": None,
             "answer_time": s.get("latency")}
    at = a.get("answer_time") or {}
    bad = (a.get("late", 0) or 0) + (a.get("never", 0) or 0)
    return {"how": how, "exit_codes": codes, "published": n, "in_time": a.get("in_time"), "late": a.get("late"),
            "never": a.get("never"), "late_or_never_pct": 100.0 * bad / n if n else None,
            "answer_p50_us": at.get("p50_us"), "answer_p99_us": at.get("p99_us"), "answer_max_us": at.get("max_us"),
            "tick_jitter_p99_us": (s.get("realtime") or {}).get("jitter_p99_us"),
            "tick_worst_us": (s.get("realtime") or {}).get("jitter_max_us"),
            "rate_hz": (s.get("realtime") or {}).get("rate_hz"),
            **({"probe": _late_in_stalls(out, stalls, (s.get("realtime") or {}).get("first_tick_wall_ns")),
                "sets": _late_near_sets(out)} if noise_probe else {})}


#: A late sample this many steps or fewer from a live set's step counts as near it
NEAR_SET_STEPS = 3


def _late_near_sets(out: Path) -> dict[str, Any] | None:
    """The live sets of the run (the controller's "parameters applied at step k" lines) against its late
    samples (``out/samples.npz``): how many sets had a late sample within :data:`NEAR_SET_STEPS` steps, and
    how many late samples were that near a set.  None without the sample log or the controller's log."""
    import numpy as np

    from sim_node.bag.through_law import APPLIED_RE

    samples = out / "samples.npz"
    logs = sorted(out.glob("**/controller.log"))
    if not samples.is_file() or not logs:
        return None
    ck = np.load(samples)["command_k"]
    late = np.flatnonzero(ck != np.arange(len(ck)))
    sets = np.asarray([int(m) for m in APPLIED_RE.findall(logs[0].read_text(errors="replace"))],
                      dtype=np.int64)
    if not len(sets):
        return {"sets": 0, "sets_with_late": 0, "late": int(len(late)), "late_near_set": 0}
    near = np.abs(late[:, None] - sets[None, :]) <= NEAR_SET_STEPS
    return {"sets": int(len(sets)), "sets_with_late": int(near.any(axis=0).sum()), "late": int(len(late)),
            "late_near_set": int(near.any(axis=1).sum())}


class _Kept:
    """A folder that stays (``--keep``), used like a TemporaryDirectory."""

    def __init__(self, path: str) -> None:
        self.path = path

    def __enter__(self) -> str:
        Path(self.path).mkdir(parents=True, exist_ok=True)
        return self.path

    def __exit__(self, *exc: object) -> None:
        pass


def _n(v: float | None, scale: float = 1.0, fmt: str = ".0f") -> str:
    """A figure as text ('-' where the run did not give it)."""
    return "-" if v is None else format(v / scale, fmt)


def _probe_cells(r: dict[str, Any]) -> str:
    """The ``--noise-probe`` columns: the cores' stalls >= 200 us, the worst, late samples during one."""
    pr = r.get("probe")
    if pr is None:
        return ""
    during = "" if pr["late_samples"] is None else f"{pr['late_in_stall']} of {pr['late_samples']}"
    if pr["stalls"] is None:
        return " | | |"
    return f" {pr['stalls']} | {pr['stall_worst_us']:.0f} | {during} ({pr['chance_pct']:.1f} % of all) |"


def _table(rows: list[dict[str, Any]]) -> None:
    probed = any("probe" in r for r in rows)
    print("| run | how | in time | late | never | late or never | answer p50 / p99 / max [us] | worst tick [ms] |"
          + (" core stalls >= 200 us | worst stall [us] | late samples during a stall (all samples) |"
             if probed else ""))
    print("|---|---|---|---|---|---|---|---|" + ("---|---|---|" if probed else ""))
    for i, r in enumerate(rows):
        if r["late_or_never_pct"] is None:
            print(f"| {r['run']} | {r['how']} | FAILED: exit codes {r['exit_codes']} (folder {r.get('kept')}) "
                  "| | | | | |" + (" | | |" if probed else ""))
            continue
        print(f"| {r['run']} | {r['how']} | {r['in_time']} | {r['late']} | {r['never']} | "
              f"{r['late_or_never_pct']:.2f} % | {_n(r['answer_p50_us'])} / {_n(r['answer_p99_us'])} / "
              f"{_n(r['answer_max_us'])} | {_n(r['tick_worst_us'], 1000, '.1f')} |" + _probe_cells(r))


def _summary(rows: list[dict[str, Any]], how: str) -> bool:
    """Print the figures of one way of starting; True when it met the goals (median <= 0.2 %, worst <= 1 %,
    no tick more than 20 ms late)."""
    mine = [r for r in rows if r["how"] == how]
    done = [r for r in mine if r["late_or_never_pct"] is not None]
    if not done:
        print(f"{how}: no run finished")
        return False
    pct = [r["late_or_never_pct"] for r in done]
    p99 = [r["answer_p99_us"] or 0.0 for r in done]
    worst_tick = max((r["tick_worst_us"] or 0) for r in done) / 1000
    ok = len(done) == len(mine) and statistics.median(pct) <= 0.2 and max(pct) <= 1.0 and worst_tick <= 20.0
    print(f"{how:8s}: late or never median {statistics.median(pct):.2f} %, worst {max(pct):.2f} %; answer p99 median "
          f"{statistics.median(p99):.0f} us, worst {max(p99):.0f} us; worst tick {worst_tick:.1f} ms"
          + (f"; {len(mine) - len(done)} of {len(mine)} runs FAILED" if len(done) < len(mine) else "")
          + f"  [goals median <= 0.2 %, worst <= 1 %, tick <= 20 ms: {'met' if ok else 'NOT met'}]")
    probed = [r["probe"] for r in done if (r.get("probe") or {}).get("late_samples") is not None]
    if probed:
        late, hit = sum(p["late_samples"] for p in probed), sum(p["late_in_stall"] for p in probed)
        chance = statistics.median(p["chance_pct"] for p in probed)
        print(f"{'':8s}  noise probe: {sum(p['stalls'] for p in probed)} core stalls >= 200 us in {len(probed)} runs "
              f"(worst {max(p['stall_worst_us'] for p in probed):.0f} us); {hit} of {late} late samples "
              f"({100.0 * hit / late if late else 0.0:.0f} %) fell within one, against {chance:.1f} % of all samples "
              "(chance)")
    sets = [r["sets"] for r in done if r.get("sets")]
    if sets and sum(x["sets"] for x in sets):
        print(f"{'':8s}  live sets: {sum(x['sets_with_late'] for x in sets)} of {sum(x['sets'] for x in sets)} had a "
              f"late sample within {NEAR_SET_STEPS} steps; {sum(x['late_near_set'] for x in sets)} of "
              f"{sum(x['late'] for x in sets)} late samples were that near a set")
    return ok


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--runs", type=int, default=10, help="runs per way of starting (default 10)")
    ap.add_argument("--duration", type=float, default=10.0, help="sim seconds per run (default 10)")
    ap.add_argument("--profile", default="paper")
    ap.add_argument("--how", choices=("quadsil", "by-hand", "both"), default="both",
                    help="start the processes through quadsil run, by hand (ros2 run), or both (default)")
    ap.add_argument("--poke-every", type=float, default=1.0,
                    help="a new participant lists the nodes and sets a controller parameter every this many "
                    "seconds (default 1; 0: off)")
    ap.add_argument("--by-hand-params", nargs="*", default=[], metavar="NAME:=VALUE",
                    help="more parameters for plant and controller started by hand (e.g. the defaults before "
                    "issue #23: cpu_priority:=0 cpu_core:=-1 cpu_latency_us:=-1)")
    ap.add_argument("--shm", action="store_true",
                    help="the nodes keep Fast DDS's shared-memory transport, as before issue #23's fix (a copy of "
                    "config/fastdds_sil.xml as the user's own profile: quad_rbf_ipid.dds_transport then changes "
                    "nothing)")
    ap.add_argument("--busy", type=int, default=0, help="busy-loop processes to run alongside (default 0)")
    ap.add_argument("--odom-reader", action="store_true", help="a second node reading odom at 1 kHz")
    ap.add_argument("--cpu-priority", type=int, default=None,
                    help="SCHED_FIFO priority of plant and controller under quadsil (default: run_sil's realtime "
                    "settings: priority 50, one core each, CPU wake-up latency request 0; 0 = normal scheduling, "
                    "unpinned, no latency request)")
    ap.add_argument("--noise-probe", action="store_true",
                    help="beside each run, a SCHED_FIFO 99 sleep loop on each core notes the machine's own stalls; "
                    "late samples are matched against them (see above)")
    ap.add_argument("--domain-id", type=int, default=141)
    ap.add_argument("--json", default=None, help="also write the rows here")
    ap.add_argument("--keep", default=None, help="keep the run folders (bags, logs) under this folder")
    args = ap.parse_args(argv)

    hows = ("quadsil", "by-hand") if args.how == "both" else (args.how,)
    if args.shm:            # a profile "of the user's own": every process of the run keeps shared memory
        import os

        from sim_node.rig.dds_profile import fastdds_profile

        own = Path(tempfile.mkdtemp(prefix="bench-realtime-shm-")) / "users_profile.xml"
        own.write_text(Path(fastdds_profile()).read_text())
        os.environ["FASTRTPS_DEFAULT_PROFILES_FILE"] = str(own)
    busy = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(args.busy)]
    rows = []
    try:
        with (tempfile.TemporaryDirectory() if args.keep is None else _Kept(args.keep)) as tmp:
            for i in range(args.runs):
                for how in hows:
                    t0 = time.monotonic()
                    folder = Path(tmp) / f"run{i}-{how}"
                    row = one_run(folder, args.profile, args.duration, args.domain_id, args.cpu_priority,
                                  args.odom_reader, how, args.poke_every, tuple(args.by_hand_params),
                                  args.noise_probe)
                    row["wall_s"], row["run"] = time.monotonic() - t0, i + 1
                    rows.append(row)
                    if row["late_or_never_pct"] is None:         # the run did not finish: keep what it left
                        kept = Path(tempfile.mkdtemp(prefix="bench-realtime-failed-"))
                        shutil.copytree(folder, kept / folder.name, dirs_exist_ok=True)
                        row["kept"] = str(kept)
                        print(f"run {i + 1}/{args.runs} {how}: FAILED, exit codes {row['exit_codes']}; folder kept "
                              f"in {kept}", file=sys.stderr, flush=True)
                        continue
                    print(f"run {i + 1}/{args.runs} {how}: {row['in_time']} in time, {row['late']} late, "
                          f"{row['never']} never of {row['published']} ({row['late_or_never_pct']:.2f} %); answer "
                          f"p99 {_n(row['answer_p99_us'])} us; worst tick {_n(row['tick_worst_us'], 1000, '.1f')} "
                          f"ms; exit {row['exit_codes']}", file=sys.stderr, flush=True)
    finally:
        for p in busy:
            p.kill()
            p.wait()
    load = (f"{args.busy} busy loop(s)" if args.busy else "no added load") + (
        " + odom reader" if args.odom_reader else "") + (
        f", a new participant listing nodes and setting a parameter every {args.poke_every:g} s"
        if args.poke_every > 0 else "")
    print(f"\nrealtime, profile {args.profile}, {args.runs} recorded runs of {args.duration:g} s per way, {load}; "
          + ("quadsil with run_sil's realtime scheduling" if args.cpu_priority is None
             else f"quadsil with cpu_priority {args.cpu_priority}") + "; by hand with the executables' defaults"
          + (f" and {' '.join(args.by_hand_params)}" if args.by_hand_params else "")
          + ("; nodes on Fast DDS's shared-memory transport (--shm)" if args.shm
             else "; nodes on the rig's UDP-only transport") + f"; kernel preemption: {kernel_preemption()}\n")
    _table(rows)
    print()
    for how in hows:
        _summary(rows, how)
    if args.json:
        Path(args.json).write_text(json.dumps({"args": vars(args), "rows": rows}, indent=2) + "\n")
    return 0 if any(r["late_or_never_pct"] is not None for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
