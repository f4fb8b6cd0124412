"""PX4-style cascaded attitude and altitude control: the baseline drone engineers fly.

Source: PX4 User Guide, "Controller Diagrams", section "Multicopter Control
Architecture" (docs.px4.io/main/en/flight_stack/controller_diagrams.html):
the attitude controller is a P loop on the angle error giving a body-rate
setpoint; the rate controller is a "K-PID" (PID on the rate error, derivative
on the measured rate only, integrator limited) plus a feed-forward of the
rate setpoint; the position controller on z is P on position → PID on
velocity → thrust, with the hover thrust as feed-forward (parameters
``MC_ROLL_P``, ``MC_ROLLRATE_P/I/D/FF``, ``MC_RR_INT_LIM``,
``MPC_Z_P``, ``MPC_Z_VEL_P_ACC/I_ACC/D_ACC``, ``MPC_THR_HOVER``).

Here, per attitude axis a in (phi, theta, psi) (Euler angles and their rates:
the small-angle, decoupled reading of PX4's quaternion/body-rate loops; the
rig's outer position loop gives phi_d, theta_d and their derivatives)::

    r_sp  = K_angle (a_d - a) + a_d_dot                        (angle P + rate feed-forward)
    e_r   = r_sp - a_dot
    U_a   = M_bar [K_P e_r + K_I ∫e_r - K_D d(a_dot)/dt + K_FF r_sp + a_d_dd]

and on z::

    v_sp  = K_z (z_r - z) + z_r_dot                            (MPC_Z_P + velocity feed-forward)
    e_v   = v_sp - z_dot
    a_sp  = K_P,v e_v + K_I,v ∫e_v - K_D,v d(z_dot)/dt + z_r_dd
    U_z   = m (g + a_sp) / (cos phi cos theta)                 (hover thrust m g as feed-forward)

PX4's rate gains act on normalised actuator outputs; here they are
acceleration-level (1/s, 1/s², s) and scaled by the same nominal input gain
the I-PID uses in the paper profile (``model.m_bar``), and the hover thrust uses the same nominal
mass as the PID baseline (``model.mass``): PX4's tuning numbers do not carry
over, its structure does.  Discretisation (period h, dt = ``samples`` h):
rectangle integral with the current sample (as the built-in PID), clamped
to ±``int_lim``; the derivative of the measured rate is a backward difference
low-passed by a first-order filter of cut-off ``dterm_cutoff`` (PX4's
``IMU_DGYRO_CUTOFF``; 0: unfiltered), 0 at k = 0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

from quad_rbf_ipid.laws.interface import Law, Rig, Signal, param

Vec3 = tuple[float, float, float]
_ATT = "per attitude axis (phi, theta, psi)"


@dataclass(frozen=True)
class PX4CascadeParams:
    """Gains of the two cascades (acceleration-level; PX4 parameter names in the descriptions)."""

    angle_p: Vec3 = param((6.5, 6.5, 2.8), f"angle P (MC_ROLL_P/PITCH_P/YAW_P), {_ATT}", unit="1/s", lo=0.0, hi=1e4)
    rate_p: Vec3 = param((30.0, 30.0, 15.0), f"rate P (MC_*RATE_P), {_ATT}", unit="1/s", lo=0.0, hi=1e5)
    rate_i: Vec3 = param((40.0, 40.0, 10.0), f"rate I (MC_*RATE_I), {_ATT}", unit="1/s²", lo=0.0, hi=1e6)
    rate_d: Vec3 = param((0.2, 0.2, 0.0), f"rate D on the measured rate (MC_*RATE_D), {_ATT}", unit="-",
                         lo=0.0, hi=1e3)
    rate_ff: Vec3 = param((0.0, 0.0, 0.0), f"rate-setpoint feed-forward (MC_*RATE_FF), {_ATT}", unit="1/s",
                          lo=0.0, hi=1e4)
    rate_int_lim: Vec3 = param((5.0, 5.0, 5.0), f"integrator limit |K_I ∫e_r| (MC_RR_INT_LIM), {_ATT}",
                               unit="rad/s²", lo=0.0, hi=1e6)
    z_p: float = param(1.0, "altitude P: velocity setpoint per metre (MPC_Z_P)", unit="1/s", lo=0.0, hi=1e4)
    z_vel_p: float = param(4.0, "vertical velocity P (MPC_Z_VEL_P_ACC)", unit="1/s", lo=0.0, hi=1e4)
    z_vel_i: float = param(2.0, "vertical velocity I (MPC_Z_VEL_I_ACC)", unit="1/s²", lo=0.0, hi=1e5)
    z_vel_d: float = param(0.0, "vertical velocity D on the measured velocity (MPC_Z_VEL_D_ACC)", unit="s",
                           lo=0.0, hi=1e3)
    z_int_lim: float = param(5.0, "integrator limit |K_I ∫e_v|", unit="m/s²", lo=0.0, hi=1e6)
    dterm_cutoff: float = param(30.0, "low-pass cut-off of the D terms (IMU_DGYRO_CUTOFF; 0: none)", unit="Hz",
                                lo=0.0, hi=1e4)


class PX4Cascade(Law):
    """Angle P → rate PID + feed-forward on phi, theta, psi; altitude P → velocity PID + hover thrust on z."""

    name = "px4_cascade"
    description = "PX4-style cascade: angle P -> rate PID + FF; altitude P -> velocity PID + hover thrust"
    Params = PX4CascadeParams
    KERNEL_STEP = "px4_cascade"     # the compiled kernel's _px4_step performs this step's operations
    SIGNALS = (
        Signal("rate_sp", "m/s (z), rad/s (attitude)", "velocity setpoint on z, Euler-rate setpoint on attitude"),
        Signal("integral", "m/s² (z), rad/s² (attitude)", "integrator output K_I ∫e (after the limit)"),
    )

    def __init__(self, params: PX4CascadeParams, rig: Rig) -> None:
        self.configure(params, rig)
        self.reset()

    def configure(self, params: PX4CascadeParams, rig: Rig) -> None:
        self.params, self.rig = params, rig
        p = params
        self.h = rig.h
        self.kang = (p.z_p,) + p.angle_p
        self.kp = (p.z_vel_p,) + p.rate_p
        self.ki = (p.z_vel_i,) + p.rate_i
        self.kd = (p.z_vel_d,) + p.rate_d
        self.kff = (0.0,) + p.rate_ff
        self.ilim = (p.z_int_lim,) + p.rate_int_lim
        self.gain = (rig.mass,) + tuple(rig.m_bar[1:])
        self.g = rig.gravity
        self.tau = 1.0 / (2.0 * math.pi * p.dterm_cutoff) if p.dterm_cutoff > 0.0 else 0.0

    def reset(self) -> None:
        self.k = 0
        self._acc = [0.0] * 4          # ∫ e dt per axis
        self._rate1 = [0.0] * 4        # measured rate at the previous sample
        self._drate = [0.0] * 4        # filtered derivative of the measured rate
        self.rate_sp = [0.0] * 4
        self.integral = [0.0] * 4

    def step(self, t: float, state: Sequence[float], x_d: Sequence[float], x_d_dot: Sequence[float],
             x_d_dd: Sequence[float], e: Sequence[float], e_dot: Sequence[float], u_prev: Sequence[float],
             samples: int) -> list[float]:
        dt = self.h * samples
        rate = (state[8], state[9], state[10], state[11])
        a = dt / (dt + self.tau)
        out = [0.0] * 4
        for i in range(4):
            r_sp = self.kang[i] * e[i] + x_d_dot[i]
            er = r_sp - rate[i]
            ki = self.ki[i]
            if ki > 0.0:
                lim = self.ilim[i] / ki
                self._acc[i] = min(max(self._acc[i] + er * dt, -lim), lim)
            integ = ki * self._acc[i]
            if self.k > 0:
                self._drate[i] += a * ((rate[i] - self._rate1[i]) / dt - self._drate[i])
            self._rate1[i] = rate[i]
            acc = self.kp[i] * er + integ - self.kd[i] * self._drate[i] + self.kff[i] * r_sp + x_d_dd[i]
            self.rate_sp[i], self.integral[i] = r_sp, integ
            out[i] = self.gain[i] * acc
        c = math.cos(state[3]) * math.cos(state[4])
        out[0] = (self.gain[0] * self.g + out[0]) / c
        self.k += 1
        return out
