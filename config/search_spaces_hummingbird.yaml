# Search spaces for `quadsil tune --profile hummingbird --space config/search_spaces_hummingbird.yaml`:
# config/search_spaces.yaml with the ranges that depend on the vehicle's size rescaled, so that the
# fairness rules below hold for THIS vehicle (M_bar 0.1x .. 1.2x its inertia; each PID range = the
# I-PID range x its mass / inertia). Vehicle (m 0.5 kg; Ixx 0.00365, Izz 0.00703 kg m^2, config/hummingbird.yaml) over the paper's
# nominal (0.5 kg; 0.0023, 0.0051 kg m^2): z x 1, phi/theta x 1.587, psi x 1.378.
# Scaled: m_bar_* and pid_*; everything else is the paper file's, verbatim (test/test_vehicle_tuning.py
# checks the relation; doc/vehicles.md, "Tuned profiles").
#
# Search spaces for `quadsil tune` (sim_node/experiments/tuning.py), one per controller.
#
# Fairness rules:
#  * every controller gets the same budget (--trials), the same sampler (Optuna TPE, seeded per round
#    from --seed and the trial count), the same objective and the same stress constraints below;
#  * trial 0 of each study is the controller's own values in the base profile (paper), so neither
#    controller starts from a better point than its published one;
#  * the gain ranges cover the same closed-loop bandwidths for both: the I-PID gains act on
#    accelerations (inside the M_bar bracket), the PID gains on forces/torques, so each PID range is
#    the I-PID range times the nominal mass / inertia (0.5 kg; 0.0023, 0.0023, 0.0051 kg m^2).
#    The PID baseline uses the nominal mass anyway (hover feed-forward);
#  * phi and theta share one value per parameter (Ix = Iy: a symmetric airframe), z and psi have their
#    own; values are written per axis (z, phi, theta, psi) into the profile;
#  * the outer position loop (position_loop.kp/kd = 9/6, doc/equations.md §7) is shared by both controllers and
#    is NOT tuned: it stays equal for both, so the comparison is about the attitude/altitude laws;
#  * M_bar stays a model-free choice: one value per axis group searched from 0.1x to 1.2x the nominal
#    inertia (an order-of-magnitude guess of the vehicle); the stress constraints reject values that
#    only work on the exact nominal plant (TDE with a d-step delay needs M_bar/M below ~0.6 for d = 2).
version: 1

objective:
  # rmse_sum = sum over x, y, z, phi, theta, psi of rmse_axis / scale_axis.  Metres and radians are
  # made comparable by dividing each axis by the whole-run RMSE of the paper-profile PID baseline on
  # the paper scenario (so the paper PID scores 6.0, and a 10 % better axis is worth 0.1 whatever its
  # unit).  The same scales serve every controller and the rmse_after_3s_sum / log_rmse_sum variants.
  scales: {x: 0.185, y: 0.226, z: 0.175, phi: 0.0100, theta: 0.0142, psi: 0.0713}
  # value of a trial that diverged (or failed a constraint); larger than any sane score
  divergence_penalty: 1000.0
  # a running trial is stopped (PRUNED) as soon as a lower bound of its score (the partial sums of
  # e^2 only grow) exceeds the best finished score of the previous rounds: it cannot be the best
  prune: true

# Stress cases every trial must survive (no divergence, doc/equations.md §14), for every controller alike: the
# extremes of the robustness sweep's mass/inertia range combined with its largest actuation delay.
# Short runs (3 s) on the paper scenario; they only accept or reject, they do not score.
constraints:
  - {name: light_delay2, duration: 3.0, mass_scale: 0.7, inertia_scale: [0.7, 0.7, 0.7], delay_steps: 2}
  - {name: heavy_delay2, duration: 3.0, mass_scale: 1.3, inertia_scale: [1.3, 1.3, 1.3], delay_steps: 2}

