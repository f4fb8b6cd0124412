"""Profiles: ROS parameter YAML → validated, typed parameters (doc/equations.md §8 "(param)").

A profile is a ROS 2 parameter file with one section per node::

    controller:
      ros__parameters:
        variant: proposed
        ipid:
          kp: [8.0, 8.0, 8.0, 8.0]
    plant:
      ros__parameters:
        duration: 20.0

Nested keys flatten into dotted ROS parameter names (``ipid.kp``), exactly as
``--ros-args --params-file`` does.  One :class:`ParamSpec` table per node
describes every parameter (type, default, range, length, choices, read-only)
and one validator (:func:`check_value`) serves YAML files, ``--ros-args -p``
overrides and live ``ros2 param set`` calls alike.  Types are strict, as in
ROS: a double parameter wants ``8.0``, not ``8``.

The controller's table lives here; the plant's in ``sim_node.plant.config``.
"""

from __future__ import annotations

import math
import os
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Mapping

from quad_rbf_ipid.laws import registry
from quad_rbf_ipid.laws.controller import (MEMORIES, PARTS, TDE_FEEDBACKS, ControllerParams, PartError,
                                           law_params_of, updated)
from quad_rbf_ipid.laws.interface import PER_AXIS, declarations
from quad_rbf_ipid.laws.ipid import ACCEL_ESTIMATES
from quad_rbf_ipid.odometry_limits import DEFAULT_ODOMETRY_LIMITS
from quad_rbf_ipid.trajectory import TRAJECTORIES

DOUBLE, DOUBLE_ARRAY, STRING, BOOL, INTEGER = "double", "double_array", "string", "bool", "integer"
#: a list of strings (node-only parameters, e.g. the recorder's topics)
STRING_ARRAY = "string_array"


class ProfileError(ValueError):
    """A profile or parameter value is invalid; the message names file, key, expected and actual."""

    def __init__(self, message: str, *, path: str | None = None, key: str | None = None) -> None:
        self.path, self.key = path, key
        where = ":".join(x for x in (path, key) if x)
        super().__init__(f"{where}: {message}" if where else message)


@dataclass(frozen=True)
class ParamSpec:
    """One ROS parameter: name (dotted), type, default and constraints."""

    name: str
    type: str
    default: Any
    description: str
    lo: float | None = None          # lower bound (each element for arrays), inclusive unless lo_open
    hi: float | None = None          # inclusive upper bound
    length: int | None = None        # required array length (None: any, >= 1)
    choices: tuple[str, ...] = ()
    read_only: bool = False
    field: str | None = None         # ControllerParams field it feeds (None: node-only)
    lo_open: bool = False            # lo itself is excluded (x > lo): a division needs it strictly positive
    law: str | None = None           # the plug-in law (prefix) that declared it (ControllerParams.law_params)
    plugins: Any = None              # a quad_rbf_ipid.plugins.Registry: ``choices`` (its registered names)
                                     # or any module:Class it resolves (laws, trajectories)

    def expected(self) -> str:
        """Human description of what a valid value is."""
        if self.type == DOUBLE_ARRAY:
            n = f"{self.length} " if self.length else ""
            s = f"a list of {n}floats"
        elif self.type == STRING_ARRAY:
            s = "a list of strings"
        elif self.type == DOUBLE:
            s = "a float"
        elif self.type == INTEGER:
            s = "an integer"
        elif self.type == BOOL:
            s = "true or false"
        else:
            s = "one of " + ", ".join(self.choices) if self.choices else "a string"
        if self.lo is not None or self.hi is not None:
            s += f" in {self.range_text()}"
        return s

    def range_text(self) -> str:
        """``[lo, hi]``, or ``(lo, hi]`` for an open lower bound."""
        lo = "-inf" if self.lo is None else f"{self.lo:g}"
        hi = "inf" if self.hi is None else f"{self.hi:g}"
        return f"{'(' if self.lo_open or self.lo is None else '['}{lo}, {hi}{']' if self.hi is not None else ')'}"

    def in_range(self, x: float) -> bool:
        """``x`` within the bounds (NaN never is)."""
        if self.lo is not None and not (x > self.lo if self.lo_open else x >= self.lo):
            return False
        return self.hi is None or x <= self.hi


