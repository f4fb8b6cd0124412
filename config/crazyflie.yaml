# Profile `crazyflie`: the Bitcraze Crazyflie 2.x as a rigid body (plant.model: rigid_body, doc/vehicles.md):
# quaternion attitude, first-order motor lag, RotorPy's aerodynamics; no wind and no Eq. 42 terms here
# (plant.wind.*, plant.disturbance.scale turn them on).
# Vehicle numbers: RotorPy 3.0.0, rotorpy/vehicles/crazyflie_params.py (S. Folk et al., "RotorPy",
# arXiv:2306.04485), which cites: bitcraze.io/2015/02/measuring-propeller-rpm-part-3, the Bitcraze wiki
# page misc:investigations:thrust, the ERAU report commons.erau.edu publication 2057, J. Foerster,
# "System Identification of the Crazyflie 2.0 Nano Quadrocopter" (ETH, 2015) for k_eta and k_m, and
# J. Eschmann et al., "Data-Driven System Identification of Quadrotors Subject to Motor Delays",
# arXiv:2404.07837 (2024) for tau_m; its notes: "k_thrust is inferred from 14.5 g thrust at 2500 rad/s",
# "k_drag is mostly made up".  RotorPy gives the Crazyflie no parasitic drag and no translational lift.
#
# What the controller knows (controller section): its nominal model only -- model.mass, the M_bar
# (0.8 x the vehicle's mass and principal inertia, as paper.yaml takes 0.8 x Table 1), the mixer of this
# x frame (b = k_eta, d = k_m, l = arm) and the motor limit w_max.  What only the plant has: the full
# inertia, the motor lag, every aerodynamic coefficient, the rotor limits' effect on the dynamics.
# The law gains are paper.yaml's (acceleration level, so they carry over); they are NOT tuned for this
# vehicle: config/crazyflie_tuned.yaml has every law tuned for it (doc/vehicles.md, "Tuned profiles").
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
      m_bar: [0.024, 1.144e-05, 1.144e-05, 2.312e-05]   # 0.8 x the vehicle's m, Ixx, Iyy, Izz (as paper.yaml does for Table 1)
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
      mass: 0.03                     # PID hover feed-forward only (the vehicle's mass)
      m_bar: [0.024, 1.144e-05, 1.144e-05, 2.312e-05]    # nominal input gain of the plug-in laws (adrc b0, px4_cascade): the I-PID's M_bar here
    mixer:                          # the vehicle's x frame: b = k_eta, d = k_m, l = centre to hub
      b: 0.000000023
      l: 0.043
      d: 0.00000000078
      frame: x
    saturation:                     # inside what the rotors can give (4 k_eta w_max^2, moments of the x frame)
      u_z_min: 0.0
      u_z_max: 0.5
      torque_max: [0.01, 0.01, 0.002]
    physical_rotors: true           # rotor speeds in [0, w_max], as the motors can
    w_max: 2500.0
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
    model: rigid_body
    step_size: 0.001                # RK4, zero-order hold, as RotorPy's Multirotor.step with RK4
    duration: 20.0
    mass: 0.03                      # kg
    inertia: [0.0000143, 0.0000143, 0.0000289]   # Ixx, Iyy, Izz [kg m^2]
    inertia_products: [0.0, 0.0, 0.0]
    rotor_inertia: 0.0              # RotorPy has no rotor gyroscopic term
    gravity: 9.81
    rigid_body:
      k_eta: 0.000000023            # thrust coefficient [N/(rad/s)^2]
      k_m: 0.00000000078            # yaw moment coefficient [N m/(rad/s)^2]
      # x frame, arm d = 0.043 m (RotorPy's r1..r4)
      rotor_positions: [0.030405591590739998, 0.030405591590739998, 0.0, 0.030405591590739998, -0.030405591590739998, 0.0,
                        -0.030405591590739998, -0.030405591590739998, 0.0, -0.030405591590739998, 0.030405591590739998, 0.0]
      rotor_directions: [1.0, -1.0, 1.0, -1.0]
      tau_m_up: 0.072               # motor response time [s] (Eschmann et al. 2024)
      tau_m_down: 0.072
      rotor_speed_min: 0.0          # [rad/s]
      rotor_speed_max: 2500.0
      aero: true
      c_d: [0.0, 0.0, 0.0]          # RotorPy: no parasitic drag
      k_d: 0.00000102506            # rotor drag [N/(rad/s m/s)]
      k_z: 0.0000007553             # induced inflow
      k_h: 0.0                      # translational lift
      k_flap: 0.0
      ground: false
    initial_state: [0.3, 0.2, 0.0, 0.05, 0.035, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]   # paper's; rotors at hover
    wind:
      type: none
    disturbance:
      scale: 0.0                    # no Eq. 42 terms on a real vehicle
