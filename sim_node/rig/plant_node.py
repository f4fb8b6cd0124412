"""ROS 2 node ``plant``: the quadrotor (RK4) as the clock authority: Eq. 5 (doc/equations.md §2) or, with
``model: rigid_body``, the rigid body of doc/vehicles.md (rotor speed commands in, actual speeds out).

Per sample k (doc/equations.md §14): check divergence; publish ``odom`` (nav_msgs/Odometry,
REP-105, stamp t_k = k h as integer nanoseconds) and ``/clock`` = t_k; take the
``rotor_speeds`` command stamped k; recover U and Om with the forward mixer
(Eq. 40) using the *plant's* mixer parameters; integrate one RK4 step to
t_{k+1}; report the speeds held over [t_k, t_k+1) on ``rotor_speeds/applied``
(while read).  Samples k = 0 .. N-1 are published and N integrations done,
N = duration / h.

Modes (read-only parameter ``mode``):

* ``lockstep`` (default): after publishing sample k the node spins its
  executor until the command stamped k arrives (no timers: the controller
  answers in its subscription callback).  Step 0 may wait up to
  ``start_timeout`` (discovery), later steps ``command_timeout``; on a timeout
  the miss is counted and logged (throttled) and the last command is held,
  or the run stops with ``missing_command_policy = stop``.
  ``real_time_factor`` > 0 paces the loop (1.0 = real time).
* ``realtime``: a steady-clock timer at 1/h integrates with the newest
  plausible command (stamped no later than the newest published sample, no
  earlier than the one held) and publishes the next sample.  Each published
  sample k ends up *in time* (its command arrived before tick k+1, so it was
  applied over [t_k, t_k+1)), *late* (arrived after that tick: applied a tick
  late, or superseded) or *never* answered; the answer time relative to the
  tick (odometry publish -> command receive) is kept as a histogram.  These
  figures are in the run summary, in the shutdown line and, once a second
  and at the end, on ``plant/timing`` (a labelled vector, recorded in bags).

Before step 0 the node waits until ``odom`` has ``wait_for_subscribers``
subscriptions, each node named in ``wait_for_nodes`` among them, and
``rotor_speeds`` a publisher; at the end it waits for its
publishers to be acknowledged.  A diverged state (``divergence_reason``)
stops the run: the reason and time are logged, exit code 3.  Optional outputs:
``summary_path`` (run summary JSON) and ``log_path`` (sample log .npz with
state, applied commands and, from ``controller/reference`` and
``controller/internals``, the controller signals, in the layout of
:func:`sim_node.experiments.runner.write_run`'s timeseries).

Exit codes: 0 finished (or interrupted by SIGINT/SIGTERM), 1 no controller /
stopped by the missing-command policy, 2 parameter error, 3 diverged.
"""

from __future__ import annotations

import json
import struct
import sys
import time
from pathlib import Path
from typing import Any, Callable, Sequence

from quad_rbf_ipid import mixer as mix
from quad_rbf_ipid import loop_log
from quad_rbf_ipid.exit_codes import EXIT_DIVERGED, EXIT_FAIL, EXIT_OK
from quad_rbf_ipid.messages import (
    REFERENCE_LABELS, LabelledCodec, OdometryCodec, RotorSpeedsCodec, decode_stamp, encode_clock, internals_labels,
    rotor_command_problem, step_index, step_ns,
)
from quad_rbf_ipid.profile import ProfileError
from quad_rbf_ipid.ros_params import declare_schema, format_value, make_on_set_callback, params_help
from quad_rbf_ipid.ros_runtime import (
    LazyPublisher, NodeBase, PeriodStats, Session, build_arg_parser, lockstep_qos,
    run_executable, spin_once, spin_until, writer_qos,
)
from quad_rbf_ipid.scheduling import apply_scheduling, freeze_heap
from quad_rbf_ipid.timing_stats import DurationHistogram
from sim_node.bag.paths import check_inside
from sim_node.plant.config import PLANT_SCHEMA, plant_setup, rotor_speed_limit
from sim_node.plant.rigid_body import odometry_fields
from sim_node.plant.sensors import Sensors
from sim_node.experiments.runner import divergence_reason
from sim_node.rig.sample_log import SampleLog
from sim_node.rig.display import DisplayPublisher
from sim_node.rig.progress import ProgressWriter

