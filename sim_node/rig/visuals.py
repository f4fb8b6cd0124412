"""Display builders: the vehicle, its travelled path and the reference path (numbers in, messages out).

Frames (REP-103/105): everything is drawn in ``odom`` (ENU, metres), the
frame of the plant's odometry; the body frame ``base_link`` is FLU.  The
vehicle's parts are posed in ``odom`` directly (not relative to
``base_link``), so a viewer shows them without any transform: the
wheel-based venv has no ``tf2_msgs`` and so publishes no ``/tf``.

Rotor layout (Eq. 40, :mod:`quad_rbf_ipid.mixer`): rotor 1 at +y, 2 at +x,
3 at -y, 4 at -x of the body, at arm length ``l``; a rigid-body vehicle (doc/vehicles.md) is drawn with
its own rotor positions (an x frame: :attr:`VehicleGeometry.rotor_positions`).

* :func:`vehicle_parts` -> :class:`Part` list (pure numbers; no ROS import):
  two arms, a hub, four rotor discs coloured by speed (:func:`speed_colour`)
  and the thrust arrow along body +z, length proportional to U_z / (m g).
* :func:`fill_marker_array` writes parts into a ``visualization_msgs/MarkerArray``.
* :class:`~quad_rbf_ipid.reference_path.PathEncoder` (controller side, used by
  both) builds ``nav_msgs/Path`` as CDR bytes pose by pose.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass
from typing import Any, Sequence

from quad_rbf_ipid.messages import (
    NS_PER_S, WORLD_FRAME, euler_to_quaternion, rotation_matrix,
)

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]
Rgba = tuple[float, float, float, float]

#: Marker namespace of the vehicle parts.
VEHICLE_NS = "vehicle"
#: Rotor positions in the body frame (FLU) per unit arm length: rotors 1..4 at +y, +x, -y, -x (Eq. 40).
ROTOR_DIRECTIONS: tuple[Vec3, ...] = ((0.0, 1.0, 0.0), (1.0, 0.0, 0.0), (0.0, -1.0, 0.0), (-1.0, 0.0, 0.0))
#: Part kinds (mapped to visualization_msgs/Marker types by :func:`fill_marker_array`).
LINE_LIST, CYLINDER, ARROW, CUBE = "line_list", "cylinder", "arrow", "cube"
#: Marker ids: arms 0, hub 1, rotors 2..5 (rotor i has id 1 + i), thrust arrow 6.
ARMS_ID, HUB_ID, THRUST_ID = 0, 1, 6
#: Colour scale of the rotors: |w| / hover speed from 0 (blue) over 1 (green) to this (red).
SPEED_RATIO_MAX = 2.0


@dataclass(frozen=True)
class VehicleGeometry:
    """What the drawing needs of a plant.

    arm_length l [m]; hover_speed sqrt(m g / 4 b) [rad/s] (rotor colour scale); hover_thrust
    m g [N] (thrust arrow scale); rotor_radius [m]; arrow_per_hover: thrust arrow length [m]
    at U_z = m g; rotor_positions: the four rotors in the body frame (FLU) [m], rotor i at index i - 1,
    or None for the Eq. 40 + frame at ``arm_length``.
    """

    arm_length: float
    hover_speed: float
    hover_thrust: float
    rotor_radius: float = 0.06
    arrow_per_hover: float = 0.3
    rotor_positions: tuple[Vec3, ...] | None = None

    def __post_init__(self) -> None:
        for name in ("arm_length", "hover_speed", "hover_thrust", "rotor_radius", "arrow_per_hover"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0.0):
                raise ValueError(f"VehicleGeometry.{name}: expected a finite number > 0, got {v!r}")
        if self.rotor_positions is not None and (len(self.rotor_positions) != 4 or not all(
                len(r) == 3 and all(math.isfinite(c) for c in r) for r in self.rotor_positions)):
            raise ValueError(f"VehicleGeometry.rotor_positions: expected four finite (x, y, z), got "
                             f"{self.rotor_positions!r}")


def vehicle_geometry(arm_length: float, mass: float, gravity: float, thrust_factor: float,
                     rotor_positions: Sequence[Vec3] | None = None) -> VehicleGeometry:
    """Geometry from plant parameters: l [m], m [kg], g [m/s²], b [N·s²] (Eq. 40; a rigid body's k_eta), and
    optionally the rotors' body-frame positions [m] (a rigid body's, drawn as they are)."""
    if not all(math.isfinite(v) and v > 0.0 for v in (arm_length, mass, gravity, thrust_factor)):
        raise ValueError(f"expected finite positive l, m, g, b; got {arm_length!r}, {mass!r}, {gravity!r}, "
                         f"{thrust_factor!r}")
    return VehicleGeometry(arm_length=arm_length, hover_speed=math.sqrt(mass * gravity / (4.0 * thrust_factor)),
                           hover_thrust=mass * gravity, rotor_radius=0.35 * arm_length,
                           rotor_positions=None if rotor_positions is None else
                           tuple(tuple(float(c) for c in r) for r in rotor_positions))


@dataclass(frozen=True)
class Part:
    """One drawn part in ``odom``: pose (position [m], quaternion x y z w), scale [m] (marker
    semantics of its kind), colour RGBA in [0, 1], points [m] in the part's own frame."""

    id: int
    kind: str
    position: Vec3
    orientation: Quat
    scale: Vec3
    colour: Rgba
    points: tuple[Vec3, ...] = ()