def short_repr(value: Any, limit: int = 120) -> str:
    """``repr(value)`` cut to ``limit`` characters (a rejected 5 MB value is not echoed whole)."""
    try:
        s = repr(value) if not isinstance(value, (list, tuple)) or len(value) <= limit else \
            repr(type(value)(value[:limit]))
    except Exception:  # noqa: BLE001 - a hostile __repr__ must not replace the reason
        s = f"<{type(value).__name__}>"
    if len(s) <= limit:
        return s
    n = f" of {len(value)} elements" if isinstance(value, (list, tuple, str, bytes)) else ""
    return s[:limit] + f"... ({type(value).__name__}{n})"


def check_value(spec: ParamSpec, value: Any, *, may_import: bool = True) -> Any:
    """Validate ``value`` for ``spec``; return it normalised (tuples for arrays).

    Raises :class:`ProfileError` (with the key) naming expected and actual.  ``may_import=False`` (a
    live set): a ``module:Class`` plug-in not loaded already is refused without importing anything.
    """
    def bad(why: str = "") -> ProfileError:
        return ProfileError(f"expected {spec.expected()}, got {short_repr(value)}" + (f" ({why})" if why else ""),
                            key=spec.name)

    in_range = spec.in_range

    t = spec.type
    if t == BOOL:
        if not isinstance(value, bool):
            raise bad("wrong type")
        return value
    if t == STRING:
        if not isinstance(value, str):
            raise bad("wrong type")
        if spec.choices and value not in spec.choices:
            reg = spec.plugins
            if reg is not None and ":" in value:
                try:
                    reg.resolve(value, may_import=may_import)
                except reg.error as exc:
                    raise bad(f"unknown value: {exc}") from None
                return value
            raise bad("unknown value")
        return value
    if t == STRING_ARRAY:
        if isinstance(value, (str, bytes)) or not isinstance(value, Iterable):
            raise bad("wrong type")
        vals = list(value)
        if not all(isinstance(v, str) for v in vals):
            raise bad("wrong element type")
        return tuple(vals)
    if t == INTEGER:
        if isinstance(value, bool) or not isinstance(value, int):
            raise bad("wrong type")
        if not in_range(value):
            raise bad("out of range")
        return value
    if t == DOUBLE:
        if isinstance(value, bool) or not isinstance(value, float):
            raise bad("wrong type; write 8.0, not 8" if isinstance(value, int) and not isinstance(value, bool)
                      else "wrong type")
        if not math.isfinite(value):
            raise bad("not finite")
        if not in_range(value):
            raise bad("out of range")
        return value
    if t == DOUBLE_ARRAY:
        if isinstance(value, (str, bytes)) or not isinstance(value, Iterable):
            raise bad("wrong type")
        vals = list(value)
        if any(isinstance(v, bool) or not isinstance(v, float) for v in vals):
            raise bad("wrong element type; write 8.0, not 8")
        if spec.length is not None and len(vals) != spec.length:
            raise bad(f"wrong length: {len(vals)} values")
        if not vals:
            raise bad("empty")
        if not all(math.isfinite(v) for v in vals):
            raise bad("not finite")
        if not all(in_range(v) for v in vals):
            raise bad("out of range")
        return tuple(vals)
    raise ProfileError(f"internal: unknown type {t}", key=spec.name)


Schema = Mapping[str, ParamSpec]


def make_schema(specs: Iterable[ParamSpec]) -> dict[str, ParamSpec]:
    out: dict[str, ParamSpec] = {}
    for s in specs:
        if s.name in out:
            raise ValueError(f"duplicate parameter {s.name}")
        check_value(s, s.default)
        out[s.name] = s
    return out


