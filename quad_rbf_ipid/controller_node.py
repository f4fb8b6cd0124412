"""ROS 2 node ``controller``: odometry in, :class:`Controller` step, rotor speeds out.

A thin adapter around :class:`quad_rbf_ipid.laws.controller.Controller`
(SPEC §5–7, §10 steps 2–6):

* subscribes ``odom`` (nav_msgs/Odometry; REP-105 body twist, converted back
  to the SPEC §1 state by :mod:`quad_rbf_ipid.messages`);
* publishes ``rotor_speeds`` (sensor_msgs/JointState rotor_1..rotor_4,
  velocity [rad/s]) stamped with the odometry stamp it answers;
* with ``publish_internals``: ``controller/reference`` and
  ``controller/internals`` (JointState as labelled vectors, same stamp),
  while they have subscribers (:class:`LazyPublisher`).

Modes (read-only parameter ``mode``):

* ``lockstep`` (default, deterministic): one step per odometry sample, in the
  subscription callback.  The sample index k is recovered exactly from the
  integer-nanosecond stamp (``k = stamp_ns / h_ns``) and the law gets
  ``t = k h``, the same float the headless runner uses.  A repeated stamp is
  answered with the cached command (no second step); a stamp going back in
  time resets the law.
* ``realtime``: a steady-clock timer at ``1 / control_period`` steps the law on
  the latest odometry (each sample at most once); with no new odometry for
  ``watchdog_timeout`` it publishes the safe output (level hover thrust
  ``m g``, no torque).  Achieved rate and period jitter are logged at exit.

TDE feedback (``tde_feedback``, SPEC §6): Eq. 29 pairs a_est, measured over
[t-h, t], with u(t-h).  In lockstep the law's own last output is exactly the
input the plant held over that interval.  In realtime it is not: odometry
and commands travel with a delay, and with ~0.8 x nominal M_bar a 2-sample
mismatch already makes the TDE loop unstable.  There (``auto``) the node
subscribes ``rotor_speeds/applied``, the plant's report of the speeds it held
over [t_j, t_j+1), turns them into U with the controller's own mixer model,
and gives the law the one for j = k-1 (the mean over the periods since the
previous stepped sample when samples were missed); when a report is missing
the law uses its own memory (counted).

Parameters come from ``CONTROLLER_SCHEMA`` (``quad_rbf_ipid.profile``); live
changes are validated in the on-set callback, staged, and applied with
:meth:`Controller.set_params` at the next step boundary (never mid-step).

Topics and messages are exchanged as serialized CDR bytes (raw subscriptions,
``publish(bytes)``) through the codecs of :mod:`quad_rbf_ipid.messages`: the
wire format is the standard one, only the Python (de)serialization is skipped.
"""

from __future__ import annotations

import argparse
import math
import signal
import sys
import time
from typing import Any, Sequence

from quad_rbf_ipid.laws.controller import Controller
from quad_rbf_ipid.messages import (
    REFERENCE_LABELS, LabelledCodec, MalformedMessage, OdometryCodec, RotorSpeedsCodec, decode_stamp,
    internals_labels, internals_values, reference_values, rotor_command_problem, step_index, step_ns,
)
from quad_rbf_ipid.profile import CONTROLLER_SCHEMA, ProfileError, controller_params
from quad_rbf_ipid.ros_params import declare_schema, format_value, make_on_set_callback, params_help, summary
from quad_rbf_ipid.timing_stats import DurationHistogram

EXIT_OK, EXIT_FAIL, EXIT_USAGE = 0, 1, 2
#: Samples of plant-applied input kept for the TDE (2^8 ms at 1 kHz: far beyond any tolerable delay).
APPLIED_RING = 256
#: Parameters shown in the start-up summary.
SUMMARY_KEYS = ("variant", "memory", "accel_estimate", "control_period", "trajectory.type", "ipid.kp", "ipid.ki",
                "ipid.kd", "ipid.m_bar", "rbf.width", "rbf.gamma", "robust.threshold", "pid.kp", "pid.kd",
                "publish_internals", "mode")

