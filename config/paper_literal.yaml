# Profile `paper_literal`: Table 2 exactly as printed, M_bar = 0.02 on every axis.
# A ROS 2 parameter file: load with `--ros-args --params-file config/paper.yaml`;
# the headless runner (`quadsil sim --profile paper`) reads the same file.
# Per-axis arrays are ordered (z, phi, theta, psi).  Doubles are written 8.0, not 8.
controller:
  ros__parameters:
    variant: proposed               # a law: proposed | pid | ipid | ipid_rbf | robust_unfiltered | adrc |
                                    # px4_cascade | another registered one | module:Class (doc/laws.md)
    memory: total                   # u(t-h) holds the applied input (doc/equations.md §8)
    tde_feedback: auto              # u(t-h) source: auto (realtime: the plant's rotor_speeds/applied) | command | applied
    accel_estimate: velocity_difference
    control_period: 0.001           # h [s]
    trajectory:                     # Eq. 41 spiral
      type: spiral
      radius: 1.0
      omega: 1.0
      decay: 0.5
      climb_rate: 0.1
      psi: 1.0
      center: [0.0, 0.0, 0.0]
    position_loop:                  # Eqs. 43-44; not given in the paper (doc/equations.md §7: wn = 3 rad/s, zeta = 1)
      kp: 9.0
      kd: 6.0
      min_thrust_ratio: 0.2
    gravity: 9.81
    ipid:                           # Table 2, acceleration-level gains inside the M_bar bracket
      kp: [8.0, 8.0, 8.0, 8.0]
      ki: [0.002, 0.002, 0.002, 0.002]
      kd: [1.6, 1.6, 1.6, 1.6]
      # Table 2 as printed.  Unstable on attitude: M_bar/I = 8.7 > 2 (doc/equations.md §8);
      # the run diverges and must be reported as such.
      m_bar: [0.02, 0.02, 0.02, 0.02]
    rbf:                            # Eqs. 11-12, 27
      centers: [-1.0, -0.5, 0.0, 0.5, 1.0]
      center_scale: [1.0, 1.0, 1.0, 1.0]
      width: [15.0, 15.0, 15.0, 15.0]
      w0: [0.1, 0.01, 0.1, 0.01, 0.1]
      gamma: [0.7, 0.7, 0.7, 0.7]
      sigma: [0.2, 0.2, 0.2, 0.2]
    robust:                         # Eqs. 18-20, 26, 28
      mu1: [0.5, 0.5, 0.5, 0.5]
      mu2: [0.2, 0.2, 0.2, 0.2]
      kappa: [0.01, 0.01, 0.01, 0.01]
      beta: [0.001, 0.001, 0.001, 0.001]
      threshold: [0.1, 0.1, 0.1, 0.1]
      rho0: [0.0, 0.0, 0.0, 0.0]
    lyapunov:                       # P = [[28.5, 0.5], [0.5, 28.5]]
      p12: 0.5
      p22: 28.5
    pid:                            # doc/equations.md §12 baseline: Table-2 gains used as force/torque gains
      kp: [8.0, 8.0, 8.0, 8.0]
      ki: [0.002, 0.002, 0.002, 0.002]
      kd: [1.6, 1.6, 1.6, 1.6]
    model:
      mass: 0.5                     # PID hover feed-forward only
      m_bar: [0.02, 0.02, 0.02, 0.02]    # nominal input gain of the plug-in laws (adrc b0, px4_cascade): the I-PID's M_bar here
    mixer:                          # Eq. 40, Table 1; d = 0.024 b (doc/equations.md §2)
      b: 0.00018
      l: 0.17
      d: 0.00000432
    saturation:                     # "threshold 10" (doc/equations.md §5)
      u_z_min: 0.0
      u_z_max: 10.0
      torque_max: [10.0, 10.0, 10.0]
    physical_rotors: false
    w_max: 0.0
    adrc:                           # peer baseline: linear ADRC per axis (Gao 2003; quad_rbf_ipid/laws/adrc.py)
      omega_c: [4.0, 12.0, 12.0, 8.0]      # controller bandwidth [rad/s] (z, phi, theta, psi): kp = w_c^2, kd = 2 w_c
      omega_o: [40.0, 120.0, 120.0, 80.0]  # observer bandwidth [rad/s], 10 x w_c
      b0_scale: [1.0, 1.0, 1.0, 1.0]       # b0 = b0_scale / model.m_bar
      hover_init: true
    px4_cascade:                    # peer baseline: PX4-style cascade (PX4 "Controller Diagrams"; laws/px4_cascade.py)
      angle_p: [6.5, 6.5, 2.8]             # MC_ROLL_P, MC_PITCH_P, MC_YAW_P defaults [1/s]
      rate_p: [30.0, 30.0, 15.0]           # acceleration-level (x model.m_bar), (phi, theta, psi)
      rate_i: [40.0, 40.0, 10.0]
      rate_d: [0.2, 0.2, 0.0]
      rate_ff: [0.0, 0.0, 0.0]
      rate_int_lim: [5.0, 5.0, 5.0]
      z_p: 1.0                             # MPC_Z_P
      z_vel_p: 4.0                         # MPC_Z_VEL_P_ACC
      z_vel_i: 2.0                         # MPC_Z_VEL_I_ACC
      z_vel_d: 0.0                         # MPC_Z_VEL_D_ACC
      z_int_lim: 5.0
      dterm_cutoff: 30.0                   # [Hz]
plant:
  ros__parameters:
    step_size: 0.001                # RK4, zero-order hold
    duration: 20.0
    mass: 0.5                       # Table 1
    inertia: [0.0023, 0.0023, 0.0051]
    rotor_inertia: 0.000065
    gravity: 9.81
    mixer:
      b: 0.00018
      l: 0.17
      d: 0.00000432
    initial_state: [0.3, 0.2, 0.0, 0.05, 0.035, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    disturbance:                    # Eq. 42, as accelerations (doc/equations.md §4)
      scale: 1.0
      k_drag: 0.9
      amplitude: [2.0, 4.0, 3.0, 3.0, 3.0, 3.0]
      frequency: [1.5, 2.0, 3.0, 2.0, 3.0, 1.5]
      phase: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
      offset: [0.8, 0.7, 1.5, 0.9, 0.7, 0.8]
      attitude_as_torque: false