def declared_specs(prefix: str, params_cls: type | None, *, owner: str, law: str | None = None,
                   part: str | None = None) -> list[ParamSpec]:
    """The ROS parameters ``{prefix}.{field}`` declared by a dataclass of
    :func:`quad_rbf_ipid.laws.interface.param` fields (a law's ``Params``, or a built-in part):
    type from the default, description with unit, range, length, read-only.  ``owner`` names the
    class in errors; ``law``: the plug-in law's prefix (its values go to ``ControllerParams.law_params``);
    ``part``: the ``ControllerParams`` field the values build (the built-in parts, ``PARTS``)."""
    out = []
    for fname, default, m in declarations(params_cls):
        if isinstance(default, bool):
            t = BOOL
        elif isinstance(default, int):
            t = INTEGER
        elif isinstance(default, float):
            t = DOUBLE
        elif isinstance(default, str):
            t = STRING
        elif isinstance(default, tuple) and default and all(isinstance(x, float) for x in default):
            t = DOUBLE_ARRAY
        else:
            raise TypeError(f"{owner}.{fname}: default {default!r} is not a float, int, "
                            "bool, str or a non-empty tuple of floats")
        unit = f" [{m['unit']}]" if m.get("unit") else ""
        length = len(default) if t == DOUBLE_ARRAY and not m.get("any_length") else None
        out.append(ParamSpec(
            f"{prefix}.{fname}", t, default, f"{m['description']}{unit}", m.get("lo"), m.get("hi"),
            length=length, choices=tuple(m.get("choices") or ()), read_only=not m.get("live", True),
            lo_open=bool(m.get("lo_open")), law=law, field=f"{part}.{fname}" if part else None))
    return out


def law_specs(law_cls: type) -> list[ParamSpec]:
    """The ROS parameters a law declares (``{name}.{field}``), from its ``Params`` dataclass metadata."""
    pc = getattr(law_cls, "Params", None)
    return declared_specs(law_cls.name, pc, owner=f"{law_cls.__qualname__}.Params", law=law_cls.name)


def part_specs() -> list[ParamSpec]:
    """The built-in family's parameters (``ipid.*``, ``rbf.*``, ...), from the parts' declarations (``PARTS``)."""
    return [s for name, cls in PARTS.items() for s in declared_specs(name, cls, owner=cls.__qualname__, part=name)]


def _registered_law_specs() -> list[ParamSpec]:
    specs: list[ParamSpec] = []
    seen: set[str] = set()
    for name, cls in registry.loadable().items():
        if cls.name in seen:
            continue
        seen.add(cls.name)
        try:
            specs += law_specs(cls)
        except TypeError as exc:
            print(f"quad_rbf_ipid: skipping the parameters of law {name!r}: {exc}", file=sys.stderr)
    return specs


_P = ParamSpec
_D = ControllerParams()
_LAWS = registry.names()
_AX = PER_AXIS

#: How a node's threads are scheduled (:mod:`quad_rbf_ipid.scheduling`): declared by the controller and
#: the plant alike (doc/explanation/realtime.md).
SCHEDULING_SPECS: tuple[ParamSpec, ...] = (
    _P("cpu_priority", INTEGER, -1, "SCHED_FIFO priority of the node's threads, the middleware's discovery and "
       "event threads 10 below (1-99; 0: normal scheduling; -1: "
       "as quadsil run: 50 in realtime, normal in lockstep, when the node has its process to itself); if the "
       "system refuses, the node says so and runs at normal priority", -1, 99, read_only=True),
    _P("cpu_core", INTEGER, -2, "pin the node's threads to this CPU core (-1: any core; -2: as quadsil run: the "
       "plant on the first core of its CPU set, the controller on the second, when there are two and the node "
       "has its process to itself); if the system refuses, the node says so and runs unpinned", -2, 1023,
       read_only=True),
    _P("cpu_latency_us", INTEGER, -2, "while running, ask the kernel (PM QoS, /dev/cpu_dma_latency) to keep CPU "
       "wake-up latency at most this [us] (0: idle cores poll instead of sleeping; -1: ask nothing; -2: as "
       "quadsil run: 0 when the node has its process to itself); if refused, the node says so", -2, 100000,
       read_only=True),
)