#: Labels of ``plant/timing`` (realtime answer accounting, cumulative; times in microseconds).
TIMING_LABELS = ("published", "in_time", "late", "never", "implausible", "answer_p50_us", "answer_p99_us",
                 "answer_max_us", "tick_jitter_p99_us")
#: ``plant/timing`` value of a figure not measured (e.g. tick jitter in lockstep, which has no ticks)
NOT_MEASURED = -1.0
#: With a sample log, wait at most this long [s] after the controller appeared for its controller/* writers.
SIGNAL_WAIT_S = 1.0
#: Realtime: a sample still unanswered this many ticks after its own counts as never answered.
ANSWER_WINDOW = 500
#: Plant parameters that may change while running (applied at the next step).
LIVE_PARAMETERS = frozenset({"real_time_factor", "command_timeout", "missing_command_policy", "ack_timeout"})

class PlantNode(NodeBase):  # type: ignore[misc,valid-type]
    """The ``plant`` node; :meth:`run` drives the whole scenario on a given executor."""

    def __init__(self, *, own_process: bool = False, **node_kwargs: Any) -> None:
        """``own_process``: the node has its process to itself (the ``plant`` executable): scheduling
        parameters left at their defaults get what ``quadsil run`` gives the plant (scheduling.resolve_auto)."""
        super().__init__("plant", **node_kwargs)
        self.values = declare_schema(self, PLANT_SCHEMA, cross_check=plant_setup)
        self.setup = plant_setup(self.values)
        self.dyn = self.setup.make_dynamics()
        self.h = self.setup.h
        self.h_ns = step_ns(self.h)
        self.n_steps = self.setup.steps
        self.mode = self.values["mode"]
        self._rigid = self.setup.model == "rigid_body"
        self.sensor = Sensors(self.setup.sensors, self.h) if self.setup.sensors.active else None
        self._period = self.sensor.period if self.sensor is not None else 1     # plant steps per odometry
        self.add_on_set_parameters_callback(make_on_set_callback(
            PLANT_SCHEMA, lambda: self.values, self._apply_live, self._check_live))

        from nav_msgs.msg import Odometry
        from rosgraph_msgs.msg import Clock
        from sensor_msgs.msg import JointState

        qos = lockstep_qos()
        self._odom = OdometryCodec()
        self._cmd = RotorSpeedsCodec()
        wqos = writer_qos(self.mode)         # realtime: a dead reader must not block the loop
        self.odom_pub = self.create_publisher(Odometry, "odom", wqos)
        self._clock = LazyPublisher(self, Clock, "/clock", wqos)
        self.clock_pub = self._clock.publisher
        # what was really applied over [t_k, t_k+1): read by a realtime controller's TDE (tde_feedback)
        self._applied = LazyPublisher(self, JointState, "rotor_speeds/applied", wqos)
        self._timing_codec = LabelledCodec(TIMING_LABELS)
        self._timing = LazyPublisher(self, JointState, "plant/timing", wqos)
        self.display = DisplayPublisher(self, self.values, self.h, self.setup)     # vehicle/markers, vehicle/path, /tf
        self.speed_limit = rotor_speed_limit(self.values)
        for key in ("log_path", "summary_path", "progress_path"):
            if self.values[key]:
                try:
                    check_inside(self.values[key], self.values["run_dir"], key)
                except ValueError as exc:
                    raise ProfileError(str(exc), key=key) from None
        self.log_path = self.values["log_path"]
        self.progress = ProgressWriter(self.values["progress_path"], self.n_steps, self.h, background=True)
        self._draw_due: tuple | None = None          # the display's draw owed for the last integration (_chores)
        self._log = SampleLog(self.n_steps, len(REFERENCE_LABELS)) if self.log_path else None
        self._signal_subs: list[Any] = []
        if self.log_path:   # created before rotor_speeds, so the controller discovers them first
            self._ref_codec = LabelledCodec(REFERENCE_LABELS)
            self._int_codec: LabelledCodec | None = None
            self._int_codecs: dict[tuple[str, ...], LabelledCodec] = {}     # one per label set seen
            self._signal_subs = [
                self.create_subscription(JointState, "controller/reference", self._on_reference, qos, raw=True),
                self.create_subscription(JointState, "controller/internals", self._on_internals, qos, raw=True)]
        self.cmd_sub = self.create_subscription(JointState, "rotor_speeds", self._on_cmd, qos, raw=True)

        self._expect = -1            # sample whose command we wait for
        self._cmd_k = -1             # sample the held command answers
        self._cmd_w: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
        self._t_pub: dict[int, int] | None = {} if self.mode == "realtime" else None
        self._t_pub_k = 0
        self.latency = DurationHistogram()   # odometry publish -> command receive
        self.missed = 0              # lockstep: timed out; realtime: ticks without the previous sample's command
        self.late = 0                # lockstep: answers to samples not awaited; realtime: answers after their tick
        self.in_time = 0             # realtime: answered before the next tick
        self.never = 0               # realtime: never answered
        self.implausible = 0         # realtime: commands stamped after the newest published sample
        self.rejected = 0            # malformed rotor commands (held the last valid one)
        self.bad_signals = 0         # malformed controller/reference or /internals (sample log rows left NaN)
        self.steps = 0               # samples published
        self.integrations = 0
        self.wall_s = 0.0
        self.end_wait_s = 0.0
        self.divergence: str | None = None
        self.divergence_time: float | None = None
        self.stopped: str | None = None
        self.interrupted = False
        self.rt_stats = PeriodStats(self.h)
        self._first_tick_wall_ns: int | None = None   # realtime: CLOCK_REALTIME of tick 0 (sample 0's publication)
        self.get_logger().info(
            f"plant ready: mode {self.mode}, h = {self.h:g} s, duration {self.setup.duration:g} s "
            f"({self.n_steps} samples), real_time_factor {self.values['real_time_factor']:g}, "
            f"model {self.setup.model}, mass {self.values['mass']:g} kg, "
            f"inertia {format_value(self.values['inertia'])}, "
            f"disturbance scale {self.values['disturbance.scale']:g}, "
            f"initial state {format_value(self.values['initial_state'])}, rotor speed limit "
            f"{self.speed_limit:.0f} rad/s")
        self.cpu_latency = apply_scheduling(self.values, self.get_logger().warning, mode=self.mode,
                                            role="plant" if own_process else None)   # held while the node lives

    # -- parameters ----------------------------------------------------------
    def _check_live(self, merged: Any) -> None:
        changed = [k for k, v in merged.items() if k in self.values and v != self.values[k]]
        fixed = [k for k in changed if k not in LIVE_PARAMETERS]
        if fixed:
            raise ProfileError(f"cannot change while running: {', '.join(fixed)} "
                               f"(live: {', '.join(sorted(LIVE_PARAMETERS))})")

    def _apply_live(self, changes: dict[str, Any]) -> None:
        self.values = {**self.values, **changes}
        loop_log.info(self.get_logger(), "parameters changed: " + ", ".join(
            f"{k} = {format_value(v)}" for k, v in changes.items()))

    # -- subscriptions ---------------------------------------------------------
    def _on_cmd(self, data: bytes) -> None:
        try:
            ns, w = self._cmd.decode_speeds(data)
            why = rotor_command_problem(w, self.speed_limit)
        except (ValueError, struct.error, UnicodeDecodeError, IndexError) as exc:
            why = f"unusable rotor_speeds ({exc})"
            try:
                ns = decode_stamp(data)
            except (ValueError, struct.error):
                ns = None
        if why is not None:
            # Rejected: counted, logged, the last valid command stays in force.  In
            # lockstep a rejected answer to the awaited sample releases the step
            # with the held command instead of waiting for command_timeout.
            self.rejected += 1
            loop_log.warn(self.get_logger(), f"rejecting rotor command: {why}; {self.rejected} so far, "
                          f"holding the last valid command", throttle_s=1.0)
            if ns is not None and self._t_pub is None and step_index(ns, self.h_ns, strict=False) == self._expect:
                self._cmd_k = self._expect
            return
        k = step_index(ns, self.h_ns, strict=False)
        now = time.perf_counter_ns()
        if self._t_pub is None:                     # lockstep: only the awaited sample counts
            if k == self._expect and self._cmd_k != k:
                self._cmd_k, self._cmd_w = k, w
                self.latency.add(now - self._t_pub_k)
                self.in_time += 1
            elif k != self._expect:
                self.late += 1
            return
        # realtime: the newest plausible command wins (a repeat of the held sample replaces it: the
        # controller's safe output re-answers its last sample)
        if k > self._expect:
            self.implausible += 1
            loop_log.warn(
                self.get_logger(),
                f"rejecting rotor command stamped {ns / 1e9:.6f} s (k = {k}): after the newest published "
                f"sample (k = {self._expect}); {self.implausible} so far", throttle_s=1.0)
            return
        t = self._t_pub.pop(k, None)
        if t is not None:                            # first answer to sample k
            self.latency.add(now - t)
            if k == self._expect:
                self.in_time += 1                    # before tick k + 1: applied over [t_k, t_k+1)
            else:
                self.late += 1
        if k >= self._cmd_k:
            self._cmd_k, self._cmd_w = k, w
        if k == self._expect:
            self._chores()                           # answered: the slack before the next tick

    def _on_reference(self, data: bytes) -> None:
        try:
            ns, v = self._ref_codec.decode_list(data)
        except (ValueError, struct.error, UnicodeDecodeError, IndexError, OverflowError) as exc:
            self._skip_signal("controller/reference", exc)
            return
        self._log.add_reference(step_index(ns, self.h_ns, strict=False), v)

    def _on_internals(self, data: bytes) -> None:
        try:
            codec = self._int_codec
            if codec is None or not codec.same_layout(data):
                # the law's signals: learn the labels from the first message, and again when they change
                # (a live switch to another law publishes other signals)
                from quad_rbf_ipid.messages import JointStateCodec

                names = tuple(JointStateCodec.decode(data)[1])
                if names[:4] != internals_labels(0)[:4]:
                    raise ValueError(f"expected labels starting U_z, U_phi, U_theta, U_psi, got {names[:4]}")
                codec = self._int_codecs.get(names)
                if codec is None and len(self._int_codecs) < 16:
                    codec = self._int_codecs[names] = LabelledCodec(names)
                elif codec is None:
                    raise ValueError("more than 16 label sets in one run")
                self._int_codec = codec
            ns, v = codec.decode_list(data)
        except (ValueError, struct.error, UnicodeDecodeError, IndexError, OverflowError) as exc:
            self._skip_signal("controller/internals", exc)
            return
        self._log.add_internals(step_index(ns, self.h_ns, strict=False), v, self._int_codec.names)

    def _skip_signal(self, topic: str, exc: Exception) -> None:
        """A controller signal for the sample log that cannot be read: counted and skipped (NaN row)."""
        self.bad_signals += 1
        loop_log.warn(self.get_logger(), f"skipping malformed {topic} ({exc}); {self.bad_signals} so far",
                      throttle_s=1.0)

    # -- publishing ------------------------------------------------------------
    def _publish_sample(self, k: int) -> bool:
        """Divergence check, then /clock and odom for sample k; False if diverged."""
        s = self.dyn.state
        why = divergence_reason(s)
        if why is not None:
            self.divergence, self.divergence_time = why, k * self.h
            self.get_logger().error(f"diverged at t = {k * self.h:.3f} s (k = {k}): {why}; stopping")
            return False
        ns = k * self.h_ns
        if self.sensor is not None:         # the sensor model (rate, noise, bias, latency), as headless
            self.sensor.record(self.setup.odometry(self.dyn))
            if k % self._period:
                self.steps = k + 1
                return True
            data = self._odom.encode_fields(ns, self.sensor.measure())
        elif self._rigid:
            data = self._odom.encode_fields(ns, odometry_fields(self.dyn.full))
        else:
            data = self._odom.encode(ns, s)
        self._expect = k
        self._t_pub_k = t = time.perf_counter_ns()
        if self._t_pub is not None:
            self._t_pub[k] = t
            if len(self._t_pub) > 2 * ANSWER_WINDOW:    # samples never answered: count and forget them
                for old in [j for j in self._t_pub if j < k - ANSWER_WINDOW]:
                    del self._t_pub[old]
                    self.never += 1
        # odom first: it is on the lockstep critical path; /clock follows with the same t_k
        self.odom_pub.publish(data)
        if self._clock.active():
            self._clock.publish(encode_clock(ns))
        self.steps = k + 1
        return True

    def _integrate(self, w: tuple[float, float, float, float]) -> None:
        """Forward mixer (Eq. 40) with the plant's parameters, then one RK4 step (eq5); or the rotor
        commands straight into the rigid body, whose actual speeds (after the motor lag, at the end of
        the step) go out on ``rotor_speeds/applied`` stamped with the step's sample."""
        if self._log is not None:
            self._log.add_step(self.dyn.state, w, self._cmd_k)
        if self._rigid:
            self._integrate_rigid(w)
            return
        if self._applied.active():       # published before odom k+1, so it normally arrives first
            self._applied.publish(self._cmd.encode_speeds(self.integrations * self.h_ns, w))
        uz, up, ut, us, om = mix.forward(self.setup.mixer, w)
        if self.integrations == self.display.next_k:        # display_rate, in sim time
            self._draw_due = (self.integrations, self.dyn.state, w, uz)
        self.dyn.step((uz, up, ut, us), om)
        self.integrations += 1

    def _integrate_rigid(self, w: tuple[float, float, float, float]) -> None:
        if self.integrations == self.display.next_k:        # thrust of the actual rotor speeds
            k_eta = self.setup.thrust_coefficient
            self._draw_due = (self.integrations, self.dyn.state, w, k_eta * sum(o * o for o in self.dyn.rotor_speeds))
        self.dyn.step_rotors(w)
        if self._applied.active():       # published before odom k+1, so it normally arrives first
            self._applied.publish(self._cmd.encode_speeds(self.integrations * self.h_ns, self.dyn.rotor_speeds))
        self.integrations += 1

    def _chores(self) -> None:
        """What a step owes that the loop does not wait for: the display's draw of the sample it integrated
        (captured by :meth:`_integrate`) and the progress report.  Called once the sample just published
        is answered (realtime: the slack before the next tick; lockstep: before integrating), never between
        a tick and its sample's publication, where it would eat the controller's time to answer."""
        due = self._draw_due
        if due is not None:
            self._draw_due = None
            self.display.draw(*due)
        if 0 <= self.progress.next_k <= self.integrations:
            self.progress.tick(self.integrations)

    # -- the run ----------------------------------------------------------------
    def wait_for_peers(self, executor: Any) -> bool:
        """Block (spinning) until odom has wait_for_subscribers readers and rotor_speeds a writer."""
        import rclpy

        need = self.values["wait_for_subscribers"]
        names = {n.strip().lstrip("/") for n in self.values["wait_for_nodes"].split(",") if n.strip()}
        if need <= 0 and not names:
            return True
        end = time.monotonic() + self.values["start_timeout"]
        t_peers: float | None = None          # when the controller's odom reader and command writer were seen
        missing = sorted(names)
        while rclpy.ok():
            n_sub, n_pub = self.odom_pub.get_subscription_count(), self.cmd_sub.get_publisher_count()
            if names:
                readers = {i.node_name for i in self.get_subscriptions_info_by_topic(self.odom_pub.topic_name)}
                missing = sorted(names - readers)
            peers = n_sub >= need and n_pub >= 1 and not missing
            if peers and t_peers is None:
                t_peers = time.monotonic()
            # with a sample log, also wait for controller/* writers: they come with the controller's
            # other endpoints, so at most SIGNAL_WAIT_S after those (a controller may not publish them)
            signals = (all(s.get_publisher_count() >= 1 for s in self._signal_subs)
                       or (t_peers is not None and time.monotonic() > t_peers + SIGNAL_WAIT_S))
            if peers and signals:
                self._clock.refresh()
                self.get_logger().info(
                    f"peers matched: odom has {n_sub} subscriptions, rotor_speeds {n_pub} publisher(s), "
                    f"/clock {self.clock_pub.get_subscription_count()} subscriptions; starting")
                return True
            if time.monotonic() > end:
                self.get_logger().error(
                    f"no controller after {self.values['start_timeout']:g} s: odom has {n_sub}/{need} "
                    f"subscriptions, rotor_speeds {n_pub}/1 publishers"
                    + (f"; not reading odom yet: {', '.join(missing)}" if missing else ""))
                self.stopped = "start_timeout"
                return False
            spin_once(executor, 0.01)
        return False

    def run(self, executor: Any) -> int:
        """The whole scenario; returns the exit code (see module docstring)."""
        try:
            if self.wait_for_peers(executor):
                freeze_heap()       # the loop's collections then walk only what it allocates (scheduling.py)
                self.progress.start()
                t0 = time.perf_counter()
                try:
                    if self.mode == "lockstep":
                        self._run_lockstep(executor)
                    else:
                        self._run_realtime(executor)
                finally:
                    self.wall_s = time.perf_counter() - t0
                    self._chores()
                    self.progress.finish(self.integrations)
                t1 = time.perf_counter()
                self._close_answers()
                self._wait_for_signals(executor)
                self._wait_acked()
                self.end_wait_s = time.perf_counter() - t1
        except KeyboardInterrupt:
            self.interrupted = True
        except Exception as exc:  # noqa: BLE001
            from rclpy.executors import ExternalShutdownException

            if not isinstance(exc, ExternalShutdownException):
                raise
            self.interrupted = True
        return self.finish()

    def _run_lockstep(self, executor: Any) -> None:
        import rclpy

        t_wall0 = time.monotonic()
        for k in range(self.n_steps):
            rtf = self.values["real_time_factor"]
            if rtf > 0.0:
                delay = t_wall0 + k * self.h / rtf - time.monotonic()
                if delay > 0.0:
                    time.sleep(delay)
            if not self._publish_sample(k):
                return
            if self._cmd_k != k and k % self._period == 0:
                timeout = self.values["start_timeout"] if k == 0 else self.values["command_timeout"]
                deadline = time.monotonic() + timeout
                remaining = timeout
                while self._cmd_k != k:      # (rclpy.ok() costs ~2 us: asked only while waiting long)
                    spin_once(executor, remaining if remaining < 0.1 else 0.1)
                    if self._cmd_k == k:
                        break
                    remaining = deadline - time.monotonic()
                    if remaining <= 0.0 or not rclpy.ok():
                        break
                if self._cmd_k != k:
                    if not rclpy.ok():
                        raise KeyboardInterrupt
                    self.missed += 1
                    self.never += 1
                    self.get_logger().warning(
                        f"no command for k = {k} (t = {k * self.h:.3f} s) within {timeout:g} s; "
                        f"{self.missed} missed so far; policy {self.values['missing_command_policy']}",
                        throttle_duration_sec=1.0)
                    if self.values["missing_command_policy"] == "stop":
                        self.stopped = f"missing command at t = {k * self.h:.3f} s"
                        return
            self._chores()
            self._integrate(self._cmd_w)
            if k % 1000 == 999 and self._timing.active():
                self._publish_timing()

    def _run_realtime(self, executor: Any) -> None:
        from rclpy.clock import Clock, ClockType

        self._tick_j = 0
        self._rt_done = False
        timer = self.create_timer(self.h, self._on_tick, clock=Clock(clock_type=ClockType.STEADY_TIME))
        try:
            spin_until(executor, lambda: self._rt_done, 0.05)
        finally:
            timer.cancel()
            self.destroy_timer(timer)

    def _on_tick(self) -> None:
        """Realtime tick j: integrate sample j-1 with the newest command, publish sample j."""
        if self._rt_done:
            return
        now = time.perf_counter_ns()
        self.rt_stats.tick(now)
        j = self._tick_j
        if j == 0:
            self._first_tick_wall_ns = time.time_ns()    # sample k goes out at ~ this + k h (the summary says it)
        self._chores()                                # still owed if sample j - 1 was not answered in time
        if j > 0:
            if self._cmd_k != j - 1 and (j - 1) % self._period == 0:
                self.missed += 1                      # command for j-1 not (yet) here: the newest is held
            self._integrate(self._cmd_w)
        if j >= self.n_steps or not self._publish_sample(j):
            self._rt_done = True
            return
        self._tick_j = j + 1
        if j % 1000 == 999 and self._timing.active():
            self._publish_timing()

    def timing_values(self) -> list[float]:
        """Current :data:`TIMING_LABELS` values (realtime answer accounting)."""
        lat, st = self.latency.summary(), self.rt_stats.summary()
        times = [lat["p50_us"], lat["p99_us"], lat["max_us"], st["jitter_p99_us"]]
        return [float(self.steps), float(self.in_time), float(self.late), float(self.never), float(self.implausible),
                *(float(v) if v is not None else NOT_MEASURED for v in times)]

    def _publish_timing(self) -> None:
        ns = max(self.steps - 1, 0) * self.h_ns
        self._timing.publish(self._timing_codec.encode_values(ns, self.timing_values()))

    def _close_answers(self) -> None:
        """End of a run: (realtime) samples still unanswered are never answered; final plant/timing."""
        if self._t_pub is not None:
            self.never += len(self._t_pub)
            self._t_pub.clear()
        if self.steps:
            self._timing.refresh()
            if self._timing.active():
                self._publish_timing()

    def _wait_for_signals(self, executor: Any, timeout_s: float = 2.0) -> None:
        """With a sample log: spin until the controller signals of every published sample arrived."""
        if not self.log_path or not self.steps:
            return
        import rclpy

        end = time.monotonic() + timeout_s
        while rclpy.ok() and time.monotonic() < end:
            ints = self._log.internals
            if self._log.reference.count >= self.steps and ints is not None and ints.count >= self.steps:
                return
            spin_once(executor, 0.01)

    def _wait_acked(self) -> None:
        """Wait for the subscribers to acknowledge everything (reliable QoS).

        Shortcut: in lockstep with a single odom subscriber and no missed
        command, that subscriber has provably received every sample (each
        command answers its sample), so only /clock is waited for.  (Fast DDS
        acknowledges on its periodic heartbeat, which can take seconds.)
        """
        from rclpy.duration import Duration

        t = self.values["ack_timeout"]
        pubs = [self.odom_pub, self.clock_pub, self._timing.publisher]
        if (self.mode == "lockstep" and not self.missed and self.integrations == self.steps
                and self.odom_pub.get_subscription_count() <= 1):
            pubs = [self.clock_pub, self._timing.publisher]
        for pub in pubs + self.display.publishers():
            if not pub.wait_for_all_acked(Duration(nanoseconds=int(t * 1e9))):
                self.get_logger().warning(f"{pub.topic_name}: not all samples acknowledged within {t:g} s")

    # -- results ------------------------------------------------------------------
    def exit_code(self) -> int:
        if self.divergence:
            return EXIT_DIVERGED
        if self.stopped:
            return EXIT_FAIL
        return EXIT_OK

    def summary(self) -> dict[str, Any]:
        """Run summary (also written to ``summary_path``)."""
        st = self.rt_stats.summary()
        return {
            "node": "plant", "mode": self.mode, "h": self.h, "duration_s": self.setup.duration,
            "steps_planned": self.n_steps, "steps": self.steps, "integrations": self.integrations,
            "missed_commands": self.missed, "late_commands": self.late, "rejected_commands": self.rejected,
            "answers": {"in_time": self.in_time, "late": self.late, "never": self.never,
                        "implausible_stamps": self.implausible, "answer_time": self.latency.summary()},
            "rotor_speed_limit": self.speed_limit, "malformed_signals": self.bad_signals,
            "wall_s": self.wall_s, "end_wait_s": self.end_wait_s,
            "steps_per_s": self.integrations / self.wall_s if self.wall_s > 0 else None,
            "realtime": {**st, "ticks": self.rt_stats.count, "first_tick_wall_ns": self._first_tick_wall_ns}
            if self.mode == "realtime" else None,
            "latency": self.latency.summary(),
            "diverged": self.divergence is not None, "divergence": self.divergence,
            "divergence_time": self.divergence_time, "stopped": self.stopped, "interrupted": self.interrupted,
            "exit_code": self.exit_code(), "log_path": self.log_path or None,
        }

    def write_log(self, path: str) -> None:
        """Sample log .npz (runner timeseries layout): t, state, rotor_speeds, command_k and,
        when received, ref, x_d, x_d_dot, x_d_dd, u, u_raw, e, e_dot, dH, eps, eps_f, rho, W."""
        import numpy as np

        out = self._log.arrays(self.h)
        missing = self._log.missing_internals()
        if missing:
            self.get_logger().warning(f"sample log: controller signals missing for {missing} samples (NaN)")
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        np.savez(path, **out)

    def finish(self) -> int:
        """Log the outcome, write summary and sample log; return the exit code."""
        s = self.summary()
        rate = f"{s['steps_per_s']:,.0f} steps/s" if s["steps_per_s"] else "-"
        lat = s["latency"]
        msg = (f"plant done: {self.steps}/{self.n_steps} samples, {self.integrations} integrations in "
               f"{self.wall_s:.2f} s ({rate}); missed commands {self.missed}, late {self.late}")
        if self.mode == "realtime":
            msg += (f" (answers: {self.in_time} in time, {self.late} late, {self.never} never, "
                    f"{self.implausible} implausible stamps)")
        if lat["p50_us"] is not None:
            msg += f"; latency p50 {lat['p50_us']:.0f} us p99 {lat['p99_us']:.0f} us"
        if s["realtime"] and s["realtime"]["rate_hz"]:
            r = s["realtime"]
            msg += (f"; realtime rate {r['rate_hz']:.1f} Hz, jitter p50 {r['jitter_p50_us']:.0f} us "
                    f"p99 {r['jitter_p99_us']:.0f} us max {r['jitter_max_us']:.0f} us")
        if self.divergence:
            msg += f"; DIVERGED at t = {self.divergence_time:.3f} s: {self.divergence}"
        if self.stopped:
            msg += f"; stopped: {self.stopped}"
        if self.interrupted:
            msg += "; interrupted"
        self.get_logger().info(msg)
        if self.log_path:
            self.write_log(self.log_path)
        path = self.values["summary_path"]
        if path:
            Path(path).parent.mkdir(parents=True, exist_ok=True)
            Path(path).write_text(json.dumps(s, indent=2) + "\n")
        return self.exit_code()


