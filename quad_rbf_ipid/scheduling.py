"""CPU scheduling of a node's threads: SCHED_FIFO and a pinned core for a realtime loop (Linux).

A 1 kHz loop on a shared machine misses its deadline whenever the kernel
gives the core to something else (the bag recorder, a compiler, a busy
loop) for more than the slack of a period.  A real-time policy for the
loop's process, as ros2_control and PX4 run their control threads, lets the
loop pre-empt normal work; pinning the plant and the controller to cores of
their own keeps them from queueing behind each other; a CPU latency request
(PM QoS ``/dev/cpu_dma_latency``, as cyclictest makes) keeps idle cores out of
the sleep states whose wake-up costs a large share of a 1 ms period (in a VM:
a halt and a VM exit per wake-up).  Pure ``os``: no ROS imports.
"""

from __future__ import annotations

import os
import struct
from typing import Any, Callable, Mapping

#: the kernel's PM QoS interface for CPU wake-up latency (held while its file is open)
CPU_LATENCY_DEVICE = "/dev/cpu_dma_latency"
#: SCHED_FIFO priority of plant and controller in realtime runs (ros2_control's control thread uses 50)
REALTIME_CPU_PRIORITY = 50
#: the parameters' "as ``quadsil run`` gives it" values (their defaults): see :func:`resolve_auto`
AUTO = {"cpu_priority": -1, "cpu_core": -2, "cpu_latency_us": -2}
#: how much lower the middleware's housekeeping threads run than the loop's (:func:`set_fifo_priority`)
HOUSEKEEPING_PRIORITY_DROP = 10
#: the core index of each node's role among the process's cores, as ``quadsil run`` pins them
ROLE_CORE_INDEX = {"plant": 0, "controller": 1}


def _threads() -> list[int]:
    try:
        return [int(t) for t in os.listdir("/proc/self/task")]
    except OSError:
        return [0]


def set_cpu_core(core: int) -> str | None:
    """Pin every thread of this process to CPU ``core`` (-1 does nothing); None on success, else why not."""
    if core < 0:
        return None
    if not hasattr(os, "sched_setaffinity"):
        return "CPU affinity is not available on this system"
    allowed = os.sched_getaffinity(0)
    if core not in allowed:
        return f"core {core} is not one of this process's cores {sorted(allowed)}"
    for tid in _threads():
        try:
            os.sched_setaffinity(tid, {core})
        except ProcessLookupError:
            continue
        except OSError as exc:
            return f"cannot pin to core {core} ({exc.strerror or exc})"
    return None


def _thread_name(tid: int) -> str:
    try:
        with open(f"/proc/self/task/{tid}/comm", encoding="utf-8", errors="replace") as f:
            return f.read().strip()
    except OSError:
        return ""


def user_data_ports(domain_id: int, participants: int = 120) -> range:
    """The UDP ports on which a Fast DDS participant of ROS domain ``domain_id`` receives user data (the
    DDS-RTPS 2.2 §9.6.1.1 well-known ports: 7400 + 250 domain + 11 + 2 participant_id), as a range."""
    first = 7400 + 250 * int(domain_id) + 11
    return range(first, first + 2 * participants, 2)


def is_housekeeping_thread(name: str, domain_id: int) -> bool:
    """A Fast DDS thread that the loop does not wait for: discovery and the other metatraffic receivers
    (``dds.udp.<port>`` on any port but a user-data one), the event thread (``dds.ev.*``: announcements,
    heartbeats, lease checks), the asynchronous writers (``dds.asyn.*``).  The user-data receiver, which
    delivers the loop's samples, and every thread that is not the middleware's are not."""
    if not name.startswith("dds."):
        return False
    if name.startswith("dds.udp."):
        port = name[len("dds.udp."):]
        return not (port.isdigit() and int(port) in user_data_ports(domain_id))
    return True


def set_fifo_priority(priority: int, domain_id: int | None = None) -> str | None:
    """Put every thread of this process under SCHED_FIFO at ``priority`` (1-99; 0 does nothing), the
    middleware's housekeeping threads (:func:`is_housekeeping_thread`) at ``priority`` -
    :data:`HOUSEKEEPING_PRIORITY_DROP`: still above all normal work, but a new participant's discovery (every
    ``ros2`` CLI call) waits while a loop's sample is being delivered or answered, instead of the other way
    round.  ``domain_id``: the ROS domain (default ``ROS_DOMAIN_ID``, else 0).

    Threads created later (by the middleware) inherit the policy from the
    thread that creates them.  Returns None on success (or for 0), else why
    it could not (no permission, not Linux): the caller says so and runs on.
    """
    if priority <= 0:
        return None
    if not hasattr(os, "sched_setscheduler"):
        return "SCHED_FIFO is not available on this system"
    if domain_id is None:
        env = os.environ.get("ROS_DOMAIN_ID", "").strip()
        domain_id = int(env) if env.isdigit() else 0
    param = os.sched_param(int(priority))
    low = os.sched_param(max(1, int(priority) - HOUSEKEEPING_PRIORITY_DROP))
    for tid in _threads():
        try:
            os.sched_setscheduler(tid, os.SCHED_FIFO,
                                  low if is_housekeeping_thread(_thread_name(tid), domain_id) else param)
        except ProcessLookupError:          # a thread that ended meanwhile
            continue
        except OSError as exc:
            return f"cannot set SCHED_FIFO priority {priority} ({exc.strerror or exc}); needs CAP_SYS_NICE " \
                   f"or an rtprio limit (ulimit -r)"
    return None


