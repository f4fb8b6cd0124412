"""The plant's display output: the vehicle, its travelled path and ``/tf``, decimated in sim time.

Topics (relative names, frame ``odom``, REP-105; stamps = sim time t_k of the drawn sample):

* ``vehicle/markers`` (visualization_msgs/MarkerArray, ``display_rate`` Hz): arms,
  hub, four rotors coloured by |w_i| / hover speed, thrust arrow (see
  :mod:`sim_node.rig.visuals`), posed in ``odom`` so no transform is needed;
* ``vehicle/path`` (nav_msgs/Path, ``trail_rate`` Hz): the poses of the last
  ``trail_length`` seconds, one every 1 / ``trail_rate`` s;
* ``/tf`` (tf2_msgs/TFMessage, ``odom`` -> ``base_link``, ``display_rate`` Hz):
  only where ``tf2_msgs`` is importable (a ROS 2 install; the wheel-based venv
  has no tf2_msgs wheel).

Rates are in sim time: a sample is drawn every round(1 / (rate h)) steps, so a
bag replayed at sim time shows the rate asked for, whatever the lockstep speed.
Every output is lazy (built and published only while it has a subscriber); the
publishers always exist, so the recorder finds them before the run.  QoS:
RELIABLE, VOLATILE, KEEP_LAST(:data:`DISPLAY_DEPTH`): a slow viewer loses old
frames instead of holding the 1 kHz loop back (lockstep's data topics are
KEEP_ALL; these are only pictures).
"""

from __future__ import annotations

import math
from typing import Any, Mapping, Sequence

from quad_rbf_ipid.messages import BODY_FRAME, NS_PER_S, WORLD_FRAME, euler_to_quaternion
from quad_rbf_ipid.reference_path import PathEncoder
from sim_node.rig.visuals import MarkerArrayEncoder, VehicleGeometry, vehicle_geometry, vehicle_parts

#: History of the display writers (samples kept for a reader that fell behind).
DISPLAY_DEPTH = 100
MARKERS_TOPIC, TRAIL_TOPIC, TF_TOPIC = "vehicle/markers", "vehicle/path", "/tf"


def tf_message_class() -> Any | None:
    """``tf2_msgs.msg.TFMessage`` where importable, else None (the wheel-based venv)."""
    try:
        from tf2_msgs.msg import TFMessage
    except ImportError:
        return None
    return TFMessage


def marker_array_class() -> Any | None:
    """``visualization_msgs.msg.MarkerArray`` where importable, else None (a pip install without it)."""
    try:
        from visualization_msgs.msg import MarkerArray
    except ImportError:
        return None
    return MarkerArray


def geometry_of(values: Mapping[str, Any], setup: Any = None) -> VehicleGeometry:
    """What the drawing needs of the plant: the Eq. 40 + frame of ``mixer.l`` / ``mass`` / ``mixer.b``, or, for a
    rigid-body plant (``setup``: :class:`sim_node.plant.config.PlantSetup` with ``model == "rigid_body"``), the
    vehicle's own rotor positions, mass and k_eta (so an x frame is drawn as one, at its size)."""
    rb = getattr(setup, "rigid_body", None)
    if getattr(setup, "model", "eq5") == "rigid_body" and rb is not None:
        pos = [r.position_m for r in rb.rotors]
        arm = max(math.hypot(p[0], p[1]) for p in pos)
        return vehicle_geometry(arm, rb.mass_kg, rb.g, rb.k_eta, rotor_positions=pos)
    return vehicle_geometry(values["mixer.l"], values["mass"], values["gravity"], values["mixer.b"])


def decimation(rate_hz: float, h: float) -> int:
    """Steps between drawn samples for ``rate_hz`` [Hz] at step ``h`` [s]; 0 = off (rate 0)."""
    if not (math.isfinite(rate_hz) and rate_hz >= 0.0) or not (math.isfinite(h) and h > 0.0):
        raise ValueError(f"expected a rate >= 0 Hz and a step > 0 s, got {rate_hz!r} Hz, {h!r} s")
    if rate_hz == 0.0:
        return 0
    return max(1, int(round(1.0 / (rate_hz * h))))


