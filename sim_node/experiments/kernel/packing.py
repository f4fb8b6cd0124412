"""Packing: PlantSetup + ControllerParams + Variation → the kernel's arrays, and back to results.

:func:`_alloc` makes every array one ``simulate_many`` call works on (per-run rows from
:func:`_pack_controller` and :func:`_pack_runs`, the shared tables' buffers); :func:`_metrics` and
:func:`_series` turn a run's accumulators and recorded columns back into the reference's dicts.
Constants are computed with the very expressions of the reference, so the kernel starts from its numbers.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import operator
import sys
from dataclasses import dataclass, replace
from typing import Any, Callable, Sequence

import numpy as np

from quad_rbf_ipid import METRIC_AXES
from quad_rbf_ipid import mixer as mix
from quad_rbf_ipid.laws.controller import ControllerParams, make_law
from quad_rbf_ipid.laws.interface import Signal
from quad_rbf_ipid.metrics import AFTER_S, INPUTS, TOLERANCE
from quad_rbf_ipid.trajectory import kernel_code
from sim_node.experiments.kernel.laws import _LAW_PACKERS, _not_compiled, compiled_terms
from sim_node.experiments.kernel.layout import (
    I_SD, I_SENS, I_SL, SN_NOISE, SN_WALK,
    A_CHAT, A_COUNT, A_EFF, A_FIRSTGOOD, A_LASTBAD, A_MAXA, A_NAFTER, A_NCHAT, A_PSIMAX, A_PSIREF, A_SS, A_SSA,
    AFTER_T, BETA, BLOCK, CB, CD, CL, CXY, CYZ, CZX, FA, FC, FF, FP, G, GI3, GI4, GI5, H, HG, HK, I_AERO, I_APPLIED,
    I_CXFRAME, I_DELAY, I_DIST, I_FGROUP, I_FILT, I_GROUND, I_IPIDONLY, I_LAW, I_M, I_NOISY, I_PHYS, I_PID, I_PLANT,
    I_PXFRAME, I_RBF, I_RGROUP, I_ROB, I_TORQUE, I_TRAJ, I_VD, I_WIND, IX_INV, IY_INV, IZ_INV, JR, KD3, KD4, KD5,
    KDD, KDRAG, KI, KP, M_INV, MB, MG, MU1, MU2, NA, NI, NP_FIXED, NREC_FIXED, NT, NZ_FIXED, P12, P22, PB, PD, PKD,
    PKI, PKP, PLANT_RIGID, PLB, POS_FLOOR, POS_G, POS_KD, POS_KP, R_DH, R_E, R_ED, R_EPS, R_EPSF, R_LAW, R_REF,
    R_RHO, R_STATE, R_U, R_URAW, R_W, R_WTS, R_XD, R_XD1, R_XD2, RB_BETA, RB_CDX, RB_CDY, RB_CDZ, RB_DIR, RB_G,
    RB_I, RB_IINV, RB_JR, RB_KD, RB_KDOWN, RB_KETA, RB_KFLAP, RB_KH, RB_KM, RB_KUP, RB_KZ, RB_M, RB_MINV, RB_R,
    RB_WMAX, RB_WMIN, REC_COLS, RHO0, RK, SG, T_ACTIVE, TCLIMB, TCX, TCY, TCZ, TDEC, THR, TOL, TOM, TOP, TPSI, TQ,
    TR, TSS, TSTEPT, UZHI, UZLO, WD_AU, WD_AX, WD_KU, WD_MEAN, WD_QU, WD_V, WD_W, WIND_CONSTANT, WIND_DRYDEN,
    WIND_NONE, X_ARM, ZRB, ZRHO, ZWIND,
)
from sim_node.plant.config import PlantSetup
from sim_node.experiments.variations import NOMINAL, Variation

#: bytes of the shared tables (sines, references) above which a call steps in blocks of ``BLOCK``
TABLE_BYTES = 64 << 20


@dataclass
class Case:
    """One run of a batch: plant, controller parameters and an optional variation."""

    plant: PlantSetup
    cparams: ControllerParams
    variation: Variation | None = None
    name: str = ""


@dataclass
class BatchResult:
    """One run of :func:`simulate_many`: doc/equations.md §15 metrics (the layout of compute_metrics) and how it
    went."""

    metrics: dict[str, Any]
    diverged: bool
    divergence: str | None
    divergence_time: float | None
    steps: int
    steps_planned: int
    stopped: int | None = None
    series: dict[str, np.ndarray] | None = None
    wall_s: float = 0.0


def _pack_controller(cp: ControllerParams, M: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The controller's part of (P, I, Z0): everything a run takes from ``cp`` alone (a batch packs it once
    per distinct ``cp``, not once per run); constants computed with the very expressions of the reference."""
    if len(cp.rbf.centers) != M:
        raise ValueError("all runs of one call need the same number of RBF centres")
    P = np.zeros(NP_FIXED + 5 * M)
    h = cp.h
    P[TR], P[TOM], P[TDEC], P[TCLIMB], P[TPSI] = (cp.trajectory_radius, cp.trajectory_omega, cp.trajectory_decay,
                                                  cp.trajectory_climb_rate, cp.trajectory_psi)
    P[TCX], P[TCY], P[TCZ] = (float(v) for v in cp.trajectory_center)
    P[TSTEPT] = cp.trajectory_step_time
    P[TSS:TSS + 4] = [float(v) for v in cp.trajectory_step_size]
    P[POS_KP], P[POS_KD], P[POS_G] = cp.pos_kp, cp.pos_kd, cp.gravity
    P[POS_FLOOR] = cp.pos_min_thrust_ratio * cp.gravity
    P[KP:KP + 4], P[KI:KI + 4], P[KDD:KDD + 4], P[MB:MB + 4] = cp.ipid.kp, cp.ipid.ki, cp.ipid.kd, cp.ipid.m_bar
    P[PKP:PKP + 4], P[PKI:PKI + 4], P[PKD:PKD + 4] = cp.pid.kp, cp.pid.ki, cp.pid.kd
    P[MG] = cp.mass * cp.gravity
    P[RK:RK + 4] = [-0.5 / (b * b) for b in cp.rbf.width]
    P[HG:HG + 4] = [h * x for x in cp.rbf.gamma]
    P[SG:SG + 4] = cp.rbf.sigma
    P[MU1:MU1 + 4], P[MU2:MU2 + 4] = cp.robust.mu1, cp.robust.mu2
    P[HK:HK + 4] = [h * x for x in cp.robust.kappa]
    P[BETA:BETA + 4], P[THR:THR + 4], P[RHO0:RHO0 + 4] = cp.robust.beta, cp.robust.threshold, cp.robust.rho0
    P[P12], P[P22] = cp.lyapunov.p12, cp.lyapunov.p22
    P[CB], P[CL], P[CD] = cp.mixer_b, cp.mixer_l, cp.mixer_d
    P[UZLO], P[UZHI] = cp.u_z_min, cp.u_z_max
    P[TQ:TQ + 3] = tuple(cp.torque_max)
    w_max = cp.w_max if cp.w_max > 0.0 else mix.hover_w_max(mix.MixerParams(cp.mixer_b, cp.mixer_l, cp.mixer_d),
                                                           cp.u_z_max)
    P[TOP] = w_max * w_max
    P[AFTER_T] = AFTER_S - 1e-9 * max(1.0, AFTER_S)          # quad_rbf_ipid.metrics.after_window
    P[TOL] = TOLERANCE
    P[NP_FIXED:NP_FIXED + M] = cp.rbf.w0
    for i in range(4):
        P[NP_FIXED + M + i * M:NP_FIXED + M + (i + 1) * M] = [c * cp.rbf.center_scale[i] for c in cp.rbf.centers]
    I = np.zeros(NI, dtype=np.int64)
    law = compiled_terms(cp)
    if law is None:
        raise ValueError(f"law {cp.variant!r} has no compiled step (simulate_many runs it on the reference path)")
    I[I_LAW] = law.step
    I[I_PID] = law.pid
    I[I_RBF], I[I_ROB], I[I_FILT] = law.rbf, law.robust, law.filtered
    I[I_IPIDONLY] = cp.memory == "ipid_only"
    I[I_VD] = cp.accel_estimate == "velocity_difference"
    I[I_PHYS] = bool(cp.physical_rotors)
    I[I_TRAJ] = kernel_code(cp.trajectory_type)
    I[I_APPLIED] = cp.tde_feedback == "applied"
    I[I_CXFRAME] = getattr(cp, "mixer_frame", "plus") == "x"
    I[I_M] = M
    pack_law = _LAW_PACKERS.get(law.step)          # a law with a step of its own: its configured numbers
    if pack_law is not None:
        pack_law(make_law(cp), P)
    Z = np.zeros(NZ_FIXED + 4 * M)
    Z[ZRHO:ZRHO + 4] = cp.robust.rho0
    for i in range(4):
        Z[NZ_FIXED + i * M:NZ_FIXED + (i + 1) * M] = cp.rbf.w0
    return P, I, Z


