"""Fault-injection relay node: republishes a topic with drops, delay and duplicates.

Insert it between plant and controller with remapping, e.g. the controller
subscribes ``odom_faulty`` (``--ros-args -r odom:=odom_faulty``) while the
relay reads ``odom`` and writes ``odom_faulty``.  Messages are relayed as
serialized bytes (no deserialization), so any type works.

Parameters: ``input``, ``output`` (topics), ``type`` (e.g.
``nav_msgs/msg/Odometry``), ``drop`` and ``duplicate`` (probabilities),
``delay`` [s], ``corrupt`` (probability of truncating a message to its
first 40 bytes: stamp readable, body not), ``seed``, ``summary_path`` (JSON counts at exit).
"""

from __future__ import annotations

import heapq
import json
import sys
import time
from typing import Any

from quad_rbf_ipid.ros_runtime import NodeBase, Session, build_arg_parser, run_executable, spin_until
from sim_node.bag import msg_class
from sim_node.rig.faults import FaultInjector, LinkFaults


class FaultRelay(NodeBase):  # type: ignore[misc,valid-type]
    """The ``fault_relay`` node (see the module docstring)."""

    def __init__(self) -> None:
        from rclpy.qos import QoSProfile, ReliabilityPolicy

        super().__init__("fault_relay")
        p = {
            "input": self.declare_parameter("input", "odom").value,
            "output": self.declare_parameter("output", "odom_faulty").value,
            "type": self.declare_parameter("type", "nav_msgs/msg/Odometry").value,
            "drop": self.declare_parameter("drop", 0.0).value,
            "delay": self.declare_parameter("delay", 0.0).value,
            "duplicate": self.declare_parameter("duplicate", 0.0).value,
            "corrupt": self.declare_parameter("corrupt", 0.0).value,
            "seed": self.declare_parameter("seed", 0).value,
        }
        self.summary_path = self.declare_parameter("summary_path", "").value
        self.params = p
        self.injector = FaultInjector(LinkFaults(p["drop"], p["delay"], p["duplicate"], p["corrupt"]), p["seed"])
        cls = msg_class(p["type"])
        # Best-effort in (matches any publisher), reliable out (matches any subscriber).
        self.pub = self.create_publisher(cls, p["output"], QoSProfile(depth=100))
        self.sub = self.create_subscription(
            cls, p["input"], self.on_msg,
            QoSProfile(depth=100, reliability=ReliabilityPolicy.BEST_EFFORT), raw=True)
        self.queue: list[tuple[float, int, bytes]] = []
        self.seq = 0
        self.published = 0
        self.timer = self.create_timer(0.0005, self.flush) if p["delay"] > 0.0 else None
        self.get_logger().info(
            f"relaying {p['input']} -> {p['output']} ({p['type']}): drop {p['drop']:.3f}, "
            f"delay {p['delay'] * 1e3:.2f} ms, duplicate {p['duplicate']:.3f}")

    def on_msg(self, data: bytes) -> None:
        now = time.monotonic()
        times = self.injector.decide(now)
        if times and self.injector.corrupts():
            data = data[:40]          # header and stamp survive, the body does not
        for t in times:
            self.seq += 1
            heapq.heappush(self.queue, (t, self.seq, data))
        self.flush()

    def flush(self) -> None:
        now = time.monotonic()
        q = self.queue
        while q and q[0][0] <= now:
            _, _, data = heapq.heappop(q)
            self.pub.publish(data)
            self.published += 1

    def summary(self) -> dict[str, Any]:
        return {**self.injector.counts(), "published": self.published, "pending": len(self.queue),
                "params": self.params}


def main(argv: list[str] | None = None) -> int:
    """``python -m sim_node.rig.fault_relay --ros-args -p input:=odom -p output:=odom_faulty ...``.

    SIGINT/SIGTERM end the relay; its summary is logged and written to ``summary_path``.
    """

    def make_nodes(s: Session) -> None:
        s.nodes.append(FaultRelay())

    def run(s: Session) -> None:
        spin_until(s.make_executor(), period_s=0.0005)

    def on_exit(s: Session) -> None:
        for node in s.nodes:
            summary = node.summary()
            node.get_logger().info(f"relay summary: {summary}")
            if node.summary_path:
                with open(node.summary_path, "w", encoding="utf-8") as f:
                    json.dump(summary, f, indent=2)

    return run_executable(argv, build_arg_parser("fault_relay", __doc__), make_nodes, run, label="fault_relay",
                          on_exit=on_exit)


if __name__ == "__main__":
    sys.exit(main())
