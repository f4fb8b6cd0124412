"""Software-in-the-loop orchestration without the launch system.

:func:`run_sil` starts the ``plant`` and ``controller`` nodes as separate
processes (``python -m sim_node.rig.plant_node`` / ``python -m
quad_rbf_ipid.controller_node`` with ``--ros-args --params-file <profile>``
plus ``-p`` overrides), or both nodes in one process on one EventsExecutor
(``composed=True``, like component composition: ``python -m sim_node.rig.sil``),
waits for the plant to finish, stops the other processes with SIGINT and
collects every exit code.  No process outlives the call, whatever happens
(plant failure, timeout, Ctrl-C or SIGTERM of the caller): survivors get
SIGINT, then SIGTERM, then SIGKILL.  Not even a SIGKILL of the caller: every
child runs under :mod:`sim_node.rig.parent_watch` (Linux parent-death signal), so
it gets SIGINT when the caller dies and stops as it would on Ctrl-C (the
recorder drains and closes its bag).

Supervision: while the plant runs, the death of any other supervised child (controller,
recorder, any extra process: the live gateway) is noticed within 0.25 s and ends the run: the
others are stopped as above (the plant writes its sample log, the recorder closes its bag),
``SilResult.died`` names the child and quotes its last error lines, and the exit code is 1.

Isolation: a fresh ``ROS_DOMAIN_ID`` (unless one is given or already set) and
``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``.

Extensible: ``extra_processes`` is a list of :class:`ProcessSpec` started
before the plant (and before the controller), e.g. the bag recorder::

    rec = ProcessSpec("recorder", python_module("sim_node.bag.recorder",
                      "--ros-args", "-p", f"output_dir:={out}/bag"), odom_subscriber=True)
    run_sil(SilConfig("paper", "proposed", 20.0, "lockstep", out, extra_processes=[rec]))

Every ``odom_subscriber`` adds one to the plant's ``wait_for_subscribers``.

Metrics (doc/equations.md §15): the plant writes its own sample log (``log_path`` =
``OUT/samples.npz``: state, applied commands and the controller signals it
receives on ``controller/reference`` and ``controller/internals``), from
which :func:`sim_node.experiments.runner.metrics_from_series` computes ``metrics.json``.

Output folder::

    OUT/samples.npz      sample log (runner timeseries layout + rotor_speeds, command_k)
    OUT/summary.json     the plant's run summary (steps, missed commands, rates, latency)
    OUT/controller_summary.json  the controller's (steps, skipped samples, TDE feedback counts)
    OUT/metrics.json     doc/equations.md §15 metrics
    OUT/sil.json         what ran: profile, variant, mode, domain id, exit codes (also after Ctrl-C)
    OUT/logs/NAME.log    stdout + stderr of each process
"""

from __future__ import annotations

import json
import math
import os
import random
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from quad_rbf_ipid.exit_codes import EXIT_DIVERGED, EXIT_FAIL, EXIT_OK, EXIT_USAGE
from quad_rbf_ipid.laws import registry
from quad_rbf_ipid.profile import ProfileError
from quad_rbf_ipid.ros_params import param_text
from quad_rbf_ipid.scheduling import REALTIME_CPU_PRIORITY
from sim_node.plant.config import MODES, PLANT_SCHEMA, load, plant_from_profile
from sim_node.rig.dds_profile import fastdds_profile, use_fastdds_profile

#: Domain ids chosen by run_sil when none is given (tests use their own ranges below 100).
AUTO_DOMAIN_RANGE = (100, 200)


@dataclass
class ProcessSpec:
    """One extra process of a SIL run.

    name: label (log file ``logs/NAME.log``, key of the exit codes);
    argv: full command line; odom_subscriber: it subscribes ``odom`` (the
    plant then waits for one more reader before step 0); node_name: the
    ROS node that reads ``odom``, if known (the plant then waits for that
    node by name, so another reader of ``odom`` cannot stand in for it);
    env: extra environment; stop_timeout: seconds to wait after SIGINT
    before escalating.
    """

    name: str
    argv: list[str]
    odom_subscriber: bool = False
    node_name: str | None = None
    env: dict[str, str] | None = None
    stop_timeout: float = 10.0
    #: its death during the run ends the run (the others stopped, the reason reported: SilResult.died)
    supervised: bool = True


