"""ROS 2 node ``controller``: odometry in, :class:`Controller` step, rotor speeds out.

A thin adapter around :class:`quad_rbf_ipid.laws.controller.Controller`
(doc/equations.md §7–§12, §13 steps 2–6):

* subscribes ``odom`` (nav_msgs/Odometry; REP-105 body twist, converted back
  to the doc/equations.md §2 state by :mod:`quad_rbf_ipid.messages`);
* publishes ``rotor_speeds`` (sensor_msgs/JointState rotor_1..rotor_4,
  velocity [rad/s]) stamped with the odometry stamp it answers;
* with ``publish_internals``: ``controller/reference`` and
  ``controller/internals`` (JointState as labelled vectors, same stamp),
  while they have subscribers (:class:`LazyPublisher`).

Modes (read-only parameter ``mode``).  In both the law steps when a sample
arrives, in the odometry callback, as a sensor-triggered discrete controller
does; the sample index k is recovered exactly from the integer-nanosecond
stamp (``k = stamp_ns / h_ns``) and the law gets ``t = k h``, the same float
the headless runner uses.  Every stamp passes a :class:`SampleGuard`: a
repeated stamp is answered with the cached command (no second step); a
stamp implausibly far ahead (> ``max_sample_gap``) or behind is counted,
logged and skipped, never latched; only ten consecutive samples agreeing on
a new timeline are taken (behind: a new run, the law is reset).

* ``lockstep`` (default, deterministic): the plant waits for each answer.
* ``realtime``: the plant runs its own 1 kHz clock.  A steady-clock watchdog
  (every ``watchdog_timeout`` / 4) publishes the safe output (level hover
  thrust ``m g``, no torque) when the law has not stepped for
  ``watchdog_timeout``, whatever the stamps did, and says why, while an
  odometry source is there (a plant that left has ended its run); the law
  takes over again on the next plausible sample.  Achieved sample rate, period
  jitter and step time are logged at exit.

A restarted controller joining a run at sample k > 0 picks up bumplessly:
its u(t-h) is the input the plant reports holding on ``rotor_speeds/applied``
(subscribed from the start, in lockstep too) until the plant reports
applying this controller's own commands (the plant may hold the old command
for a while: discovery of a new writer is not instantaneous); then the
law's own memory (doc/equations.md §13) takes over and the subscription is dropped.

TDE feedback (``tde_feedback``, doc/equations.md §8): Eq. 29 pairs a_est, measured over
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
:meth:`Controller.set_params` right after the next step's command is out (never mid-step; see
``ControllerNode._stage``).

Topics and messages are exchanged as serialized CDR bytes (raw subscriptions,
``publish(bytes)``) through the codecs of :mod:`quad_rbf_ipid.messages`: the
wire format is the standard one, only the Python (de)serialization is skipped.
"""

from __future__ import annotations

import json
import math
import sys
import time
from pathlib import Path
from typing import Any, Mapping, Sequence

from quad_rbf_ipid import loop_log
from quad_rbf_ipid.exit_codes import EXIT_FAIL
from quad_rbf_ipid.laws.contract import LawStepError
from quad_rbf_ipid.laws.controller import Controller, make_law
from quad_rbf_ipid.messages import (
    REFERENCE_LABELS, LabelledCodec, MalformedMessage, OdometryCodec, OdometryLimits, RotorSpeedsCodec,
    decode_stamp, internals_values, reference_values, rotor_command_problem, step_index, step_ns,
)
from quad_rbf_ipid.reference_path import ReferencePathPublisher, touches_path
from quad_rbf_ipid.scheduling import apply_scheduling, freeze_heap
from quad_rbf_ipid.sample_guard import DUPLICATE, JUMP, RESYNC_AHEAD, RESYNC_BACK, SampleGuard
from quad_rbf_ipid.profile import (CONTROLLER_SCHEMA, ProfileError, controller_params, controller_params_changed,
                                   controller_schema)
from quad_rbf_ipid.ros_params import declare_schema, format_value, make_on_set_callback, params_help, summary
from quad_rbf_ipid.ros_runtime import (
    LazyPublisher, NodeBase, PeriodStats, Session, build_arg_parser, lockstep_qos, run_executable, spin_until,
    writer_qos,
)
from quad_rbf_ipid.timing_stats import DurationHistogram