HELP_EPILOG = """\
topics (relative names; remap with --ros-args -r):
  odom                   out  nav_msgs/msg/Odometry (frame odom ENU, child base_link FLU, body twist),
                              stamp t_k = k h
  /clock                 out  rosgraph_msgs/msg/Clock t_k (the plant is the clock authority; published
                              while /clock has subscribers, re-checked every 100 samples)
  rotor_speeds           in   sensor_msgs/msg/JointState rotor_1..rotor_4, velocity [rad/s], stamp = t_k
  rotor_speeds/applied   out  JointState rotor_1..rotor_4: the speeds held over [t_k, t_k+1), stamp t_k
                              (while it has subscribers: a realtime controller's TDE feedback)
  controller/reference   in   (only with log_path) labelled vectors for the sample log
  controller/internals   in
  vehicle/markers        out  visualization_msgs/msg/MarkerArray in odom (arms, rotors coloured by speed,
                              thrust arrow), display_rate Hz of sim time (while read; sim_node.rig.display)
  vehicle/path           out  nav_msgs/msg/Path in odom: the last trail_length s, trail_rate Hz (while read)
  /tf                    out  odom -> base_link at display_rate, only where tf2_msgs is importable
  plant/timing           out  JointState labelled vector (published, in_time, late, never, implausible,
                              answer_p50/p99/max_us, tick_jitter_p99_us; -1 = not measured),
                              cumulative, every 1000 samples and at the end (while read)
  QoS: readers RELIABLE, KEEP_ALL, VOLATILE; writers RELIABLE, VOLATILE, KEEP_ALL (lockstep) or
       KEEP_LAST 1000 (realtime)

parameters (--ros-args --params-file config/paper.yaml, -p name:=value):
{params}

exit codes: 0 done (or SIGINT/SIGTERM), 1 no controller / stopped on a missing command,
            2 parameter error, 3 diverged
"""