@dataclass
class SilResult:
    """Outcome of :func:`run_sil`."""

    out_dir: Path
    profile: str
    controller: str
    mode: str
    composed: bool
    domain_id: int
    exit_codes: dict[str, int | None] = field(default_factory=dict)
    summary: dict[str, Any] | None = None
    controller_summary: dict[str, Any] | None = None
    series: dict[str, np.ndarray] | None = None
    metrics: dict[str, Any] | None = None
    wall_s: float = 0.0
    logs: dict[str, Path] = field(default_factory=dict)
    bag: Path | None = None
    #: a supervised process that exited while the plant ran: name, exit_code, its last error lines
    died: dict[str, Any] | None = None
    #: the run was stopped by SIGINT / SIGTERM (Ctrl-C): what was collected is up to that moment
    interrupted: bool = False
    #: the main process did not finish within the wall-clock limit [s] (None: it did): stopped, a failure
    timed_out_s: float | None = None

    @property
    def plant_exit(self) -> int | None:
        return self.exit_codes.get("plant", self.exit_codes.get("composed"))

    @property
    def diverged(self) -> bool:
        return bool(self.summary and self.summary.get("diverged"))

    @property
    def ok(self) -> bool:
        """Every process exited 0, or the plant reported a divergence (3) and the rest 0; and the run
        ended by itself (no child died, no timeout)."""
        codes = dict(self.exit_codes)
        main = codes.pop("plant", None) if "plant" in codes else codes.pop("composed", None)
        return (main in (EXIT_OK, EXIT_DIVERGED) and all(c == EXIT_OK for c in codes.values())
                and self.died is None and self.timed_out_s is None)

    def exit_code(self) -> int:
        """quadsil exit code: 3 diverged, 1 any process failed, 2 bad usage (parameters, bag path), 0 ok."""
        if self.exit_codes.get("recorder") == EXIT_USAGE or self.exit_codes.get("live") == EXIT_USAGE:
            return EXIT_USAGE
        if not self.ok:
            return EXIT_FAIL if self.plant_exit != EXIT_USAGE else EXIT_USAGE
        return EXIT_DIVERGED if self.diverged else EXIT_OK


def python_module(module: str, *args: str) -> list[str]:
    """``[python, -m, module, *args]`` with this interpreter."""
    return [sys.executable, "-m", module, *args]


def recorder_spec(output_dir: str | Path, profile_path: str | Path | None = None,
                  run_info: Mapping[str, Any] | None = None, **params: Any) -> ProcessSpec:
    """The bag recorder as an extra process (``sim_node.bag.recorder``), started before the nodes.

    ``params``: more recorder parameters (name -> value, e.g. ``compression="none"``).
    """
    from sim_node.bag.recorder import recorder_process_spec

    argv, env = recorder_process_spec(output_dir, profile_path, run_info=dict(run_info or {}), extra_params=params)
    recorder_profile = fastdds_profile("fastdds_recorder.xml")
    if recorder_profile is not None and os.environ.get("FASTRTPS_DEFAULT_PROFILES_FILE",
                                                       "") in ("", fastdds_profile()):
        env["FASTRTPS_DEFAULT_PROFILES_FILE"] = recorder_profile   # a profile of the user's own wins
    # SIGINT: the recorder drains what is already delivered (<= 2 s) and closes the bag
    return ProcessSpec("recorder", argv, odom_subscriber=True, node_name="recorder", env=env, stop_timeout=30.0)


def live_spec(host: str, port: int, read_only: bool = False, max_rate_hz: float | None = None) -> ProcessSpec:
    """The live gateway (``sim_node.rig.live_gateway``) as an extra process: started before the nodes,
    not waited for by the plant (it reads nothing the loop depends on), with the recorder's Fast DDS
    profile (UDP only: a gateway that dies cannot block the nodes' writers)."""
    from sim_node.rig.live_gateway import gateway_process_spec

    argv, env = gateway_process_spec(host, port, read_only=read_only, max_rate_hz=max_rate_hz)
    profile = fastdds_profile("fastdds_recorder.xml")
    if profile is not None and os.environ.get("FASTRTPS_DEFAULT_PROFILES_FILE",
                                              fastdds_profile()) == fastdds_profile():
        env["FASTRTPS_DEFAULT_PROFILES_FILE"] = profile     # a profile of the user's own wins
    return ProcessSpec("live", argv, env=env, stop_timeout=5.0)


def param_args(values: Mapping[str, Any]) -> list[str]:
    """``{'duration': 3.0}`` -> ``['-p', 'duration:=3.0']``."""
    out: list[str] = []
    for k, v in values.items():
        out += ["-p", f"{k}:={param_text(v)}"]
    return out