#: Every controller parameter (ROS name → spec), with the ``paper`` defaults (doc/equations.md §7–§12).
CONTROLLER_SCHEMA: dict[str, ParamSpec] = make_schema([
    _P("variant", STRING, _D.variant, "control law: a registered law (" + " | ".join(_LAWS) + ") or module:Class "
       "(entry point group quad_rbf_ipid.laws; doc/laws.md)", choices=_LAWS, field="variant", plugins=registry.LAWS),
    _P("memory", STRING, _D.memory, "what u(t-h) holds: total (applied U) | ipid_only (U minus M_bar(dH+eps_f))",
       choices=MEMORIES, field="memory"),
    _P("accel_estimate", STRING, _D.accel_estimate, "TDE acceleration estimate", choices=ACCEL_ESTIMATES,
       field="accel_estimate"),
    _P("tde_feedback", STRING, _D.tde_feedback, "where Eq. 29's u(t-h) comes from: command (the law's last output, "
       "doc/equations.md §13) | applied (the input the plant reports on rotor_speeds/applied for [t-h, t]; "
       "robust to loop delay) | auto (applied in realtime mode, command otherwise)", choices=TDE_FEEDBACKS,
       read_only=True, field="tde_feedback"),
    _P("control_period", DOUBLE, _D.h, "control period h [s]", 1e-5, 0.1, read_only=True, field="h"),
    _P("trajectory.type", STRING, _D.trajectory_type, "reference: spiral (Eq. 41) | hover | step | figure_eight, "
       "another registered one or module:Class (entry point group quad_rbf_ipid.trajectories; doc/laws.md)",
       choices=TRAJECTORIES.names(), field="trajectory_type", plugins=TRAJECTORIES),
    _P("trajectory.radius", DOUBLE, _D.trajectory_radius, "spiral/figure-eight radius [m]", 0.0, 100.0,
       field="trajectory_radius"),
    _P("trajectory.omega", DOUBLE, _D.trajectory_omega, "angular rate [rad/s]", 0.0, 100.0, field="trajectory_omega"),
    _P("trajectory.decay", DOUBLE, _D.trajectory_decay, "spiral radius build-up rate [1/s]", 0.0, 100.0,
       field="trajectory_decay"),
    _P("trajectory.climb_rate", DOUBLE, _D.trajectory_climb_rate, "vertical reference rate [m/s]", -10.0, 10.0,
       field="trajectory_climb_rate"),
    _P("trajectory.psi", DOUBLE, _D.trajectory_psi, "yaw reference [rad]", -math.pi, math.pi, field="trajectory_psi"),
    _P("trajectory.center", DOUBLE_ARRAY, _D.trajectory_center, "reference centre / hover point (x, y, z) [m]",
       -100.0, 100.0, length=3, field="trajectory_center"),
    _P("trajectory.step_time", DOUBLE, _D.trajectory_step_time, "step reference: time of the step [s]", 0.0, 1e6,
       field="trajectory_step_time"),
    _P("trajectory.step_size", DOUBLE_ARRAY, _D.trajectory_step_size, "step reference: (dx, dy, dz [m], dpsi [rad])",
       -100.0, 100.0, length=4, field="trajectory_step_size"),
    _P("position_loop.kp", DOUBLE, _D.pos_kp, "outer-loop position gain [1/s²] (Eq. 43)", 0.0, 1e4, field="pos_kp"),
    _P("position_loop.kd", DOUBLE, _D.pos_kd, "outer-loop velocity gain [1/s] (Eq. 43)", 0.0, 1e4, field="pos_kd"),
    _P("position_loop.min_thrust_ratio", DOUBLE, _D.pos_min_thrust_ratio,
       "guard: z_e + g is at least this fraction of g (Eq. 44)", 0.01, 1.0, field="pos_min_thrust_ratio"),
    _P("gravity", DOUBLE, _D.gravity, "gravity used by the position loop and PID feed-forward [m/s²]; the "
       "position loop divides by min_thrust_ratio * gravity (and squares it), so it must be clearly positive: "
       "0 and tiny values (5e-324 underflows to a division by zero) are excluded", 1e-3, 100.0, field="gravity"),
    *part_specs(),
    _P("model.mass", DOUBLE, _D.mass, "nominal mass for the PID hover feed-forward [kg]", 1e-6, 1e3, field="mass"),
    _P("model.m_bar", DOUBLE_ARRAY, _D.model_m_bar, f"nominal input gain the plug-in laws share (ADRC b0 = "
       f"b0_scale / m_bar, PX4 cascade torque scale) [kg on z, kg·m² on attitude], {_AX}; the paper profile's "
       "I-PID M_bar, and not tuned with it", 1e-9, 100.0, length=4, field="model_m_bar"),
    _P("mixer.b", DOUBLE, _D.mixer_b, "thrust factor b [N·s²] (Eq. 40)", 1e-12, 1.0, read_only=True, field="mixer_b"),
    _P("mixer.l", DOUBLE, _D.mixer_l, "arm length l [m] (Eq. 40)", 1e-6, 10.0, read_only=True, field="mixer_l"),
    _P("mixer.d", DOUBLE, _D.mixer_d, "yaw drag factor d [N·m·s²] (Eq. 40)", 1e-12, 1.0, read_only=True,
       field="mixer_d"),
    _P("mixer.frame", STRING, _D.mixer_frame, "rotor layout of the inverse mixer: plus (Eq. 40: rotor 1 at +y, "
       "2 at +x, 3 at -y, 4 at -x) | x (RotorPy's: 1 front-left, 2 front-right, 3 rear-right, 4 rear-left, "
       "l = centre to hub)", choices=("plus", "x"), read_only=True, field="mixer_frame"),
    _P("saturation.u_z_min", DOUBLE, _D.u_z_min, "thrust lower bound [N]", 0.0, 1e3, field="u_z_min"),
    _P("saturation.u_z_max", DOUBLE, _D.u_z_max, "thrust upper bound [N]", 0.0, 1e3, field="u_z_max"),
    _P("saturation.torque_max", DOUBLE_ARRAY, _D.torque_max, "|U_phi|, |U_theta|, |U_psi| bounds [N·m]", 0.0, 1e3,
       length=3, field="torque_max"),
    _P("physical_rotors", BOOL, _D.physical_rotors, "clip w_i² to [0, w_max²] instead of signed speeds",
       field="physical_rotors"),
    _P("w_max", DOUBLE, _D.w_max, "rotor speed limit [rad/s] with physical_rotors (0: 4 b w_max² = u_z_max)",
       0.0, 1e5, field="w_max"),
    # node-only parameters
    _P("watchdog_timeout", DOUBLE, 0.02, "realtime mode: odometry older than this [s] triggers the safe output",
       1e-4, 10.0),
    _P("reference_path.duration", DOUBLE, 20.0, "display: controller/reference_path (nav_msgs/Path, latched) "
       "shows the reference over t in [0, this] [s]; quadsil run sets the scenario's duration; 0 = not "
       "published (quad_rbf_ipid.reference_path)", 0.0, 1e6),
    _P("publish_internals", BOOL, True, "publish reference and internal signals (U, dH, eps, eps_f, rho)"),
    _P("mode", STRING, "lockstep", "lockstep: the plant waits for every answer (deterministic) | realtime: the "
       "plant runs on the wall clock; both step the law when a sample arrives", choices=("lockstep", "realtime"),
       read_only=True),
    _P("summary_path", STRING, "", "write a run summary JSON here at exit ('' = none)", read_only=True),
    _P("allow_live_imports", BOOL, False, "let a live set of variant / trajectory.type name a module:Class that "
       "was not loaded at start-up (it is imported: its code runs in this process); off: a live set takes "
       "registered names and classes loaded at start-up only (doc/laws.md, Switching live)", read_only=True),
    _P("max_sample_gap", DOUBLE, 1.0, "odometry stamped further ahead of the last sample than this [s] is "
       "implausible: counted and skipped (10 agreeing samples in a row start a new timeline)", 1e-4, 3600.0,
       read_only=True),
    _P("odom_limits.position", DOUBLE, DEFAULT_ODOMETRY_LIMITS.position_m, "odometry with |x|, |y| or |z| beyond "
       "this [m] is malformed (skipped)", 1e-3, 1e9, read_only=True),
    _P("odom_limits.velocity", DOUBLE, DEFAULT_ODOMETRY_LIMITS.velocity_mps, "odometry with a body velocity "
       "component beyond this [m/s] is malformed (skipped)", 1e-3, 1e9, read_only=True),
    _P("odom_limits.angular_velocity", DOUBLE, DEFAULT_ODOMETRY_LIMITS.angular_velocity_radps, "odometry with a "
       "body rate beyond this [rad/s] is malformed (skipped)", 1e-3, 1e9, read_only=True),
    *SCHEDULING_SPECS,
    *_registered_law_specs(),
])