#: Samples of plant-applied input kept for the TDE (2^8 ms at 1 kHz: far beyond any tolerable delay).
APPLIED_RING = 256
#: A controller joining a running plant waits at most this long [s] for the plant's applied-input report.
JOIN_WAIT_S = 1.0
#: Parameters shown in the start-up summary.
SUMMARY_KEYS = ("variant", "memory", "accel_estimate", "control_period", "trajectory.type", "ipid.kp", "ipid.ki",
                "ipid.kd", "ipid.m_bar", "rbf.width", "rbf.gamma", "robust.threshold", "pid.kp", "pid.kd",
                "publish_internals", "mode")

class ControllerNode(NodeBase):  # type: ignore[misc,valid-type]
    """The ``controller`` node (see module docstring)."""

    def __init__(self, *, own_process: bool = False, **node_kwargs: Any) -> None:
        """``own_process``: the node has its process to itself (the ``controller`` executable): scheduling
        parameters left at their defaults get what ``quadsil run`` gives the controller (scheduling.resolve_auto)."""
        super().__init__("controller", **node_kwargs)
        # the law first: an unregistered module:Class law brings parameters of its own
        first = declare_schema(self, {"variant": CONTROLLER_SCHEMA["variant"]})
        self.schema = controller_schema(first["variant"])
        self.values = {**first, **declare_schema(
            self, {k: s for k, s in self.schema.items() if k != "variant"})}
        try:
            self.law = Controller(controller_params(self.values))    # the law built: its contract checked
        except ValueError as exc:
            raise ProfileError(str(exc)) from None
        self.h = self.law.params.h
        self.h_ns = step_ns(self.h)
        self.mode = self.values["mode"]
        self._staged: dict[str, Any] = {}
        self._staged_law: tuple[str, Any] | None = None    # (variant, its law, built when the set came)
        self._staged_params: Any = None        # ControllerParams of values + staged, built when the set came
        self._checked_params: Any = None       # ... as the set's check built them, until the set is staged
        self._applied_note: str | None = None  # the log line of the changes just applied (said after them)
        self.add_on_set_parameters_callback(make_on_set_callback(
            self.schema, lambda: {**self.values, **self._staged}, self._stage, self._check_set,
            may_import=bool(self.values["allow_live_imports"])))

        v = self.values
        self._odom = OdometryCodec(limits=OdometryLimits(
            v["odom_limits.position"], v["odom_limits.velocity"], v["odom_limits.angular_velocity"]))
        self._cmd = RotorSpeedsCodec()
        self._ref = LabelledCodec(REFERENCE_LABELS)
        self._int = LabelledCodec(self.law.internals_labels())
        self.guard = SampleGuard(max(1, round(v["max_sample_gap"] / self.h)))
        qos = lockstep_qos()
        from nav_msgs.msg import Odometry
        from sensor_msgs.msg import JointState

        wqos = writer_qos(self.mode)
        self.cmd_pub = self.create_publisher(JointState, "rotor_speeds", wqos)
        self.ref_pub = LazyPublisher(self, JointState, "controller/reference", wqos)
        self.int_pub = LazyPublisher(self, JointState, "controller/internals", wqos)
        self.ref_path = ReferencePathPublisher(self, v)       # controller/reference_path (latched)
        self.odom_sub = self.create_subscription(Odometry, "odom", self._on_odom, qos, raw=True)
        # TDE feedback (doc/equations.md §8 u(t-h)): the input the plant applied, by sample index.  With
        # tde_feedback = command the subscription lives until the first step only (bumpless pick-up).
        fb = v["tde_feedback"]
        self.tde_feedback = ("applied" if self.mode == "realtime" else "command") if fb == "auto" else fb
        self._applied_k = [-1] * APPLIED_RING
        self._applied_u: list[Any] = [None] * APPLIED_RING
        self.applied_used = 0          # steps whose u(t-h) was the plant's applied input
        self.applied_missing = 0       # ... fell back to the law's own memory (report not here)
        self.applied_malformed = 0
        self.picked_up: int | None = None   # sample at which a law joining a running plant took its input
        self.join_waits = 0                 # samples left unanswered while waiting for that input
        self._join_deadline: float | None = None
        self._joining = False               # stepped, but the plant still holds another command
        self._joined_at: int | None = None  # first sample whose command the plant reports applying
        self._sent_k = [-1] * APPLIED_RING  # while joining: the commands sent, by sample
        self._sent_w: list[Any] = [None] * APPLIED_RING
        from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

        # telemetry, read latest-first: best effort (no acknowledgements to send, a lost report
        # only means the law's own memory for that step, counted)
        self.applied_sub: Any = self.create_subscription(
            JointState, "rotor_speeds/applied", self._on_applied,
            QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=APPLIED_RING, reliability=ReliabilityPolicy.BEST_EFFORT),
            raw=True)

        # counters
        self.steps = 0
        self.duplicates = 0
        self.resets = 0
        self.param_changes = 0
        self.safe_outputs = 0
        self.skipped_samples = 0                # periods skipped between stepped samples (lost on the way)
        self.malformed = 0                      # odometry samples skipped as unusable
        self.implausible = 0                    # odometry samples skipped for their stamp (SampleGuard)
        self.publish_errors = 0
        self._warned_period = False
        self._gap_run = 0                       # consecutive steps that skipped samples
        self._last_k: int | None = None
        self._last_cmd: bytes | None = None
        self._psi: float | None = None
        self._matched = False
        # realtime state
        self._last_step_wall = time.monotonic_ns()
        self._in_safe = False                   # watchdog: publishing the safe output
        self.rt_stats = PeriodStats(self.h)     # arrival period of the stepped samples
        self.step_time = DurationHistogram()    # wall time of one callback: decode, law, publish
        self.timer = None
        if self.mode == "realtime":
            from rclpy.clock import Clock, ClockType

            self.timer = self.create_timer(max(self.h, v["watchdog_timeout"] / 4.0), self._on_watchdog,
                                           clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.cpu_latency = apply_scheduling(v, self.get_logger().warning, mode=self.mode,
                                            role="controller" if own_process else None)   # held while the node lives
        freeze_heap()       # the loop's collections then walk only what it allocates (scheduling.py)
        self.get_logger().info(
            f"controller ready: variant {v['variant']}, mode {self.mode}, h = {self.h:g} s; "
            "parameters:\n" + summary(v, self.schema, list(SUMMARY_KEYS) + self._law_keys()))

    # -- parameters ----------------------------------------------------------
    def _law_keys(self) -> list[str]:
        """The selected law's own parameters (``{prefix}.*``)."""
        prefix = type(self.law.law).name + "."
        return [k for k, s in self.schema.items() if s.law is not None and k.startswith(prefix)]

    def _check_set(self, values: Mapping[str, Any]) -> None:
        """The cross-field check of a live set: the parameters, and a switch to another law is built (and
        its signals checked, the law contract) before the set is accepted: a law that cannot be built
        refuses the set with the reason and the old law keeps running (all-or-nothing)."""
        changed = {k: v for k, v in values.items() if k not in self.values or self.values[k] != v}
        p = controller_params_changed(self.law.params, self.values, changed)   # = controller_params(values)
        self._checked_params = p                               # the last check before a set is staged
        if p.variant != self.law.params.variant:
            law = make_law(p)                                  # LawError (a ValueError): the set is refused
            self._staged_law = (p.variant, law)

    def _stage(self, changes: dict[str, Any]) -> None:
        """Accepted by the on-set callback: applied right after the next step's answer is out, so in force
        from the step after it (before the first step: at once).  A trajectory change republishes the
        reference path now (stamped with the last sample's time).

        Why after an answer: the set comes at any moment of the 1 kHz period, and a sample arriving while
        the set's callback runs waits for it.  Applying the set in that callback (or at the start of the
        next step) made that sample, and often the next, late in realtime (issue #23); right after an
        answer the period has its idle part ahead.  The log line "parameters applied at step k" names
        the step it is in force from, which is what ``quadsil replay`` follows."""
        self._staged.update(changes)
        # the parameters :meth:`_check_set` built of exactly these values (values + staged + changes), so
        # the apply does not build them again
        self._staged_params, self._checked_params = self._checked_params, None
        if touches_path(changes):
            ns = 0 if self._last_k is None else self._last_k * self.h_ns
            self.ref_path.publish({**self.values, **self._staged}, ns)
        if self._last_k is None:                 # no step yet (nor a loop to keep in time)
            self._apply_staged()
            self._say_applied()

    def _say_applied(self) -> None:
        """The "parameters applied at step k" line of the last apply, if any."""
        if self._applied_note is not None:
            note, self._applied_note = self._applied_note, None
            loop_log.info(self.get_logger(), note)      # ~12 us; rclpy's own info() ~350 us (loop_log)

    def _apply_staged(self) -> None:
        """The staged changes into the law, between steps (:meth:`_stage`): only the law's new parameters,
        built when the set came (:meth:`_check_set`)."""
        changes, self._staged = self._staged, {}
        staged_law, self._staged_law = self._staged_law, None
        p, self._staged_params = self._staged_params, None
        values = {**self.values, **changes}
        try:
            if p is None:
                p = controller_params(values)
            built = staged_law[1] if staged_law is not None and staged_law[0] == p.variant else None
            self.law.set_params(p, built)
        except Exception as exc:  # noqa: BLE001 - validated already; a plug-in failing late keeps the old law
            self.get_logger().error(f"parameter change not applied (the law in force keeps running): {exc}")
            return
        self.values = values
        self.param_changes += 1
        labels = self.law.internals_labels()
        if labels != self._int.names:            # another law: other signals on controller/internals
            self._int = LabelledCodec(labels)
        k = 0 if self._last_k is None else self._last_k + 1
        self._applied_note = (f"parameters applied at step k = {k} (t = {k * self.h:.3f} s): "
                              + ", ".join(f"{n} = {format_value(v)}" for n, v in changes.items()))

    # -- the step ------------------------------------------------------------
    def _step(self, k: int, ns: int, state: Sequence[float], samples: int) -> bytes:
        """Controller.step for sample k (``samples`` periods after the last stepped one); publish the
        command (+ signals); return the command bytes."""
        if samples > APPLIED_RING:
            samples = 1                         # a resumed stream: differences over one period
        self._gap_run = self._gap_run + 1 if samples > 1 else 0
        self.skipped_samples += samples - 1
        if (ns % self.h_ns or self._gap_run == 10) and not self._warned_period:
            self._warned_period = True
            why = (f"odometry stamp {ns} ns is not a multiple of control_period = {self.h:g} s" if ns % self.h_ns
                   else f"10 odometry samples in a row came {samples} control periods ({self.h:g} s) apart")
            self.get_logger().error(
                f"{why}: is the plant's step_size different from the controller's control_period? "
                f"The law's integrals and adaptation assume one sample per control_period (set both equal)")
        u_prev = None
        if self._last_k is None and k > 0 and self.resets == 0:   # joining a running plant: take its input
            self._joining = True
            self.picked_up = k
            u_prev = self._applied_mean(k - 1, k)
            self.get_logger().info(
                f"joining at k = {k} (t = {k * self.h:.3f} s): first u(t-h) "
                + ("= the input the plant holds (rotor_speeds/applied)" if u_prev is not None
                   else "from the law's own memory (no rotor_speeds/applied report for k - 1)")
                + "; u(t-h) follows the plant's reports until it applies this controller's commands")
        elif self._joining or self.tde_feedback == "applied":
            u_prev = self._applied_mean(k - samples, k)
            if self.tde_feedback == "applied":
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
        if self._joining:
            if self._joined_at is None:
                slot = k % APPLIED_RING
                self._sent_k[slot], self._sent_w[slot] = k, w
            else:
                self._joining = False
                self.get_logger().info(f"the plant applies this controller's commands from k = {self._joined_at}"
                                       + ("" if self.tde_feedback == "applied" else "; u(t-h) is the law's own "
                                          "output from here (doc/equations.md §13)"))
        if not self._joining and self.tde_feedback != "applied" and self.applied_sub is not None:
            self.destroy_subscription(self.applied_sub)   # the law's own memory from here
            self.applied_sub = None
        self.steps += 1
        self._last_k = k
        self._last_cmd = cmd
        if self._staged:                        # a set since the last step, in force from the next one:
            self._apply_staged()                # applied now that the answer is out (see _stage)
            self._say_applied()
        return cmd

    def _publish(self, pub: Any, data: bytes) -> None:
        """Publish; a middleware failure is counted and logged, never fatal to the loop."""
        try:
            pub.publish(data)
        except Exception as exc:  # noqa: BLE001 - rclpy RCLError (e.g. writer history full)
            self.publish_errors += 1
            loop_log.error(self.get_logger(), f"publish failed ({exc}); {self.publish_errors} so far",
                           throttle_s=1.0)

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

    def _hold(self, ns: int) -> None:
        """Lockstep: answer the sample stamped ``ns`` with the last valid command, re-stamped (the
        plant waits for an answer to every sample); nothing before the first step."""
        if self.mode == "lockstep" and self._last_k is not None:
            self._publish(self.cmd_pub, self._cmd.encode_speeds(ns, self.law.rotor_speeds))

    def _skip_malformed(self, data: bytes, exc: MalformedMessage) -> None:
        """Count and log an unusable odometry sample; the law is not stepped (its state stays clean)."""
        self.malformed += 1
        loop_log.warn(
            self.get_logger(),
            f"skipping malformed odometry ({exc}); {self.malformed} so far, holding the last valid command",
            throttle_s=1.0)
        try:
            ns = decode_stamp(data)
        except Exception:  # noqa: BLE001 - no readable stamp: nothing to answer
            return
        if (self._last_k is not None
                and abs(step_index(ns, self.h_ns, strict=False) - self._last_k) <= self.guard.max_gap):
            self._hold(ns)

    def _on_odom(self, data: bytes) -> None:
        """One odometry sample: check, then step the law at once (both modes)."""
        t0 = time.perf_counter_ns()
        try:
            ns, state = self._odom.decode(data, self._psi)
        except MalformedMessage as exc:
            self._skip_malformed(data, exc)
            return
        k = step_index(ns, self.h_ns, strict=False)
        verdict = self.guard.check(k)
        kind = verdict.kind
        if kind == DUPLICATE:
            self.duplicates += 1
            if self._last_cmd is not None:
                self._publish(self.cmd_pub, self._last_cmd)
            return
        if not verdict.accepted:
            self.implausible += 1
            last = self._last_k if self._last_k is not None else self.guard.last
            loop_log.warn(
                self.get_logger(),
                f"skipping odometry stamped {ns / 1e9:.9f} s (k = {k}): "
                + (f"{k - last} samples ahead of the last one (k = {last}; max_sample_gap "
                   f"{self.values['max_sample_gap']:g} s)" if kind == JUMP else f"behind the last one (k = {last})")
                + f"; {self.implausible} implausible stamps so far", throttle_s=1.0)
            return
        if kind == RESYNC_BACK:
            self.get_logger().warning(f"odometry went back in time (k {self._last_k} -> {k}) for "
                                      f"{self.guard.confirm} samples in a row: a new run, resetting the law")
            self.law.reset()
            self.resets += 1
            self._last_k = None
        elif kind == RESYNC_AHEAD:
            self.get_logger().warning(f"odometry resumed at k = {k} after {k - (self._last_k or 0)} samples "
                                      f"(confirmed by {self.guard.confirm} in a row)")
        if (self._last_k is None and k > 0 and self.applied_sub is not None and kind != RESYNC_BACK
                and self._applied_mean(k - 1, k) is None):
            # joining a running plant: wait (at most JOIN_WAIT_S) for its report of the input it holds
            now_s = time.monotonic()
            if self._join_deadline is None:
                self._join_deadline = now_s + JOIN_WAIT_S
            if now_s < self._join_deadline:
                self.join_waits += 1
                return
        self._psi = state[5]
        self._wait_matched()
        self._step(k, ns, state, verdict.samples)
        if self.timer is not None:
            now = time.monotonic_ns()
            self._last_step_wall = now
            self.rt_stats.tick(now)
            self.step_time.add(time.perf_counter_ns() - t0)
            if self._in_safe:
                self._in_safe = False
                self.get_logger().info(f"odometry is back: leaving the safe output ({self.safe_outputs} published)")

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
            loop_log.warn(self.get_logger(), f"skipping malformed rotor_speeds/applied ({why}); "
                          f"{self.applied_malformed} so far", throttle_s=1.0)
            return
        j = step_index(ns, self.h_ns, strict=False)
        slot = j % APPLIED_RING
        self._applied_k[slot] = j
        self._applied_u[slot] = self.law.input_of(w)
        if self._joining and self._joined_at is None and self._sent_k[slot] == j and self._sent_w[slot] == w:
            self._joined_at = j                  # the plant integrates our answer to sample j

    # -- realtime watchdog -------------------------------------------------------
    def _on_watchdog(self) -> None:
        """Realtime: no step for watchdog_timeout (no sample, or none plausible) -> the safe output."""
        if self._last_k is None:
            return                              # nothing answered yet: the plant has not started
        idle_ns = time.monotonic_ns() - self._last_step_wall
        if idle_ns <= self.values["watchdog_timeout"] * 1e9 or self.odom_sub.get_publisher_count() == 0:
            return                              # fresh, or the odometry source is gone (the run is over)
        self.safe_outputs += 1
        self._publish(self.cmd_pub, self._cmd.encode_speeds(self._last_k * self.h_ns, self.law.safe_rotor_speeds))
        if not self._in_safe:
            self._in_safe = True
            why = (f"odometry arrives but unusable: {self.malformed} malformed samples and {self.implausible} "
                   f"implausible stamps skipped so far" if self.malformed or self.implausible else "no odometry")
            self.get_logger().warning(
                f"no step for {idle_ns / 1e9:.3f} s (watchdog_timeout {self.values['watchdog_timeout']:g} s; "
                f"{why}): publishing the safe output (hover thrust, no torque)")

    def summary(self) -> dict[str, Any]:
        """Run summary (written to ``summary_path`` at exit): the counts of :meth:`report`.

        ``tde_feedback``: ``applied`` or ``command`` (``auto`` resolved); ``tde_applied_steps`` /
        ``tde_own_memory_steps``: steps whose u(t-h) was the plant's report / the law's own memory
        for want of one (both None unless ``tde_feedback`` is ``applied``); ``realtime``: arrival
        rate [Hz], arrival jitter and step time [us] (None in lockstep).
        """
        applied = self.tde_feedback == "applied"
        realtime = None
        if self.mode == "realtime":
            step = self.step_time.summary()
            realtime = {**self.rt_stats.summary(), "step_p50_us": step["p50_us"], "step_p99_us": step["p99_us"],
                        "skipped_samples": self.skipped_samples, "safe_outputs": self.safe_outputs}
        return {
            "node": "controller", "variant": self.values["variant"], "mode": self.mode, "h": self.h,
            "steps": self.steps, "param_changes": self.param_changes, "duplicates": self.duplicates,
            "resets": self.resets, "malformed": self.malformed, "implausible": self.implausible,
            "publish_errors": self.publish_errors, "joined_at": self.picked_up, "join_waits": self.join_waits,
            "tde_feedback": self.tde_feedback,
            "tde_applied_steps": self.applied_used if applied else None,
            "tde_own_memory_steps": self.applied_missing if applied else None,
            "applied_malformed": self.applied_malformed if applied else None,
            "realtime": realtime,
        }

    def finish(self) -> None:
        """At exit: the shutdown log line, and the summary file if ``summary_path`` is set."""
        self.get_logger().info(self.report())
        path = self.values["summary_path"]
        if path:
            Path(path).parent.mkdir(parents=True, exist_ok=True)
            Path(path).write_text(json.dumps(self.summary(), indent=2) + "\n")

    def report(self) -> str:
        """Counts for the shutdown log."""
        s = (f"controller done: {self.steps} steps, {self.param_changes} parameter changes, "
             f"{self.duplicates} repeated samples, {self.resets} resets, "
             f"{self.malformed} malformed odometry samples skipped, {self.implausible} implausible stamps "
             f"skipped, {self.publish_errors} failed publishes")
        if self.picked_up is not None:
            s += f"; joined a running plant at k = {self.picked_up} after {self.join_waits} samples unanswered"
        if self.tde_feedback == "applied":
            s += (f"; TDE u(t-h) from rotor_speeds/applied on {self.applied_used} steps, own memory on "
                  f"{self.applied_missing} (report missing), {self.applied_malformed} malformed reports")
        if self.mode == "realtime":
            st = self.rt_stats.summary()
            rate = st["rate_hz"]
            step = self.step_time.summary()
            s += (f"; realtime: stepped on arrival at {rate:.1f} Hz, arrival jitter p50 {st['jitter_p50_us']:.0f} us "
                  f"p99 {st['jitter_p99_us']:.0f} us max {st['jitter_max_us']:.0f} us, step p50 "
                  f"{step['p50_us']:.0f} us p99 {step['p99_us']:.0f} us"
                  if rate else "; realtime: fewer than two samples stepped")
            s += f", {self.skipped_samples} samples lost before arrival, {self.safe_outputs} safe outputs"
        return s


# -- entry point -----------------------------------------------------------------

HELP_EPILOG = """\
topics (relative names; remap with --ros-args -r):
  odom                   in   nav_msgs/msg/Odometry: frame odom (ENU), child base_link (FLU),
                              twist in the body frame; header.stamp = t_k = k h
  rotor_speeds           out  sensor_msgs/msg/JointState: rotor_1..rotor_4, velocity [rad/s],
                              stamp = the odom stamp it answers
  rotor_speeds/applied   in   JointState rotor_1..rotor_4 [rad/s] the plant held over [t_j, t_j+1),
                              stamp t_j; subscribed when tde_feedback resolves to applied, otherwise
                              until the first step (a controller joining a running plant picks up
                              the input the plant holds)
  controller/reference   out  JointState labelled vector (x_r ... psi_d_dd), if publish_internals
  controller/internals   out  JointState labelled vector (U_z ... W_psi_4), if publish_internals
  controller/reference_path out nav_msgs/msg/Path in odom: the reference over [0, reference_path.duration],
                              RELIABLE TRANSIENT_LOCAL depth 1; again on each trajectory.* change
  QoS: odom reader RELIABLE, KEEP_ALL, VOLATILE; writers RELIABLE, VOLATILE, KEEP_ALL (lockstep) or
       KEEP_LAST 1000 (realtime); rotor_speeds/applied reader BEST_EFFORT, KEEP_LAST 256
  the law steps in the odom callback (both modes); realtime: a steady-clock watchdog every
  watchdog_timeout/4 publishes the safe output after watchdog_timeout without a step

parameters (set with --ros-args --params-file config/paper.yaml, -p name:=value, or live):
{params}

examples:
  python -m quad_rbf_ipid.controller_node --ros-args --params-file config/paper.yaml
  ros2 run quad_rbf_ipid controller --ros-args --params-file config/paper.yaml -p variant:=pid
"""


def main(argv: list[str] | None = None) -> int:
    """``controller`` executable: ``python -m quad_rbf_ipid.controller_node [--ros-args ...]``."""
    parser = build_arg_parser(
        "controller", "RBF-network I-PID quadrotor controller node (Kim & Suh, Drones 2024; doc/equations.md §7–§12).",
        HELP_EPILOG.format(params=params_help(CONTROLLER_SCHEMA, 34)))

    def make_nodes(s: Session) -> None:
        s.nodes.append(ControllerNode(own_process=True))

    def run(s: Session) -> int | None:
        try:
            spin_until(s.make_executor())
        except LawStepError as exc:       # the law broke its contract (laws/contract.py): stop, say why
            print(f"controller: error: {exc}; stopping", file=sys.stderr, flush=True)
            return EXIT_FAIL
        return None

    def on_exit(s: Session) -> None:
        for node in s.nodes:
            node.finish()

    return run_executable(argv, parser, make_nodes, run, label="controller", on_exit=on_exit,
                          node_transport=True)


if __name__ == "__main__":
    sys.exit(main())