def speed_colour(ratio: float) -> Rgba:
    """Colour of a rotor turning at ``ratio`` x hover speed: 0 blue, 1 green, >= SPEED_RATIO_MAX red
    (non-finite: magenta)."""
    if not math.isfinite(ratio):
        return (1.0, 0.0, 1.0, 1.0)
    x = min(max(ratio, 0.0), SPEED_RATIO_MAX) / SPEED_RATIO_MAX * 2.0     # 0 .. 2
    if x <= 1.0:
        return (0.0, x, 1.0 - x, 1.0)
    return (x - 1.0, 2.0 - x, 0.0, 1.0)


def _rotate(r: Sequence[Sequence[float]], v: Vec3) -> Vec3:
    return (r[0][0] * v[0] + r[0][1] * v[1] + r[0][2] * v[2],
            r[1][0] * v[0] + r[1][1] * v[1] + r[1][2] * v[2],
            r[2][0] * v[0] + r[2][1] * v[1] + r[2][2] * v[2])


def vehicle_parts(state: Sequence[float], rotor_speeds: Sequence[float], thrust: float,
                  geom: VehicleGeometry) -> list[Part]:
    """The vehicle drawn at doc/equations.md §2 ``state`` (x y z [m], phi theta psi [rad], rates), with the four
    ``rotor_speeds`` [rad/s] (signed; coloured by |w| / hover speed) and total thrust U_z [N]
    (arrow along body +z, ``arrow_per_hover`` m at m g; a negative thrust points down)."""
    if len(state) < 6 or len(rotor_speeds) != 4:
        raise ValueError(f"expected a state of at least 6 and 4 rotor speeds, got {len(state)} and "
                         f"{len(rotor_speeds)}")
    x, y, z, phi, theta, psi = (float(v) for v in state[:6])
    q = euler_to_quaternion(phi, theta, psi)
    rot = rotation_matrix(phi, theta, psi)
    p = (x, y, z)
    l = geom.arm_length
    grey: Rgba = (0.25, 0.25, 0.25, 1.0)
    rotors = list(geom.rotor_positions) if geom.rotor_positions is not None else \
        [(d[0] * l, d[1] * l, d[2] * l) for d in ROTOR_DIRECTIONS]
    parts = [
        Part(ARMS_ID, LINE_LIST, p, q, (0.02 * l / 0.17, 0.0, 0.0), grey,
             (rotors[0], rotors[2], rotors[1], rotors[3])),
        Part(HUB_ID, CUBE, p, q, (0.4 * l, 0.4 * l, 0.15 * l), (0.1, 0.1, 0.1, 1.0)),
    ]
    dia = 2.0 * geom.rotor_radius
    for i, (r_b, w) in enumerate(zip(rotors, rotor_speeds)):
        c = _rotate(rot, r_b)
        parts.append(Part(2 + i, CYLINDER, (x + c[0], y + c[1], z + c[2]), q, (dia, dia, 0.01 * dia / 0.12),
                          speed_colour(abs(float(w)) / geom.hover_speed)))
    length = geom.arrow_per_hover * float(thrust) / geom.hover_thrust
    if not math.isfinite(length):
        length = 0.0
    parts.append(Part(THRUST_ID, ARROW, p, q, (0.1 * l, 0.2 * l, 0.25 * l), (1.0, 0.55, 0.0, 0.9),
                      ((0.0, 0.0, 0.0), (0.0, 0.0, length))))
    return parts


def marker_type(kind: str, marker_cls: Any) -> int:
    """visualization_msgs/Marker type constant of a part kind."""
    return {LINE_LIST: marker_cls.LINE_LIST, CYLINDER: marker_cls.CYLINDER, ARROW: marker_cls.ARROW,
            CUBE: marker_cls.CUBE}[kind]


def new_marker_array(n: int, frame_id: str = WORLD_FRAME) -> Any:
    """A MarkerArray of ``n`` ADD markers in ``frame_id``, namespace :data:`VEHICLE_NS` (filled by
    :func:`fill_marker_array`; reused between calls, so only numbers change)."""
    from visualization_msgs.msg import Marker, MarkerArray

    arr = MarkerArray()
    for _ in range(n):
        m = Marker()
        m.header.frame_id = frame_id
        m.ns = VEHICLE_NS
        m.action = Marker.ADD
        arr.markers.append(m)
    return arr