def display_qos() -> Any:
    """RELIABLE, VOLATILE, KEEP_LAST(:data:`DISPLAY_DEPTH`)."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=DISPLAY_DEPTH, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)


class DisplayPublisher:
    """Vehicle markers, trail and ``/tf`` of a plant node (see the module docstring).

    ``values``: the plant parameters (``display_rate``, ``trail_rate``, ``trail_length``, ``mass``,
    ``gravity``, ``mixer.b``, ``mixer.l``); ``h``: step [s].  The plant calls :meth:`draw` when
    its step index reaches :attr:`next_k` (one integer compare per step otherwise).
    """

    def __init__(self, node: Any, values: Mapping[str, Any], h: float, setup: Any = None) -> None:
        from nav_msgs.msg import Path

        from quad_rbf_ipid.ros_runtime import LazyPublisher

        self.h = h
        self.h_ns = int(round(h * NS_PER_S))
        self.every = decimation(values["display_rate"], h)
        self.trail_every = decimation(values["trail_rate"], h) if self.every else 0
        self.geom: VehicleGeometry = geometry_of(values, setup)
        keep = max(1, int(round(values["trail_length"] / (self.trail_every * h)))) if self.trail_every else 1
        self.trail = PathEncoder(WORLD_FRAME, max_poses=keep)
        qos = display_qos()
        marker_cls = marker_array_class()
        self.markers_pub = LazyPublisher(node, marker_cls, MARKERS_TOPIC, qos) if marker_cls is not None else None
        self.trail_pub = LazyPublisher(node, Path, TRAIL_TOPIC, qos)
        tf_cls = tf_message_class()
        missing = [f"{pkg} (no {topic})" for pkg, topic, cls in (("visualization_msgs", MARKERS_TOPIC, marker_cls),
                                                                  ("tf2_msgs", TF_TOPIC, tf_cls)) if cls is None]
        if missing:                 # optional outputs: the node runs without them and says so, once
            node.get_logger().info(f"display: {', '.join(missing)} not installed; running without")
        self.tf_pub = LazyPublisher(node, tf_cls, TF_TOPIC, qos) if tf_cls is not None else None
        self._tf_msg = self._new_tf(tf_cls) if tf_cls is not None else None
        self._encoder: MarkerArrayEncoder | None = None      # set wherever draw() publishes markers
        if self.markers_pub is not None and self.every:
            # built now, not at the first draw inside a realtime run (serializing its template once took
            # milliseconds there: a late tick); the parts keep their ids, kinds and point counts
            self._encoder = MarkerArrayEncoder(vehicle_parts((0.0,) * 12, (0.0,) * 4, 0.0, self.geom))
        self.next_k = 0 if self.every else -1          # -1: never (off)
        self.drawn = 0                                 # marker arrays published
        self.trail_published = 0

    @staticmethod
    def _new_tf(tf_cls: Any) -> Any:
        from geometry_msgs.msg import TransformStamped

        ts = TransformStamped()
        ts.header.frame_id, ts.child_frame_id = WORLD_FRAME, BODY_FRAME
        msg = tf_cls()
        msg.transforms = [ts]
        return msg

    def publishers(self) -> list[Any]:
        """The rclpy publishers (for the end-of-run acknowledgement wait)."""
        out = [self.trail_pub.publisher]
        if self.markers_pub is not None:
            out.append(self.markers_pub.publisher)
        if self.tf_pub is not None:
            out.append(self.tf_pub.publisher)
        return out

    def draw(self, k: int, state: Sequence[float], rotor_speeds: Sequence[float], thrust: float) -> None:
        """Sample k (state at t_k = k h in the doc/equations.md §2 layout, rotor speeds [rad/s] and thrust U_z [N]
        applied over [t_k, t_k+1)): publish what is due at k; set :attr:`next_k`."""
        self.next_k = min(k + s - k % s for s in (self.every, self.trail_every) if s)
        ns = k * self.h_ns
        if self.every and k % self.every == 0:
            if self.markers_pub is not None and self.markers_pub.active():
                parts = vehicle_parts(state, rotor_speeds, thrust, self.geom)
                self.markers_pub.publish(self._encoder.encode(parts, ns))
                self.drawn += 1
            if self.tf_pub is not None and self.tf_pub.active():
                self._publish_tf(ns, state)
        if self.trail_every and k % self.trail_every == 0:
            x, y, z, phi, theta, psi = state[:6]
            self.trail.append(ns, (x, y, z), euler_to_quaternion(phi, theta, psi))
            if self.trail_pub.active():
                self.trail_pub.publish(self.trail.encode(ns))
                self.trail_published += 1

    def _publish_tf(self, ns: int, state: Sequence[float]) -> None:
        ts = self._tf_msg.transforms[0]
        ts.header.stamp.sec, ts.header.stamp.nanosec = divmod(ns, NS_PER_S)
        tr, rot = ts.transform.translation, ts.transform.rotation
        tr.x, tr.y, tr.z = (float(v) for v in state[:3])
        rot.x, rot.y, rot.z, rot.w = euler_to_quaternion(*(float(v) for v in state[3:6]))
        self.tf_pub.publish(self._tf_msg)