def auto_domain_range() -> tuple[int, int]:
    """Where run_sil picks a fresh domain id: ``$QUADSIL_DOMAIN_RANGE`` (``LO-HI``, LO included, HI
    not; e.g. two rigs or CI jobs on one machine, each its own range), else AUTO_DOMAIN_RANGE."""
    text = os.environ.get("QUADSIL_DOMAIN_RANGE", "").strip()
    if not text:
        return AUTO_DOMAIN_RANGE
    try:
        lo, hi = (int(v) for v in text.split("-"))
    except ValueError:
        lo = hi = -1
    if not 0 <= lo < hi <= 233:        # ProfileError: `quadsil: error: ...` in one line, exit code 2
        raise ProfileError(f"QUADSIL_DOMAIN_RANGE={text!r}: expected LO-HI with 0 <= LO < HI <= 233 "
                           "(ROS domain ids LO..HI-1; Fast DDS accepts 0..232)")
    return lo, hi


def pick_domain_id(domain_id: int | None = None) -> int:
    """The given id, else $ROS_DOMAIN_ID, else a random one in :func:`auto_domain_range`."""
    if domain_id is not None:
        return int(domain_id)
    env = os.environ.get("ROS_DOMAIN_ID", "").strip()
    if env:
        try:
            dom = int(env)
        except ValueError:
            dom = -1
        if not 0 <= dom <= 232:        # ProfileError: `quadsil: error: ...` in one line, exit code 2
            raise ProfileError(f"ROS_DOMAIN_ID={env!r}: expected an integer 0..232 (Fast DDS domain ids), "
                               "or unset it to let quadsil pick a free one")
        return dom
    rng = random.Random(os.getpid() * 1_000_003 + time.monotonic_ns())
    return rng.randrange(*auto_domain_range())


def child_env(domain_id: int, extra: Mapping[str, str] | None = None) -> dict[str, str]:
    """Environment for the nodes: isolated domain, localhost discovery, this source tree first."""
    env = dict(os.environ)
    env["ROS_DOMAIN_ID"] = str(domain_id)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env.pop("ROS_LOCALHOST_ONLY", None)
    env["PYTHONUNBUFFERED"] = "1"
    env.setdefault("RCUTILS_COLORIZED_OUTPUT", "0")
    use_fastdds_profile(env)
    # the children import the very package this process runs
    root = str(Path(__file__).resolve().parents[2])
    pp = env.get("PYTHONPATH", "")
    if root not in pp.split(os.pathsep):
        env["PYTHONPATH"] = root + (os.pathsep + pp if pp else "")
    if extra:
        env.update(extra)
    return env


class _Children:
    """Started processes; :meth:`stop_all` leaves none behind."""

    def __init__(self) -> None:
        self.procs: dict[str, subprocess.Popen] = {}
        self.specs: dict[str, tuple[list[str], dict[str, str], Path, float]] = {}
        self._files: list[Any] = []
        #: the children whose death ends the run (run_sil's supervision), in start order
        self.supervised: list[str] = []

    def start(self, name: str, argv: Sequence[str], env: Mapping[str, str], log: Path, stop_timeout: float,
              append: bool = False, supervised: bool = True) -> None:
        """Start ``argv`` under :mod:`sim_node.rig.parent_watch`: it gets SIGINT (its clean stop; the
        recorder closes its bag) if this process dies, even by SIGKILL, instead of running on.
        ``supervised``: its death during the run ends the run (:meth:`first_dead`)."""
        from sim_node.rig.parent_watch import wrap

        if supervised and name not in self.supervised:
            self.supervised.append(name)
        self.specs[name] = (list(argv), dict(env), log, stop_timeout)
        f = open(log, "ab" if append else "wb")
        self._files.append(f)
        self.procs[name] = subprocess.Popen(wrap(list(argv)), env=dict(env), stdout=f, stderr=subprocess.STDOUT,
                                            stdin=subprocess.DEVNULL)

    def stop(self, name: str) -> int | None:
        """SIGINT, wait stop_timeout; SIGTERM, wait 3 s; SIGKILL. Returns the exit code."""
        p = self.procs[name]
        for sig, wait in ((signal.SIGINT, self.specs[name][3]), (signal.SIGTERM, 3.0), (signal.SIGKILL, 5.0)):
            if p.poll() is not None:
                break
            try:
                p.send_signal(sig)
            except ProcessLookupError:
                break
            try:
                p.wait(wait)
            except subprocess.TimeoutExpired:
                continue
        return p.poll()

    def first_dead(self, but: str) -> str | None:
        """The first supervised child other than ``but`` that has exited, or None."""
        for name in self.supervised:
            if name != but and name in self.procs and self.procs[name].poll() is not None:
                return name
        return None

    def restart(self, name: str) -> None:
        """Start ``name`` again with its original command line (its log is appended to)."""
        argv, env, log, stop_timeout = self.specs[name]
        self.start(name, argv, env, log, stop_timeout, append=True)

    def stop_all(self) -> None:
        for name in list(self.procs):
            self.stop(name)
        for f in self._files:
            f.close()
        self._files.clear()


