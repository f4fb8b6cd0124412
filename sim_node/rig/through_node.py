"""Replay a bag's odometry through a law running in a ``controller`` node, over DDS; diff its commands.

``quadsil replay BAG --through LAW --over-dds``: the same replay as :mod:`sim_node.bag.through_law`,
but the law runs where it runs on a vehicle: in the ``controller`` node (its own process, Fast DDS,
the node's odometry checks, parameter services and publishers), not in this process.  This process
plays the plant's part in lockstep:

1. it starts ``python -m quad_rbf_ipid.controller_node`` on a fresh domain id (or ``--domain-id``)
   with the controller parameters recorded in the bag, ``variant`` = LAW and the ``--set`` changes
   (mode lockstep; no summary file, no CPU pinning);
2. for each odometry sample the node stepped in the recording (in log order, re-sent and malformed
   ones left out, as in the headless replay) it publishes ``/clock`` and the *recorded bytes* of the
   ``odom`` message, then waits for the node's ``rotor_speeds`` answer with that stamp;
3. a parameter changed live during the recorded run is set on the node through its parameter
   service (``SetParameters``, what ``ros2 param set`` calls) so that it is in force from the step it
   was in force from in the recording: before the sample ahead of that step, since the node applies
   a set right after its next answer (before the first sample, for a change in force from it);
4. the answers (and ``controller/internals`` U) are diffed against the recorded ones exactly as the
   headless replay does (:func:`sim_node.bag.through_law.diff`).

A lockstep bag replayed through the recorded law with the recorded parameters gives the recorded
commands exactly, over DDS too: the node performs the same floating-point operations on the same
bytes.
"""

from __future__ import annotations

import os
import subprocess
import tempfile
import time
from pathlib import Path
from typing import Any, Callable, Mapping

from sim_node.bag.through_law import Prepared, ReplayDiff, diff, prepare, u_rows

#: how long the node may take to answer one sample [s] (lockstep answers take < 1 ms; a loaded machine more)
ANSWER_TIMEOUT_S = 10.0
#: how long the node may take to start and match this process's topics [s]
START_TIMEOUT_S = 60.0
#: node parameters of the recording that must not carry over to a replay (paths, scheduling, mode)
NODE_LOCAL = {"summary_path": "", "mode": "lockstep", "cpu_core": -1, "cpu_priority": 0, "cpu_latency_us": -1,
              "publish_internals": True}


class ReplayError(RuntimeError):
    """The controller node did not start, match, or answer (the message says which and shows its log)."""


def replay_over_dds(bag: str | Path, law: str | None = None, overrides: Mapping[str, Any] | None = None, *,
                    tolerance: float = 0.0, domain_id: int | None = None, log_dir: str | Path | None = None,
                    progress: Callable[[int, int], None] | None = None) -> ReplayDiff:
    """Replay ``bag`` through ``law`` in a controller node over DDS (see the module docstring).

    ``log_dir``: where the node's log goes (default: a temporary directory); ``progress(done, total)``
    is called every 500 samples."""
    prep = prepare(bag, law, overrides)
    from sim_node.rig.sil import _Children, child_env, pick_domain_id, python_module

    dom = pick_domain_id(domain_id)
    logs = Path(log_dir) if log_dir is not None else Path(tempfile.mkdtemp(prefix="quadsil-replay-"))
    logs.mkdir(parents=True, exist_ok=True)
    params = logs / "controller_params.yaml"
    _write_params(params, {**prep.values, **NODE_LOCAL})
    log = logs / "controller.log"
    env = child_env(dom)
    children = _Children()           # the node ends with this process, even if it is SIGKILLed
    try:
        children.start("controller", python_module("quad_rbf_ipid.controller_node", "--ros-args", "--params-file",
                                                   str(params)), env, log, stop_timeout=15.0)
        w, u = _drive(prep, dom, env, children.procs["controller"], log, progress)
    finally:
        children.stop_all()
    d = diff(prep, w, u, tolerance=tolerance)
    d.notes.append(f"over DDS: the law ran in a controller node process (domain id {dom}; log {log})")
    return d


def _write_params(path: Path, values: Mapping[str, Any]) -> None:
    import yaml

    data = {"controller": {"ros__parameters": {k: (list(v) if isinstance(v, tuple) else v)
                                               for k, v in values.items()}}}
    path.write_text(yaml.safe_dump(data, sort_keys=False))


def _tail(log: Path, n: int = 1500) -> str:
    try:
        return log.read_text(errors="replace")[-n:]
    except OSError:
        return ""


