# Profile `crazyflie_tuned`: the Bitcraze Crazyflie 2.x (config/crazyflie.yaml's plant, unchanged) with every law's gains
# tuned for it, as config/tuned.yaml is for the paper's vehicle (doc/vehicles.md, "Tuned profiles").
#
# What the controller knows (controller section): its nominal model only -- model.mass (the vehicle's
# mass: PID hover feed-forward), model.m_bar (the plug-in laws' nominal input gain: ADRC b0, PX4 torque scale,
# 0.8 x the vehicle's mass and principal inertia, not tuned), the I-PID's M_bar (tuned: a model-free choice
# searched over 0.1x .. 1.2x the vehicle's size), the mixer of this x frame (mixer.b = k_eta, mixer.d = k_m,
# mixer.l = arm, frame: x) and the motor limit w_max.  What only the plant has (plant section): the full
# inertia, the motor lag tau_m, every aerodynamic coefficient, the rotor speed limits' effect on the dynamics.
#
# How it was made (the same budget for every law, 2026-12-23, compiled kernel):
#   quadsil tune --profile crazyflie --space config/search_spaces_crazyflie.yaml \
#       --controller proposed,pid,adrc,px4_cascade --trials 400 --seed 0 --out /tmp/h25t/tune_crazyflie --quiet
# 400 trials per law (config/tuned.yaml's budget), Optuna TPE seed 0, objective rmse_sum with the paper's
# scales, the same stress constraints (light_delay2, heavy_delay2) for every law; search spaces:
# config/search_spaces.yaml with the size-dependent ranges (M_bar, the PID's force/torque gains) rescaled to
# this vehicle (config/search_spaces_crazyflie.yaml says how), everything else the paper file's.  ipid, ipid_rbf
# and robust_unfiltered (the ablations) use the proposed study's ipid.* / rbf.* / robust.*, as in tuned.yaml.
# The studies (that study.db) are not committed.  Below: what `quadsil tune` wrote.
#
# (tuned.yaml as written:) each controller with its own tuned values, so that
# `quadsil sim --compare --profile crazyflie_tuned` runs tuned proposed against tuned pid:
# ipid.* / rbf.* / robust.* from the best trial of the `proposed` study (they are used by the
# I-PID family only) and pid.* from the best trial of the `pid` study (used by variant pid only);
# the position loop and everything else are shared and equal (the base profile's). Plug-in laws' own parameters (adrc.*, px4_cascade.*) from the best trial of their studies (each used by that law only).
# Studies: /tmp/h25t/tune_crazyflie/study.db (proposed: proposed-rmse_sum, pid: pid-rmse_sum).
# Tuned with `quadsil tune` (sim_node/experiments/tuning.py): Optuna TPE, objective rmse_sum (sum over x y z phi theta psi of RMSE / scale; scales x 0.185, y 0.226, z 0.175, phi 0.01, theta 0.0142, psi 0.0713),
# base profile crazyflie, scenario 20 s, seed 0, search spaces config/search_spaces_crazyflie.yaml (a law it does not name: derived from its declared parameters); stress constraints: light_delay2, heavy_delay2.
# Keys marked 'tuned' differ from the base profile; everything else is the base profile's value.
#
# M_bar relative to the true mass/inertia of the plant (m, Ix, Iy, Iz): z 0.178, phi 0.726, theta 0.726, psi 0.83 (crazyflie: 0.8, 0.8, 0.8, 0.8)
# RBF centres per axis: +-z 0.0313, phi 2.53, theta 2.53, psi 0.00112 (crazyflie: +-1 on every axis)
# RBF width b_w / centre half-span per axis: z 703, phi 1.03, theta 1.03, psi 20.6 (crazyflie: 15; >> 1 means every Gaussian ~ 1, so the network integrates E^T P B, doc/equations.md §17)
# RBF gamma (adaptation) / sigma (leakage): z 0.00936/7.09, phi 0.101/0.00473, theta 0.101/0.00473, psi 1.95/0.0696 (crazyflie: 0.7/0.2)
# robust term kappa / threshold N: z 0.00467/0.0042, phi 1.27/1.22, theta 1.27/1.22, psi 0.274/0.397 (crazyflie: 0.01/0.1)
controller:
  ros__parameters:
    variant: proposed
    memory: total
    accel_estimate: velocity_difference
    tde_feedback: auto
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
      kp: [33.8324, 124.401, 124.401, 3882.96]  # tuned; crazyflie: [8.0, 8.0, 8.0, 8.0]
      ki: [0.0197844, 0.00309664, 0.00309664, 0.257621]  # tuned; crazyflie: [0.002, 0.002, 0.002, 0.002]
      kd: [1.98422, 1.72245, 1.72245, 612.777]  # tuned; crazyflie: [1.6, 1.6, 1.6, 1.6]
      m_bar: [0.00534289, 1.03801e-05, 1.03801e-05, 2.39901e-05]  # tuned; crazyflie: [0.024, 1.144e-05, 1.144e-05, 2.312e-05]
    rbf:
      centers: [-1.0, -0.5, 0.0, 0.5, 1.0]
      center_scale: [0.0312917, 2.53311, 2.53311, 0.00111886]  # tuned; crazyflie: [1.0, 1.0, 1.0, 1.0]
      width: [22.0108, 2.60405, 2.60405, 0.0230366]  # tuned; crazyflie: [15.0, 15.0, 15.0, 15.0]
      w0: [0.1, 0.01, 0.1, 0.01, 0.1]
      gamma: [0.00936321, 0.101086, 0.101086, 1.95416]  # tuned; crazyflie: [0.7, 0.7, 0.7, 0.7]
      sigma: [7.08546, 0.0047316, 0.0047316, 0.0696386]  # tuned; crazyflie: [0.2, 0.2, 0.2, 0.2]
    robust:
      mu1: [5.52376, 0.353467, 0.353467, 5.37277]  # tuned; crazyflie: [0.5, 0.5, 0.5, 0.5]
      mu2: [0.0010446, 0.00217814, 0.00217814, 0.0101394]  # tuned; crazyflie: [0.2, 0.2, 0.2, 0.2]
      kappa: [0.0046676, 1.26533, 1.26533, 0.273706]  # tuned; crazyflie: [0.01, 0.01, 0.01, 0.01]
      beta: [4.54643, 0.001068, 0.001068, 0.000353597]  # tuned; crazyflie: [0.001, 0.001, 0.001, 0.001]
      threshold: [0.00419977, 1.21728, 1.21728, 0.396829]  # tuned; crazyflie: [0.1, 0.1, 0.1, 0.1]
      rho0: [0.0, 0.0, 0.0, 0.0]
    lyapunov:
      p12: 0.5
      p22: 28.5
    pid:
      kp: [30.7755, 0.0156958, 0.0156958, 0.0967738]  # tuned; crazyflie: [8.0, 8.0, 8.0, 8.0]
      ki: [0.00148122, 0.000133059, 0.000133059, 0.000391219]  # tuned; crazyflie: [0.002, 0.002, 0.002, 0.002]
      kd: [4.83797, 0.00359522, 0.00359522, 0.0221579]  # tuned; crazyflie: [1.6, 1.6, 1.6, 1.6]
    model:
      mass: 0.03
      m_bar: [0.024, 1.144e-05, 1.144e-05, 2.312e-05]
    mixer:
      b: 2.3e-08
      l: 0.043
      d: 7.8e-10
      frame: x
    saturation:
      u_z_min: 0.0
      u_z_max: 0.5
      torque_max: [0.01, 0.01, 0.002]
    physical_rotors: true
    w_max: 2500.0
    adrc:
      omega_c: [3.91703, 2.59132, 2.59132, 5.07801]  # tuned; crazyflie: [4.0, 12.0, 12.0, 8.0]
      omega_o: [43.602, 326.078, 326.078, 508.951]  # tuned; crazyflie: [40.0, 120.0, 120.0, 80.0]
      b0_scale: [1.25547, 3.68436, 3.68436, 3.07713]  # tuned; crazyflie: [1.0, 1.0, 1.0, 1.0]
      hover_init: true
    px4_cascade:
      angle_p: [20.1424, 20.1424, 6.86829]  # tuned; crazyflie: [6.5, 6.5, 2.8]
      rate_p: [186.765, 186.765, 117.976]  # tuned; crazyflie: [30.0, 30.0, 15.0]
      rate_i: [20173.7, 20173.7, 5807.81]  # tuned; crazyflie: [40.0, 40.0, 10.0]
      rate_d: [2.82875, 2.82875, 3.69504]  # tuned; crazyflie: [0.2, 0.2, 0.0]
      rate_ff: [0.0, 0.0, 0.0]
      rate_int_lim: [5.0, 5.0, 5.0]
      z_p: 3.70406  # tuned; crazyflie: 1.0
      z_vel_p: 1.67652  # tuned; crazyflie: 4.0
      z_vel_i: 0.695081  # tuned; crazyflie: 2.0
      z_vel_d: 0.0
      z_int_lim: 5.0
      dterm_cutoff: 30.0
plant:
  ros__parameters:
    step_size: 0.001
    duration: 20.0
    model: rigid_body
    mass: 0.03
    inertia: [1.43e-05, 1.43e-05, 2.89e-05]
    inertia_products: [0.0, 0.0, 0.0]
    rotor_inertia: 0.0
    gravity: 9.81
    initial_state: [0.3, 0.2, 0.0, 0.05, 0.035, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    disturbance:
      scale: 0.0
    rigid_body:
      k_eta: 2.3e-08
      k_m: 7.8e-10
      rotor_positions: [0.030405591590739998, 0.030405591590739998, 0.0, 0.030405591590739998, -0.030405591590739998, 0.0, -0.030405591590739998, -0.030405591590739998, 0.0, -0.030405591590739998, 0.030405591590739998, 0.0]
      rotor_directions: [1.0, -1.0, 1.0, -1.0]
      tau_m_up: 0.072
      tau_m_down: 0.072
      rotor_speed_min: 0.0
      rotor_speed_max: 2500.0
      aero: true
      c_d: [0.0, 0.0, 0.0]
      k_d: 1.02506e-06
      k_z: 7.553e-07
      k_h: 0.0
      k_flap: 0.0
      ground: false
    wind:
      type: none