def _raise_interrupt(signum: int, frame: Any) -> None:
    raise KeyboardInterrupt


#: the plant's log line when its peers are matched and stepping starts (events are timed from it)
STARTED_LINE = "[plant]: peers matched"


def _last_line(path: Path) -> str:
    """The last non-empty line of a child's log (its error message)."""
    lines = [ln for ln in read_log(path).splitlines() if ln.strip()]
    return lines[-1] if lines else f"(empty log {path})"


def read_log(path: Path) -> str:
    """A child's log as text ("" if it is not there yet)."""
    try:
        return path.read_text(errors="replace")
    except OSError:
        return ""


@dataclass
class SilConfig:
    """One SIL scenario for :func:`run_sil`.

    profile: name or YAML path; controller: variant (None: the profile's);
    duration [s] (None: the profile's); mode: lockstep | realtime;
    out_dir: output folder (None: a new temporary folder);
    extra_processes: started before the nodes; composed: both nodes in one
    process; domain_id: ROS_DOMAIN_ID (None: $ROS_DOMAIN_ID or a random
    one); real_time_factor: lockstep pacing (0 = as fast as possible);
    controller_overrides / plant_overrides: more parameters (name -> value);
    timeout [s]: wall-clock limit for the plant (None: generous, from the
    duration); sample_log: the plant writes samples.npz (needed for the
    metrics; off for pure speed runs); log: progress lines (None: quiet);
    record: also run the bag recorder into ``OUT/bag`` (started first, stopped
    right after the plant, before the controller).  ``controller_remaps``: ROS
    remapping rules for the controller process (``odom:=odom_faulty`` puts a
    fault relay in front of it; not with ``composed``).  ``events``:
    ``(seconds, action)`` pairs; ``action(children)`` runs that many wall-clock
    seconds after the plant logged "peers matched" (stepping starts; process
    start-up time does not count), e.g. a SIGKILL.  ``progress``: called with
    each :class:`sim_node.rig.progress.Progress` report (sim time, duration,
    wall time) while the plant runs (it writes ``OUT/progress.json``), e.g. a
    :class:`sim_node.rig.progress.ProgressPrinter`.  ``supervise``: while the plant runs, the death of
    any other supervised child (controller, recorder, an extra process such as the live gateway:
    ``ProcessSpec.supervised``) is noticed within a poll period (0.25 s) and ends the run: the others are stopped,
    :attr:`SilResult.died` says which one died and quotes its last error lines, the exit code is 1,
    and what was recorded is kept.  None (default): on, unless the run has ``events`` (fault
    injection kills and restarts children on purpose).  ``live``: ``(host, port)``: also run the live
    gateway (:mod:`sim_node.rig.live_gateway`, Foxglove over WebSocket) there, started before the
    nodes (a port in use: exit code 2 before anything else starts); ``live_read_only``: its
    parameter sets refused; ``live_max_rate``: its per-topic limit [Hz] (None: its default).
    """

    profile: str = "paper"
    controller: str | None = None
    duration: float | None = None
    mode: str = "lockstep"
    out_dir: str | Path | None = None
    extra_processes: Sequence[ProcessSpec] = ()
    composed: bool = False
    domain_id: int | None = None
    real_time_factor: float | None = None
    controller_overrides: Mapping[str, Any] | None = None
    plant_overrides: Mapping[str, Any] | None = None
    timeout: float | None = None
    sample_log: bool = True
    log: Callable[[str], None] | None = None
    record: bool = False
    controller_remaps: Sequence[str] = ()
    events: Sequence[tuple[float, Callable[["_Children"], None]]] = ()
    progress: Callable[[Any], None] | None = None
    supervise: bool | None = None
    live: tuple[str, int] | None = None
    live_read_only: bool = False
    live_max_rate: float | None = None