def controller_schema(variant: Any = None) -> dict[str, ParamSpec]:
    """:data:`CONTROLLER_SCHEMA`, plus the parameters of ``variant`` when it is an unregistered
    ``module:Class`` law (a registered law's are in the table already)."""
    if not isinstance(variant, str) or ":" not in variant:
        return CONTROLLER_SCHEMA
    try:
        cls = registry.resolve(variant)
    except registry.LawError:
        return CONTROLLER_SCHEMA
    extra = [s for s in law_specs(cls) if s.name not in CONTROLLER_SCHEMA]
    if not extra:
        return CONTROLLER_SCHEMA
    return {**CONTROLLER_SCHEMA, **make_schema(extra)}


def _fields_of(schema: Schema, values: Mapping[str, Any]) -> tuple[dict[str, Any], dict[str, Any]]:
    """What ``values`` (ROS names; those not in ``schema`` left out) feed: ControllerParams fields or
    ``part.field`` (PARTS), and the law's own parameters (``law_params``); lists as tuples."""
    fields_: dict[str, Any] = {}
    law: dict[str, Any] = {}
    for name, v in values.items():
        spec = schema.get(name)
        if spec is None:
            continue
        v = tuple(v) if isinstance(v, list) else v
        if spec.law is not None:
            law[name] = v
        if spec.field is not None:
            fields_[spec.field] = v
    return fields_, law