def _unseeded(plant: PlantSetup) -> Any:
    """``plant`` with its wind's and sensors' seeds at 0 (a rigid body; other plants as they are): runs that
    differ only in those seeds are packed as one group (:func:`_pack_runs`' ``plants``)."""
    if getattr(plant, "model", "eq5") != "rigid_body" or (plant.wind.seed == 0 and plant.sensors.seed == 0):
        return plant
    return replace(plant, wind=replace(plant.wind, seed=0), sensors=replace(plant.sensors, seed=0))


@functools.lru_cache(maxsize=None)
def _compared(cls: type, but: str = "") -> tuple[tuple[str, ...], Callable[[Any], tuple]] | None:
    """The fields a dataclass's ``==`` compares, in order, but ``but``, and a getter of their values (a
    tuple); None for a class that is not a dataclass."""
    if not dataclasses.is_dataclass(cls):
        return None
    names = tuple(f.name for f in dataclasses.fields(cls) if f.compare and f.name != but)
    return names, (lambda obj: (getattr(obj, names[0]),)) if len(names) == 1 else operator.attrgetter(*names)


def _group_key(plant: PlantSetup, memo: tuple[dict[int, Any], dict[int, int], dict[Any, int]]) -> Any:
    """A key equal for two plants exactly when their :func:`_unseeded` are, without building those
    (3 ``replace`` a run): per compared field of a rigid body's plant its value interned (``memo``: by
    identity, then by value; a batch's plants share most of their parts), for its wind and sensors their
    compared fields but the seed.  Other plants: :func:`_unseeded`.  The key is that value's index among
    the values interned (a small int, cheap to hash again); a plant object seen before (a sweep's runs
    share one): its index again.  TypeError for an unhashable field."""
    by_plant, by_id, by_value = memo
    known = by_plant.get(id(plant))
    if known is not None:
        return known
    fields = _compared(type(plant))
    if fields is None or getattr(plant, "model", "eq5") != "rigid_body":
        out = by_plant[id(plant)] = by_value.setdefault(_unseeded(plant), len(by_value))
        return out
    key: list[Any] = [type(plant)]
    for name, v in zip(fields[0], fields[1](plant)):
        if name in ("wind", "sensors"):
            sub = _compared(type(v), "seed")
            if sub is None:
                return _unseeded(plant)
            key.append((type(v), sub[1](v)))
            continue
        i = by_id.get(id(v))
        if i is None:
            i = by_id[id(v)] = by_value.setdefault(v, len(by_value))
        key.append(i)
    out = by_plant[id(plant)] = by_value.setdefault(tuple(key), len(by_value))
    return out


