"""How this project's ROS 2 executables run: exit codes, QoS, publishers, spinning, signals, teardown.

Shared by every executable (``controller``, ``plant``, ``recorder``, ``replay``, the fault
relay) and by the tests that start nodes in-process.  It lives on the controller side because
the controller deploys without the simulator; ``sim_node`` imports it from here.

* :func:`run_executable` returns the exit codes of :mod:`quad_rbf_ipid.exit_codes`;
* QoS of the interface (:func:`lockstep_qos`, :func:`writer_qos`) and :class:`LazyPublisher`;
* :class:`PeriodStats` (achieved rate and jitter of a periodic callback);
* :func:`run_executable`: argv -> exit code for one executable: ``--help`` without ROS, init,
  the nodes, the loop on one EventsExecutor (its ``spin_once`` only: the EventsExecutor's own
  ``spin()`` busy-waits and never dispatches with rclpy 7.1.x from the wheels), SIGINT and
  SIGTERM, and an orderly teardown (executor before nodes, then ``rclpy.try_shutdown``).

rclpy is imported where it is needed (and :data:`NodeBase` only if it is installed): the module
imports without ROS (``--help``, docs, pure tests).
"""

from __future__ import annotations

import argparse
import signal
import sys
from dataclasses import dataclass, field
from typing import Any, Callable, Sequence

from quad_rbf_ipid.exit_codes import EXIT_OK, EXIT_USAGE
from quad_rbf_ipid.profile import ProfileError
from quad_rbf_ipid.timing_stats import DurationHistogram

#: realtime writers keep this many samples for slow readers (1 s at 1 kHz), then overwrite the oldest
REALTIME_DEPTH = 1000

try:  # rclpy is needed to run a node, not to import a module that defines one (--help, docs)
    from rclpy.node import Node as NodeBase
except ImportError:  # pragma: no cover
    NodeBase = object  # type: ignore[assignment,misc]


class StartupError(Exception):
    """An executable cannot start (its message is printed as ``NAME: error: ...``, exit code 2)."""


# -- QoS and publishers ------------------------------------------------------------

def lockstep_qos() -> Any:
    """RELIABLE + KEEP_ALL, volatile: nothing is silently dropped (interface contract)."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)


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


# -- command line ----------------------------------------------------------------

def build_arg_parser(prog: str, description: str, epilog: str | None = None) -> argparse.ArgumentParser:
    """The ``--help`` parser of an executable (the epilog keeps its line breaks)."""
    return argparse.ArgumentParser(prog=prog, description=description, epilog=epilog,
                                   formatter_class=argparse.RawDescriptionHelpFormatter)


def non_ros_args(argv: list[str]) -> list[str]:
    """argv without its ROS arguments (``rclpy.utilities.remove_ros_args`` when available)."""
    try:
        from rclpy.utilities import remove_ros_args

        return remove_ros_args(args=argv)
    except ImportError:  # pragma: no cover - --help without rclpy
        if "--ros-args" in argv:
            return argv[:argv.index("--ros-args")]
        return argv


# -- spinning and signals ----------------------------------------------------------

def spin_until(executor: Any, done: Callable[[], bool] = lambda: False, period_s: float = 0.1) -> None:
    """Spin ``executor`` until ``done()`` or the context shuts down.

    (The EventsExecutor's own ``spin()`` is avoided: with rclpy 7.1.x from
    the wheels it busy-waits and never dispatches; ``spin_once`` with a
    timeout works.)
    """
    import rclpy

    while rclpy.ok() and not done():
        spin_once(executor, period_s)


#: interrupt bookkeeping shared by init_ros's handler, spin_once and run_executable: an interrupt that
#: arrives inside a spin or while the nodes are being made is ``pending`` until that is over
_SIGNAL_STATE = {"in_spin": False, "starting": False, "pending": False}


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
    if st["pending"] and not st["starting"]:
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
    One that arrives inside a callback or while :func:`run_executable` makes the
    nodes is raised once that is over, so every node made reports and is destroyed.
    """
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    def _interrupt(signum: int, frame: Any) -> None:
        # once only: a second signal during the shutdown must not raise again
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        if _SIGNAL_STATE["in_spin"] or _SIGNAL_STATE["starting"]:    # inside a callback, or a node half
            _SIGNAL_STATE["pending"] = True                          # made: raised once that is over
            return
        raise KeyboardInterrupt

    rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    _SIGNAL_STATE["pending"] = False
    signal.signal(signal.SIGINT, _interrupt)
    signal.signal(signal.SIGTERM, _interrupt)


# -- one executable from argv to exit code -------------------------------------------

