"""Plant parameters: the ``plant:`` section of a profile (doc/equations.md §2–§6).

The same table declares the plant node's ROS parameters and validates
profile files for headless runs (see :mod:`quad_rbf_ipid.profile`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping

from quad_rbf_ipid.mixer import MixerParams
from quad_rbf_ipid.profile import (
    BOOL, CONTROLLER_SCHEMA, DOUBLE, DOUBLE_ARRAY, INTEGER, SCHEDULING_SPECS, STRING, ParamSpec, Profile, ProfileError,
    Schema, load_profile, make_schema,
)
from sim_node.plant.disturbances import DisturbanceParams
from sim_node.plant.dynamics import PlantParams, QuadrotorDynamics

MODES = ("lockstep", "realtime")
#: ``rotor_speed_limit: 0`` means this many hover speeds (the paper's controllers stay below ~11).
ROTOR_LIMIT_HOVER_MULTIPLE = 20.0
MISSING_COMMAND_POLICIES = ("hold", "stop")

_P = ParamSpec
_PP, _DP, _MP = PlantParams(), DisturbanceParams(), MixerParams()

#: Paper initial state (doc/equations.md §6): x = 0.3, y = 0.2, phi = 0.05, theta = 0.035.
PAPER_INITIAL_STATE = (0.3, 0.2, 0.0, 0.05, 0.035, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)

PLANT_SCHEMA: dict[str, ParamSpec] = make_schema([
    _P("mode", STRING, "lockstep", "lockstep (wait for each command) | realtime (wall-clock 1 kHz)",
       choices=MODES, read_only=True),
    _P("real_time_factor", DOUBLE, 0.0, "lockstep pacing: 1.0 = real time, 0 = as fast as possible", 0.0, 1e3),
    _P("step_size", DOUBLE, 0.001, "integration step h [s] (RK4, zero-order hold)", 1e-5, 0.1, read_only=True),
    _P("duration", DOUBLE, 20.0, "scenario length [s]; the plant stops after duration/h steps (at least one "
       "step)", 0.0, 1e6, lo_open=True),
    _P("command_timeout", DOUBLE, 1.0, "lockstep: wait this long [s] for the command of a step", 1e-3, 60.0),
    _P("missing_command_policy", STRING, "hold", "lockstep, after a timeout: hold the last command | stop the run",
       choices=MISSING_COMMAND_POLICIES),
    _P("start_timeout", DOUBLE, 30.0, "lockstep: wait this long [s] for a controller before giving up", 0.1, 600.0),
    _P("mass", DOUBLE, _PP.m, "vehicle mass m [kg] (Table 1)", 1e-6, 1e3),
    _P("inertia", DOUBLE_ARRAY, (_PP.Ix, _PP.Iy, _PP.Iz), "I_x, I_y, I_z [kg·m²] (Table 1)", 1e-9, 1e3, length=3),
    _P("rotor_inertia", DOUBLE, _PP.Jr, "rotor inertia J_r [kg·m²] (Table 1)", 0.0, 1.0),
    _P("gravity", DOUBLE, _PP.g, "gravity g [m/s²]; clearly positive, as the controller's (a hover "
       "thrust m g, and a hover speed, must exist)", 1e-3, 100.0),
    _P("mixer.b", DOUBLE, _MP.b, "thrust factor b [N·s²] (Eq. 40)", 1e-12, 1.0),
    _P("mixer.l", DOUBLE, _MP.l, "arm length l [m] (Eq. 40)", 1e-6, 10.0),
    _P("mixer.d", DOUBLE, _MP.d, "yaw drag factor d [N·m·s²] (Eq. 40)", 1e-12, 1.0),
    _P("initial_state", DOUBLE_ARRAY, PAPER_INITIAL_STATE,
       "x, y, z [m], phi, theta, psi [rad], their rates [m/s, rad/s]", -1e3, 1e3, length=12),
    _P("disturbance.scale", DOUBLE, _DP.scale, "multiplies every Eq. 42 term, drag included (0 = none)", 0.0, 100.0),
    _P("disturbance.k_drag", DOUBLE, _DP.k_drag, "linear drag coefficient [1/s] (Eq. 42)", 0.0, 100.0),
    _P("disturbance.amplitude", DOUBLE_ARRAY, _DP.amplitude, "sine amplitudes, x y z phi theta psi", -1e3, 1e3,
       length=6),
    _P("disturbance.frequency", DOUBLE_ARRAY, _DP.frequency, "sine frequencies [rad/s]", 0.0, 1e3, length=6),
    _P("disturbance.phase", DOUBLE_ARRAY, _DP.phase, "sine phases [rad]", -1e3, 1e3, length=6),
    _P("disturbance.offset", DOUBLE_ARRAY, _DP.offset, "constant offsets", -1e3, 1e3, length=6),
    _P("disturbance.attitude_as_torque", BOOL, _DP.attitude_as_torque,
       "printed form: attitude disturbances are torques inside the bracket of Eq. 5"),
    # node-only parameters (plant_node)
    _P("rotor_speed_limit", DOUBLE, 0.0, "rotor commands with |w_i| beyond this [rad/s] (or non-finite) are "
       f"rejected and the last valid command is held; 0: {ROTOR_LIMIT_HOVER_MULTIPLE:g} x the hover speed "
       "sqrt(m g / 4 b) of this plant", 0.0, 1e6),
    *SCHEDULING_SPECS,
    _P("wait_for_subscribers", INTEGER, 1, "before step 0, wait until `odom` has this many subscriptions "
       "(1 = controller; 2 with a recorder)", 0, 64, read_only=True),
    _P("wait_for_nodes", STRING, "", "before step 0, also wait until each of these nodes (comma-separated names, "
       "e.g. 'controller,recorder') reads `odom`: a count alone lets an unrelated reader stand in for the "
       "recorder, which then joins mid-run ('' = count only)", read_only=True),
    _P("display_rate", DOUBLE, 30.0, "display: vehicle markers (vehicle/markers) and /tf per second of sim "
       "time [Hz]; 0 = no display output at all (sim_node.rig.display)", 0.0, 1000.0, read_only=True),
    _P("trail_rate", DOUBLE, 10.0, "display: poses per second of sim time on the travelled path "
       "(vehicle/path) [Hz]; 0 = no trail", 0.0, 1000.0, read_only=True),
    _P("trail_length", DOUBLE, 30.0, "display: the travelled path keeps the poses of the last this many "
       "seconds of sim time [s]", 0.1, 3600.0, read_only=True),
    _P("progress_path", STRING, "", "if set, write the progress (sim time, duration, wall time) to this "
       "file a few times a second of wall time while running (sim_node.rig.progress; '' = none)", read_only=True),
    _P("ack_timeout", DOUBLE, 5.0, "at the end, wait this long [s] for subscribers to acknowledge", 0.0, 600.0),
    _P("run_dir", STRING, "", "if set, summary_path and log_path must lie inside this folder ('' = anywhere)",
       read_only=True),
    _P("summary_path", STRING, "", "write a run summary JSON here at exit ('' = none)", read_only=True),
    _P("log_path", STRING, "", "write the sample log (.npz: state, commands, controller signals) here "
       "('' = none)", read_only=True),
])


@dataclass(frozen=True)
class PlantSetup:
    """Everything a plant run needs, built from validated ``plant`` parameters."""

    params: PlantParams
    disturbance: DisturbanceParams
    mixer: MixerParams
    initial_state: tuple[float, ...]
    h: float
    duration: float

    @property
    def steps(self) -> int:
        """Samples k = 0 … N-1 with N = duration / h (doc/equations.md §13)."""
        return int(round(self.duration / self.h))

    def make_dynamics(self) -> QuadrotorDynamics:
        return QuadrotorDynamics(self.params, self.disturbance, self.h, tuple(self.initial_state), 0.0)


def rotor_speed_limit(values: Mapping[str, Any]) -> float:
    """The plant's command limit [rad/s]: ``rotor_speed_limit``, or for 0 a multiple
    (:data:`ROTOR_LIMIT_HOVER_MULTIPLE`) of the hover speed sqrt(m g / (4 b))."""
    v = {k: s.default for k, s in PLANT_SCHEMA.items()}
    v.update(values)
    if v["rotor_speed_limit"] > 0.0:
        return float(v["rotor_speed_limit"])
    return max(1.0, ROTOR_LIMIT_HOVER_MULTIPLE * math.sqrt(v["mass"] * v["gravity"] / (4.0 * v["mixer.b"])))


def plant_setup(values: Mapping[str, Any]) -> PlantSetup:
    """Build a :class:`PlantSetup` from plant parameter values (defaults fill gaps)."""
    v = {k: s.default for k, s in PLANT_SCHEMA.items()}
    v.update(values)
    if v["duration"] < v["step_size"]:
        raise ProfileError(f"expected duration >= step_size (at least one step), got {v['duration']:g} s < "
                           f"{v['step_size']:g} s", key="duration")
    ix, iy, iz = v["inertia"]
    return PlantSetup(
        params=PlantParams(m=v["mass"], Ix=ix, Iy=iy, Iz=iz, Jr=v["rotor_inertia"], g=v["gravity"]),
        disturbance=DisturbanceParams(
            amplitude=tuple(v["disturbance.amplitude"]), frequency=tuple(v["disturbance.frequency"]),
            phase=tuple(v["disturbance.phase"]), offset=tuple(v["disturbance.offset"]),
            k_drag=v["disturbance.k_drag"], scale=v["disturbance.scale"],
            attitude_as_torque=v["disturbance.attitude_as_torque"],
        ),
        mixer=MixerParams(b=v["mixer.b"], l=v["mixer.l"], d=v["mixer.d"]),
        initial_state=tuple(v["initial_state"]),
        h=v["step_size"],
        duration=v["duration"],
    )


#: Node sections a profile may hold: controller and plant (recorder has none yet).
SCHEMAS: dict[str, Schema] = {"controller": CONTROLLER_SCHEMA, "plant": PLANT_SCHEMA}


def load(profile: str) -> Profile:
    """Load a profile (name or path) with both node schemas."""
    return load_profile(profile, SCHEMAS)


def plant_from_profile(profile: Profile) -> PlantSetup:
    return plant_setup(profile.values("plant", PLANT_SCHEMA))