@dataclass
class _Plan:
    """What :func:`_build` decided: the processes, their parameters and the output paths."""

    profile_name: str
    params_file: str
    variant: str
    h: float
    duration_s: float
    n_steps: int
    out: Path
    samples: Path
    summary_path: Path
    controller_summary_path: Path
    domain_id: int
    extra_processes: list[ProcessSpec]
    plant_params: dict[str, Any]
    ctl_params: dict[str, Any]
    timeout: float
    bag: Path | None


def run_sil(config: SilConfig) -> SilResult:
    """Run one SIL scenario (see the module docstring and :class:`SilConfig`) and compute its metrics.

    Four steps: build (check the options, decide processes, parameters and paths), start (the
    extra processes, the recorder's bag open, then controller and plant), events (timed actions
    while the plant runs, then stop everything in order) and collect (repair a killed recorder's
    bag, read the summaries and the sample log, write metrics.json and sil.json).
    Raises ProfileError for a bad profile or option.
    """
    say = config.log or (lambda s: None)
    plan = _build(config)
    res = SilResult(out_dir=plan.out, profile=plan.profile_name, controller=plan.variant, mode=config.mode,
                    composed=config.composed, domain_id=plan.domain_id, bag=plan.bag)
    children = _Children()
    old_term = None
    try:
        old_term = signal.signal(signal.SIGTERM, _raise_interrupt)
    except ValueError:  # not in the main thread
        old_term = None
    t0 = time.monotonic()
    main_name = None
    try:
        main_name = _start(plan, config, res, children, say)
        if main_name is None:
            return res
        _run_events(plan, config, res, children, main_name, say)
    except KeyboardInterrupt:            # stopped as a finished run is, collected, then re-raised
        res.interrupted = True
        if main_name is not None:
            _stop_in_order(children, main_name, res)
    finally:
        children.stop_all()
        if old_term is not None:
            signal.signal(signal.SIGTERM, old_term)
    res.wall_s = time.monotonic() - t0
    _collect(plan, config, res, say)
    if res.interrupted:
        raise KeyboardInterrupt
    return res