try:  # rclpy is needed to run the node, not to import this module (--help, docs)
    from rclpy.node import Node as _NodeBase
except ImportError:  # pragma: no cover
    _NodeBase = object  # type: ignore[assignment,misc]


def lockstep_qos() -> Any:
    """RELIABLE + KEEP_ALL, volatile: nothing is silently dropped (interface contract)."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)


#: realtime writers keep this many samples for slow readers (1 s at 1 kHz), then overwrite the oldest
REALTIME_DEPTH = 1000


def writer_qos(mode: str) -> Any:
    """QoS of the nodes' publishers.

    lockstep: :func:`lockstep_qos` (KEEP_ALL: a slow reader, e.g. the bag
    recorder, holds the writer back, so nothing is lost).  realtime: RELIABLE
    KEEP_LAST(:data:`REALTIME_DEPTH`): a reader that falls a second behind, or
    dies without a goodbye (SIGKILL; DDS notices only after the lease
    duration), loses its oldest samples instead of blocking the 1 kHz loop
    (with KEEP_ALL the writer's history fills, publish blocks, then fails).
    Compatible with the KEEP_ALL subscriptions (history is not matched).
    """
    if mode != "realtime":
        return lockstep_qos()
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=REALTIME_DEPTH, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)


class LazyPublisher:
    """A publisher for an optional stream (``controller/*``, ``/clock``): publish only while read.

    With no reader the message is neither built nor published (a publish
    costs ~10 us; the lockstep loop has ~300 us per step).  The state follows
    the DDS "publication matched" event, so a reader that appears is served
    from then on; where that event is unsupported, the subscription count is
    polled every ``every`` calls.
    """

    def __init__(self, node: Any, msg_type: Any, topic: str, qos: Any, every: int = 100) -> None:
        from rclpy.event_handler import PublisherEventCallbacks

        self._on = True
        self._poll = 0
        self.every = every
        try:
            self.publisher = node.create_publisher(
                msg_type, topic, qos, event_callbacks=PublisherEventCallbacks(matched=self._matched))
        except Exception:  # noqa: BLE001 - UnsupportedEventTypeError on RMWs without the event
            self.publisher = node.create_publisher(msg_type, topic, qos)
            self._poll = every
        self.refresh()

    def _matched(self, info: Any) -> None:
        self._on = info.current_count > 0

    def refresh(self) -> None:
        """Re-read the subscription count now."""
        self._on = self.publisher.get_subscription_count() > 0

    def active(self) -> bool:
        if self._poll:
            self._poll -= 1
            if self._poll == 0:
                self._poll = self.every
                self.refresh()
        return self._on

    def publish(self, data: Any) -> None:
        self.publisher.publish(data)


class PeriodStats:
    """Achieved rate and period jitter |dt - period| of a periodic callback (wall clock).

    Memory is bounded (a fixed 1 µs histogram), so hour-long realtime runs do not grow.
    """

    def __init__(self, period_s: float) -> None:
        self.period_ns = int(round(period_s * 1e9))
        self.last: int | None = None
        self.first: int | None = None
        self.count = 0
        self.jitter = DurationHistogram()

    def tick(self, now_ns: int) -> None:
        if self.last is None:
            self.first = now_ns
        else:
            self.jitter.add(abs(now_ns - self.last - self.period_ns))
        self.last = now_ns
        self.count += 1

    def summary(self) -> dict[str, float | None]:
        """rate_hz, jitter p50/p99/max [us] (None before two ticks)."""
        if self.count < 2 or self.first is None or self.last is None:
            return {"rate_hz": None, "jitter_p50_us": None, "jitter_p99_us": None, "jitter_max_us": None}
        j = self.jitter.summary()
        return {"rate_hz": (self.count - 1) / ((self.last - self.first) / 1e9),
                "jitter_p50_us": j["p50_us"], "jitter_p99_us": j["p99_us"], "jitter_max_us": j["max_us"]}


class ControllerNode(_NodeBase):  # type: ignore[misc,valid-type]
    """The ``controller`` node (see module docstring)."""

    def __init__(self, **node_kwargs: Any) -> None:
        super().__init__("controller", **node_kwargs)
        self.values = declare_schema(self, CONTROLLER_SCHEMA, cross_check=controller_params)
        self.law = Controller(controller_params(self.values))
        self.h = self.law.params.h
        self.h_ns = step_ns(self.h)
        self.mode = self.values["mode"]
        self._staged: dict[str, Any] = {}
        self.add_on_set_parameters_callback(make_on_set_callback(
            CONTROLLER_SCHEMA, lambda: {**self.values, **self._staged}, self._stage, controller_params))

        self._odom = OdometryCodec()
        self._cmd = RotorSpeedsCodec()
        self._ref = LabelledCodec(REFERENCE_LABELS)
        self._int = LabelledCodec(internals_labels(len(self.law.params.rbf_centers)))
        qos = lockstep_qos()
        from nav_msgs.msg import Odometry
        from sensor_msgs.msg import JointState

        wqos = writer_qos(self.mode)
        self.cmd_pub = self.create_publisher(JointState, "rotor_speeds", wqos)
        self.ref_pub = LazyPublisher(self, JointState, "controller/reference", wqos)
        self.int_pub = LazyPublisher(self, JointState, "controller/internals", wqos)
        cb = self._on_odom_lockstep if self.mode == "lockstep" else self._on_odom_realtime
        self.odom_sub = self.create_subscription(Odometry, "odom", cb, qos, raw=True)
        # TDE feedback (SPEC §6 u(t-h)): the input the plant applied, by sample index
        fb = self.values["tde_feedback"]
        self.tde_feedback = ("applied" if self.mode == "realtime" else "command") if fb == "auto" else fb
        self._applied_k = [-1] * APPLIED_RING
        self._applied_u: list[Any] = [None] * APPLIED_RING
        self.applied_used = 0          # steps whose u(t-h) was the plant's applied input
        self.applied_missing = 0       # ... fell back to the law's own memory (report not here)
        self.applied_malformed = 0
        self.applied_sub = None
        if self.tde_feedback == "applied":
            from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

            # telemetry, read latest-first: best effort (no acknowledgements to send, a lost report
            # only means the law's own memory for that step, counted)
            self.applied_sub = self.create_subscription(
                JointState, "rotor_speeds/applied", self._on_applied,
                QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=APPLIED_RING, reliability=ReliabilityPolicy.BEST_EFFORT),
                raw=True)

        # counters
        self.steps = 0
        self.duplicates = 0
        self.resets = 0
        self.param_changes = 0
        self.safe_outputs = 0
        self.stale_ticks = 0
        self.skipped_samples = 0
        self.malformed = 0                      # odometry samples skipped as unusable
        self.publish_errors = 0
        self._warned_period = False
        self._gap_run = 0                       # consecutive steps that skipped samples
        self._last_k: int | None = None
        self._last_cmd: bytes | None = None
        self._psi: float | None = None
        self._matched = False
        # realtime state
        self._latest: bytes | None = None
        self._latest_wall = 0
        self._in_safe = False                   # watchdog: publishing the safe output
        self._received = 0
        self._used = 0
        self.rt_stats = PeriodStats(self.h)
        self.timer = None
        if self.mode == "realtime":
            from rclpy.clock import Clock, ClockType

            self.timer = self.create_timer(self.h, self._on_tick, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.get_logger().info(
            f"controller ready: variant {self.values['variant']}, mode {self.mode}, h = {self.h:g} s; "
            "parameters:\n" + summary(self.values, CONTROLLER_SCHEMA, list(SUMMARY_KEYS)))

    # -- parameters ----------------------------------------------------------
    def _stage(self, changes: dict[str, Any]) -> None:
        """Accepted by the on-set callback: applied at the next step boundary."""
        self._staged.update(changes)

    def _apply_staged(self) -> None:
        changes, self._staged = self._staged, {}
        values = {**self.values, **changes}
        try:
            self.law.set_params(controller_params(values))
        except (ProfileError, ValueError) as exc:  # validated already; defensive
            self.get_logger().error(f"parameter change not applied: {exc}")
            return
        self.values = values
        self.param_changes += 1
        k = 0 if self._last_k is None else self._last_k + 1
        self.get_logger().info(
            f"parameters applied at step k = {k} (t = {k * self.h:.3f} s): "
            + ", ".join(f"{n} = {format_value(v)}" for n, v in changes.items()))

    # -- the step ------------------------------------------------------------
    def _step(self, k: int, ns: int, state: Sequence[float]) -> bytes:
        """Controller.step for sample k; publish command (+ signals); return the command bytes."""
        if self._staged:
            self._apply_staged()
        last = self._last_k
        samples = k - last if last is not None and 0 < k - last <= APPLIED_RING else 1
        self._gap_run = self._gap_run + 1 if samples > 1 else 0
        if (ns % self.h_ns or self._gap_run == 10) and not self._warned_period:
            self._warned_period = True
            why = (f"odometry stamp {ns} ns is not a multiple of control_period = {self.h:g} s" if ns % self.h_ns
                   else f"10 odometry samples in a row came {samples} control periods ({self.h:g} s) apart")
            self.get_logger().error(
                f"{why}: is the plant's step_size different from the controller's control_period? "
                f"The law's integrals and adaptation assume one sample per control_period (set both equal)")
        u_prev = None
        if self.tde_feedback == "applied" and k > 0:   # (a restarted law picks up the held input: bumpless)
            u_prev = self._applied_mean(k - samples, k)
            if u_prev is None:
                self.applied_missing += 1
            else:
                self.applied_used += 1
        w = self.law.step(k * self.h, state, u_prev, samples)
        cmd = self._cmd.encode_speeds(ns, w)
        self._publish(self.cmd_pub, cmd)
        if self.values["publish_internals"]:
            if self.ref_pub.active():
                self._publish(self.ref_pub, self._ref.encode_values(ns, reference_values(self.law)))
            if self.int_pub.active():
                self._publish(self.int_pub, self._int.encode_values(ns, internals_values(self.law)))
        self.steps += 1
        self._last_k = k
        self._last_cmd = cmd
        return cmd

    def _publish(self, pub: Any, data: bytes) -> None:
        """Publish; a middleware failure is counted and logged, never fatal to the loop."""
        try:
            pub.publish(data)
        except Exception as exc:  # noqa: BLE001 - rclpy RCLError (e.g. writer history full)
            self.publish_errors += 1
            self.get_logger().error(f"publish failed ({exc}); {self.publish_errors} so far",
                                    throttle_duration_sec=1.0)

    def _decode(self, data: bytes) -> tuple[int, int, tuple[float, ...]]:
        ns, state = self._odom.decode(data, self._psi)
        self._psi = state[5]
        return ns, step_index(ns, self.h_ns, strict=False), state

    def _wait_matched(self, timeout_s: float = 5.0) -> None:
        """Before the first command: make sure our rotor_speeds writer knows a reader.

        Volatile durability drops samples published before the match, and in
        lockstep a dropped command stalls the plant for command_timeout.
        """
        if self._matched:
            return
        end = time.monotonic() + timeout_s
        while self.cmd_pub.get_subscription_count() < 1 and time.monotonic() < end:
            time.sleep(0.001)
        self._matched = True
        self.ref_pub.refresh()
        self.int_pub.refresh()

    def _skip_malformed(self, data: bytes, exc: MalformedMessage) -> None:
        """Count and log an unusable odometry sample; the law is not stepped (its state stays clean).

        In lockstep the plant waits for an answer to that stamp: it gets the
        last valid command again, re-stamped (nothing before the first one).
        """
        self.malformed += 1
        self.get_logger().warning(
            f"skipping malformed odometry ({exc}); {self.malformed} so far, holding the last valid command",
            throttle_duration_sec=1.0)
        if self.mode != "lockstep" or self._last_k is None:
            return
        try:
            ns = decode_stamp(data)
        except Exception:  # noqa: BLE001 - no readable stamp: nothing to answer
            return
        self._publish(self.cmd_pub, self._cmd.encode_speeds(ns, self.law.rotor_speeds))

    def _on_odom_lockstep(self, data: bytes) -> None:
        try:
            ns, k, state = self._decode(data)
        except MalformedMessage as exc:
            self._skip_malformed(data, exc)
            return
        last = self._last_k
        if last is not None and k == last and self._last_cmd is not None:
            self.duplicates += 1
            self._publish(self.cmd_pub, self._last_cmd)
            return
        if last is not None and k < last:
            self.get_logger().warning(f"odometry went back in time (k {last} -> {k}): resetting the law")
            self.law.reset()
            self.resets += 1
        self._wait_matched()
        self._step(k, ns, state)

    def _applied_mean(self, j0: int, j1: int) -> tuple[float, ...] | None:
        """Mean plant-applied U over samples [j0, j1) -- the input behind a_est over that span -- or None.

        (Over a gap of missed samples a_est is the mean acceleration, so the TDE
        pairs it with the mean input.)
        """
        ks, us = self._applied_k, self._applied_u
        if j1 - j0 == 1:
            slot = j0 % APPLIED_RING
            return us[slot] if ks[slot] == j0 else None
        acc = [0.0, 0.0, 0.0, 0.0]
        for j in range(j0, j1):
            slot = j % APPLIED_RING
            if ks[slot] != j:
                return None
            u = us[slot]
            acc[0] += u[0]
            acc[1] += u[1]
            acc[2] += u[2]
            acc[3] += u[3]
        n = j1 - j0
        return (acc[0] / n, acc[1] / n, acc[2] / n, acc[3] / n)

    def _on_applied(self, data: bytes) -> None:
        """``rotor_speeds/applied`` stamped t_j: the speeds the plant held over [t_j, t_j+1)."""
        try:
            ns, w = self._cmd.decode_speeds(data)
            why = rotor_command_problem(w, math.inf)      # the plant's check on commands, without its limit
        except Exception as exc:  # noqa: BLE001 - counted and skipped; the law keeps its own memory
            why = str(exc)
        if why is not None:
            self.applied_malformed += 1
            self.get_logger().warning(f"skipping malformed rotor_speeds/applied ({why}); "
                                      f"{self.applied_malformed} so far", throttle_duration_sec=1.0)
            return
        j = step_index(ns, self.h_ns, strict=False)
        slot = j % APPLIED_RING
        self._applied_k[slot] = j
        self._applied_u[slot] = self.law.input_of(w)

    # -- realtime -------------------------------------------------------------
    def _on_odom_realtime(self, data: bytes) -> None:
        self._latest = data
        self._latest_wall = time.monotonic_ns()
        self._received += 1

    def _on_tick(self) -> None:
        now = time.monotonic_ns()
        self.rt_stats.tick(now)
        data = self._latest
        if data is None:
            return
        if self._received != self._used:
            if self._in_safe:
                self._in_safe = False
                self.get_logger().info(f"odometry is back: leaving the safe output ({self.safe_outputs} published)")
            self.skipped_samples += self._received - self._used - 1
            self._used = self._received
            try:
                ns, k, state = self._decode(data)
            except MalformedMessage as exc:
                self._skip_malformed(data, exc)
                return
            if self._last_k is not None and k <= self._last_k:
                return
            self._step(k, ns, state)
        elif now - self._latest_wall > self.values["watchdog_timeout"] * 1e9:
            self.safe_outputs += 1
            ns = (self._last_k or 0) * self.h_ns
            self._publish(self.cmd_pub, self._cmd.encode_speeds(ns, self.law.safe_rotor_speeds))
            if not self._in_safe:
                self._in_safe = True
                self.get_logger().warning(
                    f"no odometry for {self.values['watchdog_timeout']:g} s: publishing the safe output "
                    f"(hover thrust, no torque)")
        else:
            self.stale_ticks += 1

    def report(self) -> str:
        """Counts for the shutdown log."""
        s = (f"controller done: {self.steps} steps, {self.param_changes} parameter changes, "
             f"{self.duplicates} repeated samples, {self.resets} resets, "
             f"{self.malformed} malformed odometry samples skipped, {self.publish_errors} failed publishes")
        if self.tde_feedback == "applied":
            s += (f"; TDE u(t-h) from rotor_speeds/applied on {self.applied_used} steps, own memory on "
                  f"{self.applied_missing} (report missing), {self.applied_malformed} malformed reports")
        if self.mode == "realtime":
            st = self.rt_stats.summary()
            rate = st["rate_hz"]
            s += (f"; realtime: {self.rt_stats.count} ticks, rate {rate:.1f} Hz, jitter p50 "
                  f"{st['jitter_p50_us']:.0f} us p99 {st['jitter_p99_us']:.0f} us max {st['jitter_max_us']:.0f} us"
                  if rate else "; realtime: no ticks")
            s += (f", {self.skipped_samples} samples skipped, {self.stale_ticks} ticks without new odometry, "
                  f"{self.safe_outputs} safe outputs")
        return s


# -- entry point -----------------------------------------------------------------

HELP_EPILOG = """\
topics (relative names; remap with --ros-args -r):
  odom                   in   nav_msgs/msg/Odometry: frame odom (ENU), child base_link (FLU),
                              twist in the body frame; header.stamp = t_k = k h
  rotor_speeds           out  sensor_msgs/msg/JointState: rotor_1..rotor_4, velocity [rad/s],
                              stamp = the odom stamp it answers
  rotor_speeds/applied   in   JointState rotor_1..rotor_4 [rad/s] the plant held over [t_j, t_j+1),
                              stamp t_j; subscribed when tde_feedback resolves to applied
  controller/reference   out  JointState labelled vector (x_r ... psi_d_dd), if publish_internals
  controller/internals   out  JointState labelled vector (U_z ... W_psi_4), if publish_internals
  QoS: RELIABLE, VOLATILE; KEEP_ALL (lockstep writers, all readers) or KEEP_LAST 1000 (realtime writers)

parameters (set with --ros-args --params-file config/paper.yaml, -p name:=value, or live):
{params}

examples:
  python -m quad_rbf_ipid.controller_node --ros-args --params-file config/paper.yaml
  ros2 run quad_rbf_ipid controller --ros-args --params-file config/paper.yaml -p variant:=pid
"""


def build_arg_parser(prog: str, description: str, epilog: str) -> argparse.ArgumentParser:
    return argparse.ArgumentParser(prog=prog, description=description, epilog=epilog,
                                   formatter_class=argparse.RawDescriptionHelpFormatter)


def spin_until(executor: Any, done: Any = lambda: False, period_s: float = 0.1) -> None:
    """Spin ``executor`` until ``done()`` or the context shuts down.

    (The EventsExecutor's own ``spin()`` is avoided: with rclpy 7.1.x from
    the wheels it busy-waits and never dispatches; ``spin_once`` with a
    timeout works.)
    """
    import rclpy

    while rclpy.ok() and not done():
        spin_once(executor, period_s)


#: interrupt bookkeeping shared by init_ros's handler and spin_once
_SIGNAL_STATE = {"in_spin": False, "pending": False}


def spin_once(executor: Any, timeout_sec: float) -> None:
    """``executor.spin_once``; a SIGINT/SIGTERM that arrives meanwhile is raised after it returns.

    A KeyboardInterrupt raised inside a callback would be caught by the
    executor and logged as a FATAL "Exception in 'timers' callback" before it
    propagates; deferring it to here keeps a clean Ctrl-C clean.
    """
    st = _SIGNAL_STATE
    st["in_spin"] = True
    try:
        executor.spin_once(timeout_sec=timeout_sec)
    finally:
        st["in_spin"] = False
    if st["pending"]:
        st["pending"] = False
        raise KeyboardInterrupt


def close_executor(executor: Any, nodes: Sequence[Any]) -> None:
    """Detach ``nodes`` and shut the executor down *before* the nodes are destroyed.

    The EventsExecutor aborts the process ("Destroying callback manager with
    callbacks remaining") if it is garbage-collected while entities are
    still registered, e.g. after an interrupt arrived mid-callback.
    """
    if executor is None:
        return
    for n in nodes:
        try:
            executor.remove_node(n)
        except Exception:  # noqa: BLE001 - already removed / shutting down
            pass
    try:
        executor.shutdown(timeout_sec=1.0)
    except Exception:  # noqa: BLE001
        pass


def init_ros(argv: list[str]) -> None:
    """``rclpy.init`` without rclpy's signal handlers; SIGINT and SIGTERM raise KeyboardInterrupt.

    rclpy's own handlers shut the context down *inside* the signal, so the
    node could no longer log its shutdown summary or destroy itself cleanly.
    Here the interrupt surfaces in Python (spin loops wait at most 0.1 s at a
    time), the node reports, is destroyed, and ``rclpy.try_shutdown`` follows.
    """
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    def _interrupt(signum: int, frame: Any) -> None:
        # once only: a second signal during the shutdown must not raise again
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        if _SIGNAL_STATE["in_spin"]:        # maybe inside a callback: raised by spin_once() after it
            _SIGNAL_STATE["pending"] = True
            return
        raise KeyboardInterrupt

    rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    signal.signal(signal.SIGINT, _interrupt)
    signal.signal(signal.SIGTERM, _interrupt)


def main(argv: list[str] | None = None) -> int:
    """``controller`` executable: ``python -m quad_rbf_ipid.controller_node [--ros-args ...]``."""
    argv = list(sys.argv if argv is None else [sys.argv[0], *argv])
    parser = build_arg_parser(
        "controller", "RBF-network I-PID quadrotor controller node (Kim & Suh, Drones 2024; SPEC §5-7).",
        HELP_EPILOG.format(params=params_help(CONTROLLER_SCHEMA, 34)))
    parser.parse_args(non_ros_args(argv)[1:])
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from rclpy.experimental import EventsExecutor

    init_ros(argv)
    node = executor = None
    try:
        try:
            node = ControllerNode()
        except ProfileError as exc:
            print(f"controller: parameter error: {exc}", file=sys.stderr)
            return EXIT_USAGE
        executor = EventsExecutor()
        executor.add_node(node)
        spin_until(executor)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.get_logger().info(node.report())
            close_executor(executor, [node])
            node.destroy_node()
        rclpy.try_shutdown()
    return EXIT_OK


def non_ros_args(argv: list[str]) -> list[str]:
    """argv without its ROS arguments (``rclpy.utilities.remove_ros_args`` when available)."""
    try:
        from rclpy.utilities import remove_ros_args

        return remove_ros_args(args=argv)
    except ImportError:  # pragma: no cover - --help without rclpy
        if "--ros-args" in argv:
            return argv[:argv.index("--ros-args")]
        return argv


if __name__ == "__main__":
    sys.exit(main())
