"""The reference path for display: ``nav_msgs/Path`` of the whole scenario's reference, in ``odom``.

The controller owns the trajectory (``trajectory.*`` parameters, changed live
through its on-set callback), so it publishes the path
(:class:`ReferencePathPublisher`): on ``controller/reference_path``, RELIABLE,
TRANSIENT_LOCAL, KEEP_LAST 1 (latched: a viewer or recorder that joins later
still gets it), once at start and again whenever a ``trajectory.*`` or
``reference_path.duration`` change is accepted (the law takes the change at its
next step boundary).  Poses: the reference position (x_r, y_r, z_r) [m] in
``odom`` (ENU, REP-103/105) and the yaw psi_r as a quaternion, every
max(:data:`REFERENCE_MIN_SPACING_S`, duration / :data:`REFERENCE_MAX_POSES`)
seconds of t in [0, ``reference_path.duration``]; each pose is stamped with its
reference time t, the header with the sim time of publication.

:class:`PathEncoder` (also used by the plant's travelled path) serializes
``nav_msgs/Path`` as CDR bytes pose by pose: each appended pose costs the same,
a long path is never re-serialized.  No ROS import at module level.
"""

from __future__ import annotations

import math
import struct
from typing import Any, Callable, Iterable, Mapping, Sequence

from quad_rbf_ipid.messages import CDR_LE_HEADER, NS_PER_S, WORLD_FRAME, euler_to_quaternion

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]

#: The controller's reference path topic (relative name).
REFERENCE_PATH_TOPIC = "controller/reference_path"
#: Controller parameters whose change republishes the path.
PATH_PARAMETER_PREFIXES = ("trajectory.", "reference_path.")


class PathEncoder:
    """``nav_msgs/msg/Path`` in ``frame_id`` as CDR bytes, grown one pose at a time.

    Each PoseStamped (its own stamp, the same ``frame_id``) is serialized once
    when appended; :meth:`encode` joins header, count and the kept poses.  At
    most ``max_poses`` are kept (the oldest are dropped; None: all).  Frame ids
    whose length would make the poses' CDR padding vary (e.g. ``map``) are
    refused (ValueError).
    """

    def __init__(self, frame_id: str = WORLD_FRAME, max_poses: int | None = None) -> None:
        if not frame_id or "\x00" in frame_id:
            raise ValueError(f"expected a non-empty frame id, got {frame_id!r}")
        if max_poses is not None and max_poses < 1:
            raise ValueError(f"max_poses: expected >= 1 or None, got {max_poses!r}")
        self.frame_id, self.max_poses = frame_id, max_poses
        fb = frame_id.encode("utf-8") + b"\x00"
        # Path: stamp (8) + frame_id (4 + n) [pad to 4] + count (4); CDR offsets count from after the
        # 4-byte encapsulation header.  Every element then starts 8-aligned if its size is a multiple of 8.
        rel = 8 + 4 + len(fb)
        self._head_tail = struct.pack("<I", len(fb)) + fb + b"\x00" * ((-rel) % 4)
        rel += (-rel) % 4 + 4
        self._first = rel
        # PoseStamped at an offset o: stamp (8), frame_id string, pad to 8, pose (7 doubles)
        e_rel = 8 + 4 + len(fb)
        pad = (-(rel + e_rel)) % 8
        self._elem_str = struct.pack("<I", len(fb)) + fb + b"\x00" * pad
        self.elem_size = e_rel + pad + 56
        if rel % 8 or self.elem_size % 8:
            # then the padding inside a PoseStamped would alternate from pose to pose
            raise ValueError(f"frame id {frame_id!r}: its length gives poses of varying CDR layout; use one "
                             "like 'odom' or 'world'")
        self._pose = struct.Struct("<7d")
        self._stamp = struct.Struct("<iI")
        self._poses = bytearray()
        self.count = 0

    def append(self, ns: int, position: Sequence[float], orientation: Quat = (0.0, 0.0, 0.0, 1.0)) -> None:
        """Add a pose stamped ``ns`` [ns]: position [m], unit quaternion (x, y, z, w), in ``frame_id``."""
        sec, nsec = divmod(int(ns), NS_PER_S)
        self._poses += self._stamp.pack(sec, nsec) + self._elem_str + self._pose.pack(*position[:3], *orientation)
        self.count += 1
        if self.max_poses is not None and self.count > self.max_poses:
            del self._poses[:self.elem_size * (self.count - self.max_poses)]
            self.count = self.max_poses

    def clear(self) -> None:
        self._poses.clear()
        self.count = 0

    def encode(self, ns: int) -> bytes:
        """The Path of the kept poses, header stamped ``ns`` [ns]."""
        sec, nsec = divmod(int(ns), NS_PER_S)
        return b"".join((CDR_LE_HEADER, self._stamp.pack(sec, nsec), self._head_tail,
                         struct.pack("<I", self.count), self._poses))