def _build(config: SilConfig) -> _Plan:
    """Check the options; decide the processes, their parameters and the output paths."""
    c = config
    if c.composed and c.controller_remaps:
        raise ProfileError("controller remaps need two processes; drop --composed")
    if c.mode not in MODES:
        raise ProfileError(f"unknown mode {c.mode!r}; expected one of {', '.join(MODES)}")
    if c.controller is not None:
        try:
            registry.resolve(c.controller)
        except registry.LawError as exc:
            raise ProfileError(f"unknown controller: {exc}") from None
    prof = load(c.profile)
    variant = c.controller or prof.controller().variant
    plant = plant_from_profile(prof)
    dur = float(plant.duration if c.duration is None else c.duration)
    n_steps = replace(plant, duration=dur).steps
    if not (math.isfinite(dur) and n_steps >= 1):
        raise ProfileError(f"duration {dur:g} s: expected at least one step of {plant.h:g} s")
    dom = pick_domain_id(c.domain_id)       # a bad domain environment is refused before anything is written
    out = Path(c.out_dir) if c.out_dir is not None else Path(tempfile.mkdtemp(prefix="quadsil-"))
    out.mkdir(parents=True, exist_ok=True)
    (out / "logs").mkdir(exist_ok=True)
    samples, summary_path = out / "samples.npz", out / "summary.json"
    controller_summary_path = out / "controller_summary.json"
    for stale in (samples, summary_path, controller_summary_path, out / "metrics.json"):
        stale.unlink(missing_ok=True)

    extra_processes = list(c.extra_processes)
    bag = None
    if c.record:
        bag = out / "bag"
        if bag.exists():
            raise ProfileError(f"{bag}: exists already (the recorder creates a new bag; use a new --out)")
        extra_processes = [recorder_spec(bag, prof.path, {
            "controller": variant, "profile": prof.name, "duration_s": n_steps * plant.h,
            "mode": c.mode, "composed": c.composed}, run_dir=str(out)), *extra_processes]
    if c.live is not None:
        extra_processes.append(live_spec(c.live[0], c.live[1], c.live_read_only, c.live_max_rate))
    plant_params: dict[str, Any] = {
        "mode": c.mode, "duration": dur, "summary_path": str(summary_path),
        "log_path": str(samples) if c.sample_log else "",
        "run_dir": str(out),         # output paths may not leave the run folder
        "wait_for_subscribers": 1 + sum(1 for p in extra_processes if p.odom_subscriber),
        "wait_for_nodes": ",".join(p.node_name for p in extra_processes if p.odom_subscriber and p.node_name),
    }
    if c.real_time_factor is not None:
        plant_params["real_time_factor"] = float(c.real_time_factor)
    ctl_params: dict[str, Any] = {"variant": variant, "mode": c.mode, "publish_internals": True,
                                  "summary_path": str(controller_summary_path),
                                  "reference_path.duration": n_steps * plant.h}
    progress_path = out / "progress.json"
    progress_path.unlink(missing_ok=True)
    if c.progress is not None:
        plant_params["progress_path"] = str(progress_path)
    # Scheduling (doc/explanation/realtime.md): idle cores poll instead of halting (each hop between the nodes
    # waits for a wake-up), plant and controller on cores of their own; in realtime the 1 kHz loop also
    # pre-empts the recorder and other work.  (Lockstep stays at normal priority: it runs flat out.)  The same
    # as a plant or controller executable started by hand gets by default (scheduling.resolve_auto).
    plant_params["cpu_latency_us"] = ctl_params["cpu_latency_us"] = 0
    cores = sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else []
    if len(cores) >= 2 and not c.composed:
        plant_params["cpu_core"], ctl_params["cpu_core"] = cores[0], cores[1]
    if c.mode == "realtime":
        plant_params["cpu_priority"] = ctl_params["cpu_priority"] = REALTIME_CPU_PRIORITY
    plant_params.update(c.plant_overrides or {})
    ctl_params.update(c.controller_overrides or {})
    for name in plant_params:
        if name not in PLANT_SCHEMA:
            raise ProfileError(f"unknown plant parameter {name!r}")
    timeout = c.timeout
    if timeout is None:
        rtf = float(plant_params.get("real_time_factor", 0.0) or 0.0)
        timeout = 120.0 + dur * (10.0 if c.mode == "lockstep" and rtf == 0.0 else 3.0 / max(rtf, 1e-3) + 2.0)
    return _Plan(profile_name=prof.name, params_file=str(prof.path), variant=variant, h=plant.h, duration_s=dur,
                 n_steps=n_steps, out=out, samples=samples, summary_path=summary_path,
                 controller_summary_path=controller_summary_path, domain_id=dom, extra_processes=extra_processes,
                 plant_params=plant_params, ctl_params=ctl_params, timeout=timeout, bag=bag)


def _start(plan: _Plan, config: SilConfig, res: SilResult, children: "_Children",
           say: Callable[[str], None]) -> str | None:
    """Start the extra processes, wait for the recorder's bag, then controller and plant.

    Returns the name of the main process (``plant`` or ``composed``), or None when the recorder
    exited before the run (its code is in ``res.exit_codes``).
    """
    out, env = plan.out, child_env(plan.domain_id)
    for spec in plan.extra_processes:
        res.logs[spec.name] = out / "logs" / f"{spec.name}.log"
        children.start(spec.name, spec.argv, {**env, **(spec.env or {})}, res.logs[spec.name], spec.stop_timeout,
                       supervised=spec.supervised)
    if res.bag is not None:
        from sim_node.bag.recorder import wait_recorder_started

        code = wait_recorder_started(children.procs["recorder"], res.bag)
        if code is not None:                 # e.g. 2: output directory unusable (message in its log)
            res.exit_codes["recorder"] = code
            say(f"sil: the recorder exited with {code} before the run; see {res.logs['recorder']}")
            return None
    if "live" in children.procs:
        from sim_node.rig.live_gateway import wait_gateway_started

        code = wait_gateway_started(children.procs["live"], res.logs["live"])
        if code is not None:                 # e.g. 2: the port is in use (message in its log)
            res.exit_codes["live"] = code
            say(f"sil: the live gateway exited with {code} before the run: {_last_line(res.logs['live'])}")
            return None
    ros = ["--ros-args", "--params-file", plan.params_file]
    if config.composed:
        overrides = out / "overrides.yaml"
        _write_overrides(overrides, {"plant": plan.plant_params, "controller": plan.ctl_params})
        main_name = "composed"
        argv = python_module("sim_node.rig.sil", *ros, "--params-file", str(overrides))
    else:
        main_name = "plant"
        res.logs["controller"] = out / "logs" / "controller.log"
        remaps = [a for r in config.controller_remaps for a in ("-r", r)]
        children.start("controller", python_module("quad_rbf_ipid.controller_node", *ros,
                                                   *param_args(plan.ctl_params), *remaps),
                       env, res.logs["controller"], 10.0)
        argv = python_module("sim_node.rig.plant_node", *ros, *param_args(plan.plant_params))
    res.logs[main_name] = out / "logs" / f"{main_name}.log"
    say(f"sil: {plan.profile_name}/{plan.variant}, {config.mode}{' (composed)' if config.composed else ''}, "
        f"{plan.duration_s:g} s, ROS_DOMAIN_ID={plan.domain_id}, output {out}")
    children.start(main_name, argv, env, res.logs[main_name], 10.0)
    return main_name