def _built(base: ControllerParams, fields_: Mapping[str, Any]) -> ControllerParams:
    """``base`` with ``fields_`` (:func:`updated`), its refusals as :class:`ProfileError`, then the
    cross-field rules."""
    try:
        p = updated(base, fields_)
    except PartError as exc:               # a part's cross-field rules (its __post_init__)
        raise ProfileError(str(exc), key=exc.part) from None
    except ValueError as exc:
        raise ProfileError(str(exc), key="variant") from None
    check_controller_consistency(p)
    return p


def controller_params(values: Mapping[str, Any]) -> ControllerParams:
    """Build :class:`ControllerParams` from validated ROS parameter values (defaults fill gaps)."""
    schema = controller_schema(values.get("variant", CONTROLLER_SCHEMA["variant"].default))
    fields_, law = _fields_of(schema, {name: values.get(name, spec.default) for name, spec in schema.items()})
    return _built(ControllerParams(law_params=law), fields_)


def controller_params_changed(p: ControllerParams, values: Mapping[str, Any],
                              changes: Mapping[str, Any]) -> ControllerParams:
    """``controller_params({**values, **changes})``, where ``p = controller_params(values)``: built from
    the changed fields only (~30 us against ~120 us for the whole build), so that a live set's check
    (the controller's on-set callback, in the loop's thread) costs the realtime loop less (issue #23).
    A change of ``variant`` (another law, maybe another parameter table) is built whole."""
    if changes.get("variant", p.variant) != p.variant:
        return controller_params({**values, **changes})
    fields_, law = _fields_of(controller_schema(p.variant), changes)
    if law:
        fields_["law_params"] = {**p.law_params, **law}
    return _built(p, fields_) if fields_ else p


