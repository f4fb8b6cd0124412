# Profile `tuned_robust`: the proposed controller, the PID baseline and the two peer baselines (adrc,
# px4_cascade), each tuned on robustness instead of on the nominal run. `quadsil sim --compare
# proposed,pid,adrc,px4_cascade --profile tuned_robust` runs them against each other; ipid.*/rbf.*/robust.*
# come from the best `proposed` trial (I-PID family only), pid.* from the best `pid` trial (variant pid
# only), adrc.* and px4_cascade.* from the best trial of their own studies (each used by that law only);
# everything else is the paper profile's.
# Made with (2026-12-15, engine kernel for all four laws, one thread: NUMBA_NUM_THREADS=1; 1200 trials in
# 3 min 14 s wall: proposed 68 s, pid 38 s, adrc 43 s, px4_cascade 41 s):
#   quadsil tune --controller proposed,pid,adrc,px4_cascade --trials 300 --robust 16 --profile paper --seed 0 --workers 1
# Objective of a trial: the mean over 16 varied runs of sum_axes RMSE/scale (a diverged run counts
# 100). The runs are the sweep's variations (mass/inertia +-30 %, disturbance 0-2x, odometry noise,
# 0/1/2-step delay, initial offsets), drawn per trial index (robust seed 1): trial t of every
# controller sees the same 16 draws. Same budget (300 trials), sampler, constraints for all four.
# Best trial: proposed #131 score 2.910, pid #234 score 2.868, adrc #131 score 3.698, px4_cascade #159
# score 3.148 (trial 0, the paper profile's own values: proposed 1000, pid 24.1, adrc 33.2, px4_cascade 42.3).
# proposed and pid came out identical to the earlier two-law run (--controller proposed,pid: same trials,
# scores and values): the tuner is deterministic and each law's study depends only on its own trials.
# Measured with this file:
#   nominal 20 s paper scenario, whole-run RMSE   x       y       z         phi     theta   psi
#     proposed                                   0.1910  0.2544  2.59e-05  0.0043  0.0060  0.0320
#     pid                                        0.1872  0.2472  0.0266    0.0028  0.0042  0.0340
#     adrc                                       0.1935  0.2590  0.0273    0.0043  0.0063  0.0649
#     px4_cascade                                0.1908  0.2546  0.0051    0.0033  0.0050  0.0396
#   held-out sweep, seed 777 (never used in tuning), 1000 runs x 20 s per controller (4000 runs in 26 s,
#   one thread): `quadsil sweep --profile tuned_robust --runs 1000 --seed 777
#   --controllers proposed,pid,adrc,px4_cascade`, RMSE of the runs that did not diverge
#     proposed     failures 19/1000 (1.9 %)  median 0.1868  0.2493  0.0034    0.0044  0.0063  0.0333
#                                            p95    0.4808  0.5820  0.0067    0.0072  0.0096  0.0385
#     pid          failures 0/1000 (0.0 %)   median 0.1852  0.2455  0.0356    0.0030  0.0044  0.0347
#                                            p95    0.4906  0.5578  0.0671    0.0050  0.0066  0.0399
#     adrc         failures 92/1000 (9.2 %)  median 0.1744  0.2334  0.0326    0.0051  0.0073  0.0654
#                                            p95    0.4256  0.5203  0.0568    0.0089  0.0145  0.0738
#     px4_cascade  failures 1/1000 (0.1 %)   median 0.1895  0.2543  0.0072    0.0044  0.0064  0.0397
#                                            p95    0.5053  0.6017  0.0113    0.0098  0.0161  0.0438
#   same sweep of profile `tuned` (tuned on the nominal run): failures proposed 15/1000 (1.5 %), pid
#   921/1000 (92.1 %), adrc 63/1000 (6.3 %), px4_cascade 0/1000 (0.0 %). Tuned on the conditions it is
#   judged on, the PID baseline no longer fails; the proposed controller keeps a small failure rate and
#   wins z and psi (nominal: whole run and after 3 s), PID x/y/phi/theta whole-run, px4_cascade
#   phi/theta after 3 s; px4_cascade is the robust peer (1 failure, second on z in the sweep).
#   adrc fails more than with its nominal tuning: all 92 failures are draws with
#   the Eq. 42 disturbance scaled 1.79-2.0x (theta leaves pi/2 within 0.5-13 s), and its best trial
#   #131 (proposed's too) has the easiest draws of the 300 (largest disturbance scale 1.45x; 87 % of
#   the trials see one above 1.79x): with 16 draws per trial, the best of 300 trials is partly picked
#   by its draws.
# Studies: runs/tune-robust/study.db (proposed: proposed-rmse_sum-robust16, pid: pid-rmse_sum-robust16,
# adrc: adrc-rmse_sum-robust16, px4_cascade: px4_cascade-rmse_sum-robust16).
# Tuned with `quadsil tune` (sim_node/experiments/tuning.py): Optuna TPE, objective rmse_sum (sum over x y z phi theta psi of RMSE / scale; scales x 0.185, y 0.226, z 0.175, phi 0.01, theta 0.0142, psi 0.0713),
# base profile paper, scenario 20 s, seed 0, search spaces config/search_spaces.yaml; stress constraints: light_delay2, heavy_delay2.
# Robust scoring (--robust 16): each trial = mean over 16 varied runs (sweep variations, draws seeded per trial index, robust seed 1) of the score, a diverged run counting 100.
# Keys marked 'tuned' differ from the base profile; everything else is the base profile's value.
#
# M_bar relative to the true mass/inertia of the plant (m, Ix, Iy, Iz): z 0.994, phi 0.125, theta 0.125, psi 0.784 (paper: 0.8, 0.87, 0.87, 0.784)
# RBF centres per axis: +-z 1.79, phi 0.584, theta 0.584, psi 0.00261 (paper: +-1 on every axis)
# RBF width b_w / centre half-span per axis: z 12.6, phi 0.0242, theta 0.0242, psi 3.05 (paper: 15; >> 1 means every Gaussian ~ 1, so the network integrates E^T P B, doc/equations.md §17)
# RBF gamma (adaptation) / sigma (leakage): z 0.267/1.43, phi 0.389/0.559, theta 0.389/0.559, psi 8.77/0.00576 (paper: 0.7/0.2)
# robust term kappa / threshold N: z 0.000183/0.0393, phi 0.000188/0.00174, theta 0.000188/0.00174, psi 0.000113/0.000227 (paper: 0.01/0.1)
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
      kp: [4236.21, 7504.86, 7504.86, 2662.13]  # tuned; paper: [8.0, 8.0, 8.0, 8.0]
      ki: [3158.51, 0.745734, 0.745734, 7.32031]  # tuned; paper: [0.002, 0.002, 0.002, 0.002]
      kd: [507.94, 218.451, 218.451, 57.6259]  # tuned; paper: [1.6, 1.6, 1.6, 1.6]
      m_bar: [0.497097, 0.000287736, 0.000287736, 0.0039963]  # tuned; paper: [0.4, 0.002, 0.002, 0.004]
    rbf:
      centers: [-1.0, -0.5, 0.0, 0.5, 1.0]
      center_scale: [1.7914, 0.583717, 0.583717, 0.00260525]  # tuned; paper: [1.0, 1.0, 1.0, 1.0]
      width: [22.5147, 0.0141471, 0.0141471, 0.00795239]  # tuned; paper: [15.0, 15.0, 15.0, 15.0]
      w0: [0.1, 0.01, 0.1, 0.01, 0.1]
      gamma: [0.266609, 0.389282, 0.389282, 8.76514]  # tuned; paper: [0.7, 0.7, 0.7, 0.7]
      sigma: [1.43321, 0.558994, 0.558994, 0.00575645]  # tuned; paper: [0.2, 0.2, 0.2, 0.2]
    robust:
      mu1: [6.3216, 0.0847081, 0.0847081, 0.0255869]  # tuned; paper: [0.5, 0.5, 0.5, 0.5]
      mu2: [0.725177, 0.0455726, 0.0455726, 0.0102025]  # tuned; paper: [0.2, 0.2, 0.2, 0.2]
      kappa: [0.00018256, 0.000188125, 0.000188125, 0.00011336]  # tuned; paper: [0.01, 0.01, 0.01, 0.01]
      beta: [6.89366, 7.68822, 7.68822, 0.000672749]  # tuned; paper: [0.001, 0.001, 0.001, 0.001]
      threshold: [0.0392941, 0.00174452, 0.00174452, 0.000226952]  # tuned; paper: [0.1, 0.1, 0.1, 0.1]
      rho0: [0.0, 0.0, 0.0, 0.0]
    lyapunov:
      p12: 0.5
      p22: 28.5
    pid:
      kp: [14.7556, 50.2247, 50.2247, 11.4785]  # tuned; paper: [8.0, 8.0, 8.0, 8.0]
      ki: [1.77817, 8.29329e-06, 8.29329e-06, 1.51688e-05]  # tuned; paper: [0.002, 0.002, 0.002, 0.002]
      kd: [23.6822, 0.623032, 0.623032, 0.169389]  # tuned; paper: [1.6, 1.6, 1.6, 1.6]
    model:
      mass: 0.5
      m_bar: [0.4, 0.002, 0.002, 0.004]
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
      omega_c: [0.73138, 83.8126, 83.8126, 18.8176]  # tuned; paper: [4.0, 12.0, 12.0, 8.0]
      omega_o: [90.2371, 181.212, 181.212, 117.614]  # tuned; paper: [40.0, 120.0, 120.0, 80.0]
      b0_scale: [0.810526, 1.5815, 1.5815, 2.70952]  # tuned; paper: [1.0, 1.0, 1.0, 1.0]
      hover_init: true
    px4_cascade:
      angle_p: [60.9067, 60.9067, 28.2114]  # tuned; paper: [6.5, 6.5, 2.8]
      rate_p: [213.131, 213.131, 132.682]  # tuned; paper: [30.0, 30.0, 15.0]
      rate_i: [36678.8, 36678.8, 33.4421]  # tuned; paper: [40.0, 40.0, 10.0]
      rate_d: [0.316343, 0.316343, 2.59502]  # tuned; paper: [0.2, 0.2, 0.0]
      rate_ff: [0.0, 0.0, 0.0]
      rate_int_lim: [5.0, 5.0, 5.0]
      z_p: 14.2802  # tuned; paper: 1.0
      z_vel_p: 35.5357  # tuned; paper: 4.0
      z_vel_i: 0.00213137  # tuned; paper: 2.0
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