def _run_events(plan: _Plan, config: SilConfig, res: SilResult, children: "_Children", main_name: str,
                say: Callable[[str], None]) -> None:
    """Run the timed events while the main process runs, wait for it (at most the timeout), then
    stop every process and record the exit codes."""
    timeout = plan.timeout
    main = children.procs[main_name]
    t_main = time.monotonic()
    pending = sorted(config.events, key=lambda e: e[0])
    t_run: float | None = None               # when the plant logged "peers matched" (stepping starts)
    try:
        while pending:
            if main.poll() is not None:
                break
            if t_run is None:
                if STARTED_LINE in read_log(res.logs[main_name]):
                    t_run = time.monotonic()
                else:
                    try:
                        main.wait(0.02)
                    except subprocess.TimeoutExpired:
                        pass
                    continue
            at, action = pending[0]
            delay = t_run + at - time.monotonic()
            if delay > 0:
                try:
                    main.wait(min(delay, 0.05))
                except subprocess.TimeoutExpired:
                    pass
                continue
            pending.pop(0)
            action(children)
        left = max(1.0, timeout - (time.monotonic() - t_main))
        from sim_node.rig.progress import wait_reporting

        supervise = not config.events if config.supervise is None else config.supervise
        dead: list[str] = []

        def died() -> bool:          # supervision: a child's death is noticed within one poll period
            name = children.first_dead(main_name) if supervise else None
            if name is not None:
                dead.append(name)
            return name is not None

        wait_reporting(main, left, plan.out / "progress.json" if config.progress else None, config.progress,
                       died)
        if dead:
            res.died = death_report(dead[0], children.procs[dead[0]].returncode, res.logs.get(dead[0]))
            say(f"sil: {describe_death(res.died)}; stopping the others (what was recorded is kept)")
    except subprocess.TimeoutExpired:
        res.timed_out_s = timeout
        say(f"sil: {main_name} did not finish within {timeout:.0f} s; stopping everything")
    _stop_in_order(children, main_name, res)


def _stop_in_order(children: _Children, main_name: str, res: SilResult) -> None:
    """Stop the main process first, then the others in start order (the recorder, an extra process, before
    the controller, whose reliable writers must live until the recorder has drained); their exit codes
    into ``res``."""
    res.exit_codes[main_name] = children.stop(main_name)
    for name in children.procs:
        if name != main_name:
            res.exit_codes[name] = children.stop(name)


#: markers of a child's error lines, quoted when it dies (Python tracebacks, rclpy's [ERROR]/[FATAL])
_ERROR_MARKERS = ("Traceback", "Error", "error", "[FATAL]", "Exception", "Killed")


def death_report(name: str, code: int | None, log: Path | None, n_lines: int = 6) -> dict[str, Any]:
    """What :attr:`SilResult.died` holds: the child, its exit code (negative: the signal) and its
    last error lines (its last lines when none looks like an error)."""
    lines = [ln.rstrip() for ln in read_log(log).splitlines() if ln.strip()] if log is not None else []
    errors = [ln for ln in lines if any(m in ln for m in _ERROR_MARKERS)]
    return {"name": name, "exit_code": code, "lines": (errors or lines)[-n_lines:],
            "log": str(log) if log is not None else None}


def describe_death(died: Mapping[str, Any]) -> str:
    """One line: which child died and how."""
    code = died.get("exit_code")
    how = (f"killed by {signal.Signals(-code).name}" if isinstance(code, int) and code < 0
           and -code in signal.Signals._value2member_map_ else f"exit code {code}")
    return f"the {died['name']} died during the run ({how})"