def run_plant_process(argv: list[str] | None, prog: str, description: str, epilog: str, *,
                      label: str = "plant", before: Sequence[Callable[[], Any]] = (), own_process: bool = False) -> int:
    """A plant process from argv to exit code (:func:`~quad_rbf_ipid.ros_runtime.run_executable`):
    the nodes (``before`` factories first, e.g. a composed ControllerNode, then the plant; a
    ProfileError is exit 2), the scenario on one EventsExecutor, ``finish()`` on SIGINT/SIGTERM
    (exit 0), the other nodes' reports, and an orderly teardown."""

    def make_nodes(s: Session) -> None:
        for make in before:
            s.nodes.append(make())
        s.nodes.append(PlantNode(own_process=own_process and not before))

    def plant(s: Session) -> PlantNode | None:
        node = s.nodes[-1] if s.nodes else None
        return node if isinstance(node, PlantNode) else None

    def run(s: Session) -> int:
        return plant(s).run(s.make_executor())

    def on_interrupt(s: Session) -> int:
        node = plant(s)
        if node is not None:
            node.interrupted = True
            node.finish()
        return EXIT_OK

    def on_exit(s: Session) -> None:
        for n in s.nodes:
            if not isinstance(n, PlantNode):
                n.finish()                      # a composed controller: its log line and summary

    return run_executable(argv, build_arg_parser(prog, description, epilog), make_nodes, run, label=label,
                          on_interrupt=on_interrupt, on_exit=on_exit, node_transport=True)


def main(argv: list[str] | None = None) -> int:
    """``plant`` executable: ``python -m sim_node.rig.plant_node [--ros-args ...]``."""
    return run_plant_process(
        argv, "plant", "Quadrotor plant node: Eq. 5 with RK4, clock authority (doc/equations.md §2–§5, §13).",
        HELP_EPILOG.format(params=params_help(PLANT_SCHEMA, 30)), own_process=True)


if __name__ == "__main__":
    sys.exit(main())