#: Reference path sampling: at most this many poses, at least this spacing [s].
REFERENCE_MAX_POSES = 4000
REFERENCE_MIN_SPACING_S = 0.02


def reference_times(duration: float, max_poses: int = REFERENCE_MAX_POSES,
                    min_spacing: float = REFERENCE_MIN_SPACING_S) -> list[float]:
    """Sample times [s] of a whole-scenario reference path: 0 .. duration, evenly spaced, no closer
    than ``min_spacing``, at most ``max_poses`` (both ends included)."""
    if not (math.isfinite(duration) and duration >= 0.0):
        raise ValueError(f"reference path duration: expected a finite number >= 0, got {duration!r}")
    if duration == 0.0:
        return [0.0]
    n = max(1, min(max_poses - 1, int(math.ceil(duration / min_spacing))))
    return [duration * i / n for i in range(n + 1)]


def reference_poses(reference: Callable[[float], Sequence[float]],
                    times: Iterable[float]) -> list[tuple[float, Vec3, Quat]]:
    """(t [s], position [m], yaw quaternion) of a reference (12-tuple x y z ... psi ..., see
    :mod:`quad_rbf_ipid.trajectory`) at ``times``."""
    out = []
    for t in times:
        r = reference(t)
        out.append((t, (float(r[0]), float(r[1]), float(r[2])), euler_to_quaternion(0.0, 0.0, float(r[9]))))
    return out


def encode_reference_path(reference: Callable[[float], Sequence[float]], duration: float, stamp_ns: int,
                          frame_id: str = WORLD_FRAME) -> bytes:
    """The whole scenario's reference as a serialized ``nav_msgs/Path`` (pose stamps = their
    reference time t, header stamp ``stamp_ns``)."""
    enc = PathEncoder(frame_id)
    for t, p, q in reference_poses(reference, reference_times(duration)):
        enc.append(int(round(t * NS_PER_S)), p, q)
    return enc.encode(stamp_ns)


def reference_path_qos() -> Any:
    """RELIABLE, TRANSIENT_LOCAL, KEEP_LAST 1 (latched)."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)


def touches_path(changes: Iterable[str]) -> bool:
    """True if any of the parameter names changes the reference path."""
    return any(n.startswith(PATH_PARAMETER_PREFIXES) for n in changes)


def reference_of(values: Mapping[str, Any]) -> Callable[[float], Sequence[float]]:
    """The reference (:func:`quad_rbf_ipid.trajectory.make_reference`) of controller parameter
    values (``trajectory.*``)."""
    from quad_rbf_ipid.trajectory import make_reference

    return make_reference(
        values["trajectory.type"], radius=values["trajectory.radius"], omega=values["trajectory.omega"],
        decay=values["trajectory.decay"], climb_rate=values["trajectory.climb_rate"], psi=values["trajectory.psi"],
        center=tuple(values["trajectory.center"]), step_time=values["trajectory.step_time"],
        step_size=tuple(values["trajectory.step_size"]))


class ReferencePathPublisher:
    """The controller node's ``controller/reference_path`` (see the module docstring).

    ``values``: the controller parameters (``trajectory.*``, ``reference_path.duration`` [s]; 0 =
    none).  Publishes once on construction (stamp 0).
    """

    def __init__(self, node: Any, values: Mapping[str, Any]) -> None:
        from nav_msgs.msg import Path

        self.publisher = node.create_publisher(Path, REFERENCE_PATH_TOPIC, reference_path_qos())
        self.published = 0
        self.publish(values, 0)

    def publish(self, values: Mapping[str, Any], stamp_ns: int) -> bool:
        """Publish the path of ``values`` with header stamp ``stamp_ns`` (sim time); False if
        ``reference_path.duration`` is 0 (nothing published)."""
        duration = float(values["reference_path.duration"])
        if duration <= 0.0:
            return False
        self.publisher.publish(encode_reference_path(reference_of(values), duration, stamp_ns))
        self.published += 1
        return True