def _collect(plan: _Plan, config: SilConfig, res: SilResult, say: Callable[[str], None]) -> None:
    """Repair a killed recorder's bag; read the summaries and the sample log; write metrics.json
    and sil.json."""
    out = plan.out
    if res.bag is not None and res.bag.is_dir():
        from sim_node.bag.recover import RecoverError, ensure_readable

        try:                                     # a recorder that had to be killed: repair its bag
            ensure_readable(res.bag)
        except RecoverError as exc:
            say(f"sil: bag {res.bag} not recoverable: {exc}")
    if plan.summary_path.is_file():
        res.summary = json.loads(plan.summary_path.read_text())
    if plan.controller_summary_path.is_file():
        res.controller_summary = json.loads(plan.controller_summary_path.read_text())
    if plan.samples.is_file():
        with np.load(plan.samples) as z:
            res.series = {k: z[k] for k in z.files}
        res.metrics = metrics_of(res.series, plan.h, plan.variant, plan.profile_name, res.summary, plan.n_steps)
        if res.metrics is not None:
            (out / "metrics.json").write_text(json.dumps(res.metrics, indent=2) + "\n")
    (out / "sil.json").write_text(json.dumps({
        "profile": plan.profile_name, "profile_path": plan.params_file, "controller": plan.variant,
        "mode": config.mode, "composed": config.composed, "duration_s": plan.duration_s,
        "domain_id": plan.domain_id, "exit_codes": res.exit_codes, "wall_s": res.wall_s, "died": res.died,
        "interrupted": res.interrupted, "timed_out_s": res.timed_out_s,
        "plant_parameters": plan.plant_params, "controller_parameters": plan.ctl_params,
        "extra_processes": [{"name": p.name, "argv": p.argv} for p in plan.extra_processes],
    }, indent=2) + "\n")


def metrics_of(series: Mapping[str, np.ndarray], h: float, variant: str, profile: str,
               summary: Mapping[str, Any] | None, steps_planned: int) -> dict[str, Any] | None:
    """doc/equations.md §15 metrics from a plant sample log (None without the controller signals)."""
    from sim_node.experiments.runner import metrics_from_series

    from sim_node.experiments.series import METRIC_KEYS

    if not all(k in series for k in METRIC_KEYS) or series["state"].shape[0] == 0:
        return None
    diverged = bool(summary and summary.get("diverged"))
    div = None
    if diverged:
        div = f"{summary['divergence']} at t = {summary['divergence_time']:.3f} s"
    from sim_node.bag.reader import state_as_received

    # the state as the controller received it (odom round trip, ~1e-16 from the plant's own):
    # exactly what a bag of the run holds, so `quadsil report BAG` reproduces these metrics bit for bit
    series = {**series, "state": state_as_received(series["state"])}
    # realtime: samples the controller did not answer have no reference (NaN rows); they are
    # left out, as they are in a bag of the run (the controller never published them)
    answered = ~np.isnan(series["x_d"]).any(axis=1) & ~np.isnan(series["u"]).any(axis=1)
    if not answered.all():
        series = {k: (v[answered] if hasattr(v, "shape") and v.shape[:1] == answered.shape else v)
                  for k, v in series.items()}
        if series["state"].shape[0] == 0:
            return None
    m = metrics_from_series(series, h=h, controller=variant, profile=profile, duration_s=steps_planned * h,
                            diverged=diverged, divergence=div)
    m["source"] = "sil"
    if summary:
        m["sil"] = {k: summary.get(k) for k in ("mode", "steps_per_s", "missed_commands", "latency", "realtime")}
    return m


def _write_overrides(path: Path, sections: Mapping[str, Mapping[str, Any]]) -> None:
    import yaml

    data = {node: {"ros__parameters": {k: (list(v) if isinstance(v, tuple) else v) for k, v in p.items()}}
            for node, p in sections.items()}
    path.write_text(yaml.safe_dump(data, sort_keys=False))


# -- composed: both nodes in one process --------------------------------------------

def composed_main(argv: list[str] | None = None) -> int:
    """``python -m sim_node.rig.sil --ros-args --params-file ...``: plant + controller on one EventsExecutor.

    Like component composition: both nodes read their sections of the same
    parameter files; the plant's run loop spins the shared executor, so the
    controller answers inside it.  Exit code: the plant's.
    """
    from quad_rbf_ipid.controller_node import ControllerNode
    from sim_node.rig.plant_node import run_plant_process

    return run_plant_process(
        argv, "sim_node.rig.sil", "plant and controller nodes composed in one process",
        "parameters: as for the plant and controller nodes (per-node sections of the --params-file YAML)",
        label="composed", before=(ControllerNode,))


if __name__ == "__main__":
    sys.exit(composed_main())