#: SIGINT/SIGTERM raise KeyboardInterrupt (deferred past a callback, see :func:`spin_once`)
RAISE = "raise"
#: SIGINT/SIGTERM are counted in :attr:`Session.stops`; the executable's loop decides (drain, stop)
COUNT = "count"


@dataclass
class Session:
    """What :func:`run_executable` hands to an executable's functions."""

    argv: list[str]                       #: the full command line, program name first (for rclpy)
    args: argparse.Namespace              #: the parsed non-ROS arguments
    nodes: list[Any] = field(default_factory=list)   #: destroyed at the end, in this order
    executor: Any = None                  #: the EventsExecutor (made by :meth:`make_executor`)
    stops: int = 0                        #: SIGINT/SIGTERM received (``interrupts=COUNT``)

    def make_executor(self) -> Any:
        """One EventsExecutor holding every node added so far."""
        from rclpy.experimental import EventsExecutor

        self.executor = EventsExecutor()
        for n in self.nodes:
            self.executor.add_node(n)
        return self.executor


def run_executable(
    argv: Sequence[str] | None,
    parser: argparse.ArgumentParser,
    make_nodes: Callable[[Session], None],
    run: Callable[[Session], int | None],
    *,
    label: str,
    interrupts: str = RAISE,
    on_interrupt: Callable[[Session], int] | None = None,
    on_exit: Callable[[Session], None] | None = None,
    node_transport: bool = False,
) -> int:
    """One executable, from its arguments to its exit code.

    ``argv``: the arguments after the program name (None: ``sys.argv[1:]``).  The non-ROS
    arguments are parsed with ``parser`` (``--help`` works without a ROS context), then rclpy
    is initialised without its own signal handlers and SIGINT/SIGTERM are installed as
    ``interrupts`` says (:data:`RAISE` or :data:`COUNT`).  ``make_nodes(session)`` creates the
    nodes and appends them to ``session.nodes`` (a :class:`ProfileError` or
    :class:`StartupError` there: message on stderr, :data:`EXIT_USAGE`); ``run(session)`` does
    the work and returns the exit code (None: :data:`EXIT_OK`).  On an interrupt,
    ``on_interrupt(session)`` gives the code (default :data:`EXIT_OK`).  Then, whatever
    happened: ``on_exit(session)`` (reports, summary files), the executor is shut down before
    the nodes are destroyed, ``rclpy.try_shutdown()``, and signal handlers of ``COUNT`` restored.
    ``node_transport``: before ``rclpy.init``, give the process's participant the rig's UDP-only Fast
    DDS transport unless the user chose a profile (:mod:`quad_rbf_ipid.dds_transport`; the loop's
    nodes: plant, controller, recorder), and log which transport it got, once.
    """
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from rclpy.signals import SignalHandlerOptions

    full = [sys.argv[0], *(sys.argv[1:] if argv is None else argv)]
    session = Session(full, parser.parse_args(non_ros_args(full)[1:]))
    old: dict[int, Any] = {}
    transport = None
    if node_transport:
        from quad_rbf_ipid.dds_transport import apply_node_transport

        transport = apply_node_transport()
    if interrupts == RAISE:
        init_ros(full)
    else:
        def _count(signum: int, frame: Any) -> None:
            session.stops += 1

        old = {s: signal.signal(s, _count) for s in (signal.SIGINT, signal.SIGTERM)}
        rclpy.init(args=full, signal_handler_options=SignalHandlerOptions.NO)
    if transport is not None:
        rclpy.logging.get_logger(label).info(transport.reason)
    code = EXIT_OK
    try:
        try:
            _SIGNAL_STATE["starting"] = True     # a node interrupted inside its constructor would never be
            try:                                 # in session.nodes: no report, never destroyed
                make_nodes(session)
            finally:
                _SIGNAL_STATE["starting"] = False
            if _SIGNAL_STATE["pending"]:         # interrupted while the nodes were made: stop now that they exist
                _SIGNAL_STATE["pending"] = False
                raise KeyboardInterrupt
        except ProfileError as exc:
            print(f"{label}: parameter error: {exc}", file=sys.stderr, flush=True)
            return EXIT_USAGE
        except StartupError as exc:
            print(f"{label}: error: {exc}", file=sys.stderr, flush=True)
            return EXIT_USAGE
        result = run(session)
        code = EXIT_OK if result is None else result
    except (KeyboardInterrupt, ExternalShutdownException):
        code = on_interrupt(session) if on_interrupt is not None else EXIT_OK
    finally:
        if on_exit is not None:
            on_exit(session)
        close_executor(session.executor, session.nodes)
        for n in session.nodes:
            try:
                n.destroy_node()
            except Exception:  # noqa: BLE001 - a node half torn down by an interrupt
                pass
        rclpy.try_shutdown()
        for s, h in old.items():
            signal.signal(s, h)
    return code