# `quadsil tune --robust N`: each trial is scored on N runs of the robustness sweep's variations
# (quadsil sweep defaults: mass/inertia +-30 %, disturbance 0-2x, odometry noise, 0/1/2-step delay,
# initial offsets). Run i of trial t uses draw_variation(spec, robust_seed(seed, t), i): the draws
# change with the trial index but are the same for every controller at the same index. The trial's
# value is the mean over its N runs of the run's score (the rmse_sum above), a diverged run counting
# failure_penalty (about 15x the paper PID's score: one failure in 32 runs costs ~3, i.e. half the
# paper PID's whole score). No pruning in this mode.
robust:
  failure_penalty: 100.0
  seed: 1

sampler:
  n_startup_trials: 24         # random trials (after the enqueued base trial) before TPE models
  multivariate: true
  batch: 8                     # trials asked per round, evaluated in parallel (fixed: not the worker count)

controllers:
  proposed:
    variant: proposed
    params:
      # I-PID (Eq. 29), acceleration-level gains
      - {name: ipid_kp_z,     param: ipid.kp, axes: [z],          low: 1.0,     high: 1.0e+5, log: true}
      - {name: ipid_kp_att,   param: ipid.kp, axes: [phi, theta], low: 1.0,     high: 1.0e+5, log: true}
      - {name: ipid_kp_psi,   param: ipid.kp, axes: [psi],        low: 1.0,     high: 1.0e+5, log: true}
      - {name: ipid_kd_z,     param: ipid.kd, axes: [z],          low: 0.5,     high: 1000.0, log: true}
      - {name: ipid_kd_att,   param: ipid.kd, axes: [phi, theta], low: 0.5,     high: 1000.0, log: true}
      - {name: ipid_kd_psi,   param: ipid.kd, axes: [psi],        low: 0.5,     high: 1000.0, log: true}
      - {name: ipid_ki_z,     param: ipid.ki, axes: [z],          low: 1.0e-3,  high: 1.0e+5, log: true}
      - {name: ipid_ki_att,   param: ipid.ki, axes: [phi, theta], low: 1.0e-3,  high: 1.0e+5, log: true}
      - {name: ipid_ki_psi,   param: ipid.ki, axes: [psi],        low: 1.0e-3,  high: 1.0e+5, log: true}
      # TDE input gain M_bar: 0.1x .. 1.2x nominal (kg on z, kg m^2 on attitude)
      - {name: m_bar_z,       param: ipid.m_bar, axes: [z],          low: 0.05,    high: 0.6,     log: true}
      - {name: m_bar_att,     param: ipid.m_bar, axes: [phi, theta], low: 0.000365,  high: 0.00438, log: true}
      - {name: m_bar_psi,     param: ipid.m_bar, axes: [psi],        low: 0.000703,  high: 0.008436, log: true}
      # RBF (Eqs. 11, 27): centres +-center_scale (paper +-1), width b_w, adaptation gamma, leakage sigma
      - {name: rbf_cs_z,      param: rbf.center_scale, axes: [z],          low: 1.0e-3, high: 10.0,  log: true}
      - {name: rbf_cs_att,    param: rbf.center_scale, axes: [phi, theta], low: 1.0e-3, high: 10.0,  log: true}
      - {name: rbf_cs_psi,    param: rbf.center_scale, axes: [psi],        low: 1.0e-3, high: 10.0,  log: true}
      - {name: rbf_width_z,   param: rbf.width, axes: [z],          low: 1.0e-3, high: 100.0, log: true}
      - {name: rbf_width_att, param: rbf.width, axes: [phi, theta], low: 1.0e-3, high: 100.0, log: true}
      - {name: rbf_width_psi, param: rbf.width, axes: [psi],        low: 1.0e-3, high: 100.0, log: true}
      - {name: rbf_gamma_z,   param: rbf.gamma, axes: [z],          low: 1.0e-4, high: 100.0, log: true}
      - {name: rbf_gamma_att, param: rbf.gamma, axes: [phi, theta], low: 1.0e-4, high: 100.0, log: true}
      - {name: rbf_gamma_psi, param: rbf.gamma, axes: [psi],        low: 1.0e-4, high: 100.0, log: true}
      - {name: rbf_sigma_z,   param: rbf.sigma, axes: [z],          low: 1.0e-3, high: 100.0, log: true}
      - {name: rbf_sigma_att, param: rbf.sigma, axes: [phi, theta], low: 1.0e-3, high: 100.0, log: true}
      - {name: rbf_sigma_psi, param: rbf.sigma, axes: [psi],        low: 1.0e-3, high: 100.0, log: true}
      # adaptive robust term (Eqs. 18-20, 26, 28)
      - {name: mu1_z,         param: robust.mu1, axes: [z],          low: 1.0e-2, high: 100.0, log: true}
      - {name: mu1_att,       param: robust.mu1, axes: [phi, theta], low: 1.0e-2, high: 100.0, log: true}
      - {name: mu1_psi,       param: robust.mu1, axes: [psi],        low: 1.0e-2, high: 100.0, log: true}
      - {name: mu2_z,         param: robust.mu2, axes: [z],          low: 1.0e-3, high: 10.0,  log: true}
      - {name: mu2_att,       param: robust.mu2, axes: [phi, theta], low: 1.0e-3, high: 10.0,  log: true}
      - {name: mu2_psi,       param: robust.mu2, axes: [psi],        low: 1.0e-3, high: 10.0,  log: true}
      - {name: kappa_z,       param: robust.kappa, axes: [z],          low: 1.0e-5, high: 100.0, log: true}
      - {name: kappa_att,     param: robust.kappa, axes: [phi, theta], low: 1.0e-5, high: 100.0, log: true}
      - {name: kappa_psi,     param: robust.kappa, axes: [psi],        low: 1.0e-5, high: 100.0, log: true}
      - {name: beta_z,        param: robust.beta, axes: [z],          low: 1.0e-4, high: 10.0,  log: true}
      - {name: beta_att,      param: robust.beta, axes: [phi, theta], low: 1.0e-4, high: 10.0,  log: true}
      - {name: beta_psi,      param: robust.beta, axes: [psi],        low: 1.0e-4, high: 10.0,  log: true}
      - {name: thr_z,         param: robust.threshold, axes: [z],          low: 1.0e-4, high: 10.0, log: true}
      - {name: thr_att,       param: robust.threshold, axes: [phi, theta], low: 1.0e-4, high: 10.0, log: true}
      - {name: thr_psi,       param: robust.threshold, axes: [psi],        low: 1.0e-4, high: 10.0, log: true}
  pid:
    variant: pid
    params:
      # force/torque gains: the I-PID ranges above times the nominal mass / inertia
      - {name: pid_kp_z,    param: pid.kp, axes: [z],          low: 0.5,     high: 5e+04, log: true}
      - {name: pid_kp_att,  param: pid.kp, axes: [phi, theta], low: 0.00365,  high: 365,  log: true}
      - {name: pid_kp_psi,  param: pid.kp, axes: [psi],        low: 0.00703,  high: 703,  log: true}
      - {name: pid_kd_z,    param: pid.kd, axes: [z],          low: 0.25,    high: 500,  log: true}
      - {name: pid_kd_att,  param: pid.kd, axes: [phi, theta], low: 0.001825, high: 3.65,    log: true}
      - {name: pid_kd_psi,  param: pid.kd, axes: [psi],        low: 0.003515, high: 7.03,    log: true}
      - {name: pid_ki_z,    param: pid.ki, axes: [z],          low: 0.0005,  high: 5e+04, log: true}
      - {name: pid_ki_att,  param: pid.ki, axes: [phi, theta], low: 3.65e-06,  high: 365,  log: true}
      - {name: pid_ki_psi,  param: pid.ki, axes: [psi],        low: 7.03e-06,  high: 703,  log: true}
  # Peer baselines, same budget, sampler, objective and constraints. Fairness of the ranges:
  #  * ADRC: b0 = b0_scale / model.m_bar (paper: 0.8 x nominal), so b0_scale 0.667 .. 8 puts the implied
  #    input gain 1 / b0 at 0.1x .. 1.2x nominal, the I-PID's M_bar range above; the bandwidths cover the
  #    I-PID's gain ranges (kp = w_c^2 from 1 to 1e4, w_c 1 .. 100 rad/s; psi 1 .. 60), and w_o >= w_c holds by
  #    construction (disjoint ranges; Gao 2003 suggests w_o = 3 .. 10 w_c). w_o stays below 900 rad/s so
  #    the Euler ESO (3 w_o h < 2.7 at h = 1 ms) stays stable: a range that is not a divergence trap.
  #  * PX4 cascade: acceleration-level gains scaled by the same nominal M_bar / model.mass; the rate and
  #    velocity loops' P/I/D ranges cover the I-PID's (kp 1 .. 1e5 as angle_p x rate_p, kd 0.5 .. 1000 as rate_p).
  adrc:
    variant: adrc
    params:
      - {name: adrc_wc_z,   param: adrc.omega_c, axes: [z],          low: 0.5,  high: 30.0,  log: true}
      - {name: adrc_wc_att, param: adrc.omega_c, axes: [phi, theta], low: 1.0,  high: 100.0, log: true}
      - {name: adrc_wc_psi, param: adrc.omega_c, axes: [psi],        low: 1.0,  high: 60.0,  log: true}
      - {name: adrc_wo_z,   param: adrc.omega_o, axes: [z],          low: 30.0, high: 900.0, log: true}
      - {name: adrc_wo_att, param: adrc.omega_o, axes: [phi, theta], low: 100.0, high: 900.0, log: true}
      - {name: adrc_wo_psi, param: adrc.omega_o, axes: [psi],        low: 60.0,  high: 900.0, log: true}
      - {name: adrc_b0_z,   param: adrc.b0_scale, axes: [z],          low: 0.667, high: 8.0, log: true}
      - {name: adrc_b0_att, param: adrc.b0_scale, axes: [phi, theta], low: 0.667, high: 8.0, log: true}
      - {name: adrc_b0_psi, param: adrc.b0_scale, axes: [psi],        low: 0.667, high: 8.0, log: true}
  px4_cascade:
    variant: px4_cascade
    params:
      - {name: px4_angle_p_att, param: px4_cascade.angle_p, axes: [phi, theta], low: 0.5,   high: 100.0,  log: true}
      - {name: px4_angle_p_psi, param: px4_cascade.angle_p, axes: [psi],        low: 0.5,   high: 100.0,  log: true}
      - {name: px4_rate_p_att,  param: px4_cascade.rate_p,  axes: [phi, theta], low: 1.0,   high: 1000.0, log: true}
      - {name: px4_rate_p_psi,  param: px4_cascade.rate_p,  axes: [psi],        low: 1.0,   high: 1000.0, log: true}
      - {name: px4_rate_i_att,  param: px4_cascade.rate_i,  axes: [phi, theta], low: 1.0e-3, high: 1.0e+5, log: true}
      - {name: px4_rate_i_psi,  param: px4_cascade.rate_i,  axes: [psi],        low: 1.0e-3, high: 1.0e+5, log: true}
      # D on the measured rate: linear from 0 (PX4's yaw default is 0, and trial 0 is the profile's own values)
      - {name: px4_rate_d_att,  param: px4_cascade.rate_d,  axes: [phi, theta], low: 0.0,    high: 5.0,    log: false}
      - {name: px4_rate_d_psi,  param: px4_cascade.rate_d,  axes: [psi],        low: 0.0,    high: 5.0,    log: false}
      - {name: px4_z_p,         param: px4_cascade.z_p,                         low: 0.1,    high: 100.0,  log: true}
      - {name: px4_z_vel_p,     param: px4_cascade.z_vel_p,                     low: 0.5,    high: 1000.0, log: true}
      - {name: px4_z_vel_i,     param: px4_cascade.z_vel_i,                     low: 1.0e-3, high: 1.0e+5, log: true}
