# Profile `hummingbird_tuned`: the AscTec Hummingbird (config/hummingbird.yaml's plant, unchanged) with every law's gains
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
#   quadsil tune --profile hummingbird --space config/search_spaces_hummingbird.yaml \
#       --controller proposed,pid,adrc,px4_cascade --trials 400 --seed 0 --out /tmp/h25t/tune_hummingbird --quiet
# 400 trials per law (config/tuned.yaml's budget), Optuna TPE seed 0, objective rmse_sum with the paper's
# scales, the same stress constraints (light_delay2, heavy_delay2) for every law; search spaces:
# config/search_spaces.yaml with the size-dependent ranges (M_bar, the PID's force/torque gains) rescaled to
# this vehicle (config/search_spaces_hummingbird.yaml says how), everything else the paper file's.  ipid, ipid_rbf
# and robust_unfiltered (the ablations) use the proposed study's ipid.* / rbf.* / robust.*, as in tuned.yaml.
# The studies (that study.db) are not committed.  Below: what `quadsil tune` wrote.
#
# (tuned.yaml as written:) each controller with its own tuned values, so that
# `quadsil sim --compare --profile hummingbird_tuned` runs tuned proposed against tuned pid:
# ipid.* / rbf.* / robust.* from the best trial of the `proposed` study (they are used by the
# I-PID family only) and pid.* from the best trial of the `pid` study (used by variant pid only);
# the position loop and everything else are shared and equal (the base profile's). Plug-in laws' own parameters (adrc.*, px4_cascade.*) from the best trial of their studies (each used by that law only).
# Studies: /tmp/h25t/tune_hummingbird/study.db (proposed: proposed-rmse_sum, pid: pid-rmse_sum).
# Tuned with `quadsil tune` (sim_node/experiments/tuning.py): Optuna TPE, objective rmse_sum (sum over x y z phi theta psi of RMSE / scale; scales x 0.185, y 0.226, z 0.175, phi 0.01, theta 0.0142, psi 0.0713),
# base profile hummingbird, scenario 20 s, seed 0, search spaces config/search_spaces_hummingbird.yaml (a law it does not name: derived from its declared parameters); stress constraints: light_delay2, heavy_delay2.
# Keys marked 'tuned' differ from the base profile; everything else is the base profile's value.
#
# M_bar relative to the true mass/inertia of the plant (m, Ix, Iy, Iz): z 1.04, phi 0.199, theta 0.198, psi 0.515 (hummingbird: 0.8, 0.8, 0.8, 0.8)
# RBF centres per axis: +-z 0.0702, phi 4.81, theta 4.81, psi 2.68 (hummingbird: +-1 on every axis)
# RBF width b_w / centre half-span per axis: z 10.4, phi 0.0183, theta 0.0183, psi 0.00576 (hummingbird: 15; >> 1 means every Gaussian ~ 1, so the network integrates E^T P B, doc/equations.md §17)
# RBF gamma (adaptation) / sigma (leakage): z 2.33/0.153, phi 0.000492/0.351, theta 0.000492/0.351, psi 0.747/21 (hummingbird: 0.7/0.2)
# robust term kappa / threshold N: z 2.42e-05/0.00712, phi 0.00201/0.000288, theta 0.00201/0.000288, psi 0.00729/0.0936 (hummingbird: 0.01/0.1)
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
      kp: [4505.29, 695.428, 695.428, 1410.95]  # tuned; hummingbird: [8.0, 8.0, 8.0, 8.0]
      ki: [0.612946, 379.204, 379.204, 0.153806]  # tuned; hummingbird: [0.002, 0.002, 0.002, 0.002]
      kd: [387.538, 44.5964, 44.5964, 133.258]  # tuned; hummingbird: [1.6, 1.6, 1.6, 1.6]
      m_bar: [0.517746, 0.000727769, 0.000727769, 0.00361723]  # tuned; hummingbird: [0.4, 0.00292, 0.002944, 0.005624]
    rbf:
      centers: [-1.0, -0.5, 0.0, 0.5, 1.0]
      center_scale: [0.0701752, 4.80959, 4.80959, 2.68357]  # tuned; hummingbird: [1.0, 1.0, 1.0, 1.0]
      width: [0.727069, 0.088013, 0.088013, 0.0154523]  # tuned; hummingbird: [15.0, 15.0, 15.0, 15.0]
      w0: [0.1, 0.01, 0.1, 0.01, 0.1]
      gamma: [2.32545, 0.000492034, 0.000492034, 0.746538]  # tuned; hummingbird: [0.7, 0.7, 0.7, 0.7]
      sigma: [0.152786, 0.351411, 0.351411, 20.9813]  # tuned; hummingbird: [0.2, 0.2, 0.2, 0.2]
    robust:
      mu1: [0.0849316, 0.495614, 0.495614, 0.0461834]  # tuned; hummingbird: [0.5, 0.5, 0.5, 0.5]
      mu2: [0.315765, 0.00469829, 0.00469829, 0.0229615]  # tuned; hummingbird: [0.2, 0.2, 0.2, 0.2]
      kappa: [2.41882e-05, 0.00201248, 0.00201248, 0.00729122]  # tuned; hummingbird: [0.01, 0.01, 0.01, 0.01]
      beta: [0.0302261, 1.12577, 1.12577, 0.0242216]  # tuned; hummingbird: [0.001, 0.001, 0.001, 0.001]
      threshold: [0.00712332, 0.00028825, 0.00028825, 0.0935752]  # tuned; hummingbird: [0.1, 0.1, 0.1, 0.1]
      rho0: [0.0, 0.0, 0.0, 0.0]
    lyapunov:
      p12: 0.5
      p22: 28.5
    pid:
      kp: [11.7907, 18.7433, 18.7433, 3.73366]  # tuned; hummingbird: [8.0, 8.0, 8.0, 8.0]
      ki: [0.00262144, 0.00296274, 0.00296274, 0.00259946]  # tuned; hummingbird: [0.002, 0.002, 0.002, 0.002]
      kd: [1.53027, 1.25108, 1.25108, 0.895174]  # tuned; hummingbird: [1.6, 1.6, 1.6, 1.6]
    model:
      mass: 0.5
      m_bar: [0.4, 0.00292, 0.002944, 0.005624]
    mixer:
      b: 5.57e-06
      l: 0.17
      d: 1.36e-07
      frame: x
    saturation:
      u_z_min: 0.0
      u_z_max: 10.0
      torque_max: [1.0, 1.0, 0.2]
    physical_rotors: true
    w_max: 1500.0
    adrc:
      omega_c: [3.55876, 34.7855, 34.7855, 13.7305]  # tuned; hummingbird: [4.0, 12.0, 12.0, 8.0]
      omega_o: [267.473, 502.634, 502.634, 512.878]  # tuned; hummingbird: [40.0, 120.0, 120.0, 80.0]
      b0_scale: [1.12837, 0.691684, 0.691684, 1.06616]  # tuned; hummingbird: [1.0, 1.0, 1.0, 1.0]
      hover_init: true
    px4_cascade:
      angle_p: [20.0136, 20.0136, 9.38774]  # tuned; hummingbird: [6.5, 6.5, 2.8]
      rate_p: [352.608, 352.608, 49.1345]  # tuned; hummingbird: [30.0, 30.0, 15.0]
      rate_i: [24414.6, 24414.6, 1679.66]  # tuned; hummingbird: [40.0, 40.0, 10.0]
      rate_d: [0.430486, 0.430486, 0.525267]  # tuned; hummingbird: [0.2, 0.2, 0.0]
      rate_ff: [0.0, 0.0, 0.0]
      rate_int_lim: [5.0, 5.0, 5.0]
      z_p: 0.114302  # tuned; hummingbird: 1.0
      z_vel_p: 326.964  # tuned; hummingbird: 4.0
      z_vel_i: 277.403  # tuned; hummingbird: 2.0
      z_vel_d: 0.0
      z_int_lim: 5.0
      dterm_cutoff: 30.0
plant:
  ros__parameters:
    step_size: 0.001
    duration: 20.0
    model: rigid_body
    mass: 0.5
    inertia: [0.00365, 0.00368, 0.00703]
    inertia_products: [0.0, 0.0, 0.0]
    rotor_inertia: 0.0
    gravity: 9.81
    initial_state: [0.3, 0.2, 0.0, 0.05, 0.035, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    disturbance:
      scale: 0.0
    rigid_body:
      k_eta: 5.57e-06
      k_m: 1.36e-07
      rotor_positions: [0.12020815280060002, 0.12020815280060002, 0.0, 0.12020815280060002, -0.12020815280060002, 0.0, -0.12020815280060002, -0.12020815280060002, 0.0, -0.12020815280060002, 0.12020815280060002, 0.0]
      rotor_directions: [1.0, -1.0, 1.0, -1.0]
      tau_m_up: 0.005
      tau_m_down: 0.005
      rotor_speed_min: 0.0
      rotor_speed_max: 1500.0
      aero: true
      c_d: [0.005, 0.005, 0.01]
      k_d: 0.000119
      k_z: 0.000232
      k_h: 0.00339
      k_flap: 0.0
      ground: false
    wind:
      type: none