def check_controller_consistency(p: ControllerParams) -> None:
    """Cross-field rules that a single parameter cannot express."""
    if p.u_z_min >= p.u_z_max:
        raise ProfileError(f"expected u_z_min < u_z_max, got {p.u_z_min} >= {p.u_z_max}", key="saturation.u_z_min")
    cls = registry.resolve(p.variant)
    try:                                   # the law's own cross-field rules (Params.__post_init__)
        law_params_of(cls, p.law_params)
    except (TypeError, ValueError) as exc:
        raise ProfileError(f"invalid {cls.name} parameters: {exc}", key=cls.name) from None


# -- YAML files ------------------------------------------------------------------

def flatten(d: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """Nested mapping → dotted keys, as ROS does for parameter files."""
    out: dict[str, Any] = {}
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, Mapping):
            out.update(flatten(v, key + "."))
        else:
            out[key] = v
    return out


@dataclass
class Profile:
    """A loaded, validated profile: name, source file and per-node parameter values."""

    name: str
    path: str | None
    sections: dict[str, dict[str, Any]] = field(default_factory=dict)

    def values(self, node: str, schema: Schema) -> dict[str, Any]:
        """All parameters of ``node``: defaults overlaid with the file's values."""
        out = {k: s.default for k, s in schema.items()}
        out.update(self.sections.get(node, {}))
        return out

    def controller(self) -> ControllerParams:
        return controller_params(self.values("controller", self.controller_schema()))

    def controller_schema(self) -> dict[str, ParamSpec]:
        """The controller table for this profile's ``variant`` (:func:`controller_schema`)."""
        return controller_schema(self.sections.get("controller", {}).get("variant"))


def validate_section(values: Mapping[str, Any], schema: Schema, *, path: str | None, node: str) -> dict[str, Any]:
    """Validate the flat parameters of one node; unknown keys are errors."""
    out: dict[str, Any] = {}
    for key, value in values.items():
        spec = schema.get(key)
        if spec is None:
            import difflib

            close = difflib.get_close_matches(key, list(schema), n=1)
            hint = f"; did you mean {close[0]}?" if close else ""
            raise ProfileError(
                f"unknown parameter for node '{node}': expected one of its {len(schema)} parameters "
                f"(see config/paper.yaml), got {key!r}{hint}", path=path, key=f"{node}.{key}")
        try:
            out[key] = check_value(spec, value)
        except ProfileError as exc:
            raise ProfileError(str(exc).split(": ", 1)[1], path=path, key=f"{node}.{key}") from None
    return out


def parse_profile(data: Any, schemas: Mapping[str, Schema], *, name: str, path: str | None = None) -> Profile:
    """Validate a parameter-file mapping (already parsed YAML) against per-node schemas."""
    if data is None:
        data = {}
    if not isinstance(data, Mapping):
        raise ProfileError("expected a mapping of node names to {ros__parameters: ...}", path=path)
    prof = Profile(name=name, path=path)
    for node, body in data.items():
        node_name = str(node).lstrip("/")
        if node_name not in schemas:
            raise ProfileError(f"unknown node section; expected one of {', '.join(schemas)}", path=path, key=node_name)
        if not isinstance(body, Mapping) or set(body) != {"ros__parameters"}:
            raise ProfileError("expected exactly one key 'ros__parameters'", path=path, key=node_name)
        params = body["ros__parameters"] or {}
        if not isinstance(params, Mapping):
            raise ProfileError("expected a mapping of parameters", path=path, key=f"{node_name}.ros__parameters")
        flat = flatten(params)
        schema = schemas[node_name]
        if schema is CONTROLLER_SCHEMA:      # an unregistered module:Class law brings its parameters
            schema = controller_schema(flat.get("variant"))
        prof.sections[node_name] = validate_section(flat, schema, path=path, node=node_name)
    if "controller" in prof.sections:
        try:
            prof.controller()
        except ProfileError as exc:
            raise ProfileError(str(exc), path=path) from None
    return prof