def _pack_runs(plant: PlantSetup, cp: ControllerParams, variations: Sequence[Variation | None], M: int,
               controller: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
               plants: Sequence[PlantSetup] | None = None, readable: bool = False,
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(P, I, Z0, WS), one row per variation, of runs of one plant and one controller: the controller's part
    (``controller``: :func:`_pack_controller` of ``cp``, made here if not given) completed with the plant
    as each variation makes it — :meth:`Variation.apply`'s numbers (mass and inertia scaled, Eq. 42
    amplitudes and offsets times the disturbance scale, initial offsets added), computed for every row
    at once with the same floating-point operations.  A rigid body (:func:`_pack_rigid`) also fills WS,
    its Dryden wind's random stream.  ``plants``: each row's own plant, ``plant`` but for the wind's and
    sensors' seeds (:func:`_unseeded`), which only the rigid body's packing reads.

    A rigid body's rows are packed by :func:`_pack_rigid_rows` (the numbers shared by the rows once, the
    rest for all rows at once), the same bytes as ``readable``: :func:`_pack_rigid` of each row's
    :meth:`Variation.apply` (the reference's own objects, one set per row; test_kernel holds the two
    to each other), which also takes any row the fast path does not vouch for."""
    if abs(plant.h - cp.h) > 1e-15:
        raise ValueError(f"plant step_size {plant.h} s differs from controller control_period {cp.h} s")
    n = len(variations)
    vs = [v or NOMINAL for v in variations]
    Pc, Ic, Zc = controller or _pack_controller(cp, M)
    P, I, Z = (np.repeat(a[None, :], n, axis=0) for a in (Pc, Ic, Zc))
    pp, dp = plant.params, plant.disturbance
    inertia = np.array([v.inertia_scale for v in vs], dtype=float).reshape(n, 3) * (pp.Ix, pp.Iy, pp.Iz)
    ix, iy, iz = inertia.T
    ix_inv, iy_inv, iz_inv = 1.0 / ix, 1.0 / iy, 1.0 / iz
    sc = dp.scale
    kd = sc * dp.k_drag
    gi3, gi4, gi5 = (ix_inv, iy_inv, iz_inv) if dp.attitude_as_torque else (1.0, 1.0, 1.0)
    P[:, M_INV] = 1.0 / (pp.m * np.array([v.mass_scale for v in vs], dtype=float))
    P[:, G], P[:, IX_INV], P[:, IY_INV], P[:, IZ_INV] = pp.g, ix_inv, iy_inv, iz_inv
    P[:, CYZ], P[:, CZX], P[:, CXY], P[:, JR] = iy - iz, iz - ix, ix - iy, pp.Jr
    P[:, KDRAG], P[:, KD3], P[:, KD4], P[:, KD5] = kd, kd * gi3, kd * gi4, kd * gi5
    f = np.array([v.disturbance_scale for v in vs], dtype=float)[:, None]
    P[:, FA:FA + 6] = sc * (np.asarray(dp.amplitude, dtype=float) * f)
    P[:, FF:FF + 6] = dp.frequency
    P[:, FP:FP + 6] = dp.phase
    P[:, FC:FC + 6] = sc * (np.asarray(dp.offset, dtype=float) * f)
    P[:, GI3], P[:, GI4], P[:, GI5] = gi3, gi4, gi5
    xframe = getattr(plant.mixer, "frame", "plus") == "x"
    P[:, PB], P[:, PD] = plant.mixer.b, plant.mixer.d
    P[:, PLB] = X_ARM * plant.mixer.l * plant.mixer.b if xframe else plant.mixer.l * plant.mixer.b
    I[:, I_PXFRAME] = xframe
    P[:, H] = plant.h
    I[:, I_DELAY] = [int(v.delay_steps) for v in vs]
    I[:, I_NOISY] = [v.has_noise for v in vs]
    Z[:, 0:12] = np.asarray(plant.initial_state, dtype=float) + np.array([v.initial_offset for v in vs],
                                                                         dtype=float).reshape(n, 12)
    WS = np.zeros((n, 8), dtype=np.uint64)
    if getattr(plant, "model", "eq5") == "rigid_body" and (
            readable or not _pack_rigid_rows(P, I, Z, WS, plant, vs, plants)):
        for r, v in enumerate(vs):
            _pack_rigid(P[r], I[r], Z[r], WS[r], v.apply(plant if plants is None else plants[r]))
    return P, I, Z, WS


def _pack_rigid(p: np.ndarray, i: np.ndarray, z: np.ndarray, ws: np.ndarray, plant: PlantSetup) -> None:
    """One rigid-body run's numbers (``plant``: as its variation made it) from the reference's own objects:
    ``plant.make_dynamics()`` is the :class:`sim_node.plant.rigid_body.RigidBodyDynamics` the reference loop
    steps (its inertia inverse, 1/tau, initial flat state and 12-vector; its wind, for Dryden with the
    filters' start and the random stream's state after drawing it: ``ws``, PCG64's (state, increment) as
    four uint64)."""
    from sim_node.plant.sensors import Sensors
    from sim_node.plant.wind import DrydenWind

    m64 = (1 << 64) - 1
    if plant.sensors.active:                       # rate 0 only (_plant_not_compiled)
        sensor = Sensors(plant.sensors, plant.h)
        i[I_SENS] = 1
        i[I_SD:I_SD + 4] = sensor.delays
        i[I_SL] = sensor_ring(plant)
        p[SN_NOISE:SN_NOISE + 4] = plant.sensors.noise
        p[SN_WALK:SN_WALK + 4] = sensor._walk
        bs = sensor._rng.bit_generator.state["state"]
        ws[4:8] = [bs["state"] >> 64, bs["state"] & m64, bs["inc"] >> 64, bs["inc"] & m64]
    dyn = plant.make_dynamics()
    body, rb = dyn.body, plant.rigid_body
    i[I_PLANT] = PLANT_RIGID
    i[I_AERO], i[I_GROUND] = bool(rb.aero), bool(rb.ground)
    dist = body._dist
    i[I_DIST] = dist is not None
    i[I_TORQUE] = dist is not None and bool(dist.params.attitude_as_torque)
    p[RB_M], p[RB_MINV], p[RB_G] = body._m, 1.0 / body._m, rb.g
    p[RB_I:RB_I + 9] = [v for row in body._inertia for v in row]
    p[RB_IINV:RB_IINV + 9] = [v for row in body._inv for v in row]
    p[RB_R:RB_R + 12] = [c for r in body._r for c in r]
    p[RB_DIR:RB_DIR + 4] = body._dir
    p[RB_KETA], p[RB_KM], p[RB_KH] = rb.k_eta, rb.k_m, rb.k_h
    p[RB_KD], p[RB_KZ], p[RB_KFLAP] = rb.k_d, rb.k_z, rb.k_flap
    p[RB_JR], p[RB_KUP], p[RB_KDOWN] = rb.rotor_inertia_kgm2, body._k_up, body._k_down
    p[RB_CDX], p[RB_CDY], p[RB_CDZ] = rb.c_dx, rb.c_dy, rb.c_dz
    p[RB_WMIN], p[RB_WMAX], p[RB_BETA] = rb.rotor_speed_min_rad_s, rb.rotor_speed_max_rad_s, rb.ground_friction_beta
    z[ZRB:ZRB + 17] = dyn.full
    z[0:12] = dyn.state
    wind = dyn.wind
    if wind is None:
        i[I_WIND] = WIND_NONE
    elif isinstance(wind, DrydenWind):
        i[I_WIND] = WIND_DRYDEN
        p[WD_MEAN:WD_MEAN + 3] = wind.mean
        p[WD_AU], p[WD_QU], p[WD_KU] = wind._au, wind._qu, wind._ku
        p[WD_V:WD_V + 9] = wind._vw[0]
        p[WD_W:WD_W + 9] = wind._vw[1]
        (ax, ay), (cx, cy) = wind._axes
        p[WD_AX:WD_AX + 4] = ax, ay, cx, cy
        z[ZWIND:ZWIND + 5] = wind._xu, *wind._xv, *wind._xw
        bg = wind._rng.bit_generator.state["state"]
        ws[0:4] = [bg["state"] >> 64, bg["state"] & m64, bg["inc"] >> 64, bg["inc"] & m64]
    else:                                          # constant: WindParams.make's velocity
        i[I_WIND] = WIND_CONSTANT
        p[WD_MEAN:WD_MEAN + 3] = wind(0.0, (0.0, 0.0, 0.0))


def _pack_rigid_rows(P: np.ndarray, I: np.ndarray, Z: np.ndarray, WS: np.ndarray, plant: PlantSetup,
                     vs: Sequence[Variation], plants: Sequence[PlantSetup] | None) -> bool:
    """:func:`_pack_rigid` of every row of one group at once, the same bytes (test_kernel holds them so),
    without building the reference's objects per row: what the rows share (the vehicle's constants, the
    wind's filter coefficients, the sensor's delays) from one set of them, built from ``plant``; what a
    variation changes (mass, inertia and its inverse, hover speed) for all rows at once with the very
    floating-point operations of :meth:`Variation.apply`, :class:`RigidBodyParams` and
    :func:`inertia_inverse`; per row only the initial state's trigonometry (the reference's own functions)
    and the seeded random streams (wind's and sensor's seeds: ``plants[r]``, else ``plant``'s).

    False, with nothing written, when a row needs the reference's objects to say what is wrong with it (a
    scaled inertia its check would refuse, a seed outside [0, 2**64)): the caller then packs the group the
    readable way, which raises the reference's error.  (A scale that is not finite and > 0 never gets
    here: :class:`Variation` refuses it when made.)"""
    from sim_node.plant.rigid_body import from_euler_state, to_euler_state
    from sim_node.plant.sensors import Sensors
    from sim_node.plant.wind import DrydenWind

    rb = plant.rigid_body
    n = len(vs)
    if rb is None or n == 0:
        return False
    # --- Variation.apply's mass and inertia (every row; a row with scales 1 keeps rb's: x * 1.0 == x) ---
    ms = np.array([v.mass_scale for v in vs], dtype=float)
    sc = np.array([v.inertia_scale for v in vs], dtype=float).reshape(n, 3)
    with np.errstate(all="ignore"):
        mass = float(rb.mass_kg) * ms
        rt = np.sqrt(sc)
        i0 = [[float(v) for v in row] for row in rb.inertia_kgm2]
        a = [[i0[i][j] * (rt[:, i] * rt[:, j]) for j in range(3)] for i in range(3)]
        # inertia_inverse: its checks, then the cofactors over the determinant, in its order of operations
        scale = np.max(np.abs(np.array([a[i][j] for i in range(3) for j in range(3)])), axis=0)
        d2 = a[0][0] * a[1][1] - a[0][1] * a[1][0]
        det = (a[0][0] * (a[1][1] * a[2][2] - a[1][2] * a[2][1])
               - a[0][1] * (a[1][0] * a[2][2] - a[1][2] * a[2][0])
               + a[0][2] * (a[1][0] * a[2][1] - a[1][1] * a[2][0]))
        floor = np.array([1e-12 * s ** 3 for s in scale.tolist()])
        ok = np.isfinite(mass) & (mass > 0.0) & (a[0][0] > 0.0) & (d2 > 0.0) & (det > 0.0) & (det > floor)
        for i in range(3):
            for j in range(3):
                ok &= np.isfinite(a[i][j])
                if j > i:
                    ok &= ~(np.abs(a[i][j] - a[j][i]) > 1e-12 * scale)
        inv = [[None] * 3 for _ in range(3)]
        for i in range(3):
            for j in range(3):
                r0, r1 = [k for k in range(3) if k != j]
                c0, c1 = [k for k in range(3) if k != i]
                cof = a[r0][c0] * a[r1][c1] - a[r0][c1] * a[r1][c0]
                inv[i][j] = float((-1) ** (i + j)) * cof / det
    if not bool(np.all(ok)):
        return False
    # --- the seeds the reference's objects read (int() as they take them): a Dryden wind's, a sensor's ---
    own = plants if plants is not None else [plant] * n
    try:
        wseeds = [int(p.wind.seed) for p in own] if plant.wind.type == "dryden" else []
        sseeds = [int(p.sensors.seed) for p in own] if plant.sensors.active else []
    except (TypeError, ValueError, AttributeError):
        return False
    if not all(0 <= s < 1 << 64 for s in wseeds + sseeds):
        return False
    # --- from here on every row packs (errors are the reference's, raised by its own objects) ---
    h = plant.h
    if plant.sensors.active:                       # rate 0 only (_plant_not_compiled)
        sensor = Sensors(plant.sensors, h)
        I[:, I_SENS] = 1
        I[:, I_SD:I_SD + 4] = sensor.delays
        I[:, I_SL] = sensor_ring(plant)
        P[:, SN_NOISE:SN_NOISE + 4] = plant.sensors.noise
        P[:, SN_WALK:SN_WALK + 4] = sensor._walk
        WS[:, 4:8] = _seeded_states(sseeds)        # Sensors' stream, nothing drawn yet
    wind = plant.wind.make(h)                      # make_dynamics: built before the body
    I[:, I_PLANT] = PLANT_RIGID
    I[:, I_AERO], I[:, I_GROUND] = bool(rb.aero), bool(rb.ground)
    dist = plant.disturbance is not None and plant.disturbance.scale != 0.0   # RigidBody._dist
    I[:, I_DIST] = dist
    I[:, I_TORQUE] = dist and bool(plant.disturbance.attitude_as_torque)
    P[:, RB_M], P[:, RB_MINV], P[:, RB_G] = mass, 1.0 / mass, rb.g
    for i in range(3):
        for j in range(3):
            P[:, RB_I + 3 * i + j] = a[i][j]
            P[:, RB_IINV + 3 * i + j] = inv[i][j]
    P[:, RB_R:RB_R + 12] = [float(c) for r in rb.rotors for c in r.position_m]
    P[:, RB_DIR:RB_DIR + 4] = [float(r.direction) for r in rb.rotors]
    P[:, RB_KETA], P[:, RB_KM], P[:, RB_KH] = rb.k_eta, rb.k_m, rb.k_h
    P[:, RB_KD], P[:, RB_KZ], P[:, RB_KFLAP] = rb.k_d, rb.k_z, rb.k_flap
    P[:, RB_JR], P[:, RB_KUP], P[:, RB_KDOWN] = rb.rotor_inertia_kgm2, 1.0 / rb.tau_m_up_s, 1.0 / rb.tau_m_down_s
    P[:, RB_CDX], P[:, RB_CDY], P[:, RB_CDZ] = rb.c_dx, rb.c_dy, rb.c_dz
    P[:, RB_WMIN], P[:, RB_WMAX], P[:, RB_BETA] = (rb.rotor_speed_min_rad_s, rb.rotor_speed_max_rad_s,
                                                   rb.ground_friction_beta)
    # RigidBodyDynamics: the flat state of the 12-vector at the hover speed sqrt(m g / (4 k_eta)) of each
    # row's mass, or the plant's initial rotor speeds; the 12-vector of that flat state (its yaw unwrapped
    # near its own: the same numbers when finite, else the reference's own call says what it says)
    given = any(plant.initial_rotor_speeds)
    hover = (np.sqrt(mass * rb.g / (len(rb.rotors) * rb.k_eta))).tolist()
    starts = Z[:, 0:12].tolist()                   # initial state + offset (Variation.apply's sums)
    fulls, states = [], []
    for r in range(n):
        om = tuple(plant.initial_rotor_speeds) if given else (hover[r],) * 4
        full = from_euler_state(starts[r], om)
        e = to_euler_state(full)
        if not math.isfinite(e[5]):
            e = to_euler_state(full, e[5])
        fulls.append(full)
        states.append(e)
    Z[:, ZRB:ZRB + 17] = fulls
    Z[:, 0:12] = states
    if wind is None:
        I[:, I_WIND] = WIND_NONE
    elif isinstance(wind, DrydenWind):
        I[:, I_WIND] = WIND_DRYDEN
        P[:, WD_MEAN:WD_MEAN + 3] = wind.mean
        P[:, WD_AU], P[:, WD_QU], P[:, WD_KU] = wind._au, wind._qu, wind._ku
        P[:, WD_V:WD_V + 9] = wind._vw[0]
        P[:, WD_W:WD_W + 9] = wind._vw[1]
        (ax, ay), (cx, cy) = wind._axes
        P[:, WD_AX:WD_AX + 4] = ax, ay, cx, cy
        # DrydenWind.__init__ per row: its stream, 5 normals for the filters' stationary start (one
        # Generator for all rows, set to each row's seeded state: numpy's draws, without 512 seedings)
        N = np.empty((n, 5))
        g = np.random.Generator(np.random.PCG64())
        bg = g.bit_generator
        m64 = (1 << 64) - 1
        after = []
        for r, (shi, slo, ihi, ilo) in enumerate(_seeded_states(wseeds).tolist()):
            bg.state = {"bit_generator": "PCG64", "state": {"state": (shi << 64) | slo, "inc": (ihi << 64) | ilo},
                        "has_uint32": 0, "uinteger": 0}
            N[r] = g.standard_normal(5)
            st = bg.state["state"]
            after.append((st["state"] >> 64, st["state"] & m64, st["inc"] >> 64, st["inc"] & m64))
        WS[:, 0:4] = np.array(after, dtype=np.uint64).reshape(n, 4)
        fv, fw = wind._vw
        Z[:, ZWIND] = wind._su * N[:, 0]
        Z[:, ZWIND + 1], Z[:, ZWIND + 2] = fv[5] * N[:, 1], fv[6] * N[:, 1] + fv[7] * N[:, 2]
        Z[:, ZWIND + 3], Z[:, ZWIND + 4] = fw[5] * N[:, 3], fw[6] * N[:, 3] + fw[7] * N[:, 4]
    else:                                          # constant: WindParams.make's velocity
        I[:, I_WIND] = WIND_CONSTANT
        P[:, WD_MEAN:WD_MEAN + 3] = wind(0.0, (0.0, 0.0, 0.0))
    return True


#: seed with the kernel's compiled PCG64 seeding when the kernel is loaded (tests turn it off to hold
#: numpy's path to the same bytes)
COMPILED_SEEDING = True


def _seeded_states(seeds: Sequence[int]) -> np.ndarray:
    """``np.random.PCG64(seed)``'s state of each seed (0 <= seed < 2**64), as :func:`seed_streams` keeps it:
    (state high, low, increment high, low) uint64.  The kernel's compiled seeding (numpy's SeedSequence
    and PCG64 seeding, held to numpy's by test_kernel) when the kernel is already loaded (the
    ahead-of-time build or numba's, as before a batch steps), else numpy's own, one seed at a time."""
    from sim_node.experiments.kernel.build import _STATE

    out = np.empty((len(seeds), 4), dtype=np.uint64)
    if COMPILED_SEEDING and (_STATE["aot"] or (_STATE["jit"] and _STATE["warm"])):
        from sim_node.experiments.kernel.engines import _fill

        _fill("seed_streams")(np.array(seeds, dtype=np.uint64), out)
        return out
    m64 = (1 << 64) - 1
    for r, s in enumerate(seeds):
        st = np.random.PCG64(s).state["state"]
        out[r] = [st["state"] >> 64, st["state"] & m64, st["inc"] >> 64, st["inc"] & m64]
    return out


def sensor_ring(plant: PlantSetup) -> int:
    """Slots of the odometry sensor's history ring a run of ``plant`` needs (its longest latency in steps
    + 1), 0 without the sensor."""
    s = getattr(plant, "sensors", None)
    if s is None or not s.active:
        return 0
    return max(s.latency_steps(plant.h)) + 1


def _plant_not_compiled(plant: PlantSetup | None) -> str | None:
    """What of ``plant`` the kernel has no step for (said once, the run takes the reference path), or None."""
    if plant is None:
        return None
    sensors = getattr(plant, "sensors", None)
    if sensors is not None and sensors.active and (sensors.rate or getattr(plant, "model", "eq5") != "rigid_body"):
        return "plant sensors (plant.sensors.*) at a rate of their own or on the Eq. 5 plant"
    if getattr(plant.mixer, "frame", "plus") not in ("plus", "x"):
        return f"plant mixer frame {plant.mixer.frame!r}"
    model = getattr(plant, "model", "eq5")
    if model not in ("eq5", "rigid_body"):
        return f"plant model {model!r}"
    if model == "rigid_body" and plant.wind.type not in ("none", "constant", "dryden"):
        return f"wind type {plant.wind.type!r}"
    return None





#: the reasons already said on stderr (once per process)
_TOLD: set[str] = set()


def _uncompiled(cases: Sequence[Case]) -> list[int]:
    """Indices of the cases the kernel cannot run (said once per reason): their law or trajectory has no
    compiled step (a law, a trajectory, a plant feature: :func:`_plant_not_compiled`), or their odometry
    noise seed is not one :func:`seed_streams` takes."""
    out = []
    seen: dict[int, str | None] = {}             # by id: a batch shares a few ControllerParams among many runs
    for r, c in enumerate(cases):
        what = seen[id(c.cparams)] if id(c.cparams) in seen else seen.setdefault(id(c.cparams),
                                                                                _not_compiled(c.cparams))
        if what is not None:
            out.append(r)
            if what not in _TOLD:
                _TOLD.add(what)
                print(f"quadsil: {what} has no compiled step: its headless runs take the "
                      "pure-Python reference path (sim_node.experiments.runner)", file=sys.stderr)
    slow = set(out)
    for r, c in enumerate(cases):
        what = _plant_not_compiled(c.plant) if r not in slow else None
        if what is not None:
            out.append(r)
            if what not in _TOLD:
                _TOLD.add(what)
                print(f"quadsil: {what} has no compiled step: its headless runs take the "
                      "pure-Python reference path (sim_node.experiments.runner)", file=sys.stderr)
    out.sort()
    wide = [r for r, c in enumerate(cases) if c.variation is not None and c.variation.has_noise
            and not 0 <= int(c.variation.noise_seed) < 2**64 and r not in out]
    if wide:                                 # seed_streams takes seeds of one or two uint32 words
        what = "odometry noise seed outside [0, 2**64)"
        if what not in _TOLD:
            _TOLD.add(what)
            print(f"quadsil: runs with an {what} take the pure-Python reference path "
                  "(sim_node.experiments.runner)", file=sys.stderr)
        out = sorted(out + wide)
    return out


def _acc_init(R: int) -> np.ndarray:
    A = np.zeros((R, NA))
    A[:, A_MAXA:A_MAXA + 6] = -np.inf
    A[:, A_LASTBAD:A_LASTBAD + 6] = -1.0
    A[:, A_FIRSTGOOD:A_FIRSTGOOD + 6] = -1.0
    A[:, A_PSIMAX] = -np.inf
    return A


def _metrics(a: np.ndarray, h: float, *, controller: str, profile: str, duration_s: float, diverged: bool,
             divergence: str | None) -> dict[str, Any]:
    """doc/equations.md §15 metrics dict of one run's accumulators (the layout of
    quad_rbf_ipid.metrics.compute_metrics)."""
    a = a.tolist()                      # Python floats: the same values, read ~40 times here
    n = int(a[A_COUNT])
    na = int(a[A_NAFTER])
    axes = {}
    for i, ax in enumerate(METRIC_AXES):
        lb, fg = int(a[A_LASTBAD + i]), int(a[A_FIRSTGOOD + i])
        if lb < 0:
            settling: float | None = 0.0
        elif lb == n - 1:
            settling = None
        else:
            settling = float((lb + 1) * h)
        axes[ax] = {
            "rmse": float(math.sqrt(a[A_SS + i] / n)) if n else None,
            "rmse_after_3s": float(math.sqrt(a[A_SSA + i] / na)) if na else None,
            "max_abs_after_3s": float(a[A_MAXA + i]) if na else None,
            "settling_time": settling,
            "first_reach": float(fg * h) if fg >= 0 else None,
        }
    psi_r = float(a[A_PSIREF]) if n else 1.0
    scale = abs(psi_r) if psi_r != 0.0 else 1.0
    out: dict[str, Any] = {
        "controller": controller, "profile": profile, "duration_s": float(duration_s), "steps": n, "axes": axes,
        "psi_overshoot_pct": float((a[A_PSIMAX] - psi_r) / scale * 100.0) if n else None,
        "diverged": bool(diverged),
    }
    if divergence:
        out["divergence"] = divergence
    if n:
        nc = int(a[A_NCHAT])
        out["control_effort"] = {nm: float(a[A_EFF + i] * h) for i, nm in enumerate(INPUTS)}
        out["chattering"] = {nm: (float(a[A_CHAT + i] / nc) if nc else None) for i, nm in enumerate(INPUTS)}
    return out


def _series(rec: np.ndarray, k_done: int, h: float, M: int,
            signals: Sequence[Signal] | None = None) -> dict[str, np.ndarray]:
    """One run's recorded columns in the layout of :class:`sim_node.experiments.runner.RunResult` series.

    ``signals``: the law's declared signals, recorded from :data:`R_LAW` on (a law other than the I-PID
    family, :func:`_recorded_signals`); None: the I-PID family's dH, eps, eps_f, rho and W."""
    rec = rec[:k_done]
    out = {"t": np.arange(k_done, dtype=float) * h}
    for name, width in REC_COLS:
        at = {"state": R_STATE, "ref": R_REF, "x_d": R_XD, "x_d_dot": R_XD1, "x_d_dd": R_XD2, "e": R_E,
              "e_dot": R_ED, "u": R_U, "u_raw": R_URAW, "rotor_speeds": R_W, "dH": R_DH, "eps": R_EPS,
              "eps_f": R_EPSF, "rho": R_RHO}[name]
        if signals is not None and at >= R_LAW:
            continue
        out[name] = np.ascontiguousarray(rec[:, at:at + width])
    if signals is None:
        out["W"] = np.ascontiguousarray(rec[:, R_WTS:R_WTS + 4 * M]).reshape(k_done, 4, M)
        return out
    at = R_LAW
    for sg in signals:
        block = np.ascontiguousarray(rec[:, at:at + sg.width])
        out[sg.name] = block.reshape(k_done, 4, sg.columns) if sg.columns else block
        at += sg.width
    return out



