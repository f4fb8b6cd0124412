# Profile `tuned`: each controller with its own tuned values, so that
# `quadsil sim --compare --profile tuned` runs tuned proposed against tuned pid:
# ipid.* / rbf.* / robust.* from the best trial of the `proposed` study (they are used by the
# I-PID family only) and pid.* from the best trial of the `pid` study (used by variant pid only);
# the position loop and everything else are shared and equal (the base profile's).
# Studies: runs/tune/study.db (proposed: proposed-rmse_sum, pid: pid-rmse_sum).
# adrc.* and px4_cascade.* (used by those laws only): best trials of `quadsil tune --controller adrc,px4_cascade
# --trials 400 --workers 1` (seed 0, same objective, constraints and search-space file; studies adrc-rmse_sum
# #363 score 3.406, px4_cascade-rmse_sum #284 score 3.119), run 2026-12-15 on the reference loop. Several sit
# at the top of their ranges (adrc omega_c phi/theta 99.4 of 100; px4 angle_p 98.5 of 100, rate_p 878 of 1000):
# as for the I-PID, whole-run RMSE rewards the fastest step response on the initial offsets.
# Tuned with `quadsil tune` (sim_node/experiments/tuning.py): Optuna TPE, objective rmse_sum (sum over x y z phi theta psi of RMSE / scale; scales x 0.185, y 0.226, z 0.175, phi 0.01, theta 0.0142, psi 0.0713),
# base profile paper, scenario 20 s, seed 0, search spaces config/search_spaces.yaml; stress constraints: light_delay2, heavy_delay2.
# Keys marked 'tuned' differ from the base profile; everything else is the base profile's value.
#
# What differs from the paper and why (see doc/equations.md §17; numbers from 400 trials per controller):
# * I-PID gains: far stiffer than Table 2 (attitude sqrt(kp) ~ 300 rad/s, psi ~ 93 rad/s, instead of
#   sqrt(8) = 2.8 rad/s). Whole-run RMSE on phi/theta/psi is decided in the first 0.1 s (the initial
#   attitude offset and the 1 rad yaw step): only the step-response speed counts there.
# * M_bar 0.13-0.31 x the true mass/inertia (paper profile 0.8 x): a TDE with a d-step actuation delay
#   is stable only for M_bar/M < 0.618 at d = 2; the stress constraints (2-step delay on a 0.7x / 1.3x
#   plant) push it well below that. It stays a model-free choice: one number per axis, not the model.
# * RBF: centres scaled to the error range (+-0.003 rad on phi/theta, +-0.004 rad on psi, +-0.012 m on
#   z instead of +-1). On phi/theta/psi the tuner made the network harmless (gamma ~ 0.008-0.17 with
#   strong leakage sigma 4.6-95): with these widths every Gaussian is ~1 anyway (the paper's problem).
#   On z (b_w/span 6.6, gamma 9.5, sigma 0.06) it acts as a leaky adaptive integral of E^T P B.
# * Robust term: on psi large kappa (1.3) and a tiny threshold N (0.0012) make it active (the paper's
#   N = 0.1 filtered it out on almost every step); elsewhere it stays small.
# M_bar relative to the true mass/inertia of the plant (m, Ix, Iy, Iz): z 0.132, phi 0.306, theta 0.306, psi 0.239 (paper: 0.8, 0.87, 0.87, 0.784)
# RBF centres per axis: +-z 0.0115, phi 0.00303, theta 0.00303, psi 0.00427 (paper: +-1 on every axis)
# RBF width b_w / centre half-span per axis: z 6.58, phi 1.17e+04, theta 1.17e+04, psi 7.77e+03 (paper: 15; >> 1 means every Gaussian ~ 1, so the network integrates E^T P B, doc/equations.md §17)
# RBF gamma (adaptation) / sigma (leakage): z 9.55/0.0576, phi 0.00764/4.64, theta 0.00764/4.64, psi 0.173/95.4 (paper: 0.7/0.2)
# robust term kappa / threshold N: z 0.0289/0.0973, phi 0.00606/0.0305, theta 0.00606/0.0305, psi 1.29/0.00119 (paper: 0.01/0.1)
controller:
  ros__parameters:
    variant: proposed
    memory: total
    tde_feedback: auto
    accel_estimate: velocity_difference
    control_period: 0.001
    trajectory:
      type: spiral
      radius: 1.0
      omega: 1.0
      decay: 0.5
      climb_rate: 0.1
      psi: 1.0
      center: [0.0, 0.0, 0.0]
    position_loop:
      kp: 9.0
      kd: 6.0
      min_thrust_ratio: 0.2
    gravity: 9.81
    ipid:
      kp: [52.4559, 94164.5, 94164.5, 8656.88]  # tuned; paper: [8.0, 8.0, 8.0, 8.0]
      ki: [0.0112598, 91.9748, 91.9748, 4.11843]  # tuned; paper: [0.002, 0.002, 0.002, 0.002]
      kd: [96.8447, 544.094, 544.094, 116.404]  # tuned; paper: [1.6, 1.6, 1.6, 1.6]
      m_bar: [0.0658191, 0.000704009, 0.000704009, 0.00122038]  # tuned; paper: [0.4, 0.002, 0.002, 0.004]
    rbf:
      centers: [-1.0, -0.5, 0.0, 0.5, 1.0]
      center_scale: [0.0115389, 0.00303431, 0.00303431, 0.00427346]  # tuned; paper: [1.0, 1.0, 1.0, 1.0]
      width: [0.075966, 35.5983, 35.5983, 33.1881]  # tuned; paper: [15.0, 15.0, 15.0, 15.0]
      w0: [0.1, 0.01, 0.1, 0.01, 0.1]
      gamma: [9.54521, 0.00763982, 0.00763982, 0.173117]  # tuned; paper: [0.7, 0.7, 0.7, 0.7]
      sigma: [0.0576493, 4.63591, 4.63591, 95.3963]  # tuned; paper: [0.2, 0.2, 0.2, 0.2]
    robust:
      mu1: [3.74539, 0.0591452, 0.0591452, 10.491]  # tuned; paper: [0.5, 0.5, 0.5, 0.5]
      mu2: [0.82906, 0.00228036, 0.00228036, 0.0022443]  # tuned; paper: [0.2, 0.2, 0.2, 0.2]
      kappa: [0.0289285, 0.00606241, 0.00606241, 1.29393]  # tuned; paper: [0.01, 0.01, 0.01, 0.01]
      beta: [0.039137, 3.71497, 3.71497, 1.50022]  # tuned; paper: [0.001, 0.001, 0.001, 0.001]
      threshold: [0.0973444, 0.0304716, 0.0304716, 0.00118523]  # tuned; paper: [0.1, 0.1, 0.1, 0.1]
      rho0: [0.0, 0.0, 0.0, 0.0]
    lyapunov:
      p12: 0.5
      p22: 28.5
    pid:
      kp: [2330.05, 216.122, 216.122, 64.981]  # tuned; paper: [8.0, 8.0, 8.0, 8.0]
      ki: [33300.2, 121.548, 121.548, 12.8557]  # tuned; paper: [0.002, 0.002, 0.002, 0.002]
      kd: [22.0158, 1.09568, 1.09568, 0.96031]  # tuned; paper: [1.6, 1.6, 1.6, 1.6]
    model:
      mass: 0.5
    mixer:
      b: 0.00018
      l: 0.17
      d: 4.32e-06
    saturation:
      u_z_min: 0.0
      u_z_max: 10.0
      torque_max: [10.0, 10.0, 10.0]
    physical_rotors: false
    w_max: 0.0
    adrc:
      omega_c: [5.72612, 99.3612, 99.3612, 57.5744]  # tuned; paper: [4.0, 12.0, 12.0, 8.0]
      omega_o: [127.87, 101.725, 101.725, 302.296]  # tuned; paper: [40.0, 120.0, 120.0, 80.0]
      b0_scale: [0.77839, 0.684548, 0.684548, 1.6995]  # tuned; paper: [1.0, 1.0, 1.0, 1.0]
      hover_init: true
    px4_cascade:
      angle_p: [98.4526, 98.4526, 93.1884]  # tuned; paper: [6.5, 6.5, 2.8]
      rate_p: [878.049, 878.049, 670.128]  # tuned; paper: [30.0, 30.0, 15.0]
      rate_i: [10044.5, 10044.5, 12.524]  # tuned; paper: [40.0, 40.0, 10.0]
      rate_d: [1.13299, 1.13299, 1.66926]  # tuned; paper: [0.2, 0.2, 0.0]
      rate_ff: [0.0, 0.0, 0.0]
      rate_int_lim: [5.0, 5.0, 5.0]
      z_p: 1.4424  # tuned; paper: 1.0
      z_vel_p: 711.393  # tuned; paper: 4.0
      z_vel_i: 0.00191013  # tuned; paper: 2.0
      z_vel_d: 0.0
      z_int_lim: 5.0
      dterm_cutoff: 30.0
plant:
  ros__parameters:
    step_size: 0.001
    duration: 20.0
    mass: 0.5
    inertia: [0.0023, 0.0023, 0.0051]
    rotor_inertia: 6.5e-05
    gravity: 9.81
    mixer:
      b: 0.00018
      l: 0.17
      d: 4.32e-06
    initial_state: [0.3, 0.2, 0.0, 0.05, 0.035, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    disturbance:
      scale: 1.0
      k_drag: 0.9
      amplitude: [2.0, 4.0, 3.0, 3.0, 3.0, 3.0]
      frequency: [1.5, 2.0, 3.0, 2.0, 3.0, 1.5]
      phase: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
      offset: [0.8, 0.7, 1.5, 0.9, 0.7, 0.8]
      attitude_as_torque: false