class CpuLatencyRequest:
    """Ask the kernel to keep CPU wake-up latency at most ``us`` microseconds while this object lives.

    ``us < 0`` asks nothing.  The request is the open file: it ends with :meth:`release` or the
    process.  ``why`` says why it could not be made (no such device, no permission), else None.
    """

    def __init__(self, us: int, device: str = CPU_LATENCY_DEVICE) -> None:
        self.fd: int | None = None
        self.why: str | None = None
        if us < 0:
            return
        try:
            fd = os.open(device, os.O_WRONLY)
        except OSError as exc:
            self.why = f"cannot open {device} ({exc.strerror or exc})"
            return
        try:
            os.write(fd, struct.pack("i", int(us)))
        except OSError as exc:
            os.close(fd)
            self.why = f"cannot write {device} ({exc.strerror or exc})"
            return
        self.fd = fd

    def release(self) -> None:
        if self.fd is not None:
            os.close(self.fd)
            self.fd = None


def resolve_auto(values: Mapping[str, Any], *, mode: str, role: str | None,
                 cores: list[int] | None = None) -> dict[str, int]:
    """The ``cpu_priority``, ``cpu_core`` and ``cpu_latency_us`` to apply: values left at :data:`AUTO` (the
    defaults) become what ``quadsil run`` (sim_node.rig.sil) gives a node of that ``role`` in its own process:
    SCHED_FIFO :data:`REALTIME_CPU_PRIORITY` in realtime (normal in lockstep), the plant on the first core of
    the process's CPU set and the controller on the second (where there are two; ``cores``: that set, default
    this process's), idle cores polling (latency 0).  ``role`` None (a node sharing its process with others:
    in-process, composed): AUTO means nothing is changed.  Values set otherwise are kept."""
    out = {k: int(values[k]) for k in AUTO}
    if role is None:
        return {k: (v if v != AUTO[k] else (0 if k == "cpu_priority" else -1)) for k, v in out.items()}
    if cores is None:
        cores = sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else []
    auto = {"cpu_priority": REALTIME_CPU_PRIORITY if mode == "realtime" else 0,
            "cpu_core": cores[ROLE_CORE_INDEX[role]] if len(cores) >= 2 else -1,
            "cpu_latency_us": 0}
    return {k: (auto[k] if v == AUTO[k] else v) for k, v in out.items()}


def apply_scheduling(values: Mapping[str, Any], warn: Callable[[str], None], *, mode: str = "lockstep",
                     role: str | None = None) -> CpuLatencyRequest:
    """A node's ``cpu_core``, ``cpu_priority`` and ``cpu_latency_us`` parameters (defaults resolved by
    :func:`resolve_auto` for ``mode`` and ``role``), applied to this process; what the system refuses is said
    through ``warn`` and the node runs on.  Returns the latency request, which the node keeps for its
    lifetime."""
    values = resolve_auto(values, mode=mode, role=role)
    for name, apply, fallback in (("cpu_core", set_cpu_core, "unpinned"),
                                  ("cpu_priority", set_fifo_priority, "at normal priority")):
        why = apply(values[name])
        if why is not None:
            warn(f"{name} {values[name]}: {why}; running {fallback}")
    request = CpuLatencyRequest(values["cpu_latency_us"])
    if request.why is not None:
        warn(f"cpu_latency_us {values['cpu_latency_us']}: {request.why}")
    return request


def freeze_heap() -> None:
    """Collect once, then move every live object out of the cyclic garbage collector's reach
    (``gc.freeze``): its later collections traverse only what the loop itself allocates.

    Called when a node is set up, before its 1 kHz loop: without it, each of the collector's
    periodic full passes walks everything the imports and set-up left (rclpy, numpy, the law),
    measured at 20-60 ms in the plant within a 10 s realtime run, a burst of late samples each.
    """
    import gc

    gc.collect()
    gc.freeze()