def _drive(prep: Prepared, dom: int, env: Mapping[str, str], proc: subprocess.Popen, log: Path,
           progress: Callable[[int, int], None] | None) -> tuple[list, list]:
    """Play the plant: /clock + recorded odom per sample, wait for the answer; returns (w rows, U rows)."""
    for key in ("FASTRTPS_DEFAULT_PROFILES_FILE", "ROS_AUTOMATIC_DISCOVERY_RANGE"):
        if key in env:                       # this process's participant must match the node's transports
            os.environ[key] = env[key]
    from rclpy.context import Context
    from rclpy.experimental import EventsExecutor
    from rclpy.parameter import Parameter
    from rclpy.parameter_client import AsyncParameterClient
    from rosgraph_msgs.msg import Clock
    from nav_msgs.msg import Odometry
    from sensor_msgs.msg import JointState

    from quad_rbf_ipid.messages import RotorSpeedsCodec, decode_stamp, encode_clock, step_ns
    from quad_rbf_ipid.ros_runtime import lockstep_qos

    ctx = Context()
    ctx.init(domain_id=dom)
    node = None
    ex = None
    try:
        import rclpy

        node = rclpy.create_node("replay_plant", context=ctx)
        ex = EventsExecutor(context=ctx)
        ex.add_node(node)
        qos = lockstep_qos()
        answers: dict[int, bytes] = {}
        internals: dict[int, bytes] = {}
        odom_pub = node.create_publisher(Odometry, "odom", qos)
        clock_pub = node.create_publisher(Clock, "/clock", qos)
        node.create_subscription(JointState, "rotor_speeds", lambda m: answers.setdefault(decode_stamp(m), m),
                                 qos, raw=True)
        node.create_subscription(JointState, "controller/internals",
                                 lambda m: internals.setdefault(decode_stamp(m), m), qos, raw=True)
        client = AsyncParameterClient(node, "controller")

        def spin_until(done: Callable[[], bool], timeout_s: float, what: str) -> None:
            end = time.monotonic() + timeout_s
            while not done():
                if proc.poll() is not None:
                    raise ReplayError(f"the controller node exited (code {proc.returncode}) {what}:\n{_tail(log)}")
                if time.monotonic() > end:
                    raise ReplayError(f"no answer from the controller node within {timeout_s:g} s {what}:\n"
                                      f"{_tail(log)}")
                ex.spin_once(timeout_sec=0.005)

        spin_until(lambda: odom_pub.get_subscription_count() >= 1 and node.count_publishers("rotor_speeds") >= 1,
                   START_TIMEOUT_S, "while starting")
        if prep.schedule:
            spin_until(lambda: client.services_are_ready(), START_TIMEOUT_S, "(its parameter services)")
        time.sleep(0.2)                      # let the node's reader match this writer both ways
        h_ns = step_ns(prep.h)
        rcodec = RotorSpeedsCodec()
        w_rows = []
        total = len(prep.samples)

        def set_live(kcs: list[int]) -> None:
            for kc in kcs:
                change = [Parameter(name, value=list(v) if isinstance(v, tuple) else v)
                          for name, v in prep.schedule[kc].items()]
                fut = client.set_parameters(change)
                spin_until(fut.done, ANSWER_TIMEOUT_S, f"to a parameter set before sample k = {kc}")
                bad = [r.reason for r in fut.result().results if not r.successful]
                if bad:
                    raise ReplayError(f"the controller node rejected the recorded change before k = {kc}: {bad}")

        ks = [s[0] for s in prep.samples]
        if ks:
            set_live(prep.due(ks[0], None))  # before the node's first step: in force from it
        for i, (k, ns, _state, raw) in enumerate(prep.samples):
            if i + 1 < len(ks):              # the node applies a set right after its next answer, so a
                set_live(prep.due(ks[i + 1], k))   # change in force from the next sample is set before this one
            clock_pub.publish(encode_clock(k * h_ns))
            odom_pub.publish(raw)
            spin_until(lambda: ns in answers, ANSWER_TIMEOUT_S, f"to sample k = {k} (t = {k * prep.h:.3f} s)")
            w_rows.append(rcodec.decode_speeds(answers[ns])[1])
            if progress is not None and (i + 1) % 500 == 0:
                progress(i + 1, total)
        last_ns = prep.samples[-1][1] if prep.samples else None
        if last_ns is not None:              # internals of the last sample may trail its answer
            try:
                spin_until(lambda: last_ns in internals, 2.0, "(internals)")
            except ReplayError:
                pass
        return w_rows, u_rows(internals, prep.samples)
    finally:
        if ex is not None:
            ex.shutdown()
        if node is not None:
            node.destroy_node()
        ctx.try_shutdown()
