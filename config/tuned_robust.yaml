# Profile `tuned_robust`: the proposed controller, the PID baseline and the two peer baselines (adrc,
# px4_cascade), each tuned on robustness instead of on the nominal run. `quadsil sim --compare
# proposed,pid,adrc,px4_cascade --profile tuned_robust` runs them against each other; ipid.*/rbf.*/robust.*
# come from the best `proposed` trial (I-PID family only), pid.* from the best `pid` trial (variant pid
# only), adrc.* and px4_cascade.* from the best trial of their own studies (each used by that law only);
# everything else is the paper profile's.
# Made with (2026-12-15, engine kernel, one thread: NUMBA_NUM_THREADS=1; 1200 trials in 3 min 5 s wall:
# proposed 68 s, pid 35 s, adrc 39 s, px4_cascade ~40 s):
#   quadsil tune --controller proposed,pid,adrc,px4_cascade --trials 300 --robust 16 --robust-draws same --profile paper --seed 0 --workers 1
# Objective of a trial: the mean over 16 varied runs of sum_axes RMSE/scale (a diverged run counts
# 100). The runs are the sweep's variations (mass/inertia +-30 %, disturbance 0-2x, odometry noise,
# 0/1/2-step delay, initial offsets): the same 16 draws for every trial of every controller (those of
# trial 0, robust seed 1: common random numbers). Same budget (300 trials), sampler, constraints for all four.
# Best trial: proposed #294 score 4.090, pid #290 score 3.746, adrc #281 score 4.669, px4_cascade #291
# score 3.832 (the paper profile's own values: proposed 1000, pid 24.1, adrc 33.2, px4_cascade 42.3).
# Why the same draws: with per-trial draws (the earlier version of this file, --robust-draws per-trial)
# each trial was scored on its own 16 draws, and the best of 300 was partly the trial that drew easy
# conditions: proposed's and adrc's best were both trial #131, whose largest disturbance scale was 1.45x
# where 87 % of the trials drew one above 1.79x. Scores of the two are not comparable (other draws).
# Measured with this file:
#   nominal 20 s paper scenario, whole-run RMSE   x       y       z         phi     theta   psi
#     proposed                                   0.1901  0.2544  0.0013    0.0043  0.0057  0.0328
#     pid                                        0.1878  0.2492  0.0200    0.0025  0.0037  0.0305
#     adrc                                       0.1910  0.2545  0.0015    0.0047  0.0067  0.0730
#     px4_cascade                                0.1906  0.2545  0.0009    0.0025  0.0040  0.0300
#   held-out sweep, seed 777 (never used in tuning), 1000 runs x 20 s per controller (4000 runs in 18 s,
#   2 workers): `quadsil sweep --profile tuned_robust --runs 1000 --seed 777
#   --controllers proposed,pid,adrc,px4_cascade`, RMSE of the runs that did not diverge
#     proposed     failures 6/1000 (0.6 %)   median 0.1889  0.2542  0.0040    0.0048  0.0063  0.0331
#                                            p95    0.4964  0.5982  0.0073    0.0077  0.0177  0.0372
#     pid          failures 0/1000 (0.0 %)   median 0.1860  0.2473  0.0264    0.0028  0.0040  0.0311
#                                            p95    0.4948  0.5712  0.0513    0.0049  0.0063  0.0352
#     adrc         failures 37/1000 (3.7 %)  median 0.1825  0.2453  0.0035    0.0049  0.0070  0.0733
#                                            p95    0.4691  0.5704  0.0067    0.0085  0.0108  0.0818
#     px4_cascade  failures 6/1000 (0.6 %)   median 0.1891  0.2542  0.0032    0.0035  0.0053  0.0306
#                                            p95    0.4978  0.5971  0.0064    0.0065  0.0105  0.0351
#   the per-trial version on the same sweep: failures proposed 1.9 %, pid 0.0 %, adrc 9.2 %,
#   px4_cascade 0.1 %; median z proposed 0.0034, pid 0.0356, adrc 0.0326, px4_cascade 0.0072.
#   same sweep of profile `tuned` (tuned on the nominal run): failures proposed 15/1000 (1.5 %), pid
#   921/1000 (92.1 %), adrc 63/1000 (6.3 %), px4_cascade 0/1000 (0.0 %).
#   Tuned on the same conditions it is judged on, no controller fails more than 1 % except adrc (3.7 %);
#   px4_cascade is best or equal on z, psi (nominal and sweep medians), pid on phi/theta, proposed and
#   adrc close on z; x/y (the shared outer loop) agree within ~2 % nominal, 4 % in the sweep medians.
# Studies: runs/tune-robust/study.db (proposed-rmse_sum-robust16same, pid-rmse_sum-robust16same,
# adrc-rmse_sum-robust16same, px4_cascade-rmse_sum-robust16same).
# Tuned with `quadsil tune` (sim_node/experiments/tuning.py): Optuna TPE, objective rmse_sum (sum over x y z phi theta psi of RMSE / scale; scales x 0.185, y 0.226, z 0.175, phi 0.01, theta 0.0142, psi 0.0713),
# base profile paper, scenario 20 s, seed 0, search spaces config/search_spaces.yaml; stress constraints: light_delay2, heavy_delay2.
# Robust scoring (--robust 16): each trial = mean over 16 varied runs (sweep variations, draws of trial 0 for every trial, robust seed 1) of the score, a diverged run counting 100.
# Keys marked 'tuned' differ from the base profile; everything else is the base profile's value.
#
# M_bar relative to the true mass/inertia of the plant (m, Ix, Iy, Iz): z 0.145, phi 0.336, theta 0.336, psi 0.869 (paper: 0.8, 0.87, 0.87, 0.784)
# RBF centres per axis: +-z 0.0137, phi 5.97, theta 5.97, psi 5.93 (paper: +-1 on every axis)
# RBF width b_w / centre half-span per axis: z 6.38, phi 0.0231, theta 0.0231, psi 6.67 (paper: 15; >> 1 means every Gaussian ~ 1, so the network integrates E^T P B, doc/equations.md §17)
# RBF gamma (adaptation) / sigma (leakage): z 0.00198/34.6, phi 62.2/2.22, theta 62.2/2.22, psi 19.4/0.0477 (paper: 0.7/0.2)
# robust term kappa / threshold N: z 3.2e-05/0.000404, phi 0.00303/2.25, theta 0.00303/2.25, psi 0.894/0.00188 (paper: 0.01/0.1)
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
      kp: [142.959, 4068.01, 4068.01, 37571.7]  # tuned; paper: [8.0, 8.0, 8.0, 8.0]
      ki: [0.0946367, 0.00470402, 0.00470402, 0.288689]  # tuned; paper: [0.002, 0.002, 0.002, 0.002]
      kd: [22.6801, 53.7464, 53.7464, 729.205]  # tuned; paper: [1.6, 1.6, 1.6, 1.6]
      m_bar: [0.0723833, 0.000773643, 0.000773643, 0.00443386]  # tuned; paper: [0.4, 0.002, 0.002, 0.004]
    rbf:
      centers: [-1.0, -0.5, 0.0, 0.5, 1.0]
      center_scale: [0.0137071, 5.97322, 5.97322, 5.92595]  # tuned; paper: [1.0, 1.0, 1.0, 1.0]
      width: [0.0874788, 0.138142, 0.138142, 39.5543]  # tuned; paper: [15.0, 15.0, 15.0, 15.0]
      w0: [0.1, 0.01, 0.1, 0.01, 0.1]
      gamma: [0.00198114, 62.2149, 62.2149, 19.3965]  # tuned; paper: [0.7, 0.7, 0.7, 0.7]
      sigma: [34.605, 2.21554, 2.21554, 0.0477373]  # tuned; paper: [0.2, 0.2, 0.2, 0.2]
    robust:
      mu1: [1.0696, 0.473142, 0.473142, 4.92504]  # tuned; paper: [0.5, 0.5, 0.5, 0.5]
      mu2: [0.00503016, 0.0164141, 0.0164141, 0.153566]  # tuned; paper: [0.2, 0.2, 0.2, 0.2]
      kappa: [3.20048e-05, 0.00302957, 0.00302957, 0.893805]  # tuned; paper: [0.01, 0.01, 0.01, 0.01]
      beta: [9.34862, 0.138784, 0.138784, 0.000644433]  # tuned; paper: [0.001, 0.001, 0.001, 0.001]
      threshold: [0.000404474, 2.2475, 2.2475, 0.00187943]  # tuned; paper: [0.1, 0.1, 0.1, 0.1]
      rho0: [0.0, 0.0, 0.0, 0.0]
    lyapunov:
      p12: 0.5
      p22: 28.5
    pid:
      kp: [40.5056, 75.8685, 75.8685, 60.4523]  # tuned; paper: [8.0, 8.0, 8.0, 8.0]
      ki: [0.00151526, 0.000463724, 0.000463724, 2.21283e-05]  # tuned; paper: [0.002, 0.002, 0.002, 0.002]
      kd: [33.1959, 0.522475, 0.522475, 1.10868]  # tuned; paper: [1.6, 1.6, 1.6, 1.6]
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
      omega_c: [29.1067, 75.7206, 75.7206, 14.3326]  # tuned; paper: [4.0, 12.0, 12.0, 8.0]
      omega_o: [37.4172, 514.083, 514.083, 92.1632]  # tuned; paper: [40.0, 120.0, 120.0, 80.0]
      b0_scale: [0.724834, 2.90575, 2.90575, 2.54502]  # tuned; paper: [1.0, 1.0, 1.0, 1.0]
      hover_init: true
    px4_cascade:
      angle_p: [99.9592, 99.9592, 95.0384]  # tuned; paper: [6.5, 6.5, 2.8]
      rate_p: [420.174, 420.174, 251.72]  # tuned; paper: [30.0, 30.0, 15.0]
      rate_i: [26566.5, 26566.5, 10223.5]  # tuned; paper: [40.0, 40.0, 10.0]
      rate_d: [0.0849455, 0.0849455, 1.24502]  # tuned; paper: [0.2, 0.2, 0.0]
      rate_ff: [0.0, 0.0, 0.0]
      rate_int_lim: [5.0, 5.0, 5.0]
      z_p: 14.2355  # tuned; paper: 1.0
      z_vel_p: 190.576  # tuned; paper: 4.0
      z_vel_i: 0.0040821  # tuned; paper: 2.0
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