def config_dirs() -> list[Path]:
    """Where named profiles are looked up, in order."""
    dirs: list[Path] = []
    env = os.environ.get("QUAD_RBF_IPID_CONFIG")
    if env:
        dirs.append(Path(env))
    src = Path(__file__).resolve().parent.parent / "config"   # source tree / colcon --symlink-install
    dirs.append(src)
    try:  # an installed package (colcon, or pip with AMENT_PREFIX_PATH)
        from ament_index_python.packages import get_package_share_directory

        dirs.append(Path(get_package_share_directory("quad_rbf_ipid")) / "config")
    except Exception:  # noqa: BLE001 - ament index absent or package not indexed
        pass
    dirs.append(Path(sys.prefix) / "share" / "quad_rbf_ipid" / "config")
    return dirs


#: YAML files in config/ that are not parameter files: the search spaces (``search_spaces.yaml``, the
#: vehicles' ``search_spaces_<vehicle>.yaml``), named by this prefix
NOT_PROFILE_PREFIX = "search_spaces"


def profile_names(directory: Path) -> set[str]:
    """The names of the profiles in ``directory``: its YAML files' stems, but the search spaces'."""
    return {f.stem for f in directory.glob("*.yaml") if not f.stem.startswith(NOT_PROFILE_PREFIX)}


def resolve_profile_path(profile: str) -> Path:
    """A profile name (``paper``) or a path to a YAML file → an existing path."""
    p = Path(profile)
    if p.suffix in (".yaml", ".yml") or os.sep in profile:
        if not p.is_file():
            raise ProfileError("no such profile file", path=profile)
        return p
    for d in config_dirs():
        cand = d / f"{profile}.yaml"
        if cand.is_file():
            return cand
    known = sorted(set().union(*(profile_names(d) for d in config_dirs() if d.is_dir())))
    raise ProfileError(f"unknown profile {profile!r}; known: {', '.join(known) or 'none found'}")


def load_profile(profile: str, schemas: Mapping[str, Schema]) -> Profile:
    """Load and validate a profile by name or path."""
    path = resolve_profile_path(profile)
    data = read_yaml(path)
    return parse_profile(data, schemas, name=path.stem, path=str(path))


#: parsed YAML files of this process: (path, mtime [ns], size) -> data (a command reads its profile several
#: times; the pure-Python, limit-checking parser takes ~10 ms per profile)
_YAML_CACHE: dict[tuple[str, int, int], Any] = {}


def read_yaml(path: str | os.PathLike) -> Any:
    """A YAML file parsed with :mod:`quad_rbf_ipid.safe_yaml`'s limits (size, depth, no anchors or
    aliases, no duplicate keys, UTF-8 only); any problem is a one-line :class:`ProfileError` naming
    the file.  A file unchanged since this process last read it (same mtime and size) is not parsed
    again; the caller gets its own copy."""
    import copy

    from quad_rbf_ipid.safe_yaml import YamlLimitError, load_yaml_file

    try:
        st = os.stat(path)
        key = (os.path.abspath(path), st.st_mtime_ns, st.st_size)
        if key not in _YAML_CACHE:
            if len(_YAML_CACHE) > 64:
                _YAML_CACHE.clear()
            _YAML_CACHE[key] = load_yaml_file(path)
        return copy.deepcopy(_YAML_CACHE[key])
    except YamlLimitError as exc:
        raise ProfileError(str(exc), path=str(path)) from None
    except OSError as exc:
        raise ProfileError(f"cannot read: {exc.strerror or exc}", path=str(path)) from None