def _alloc(cases: Sequence[Case], n: int, record: bool, blocks: bool = False,
           readable: bool = False) -> dict[str, np.ndarray]:
    """Every array one :func:`simulate_many` call works on.

    Per run: parameters, loop state, metric accumulators, delay FIFO; the
    series only with ``record`` (a noisy run's noise lives in the kernel, a chunk
    at a time).  Shared: the Eq. 42 sines of each forcing group and the reference
    of each trajectory group for one call's span of samples (the whole run when
    nothing happens between blocks and that fits :data:`TABLE_BYTES`, else :data:`BLOCK`).
    ``blocks``: force block-wise stepping (a monitor).  ``readable``: pack rigid bodies from the
    reference's objects, one set per run (:func:`_pack_runs`; the same bytes, slower).
    """
    M = len(cases[0].cparams.rbf.centers)
    R = len(cases)
    controllers: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}    # by id: the cases hold them
    groups_of: dict[tuple[Any, int], list[int]] = {}             # runs of one plant (by value) and controller
    memo: tuple[dict[int, Any], dict[int, int], dict[Any, int]] = ({}, {}, {})
    for r, c in enumerate(cases):
        if id(c.cparams) not in controllers:
            controllers[id(c.cparams)] = _pack_controller(c.cparams, M)
        try:
            key: tuple[Any, int] = (_group_key(c.plant, memo), id(c.cparams))
            hash(key)
        except TypeError:                                          # a plant with unhashable fields: by identity
            key = (id(c.plant), id(c.cparams))
        groups_of.setdefault(key, []).append(r)
    P = np.empty((R, NP_FIXED + 5 * M))
    Iv = np.empty((R, NI), dtype=np.int64)
    nz = NZ_FIXED + 4 * M
    Z = np.zeros((R, nz + 13 * max(sensor_ring(c.plant) for c in cases)))
    WS = np.zeros((R, 8), dtype=np.uint64)
    for rows in groups_of.values():
        c0 = cases[rows[0]]
        P[rows], Iv[rows], Z[rows, :nz], WS[rows] = _pack_runs(c0.plant, c0.cparams, [cases[r].variation for r in rows],
                                                          M, controllers[id(c0.cparams)],
                                                          [cases[r].plant for r in rows], readable)
    T = np.zeros((R, NT), dtype=np.int64)
    T[:, T_ACTIVE] = 1
    if np.any(P[:, H] != P[0, H]):
        raise ValueError("all runs of one call need the same step size")
    # forcing groups: runs with the same Eq. 42 frequencies and phases share one table of sines
    groups: dict[tuple, int] = {}
    freq, phase = P[:, FF:FF + 6].tolist(), P[:, FP:FP + 6].tolist()
    Iv[:, I_FGROUP] = [groups.setdefault(tuple(f) + tuple(p), len(groups)) for f, p in zip(freq, phase)]
    FPH = np.array(list(groups), dtype=float).reshape(len(groups), 12)
    # trajectory groups: runs with the same reference share one table of it
    tgroups: dict[tuple, int] = {}
    kinds, shapes = Iv[:, I_TRAJ].tolist(), P[:, TR:TSS + 4].tolist()
    Iv[:, I_RGROUP] = [tgroups.setdefault((k,) + tuple(t), len(tgroups)) for k, t in zip(kinds, shapes)]
    TRAJ = np.array([k[0] for k in tgroups], dtype=np.int64)
    TP = np.array([k[1:] for k in tgroups], dtype=float).reshape(len(tgroups), 13)
    # one kernel call for the whole run, unless something happens between blocks or the tables are big
    whole = max(n, 1)
    table = whole * (len(groups) * 18 + len(tgroups) * 12) * 8
    step = BLOCK if (blocks or table > TABLE_BYTES) else whole
    return {
        "FPH": FPH,
        "SIN": np.empty((len(groups), min(step, whole), 18)),
        "REF": np.empty((len(tgroups), min(step, whole), 12)),
        "TRAJ": TRAJ,
        "TP": TP,
        "P": P,
        "I": Iv,
        "Z": Z,
        "HIST": np.zeros((R, int(Iv[:, I_DELAY].max()) + 1, 4)),
        "A": _acc_init(R),
        "T": T,
        "WS": WS,
        "REC": np.zeros((R, n if record else 0, NREC_FIXED + 4 * M)),
    }


def state_bytes(cases: Sequence[Case], *, steps: int, record: bool = False) -> int:
    """Bytes of the arrays :func:`simulate_many` allocates for ``cases`` (memory budget of a sweep chunk)."""
    cases = [c for c in cases if _not_compiled(c.cparams) is None]     # the others run on the reference path
    if not cases:
        return 0
    return int(sum(a.nbytes for a in _alloc(cases, int(steps), record).values()))