def fill_marker_array(arr: Any, parts: Sequence[Part], ns: int) -> Any:
    """Write ``parts`` (stamped ``ns`` [ns], sim time) into ``arr`` (from :func:`new_marker_array`)."""
    from geometry_msgs.msg import Point
    from visualization_msgs.msg import Marker

    if len(arr.markers) != len(parts):
        raise ValueError(f"{len(arr.markers)} markers for {len(parts)} parts")
    sec, nsec = divmod(int(ns), NS_PER_S)
    for m, part in zip(arr.markers, parts):
        m.header.stamp.sec, m.header.stamp.nanosec = sec, nsec
        m.id = part.id
        m.type = marker_type(part.kind, Marker)
        pos, q = m.pose.position, m.pose.orientation
        pos.x, pos.y, pos.z = part.position
        q.x, q.y, q.z, q.w = part.orientation
        m.scale.x, m.scale.y, m.scale.z = part.scale
        m.color.r, m.color.g, m.color.b, m.color.a = part.colour
        if part.points:
            m.points = [Point(x=a, y=b, z=c) for a, b, c in part.points]
    return arr


class MarkerArrayEncoder:
    """``visualization_msgs/MarkerArray`` of a fixed part list as CDR bytes, by patching numbers.

    The first :meth:`encode` (or the constructor, given ``template`` parts)
    serializes a MarkerArray once with rclpy, each number to be changed set
    to a unique sentinel, and finds the sentinels' byte offsets; later calls
    only ``struct.pack_into`` stamps, poses, scales, colours and points
    (about 10x cheaper than filling and serializing message objects).  The
    parts must keep their ids, kinds and point counts from call to call
    (those of :func:`vehicle_parts` do); a change raises ValueError.
    """

    _STAMP = struct.Struct("<iI")
    _BODY = struct.Struct("<10d4f")        # pose (position, orientation), scale, colour: contiguous in CDR

    def __init__(self, template: Sequence[Part], frame_id: str = WORLD_FRAME) -> None:
        from rclpy.serialization import serialize_message

        self.frame_id = frame_id
        self._shape = [(p.id, p.kind, len(p.points)) for p in template]
        arr = new_marker_array(len(template), frame_id)
        sentinels = []
        for i, part in enumerate(template):
            sec, nsec, base = 1_234_000 + i, 987_000_000 + i, 9.87654321e5 + 17.0 * i
            pts = tuple((base + 4.0 + 3 * j, base + 5.0 + 3 * j, base + 6.0 + 3 * j) for j in range(len(part.points)))
            fill_marker_array(_Single(arr.markers[i]), [Part(
                part.id, part.kind, (base, 0.0, 0.0), part.orientation, part.scale, part.colour, pts)], 0)
            m = arr.markers[i]
            m.header.stamp.sec, m.header.stamp.nanosec = sec, nsec
            sentinels.append((self._STAMP.pack(sec, nsec), struct.pack("<d", base),
                              struct.pack("<d", base + 4.0) if pts else None))
        self._template = serialize_message(arr)
        self._offsets: list[tuple[int, int, int | None]] = []
        for st, body, pts in sentinels:
            offs = [self._find(st), self._find(body), self._find(pts) if pts is not None else None]
            self._offsets.append((offs[0], offs[1], offs[2]))  # type: ignore[arg-type]

    def _find(self, needle: bytes) -> int:
        at = self._template.find(needle)
        if at < 0 or self._template.find(needle, at + 1) >= 0:
            raise AssertionError("MarkerArray template: a sentinel is missing or not unique")
        return at

    def encode(self, parts: Sequence[Part], ns: int) -> bytes:
        """Serialized MarkerArray of ``parts`` (same shape as the template), every marker stamped ``ns``."""
        if [(p.id, p.kind, len(p.points)) for p in parts] != self._shape:
            raise ValueError("MarkerArrayEncoder: parts differ in ids, kinds or point counts from the template")
        buf = bytearray(self._template)
        sec, nsec = divmod(int(ns), NS_PER_S)
        stamp, body = self._STAMP.pack_into, self._BODY.pack_into
        for part, (o_st, o_body, o_pts) in zip(parts, self._offsets):
            stamp(buf, o_st, sec, nsec)
            body(buf, o_body, *part.position, *part.orientation, *part.scale, *part.colour)
            if o_pts is not None:
                flat = [c for pt in part.points for c in pt]
                struct.pack_into(f"<{len(flat)}d", buf, o_pts, *flat)
        return bytes(buf)


class _Single:
    """A one-marker stand-in for a MarkerArray (for :func:`fill_marker_array`)."""

    def __init__(self, marker: Any) -> None:
        self.markers = [marker]
