# rotorpy's AscTec Hummingbird (rotorpy.vehicles.hummingbird_params, rotorpy 3.0) flown through the rotorpy
# adapter (sim_bridge/rotorpy_plant.py, docs/plants.md). Nominal model = rotorpy's numbers; "rotorpy" marks a
# value copied from hummingbird_params, "derived" one computed from those. Every controller's gains are
# config/f450.yaml's: all but RASMC's are per unit mass or inertia (bandwidths, PX4's accelerations, FT-RASMC's
# per-unit gains), and RASMC's are carried over by f450.yaml's own scaling rules (below). None was re-tuned here.
name: rotorpy_hummingbird
description: >
  rotorpy's Hummingbird quad X, 0.5 kg, arm 0.17 m, rotor lag 5 ms, with rotorpy's parasitic drag, rotor drag,
  induced inflow and translational lift. The nominal model's drag is rotorpy's rotor drag linearised at hover.
vehicle:
  mass_kg: 0.5                                  # rotorpy
  gravity_mps2: 9.81
  inertia_kgm2: [3.65e-3, 3.68e-3, 7.03e-3]     # rotorpy (Ixx, Iyy, Izz; products 0)
  # derived: rotor drag k_d and induced inflow k_z at hover speed 469 rad/s, four rotors (rotorpy_plant.linear_drag)
  drag_translational_ns_m: [0.223, 0.223, 0.435]
  drag_rotational_nms_rad: [0.0063, 0.0063, 0.0065]
  hover_thrust_normalised: 0.098                # derived: 4.905 N of 4 x 5.57e-6 x 1500^2 = 50.1 N
  arm_length_m: 0.17                            # rotorpy (d)
  rotor_torque_ratio_m: 0.0244                  # derived: k_m / k_eta = 1.36e-7 / 5.57e-6
loops:
  position_hz: 50       # paper Sec. 4.2
  attitude_hz: 200      # paper Sec. 4.2
  physics_dt_s: 0.001   # the time quantum; rotorpy integrates each 5 ms attitude period with its own RK45
limits:
  tilt_max_rad: 0.6                  # 34 deg, as the F450
  thrust_min_n: 0.0
  thrust_max_n: 45.0                 # 90 % of the rotors' 50.1 N (rotorpy's rotor_speed_max 1500 rad/s)
  # Roll/pitch: at hover two rotors can go from 1.23 N to 0 and two to 2.45 N: 4 x 1.23 N x 0.12 m = 0.59 N m.
  # Yaw: 0.0244 m x 4.9 N = 0.12 N m at hover (yaw is what the mixer gives up first).
  torque_max_nm: [0.5, 0.5, 0.12]
  vertical_accel_min_mps2: 1.0
command_filter:
  natural_frequency_rad_s: 40.0      # as the F450; the rotors (tau 5 ms, 200 rad/s) are well above it
  damping: 1.0
controllers:
  rasmc:
    # config/f450.yaml's RASMC, carried to this airframe by that file's own scaling rules (mass 1.5 -> 0.5 kg,
    # inertia 0.015 -> 3.65e-3 kg m^2): surfaces c, h, a are accelerations per unit error (unchanged);
    # gamma_pos x (0.5 / 1.5)^2, gamma_att x (I / I_f450)^2, lambda_att x I_f450 / I; drag_max about 4x this
    # plant's linear-equivalent drag (plant below); sigma_max as the F450's: a 30 % rotor loss here is
    # 0.3 x 1.23 N x 0.12 m / 3.65e-3 = 12 rad/s^2 on roll, the same as on the F450. No search was run here.
    position:
      c: [1.5, 1.5, 1.5]
      h: [3.5, 3.5, 3.5]
      b: [0.5, 0.5, 0.5]
      gamma: [0.0694, 0.347, 0.0868]
      lam: [1.2, 1.2, 1.5]
      drag_initial: [0.0, 0.0, 0.0]
      drag_max: [0.9, 0.9, 1.75]
      sigma_initial: [0.0, 0.0, 0.0]
      sigma_max: [4.0, 4.0, 4.0]
      deadzone: 0.0
    attitude:
      c: [10.0, 10.0, 10.0]
      a: [20.0, 20.0, 20.0]
      b: [0.5, 0.5, 0.5]
      gamma: [4.26e-7, 8.43e-8, 3.19e-7]
      lam: [3.41, 3.38, 1.77]
      drag_initial: [0.0, 0.0, 0.0]
      drag_max: [0.025, 0.025, 0.026]
      sigma_initial: [0.0, 0.0, 0.0]
      sigma_max: [20.0, 20.0, 4.0]
      deadzone: 0.0
  # From here to plant: config/f450.yaml's gains and comments unchanged (the searches they cite ran on the F450).
  ftrasmc:
    # Fault-tolerant RASMC (docs/ft-rasmc.md). Every gain is per unit of mass or inertia, so the position
    # surfaces, adaptation and leakage are config/paper_tuned.yaml's unchanged. What differs, and why:
    # - observer bandwidths: this profile's sensor noise (position 5 mm, attitude 3 mrad) sets them. Searched
    #   on position {6, 10, 14} x attitude {15, 20, 30} rad/s over motor_loss_30, wind_gust and
    #   prototype_circle (the issue's F450 benchmark set): every point with position <= 10 beats the best
    #   baseline in every phase; 14 loses motor_loss_30's nominal phase (noise). Picked 8 and 20.
    # - attitude surfaces: RASMC's (10, 20) for this airframe (below), the motors' 33 rad/s above them.
    # - drag projections: 3x this vehicle's drag per unit mass / inertia (0.17 /s, 0.67 /s).
    position:
      c: [3.5, 3.5, 3.5]
      h: [3.5, 3.5, 3.5]
      b: [0.5, 0.5, 0.5]
      observer_bandwidth_rad_s: [8.0, 8.0, 8.0]
      gamma: [0.02, 0.02, 0.02]
      drag_leak: 0.2
      drag_max_per_s: [0.5, 0.5, 0.5]
      lam: [0.3, 0.3, 0.3]
      sigma_leak: 1.0
      sigma_max: [2.0, 2.0, 2.0]
      lag_lumped_max_rad: 0.05
      lag_phase_in_s: 0.5
      surface_authority: 0.5   # beyond the knee 2 A / c^2 the surface brakes with half the tilt authority
    attitude:
      c: [10.0, 10.0, 10.0]
      a: [20.0, 20.0, 20.0]
      b: [0.5, 0.5, 0.5]
      observer_bandwidth_rad_s: [20.0, 20.0, 20.0]
      gamma: [0.02, 0.02, 0.02]
      drag_leak: 0.2
      drag_max_per_s: [2.0, 2.0, 2.0]
      lam: [0.3, 0.3, 0.3]
      sigma_leak: 1.0
      sigma_max: [4.0, 4.0, 4.0]
      fault_time_constant_s: 0.1
      surface_authority: 0.5   # beyond the knee the surface brakes with half the torque authority
  # Baselines: the same limits, command filter and feed-forward as RASMC where the method has one, and
  # the procedure of config/paper.yaml with this vehicle's plant: bandwidths (w_p, w_a) searched on
  # w_p in {1, 1.5, 2, 2.5, 3, 3.5, 4} x w_a in {5, 8, 10, 12, 15, 20, 25} rad/s with the cascade rule
  # w_a >= 3 w_p; the pick is the lowest RMS position error over the nominal phase (2-5 s) of
  # paper_helix flown on the f450 plant with this profile's sensor noise (seed 0), among points whose
  # disturbance phase (5-10 s) stays below 1 m. (Its fault phase, 2 N m of torque bias, is 8x the yaw
  # authority and no controller survives it.) Without the cascade rule the search runs to w_a <= w_p
  # (LQR: (3.5, 3)), tracking by the filter's feed-forward alone; LQR at w_a = 5 already loses the
  # vehicle in motor_loss_30.
  adrc:
    # Picked (w_p, w_a) = (2.5, 8), w_o = 4 w_c: nominal RMS 0.049 m.
    position_bandwidth_rad_s: [2.5, 2.5, 2.5]
    position_observer_bandwidth_rad_s: [10.0, 10.0, 10.0]
    attitude_bandwidth_rad_s: [8.0, 8.0, 8.0]
    attitude_observer_bandwidth_rad_s: [32.0, 32.0, 32.0]
  lqr:
    # With the integral state (LQI): a real vehicle always has a constant bias (wind, motor wear, hover
    # thrust), and an LQR without one leaves d / w^2 of steady error (0.59 m RMS in motor_loss_30's
    # fault, 0.12 m in prototype_circle's wind). Q = diag(w^4 wi^2, w^4 + 2 w^2 wi^2, 2 w^2 + wi^2),
    # R = 1 puts the poles at -w, -w, -wi with wi = w/4 (config/paper.yaml); the search above, run for
    # this structure, picks (2.5, 8) as it does without the integral: nominal RMS 0.37 m (0.092 m
    # without: the integral winds up in the 3.6 m start), and better in every phase of the F450 scenarios.
    position_q_integral: [15.2587890625, 15.2587890625, 15.2587890625]   # 2.5^4 x 0.625^2
    position_q_error: [43.9453125, 43.9453125, 43.9453125]              # 2.5^4 + 2 x 2.5^2 x 0.625^2
    position_q_rate: [12.890625, 12.890625, 12.890625]                   # 2 x 2.5^2 + 0.625^2
    position_r: 1.0
    position_integral_max_mps2: 3.0
    attitude_q_error: [4096.0, 4096.0, 4096.0]        # 8^4
    attitude_q_rate: [128.0, 128.0, 128.0]            # 2 x 8^2
    attitude_r: 1.0
  pid:
    # PX4 multicopter defaults, untuned: the rate gains' A = (200, 200, 20) rad/s^2 per unit of
    # normalised torque is PX4's F450 reference airframe (rasmc_offboard/core/controllers/pid.py).
    position:
      position_p: [0.95, 0.95, 1.0]      # MPC_XY_P, MPC_Z_P
      velocity_p: [1.8, 1.8, 4.0]        # MPC_XY_VEL_P_ACC, MPC_Z_VEL_P_ACC
      velocity_i: [0.4, 0.4, 2.0]        # MPC_XY_VEL_I_ACC, MPC_Z_VEL_I_ACC
      velocity_d: [0.2, 0.2, 0.0]        # MPC_XY_VEL_D_ACC, MPC_Z_VEL_D_ACC
      velocity_d_cutoff_hz: 5.0          # MPC_VELD_LP (PX4 up to v1.11)
      velocity_max_xy_mps: 12.0          # MPC_XY_VEL_MAX
      velocity_max_up_mps: 3.0           # MPC_Z_VEL_MAX_UP
      velocity_max_down_mps: 1.5         # MPC_Z_VEL_MAX_DN
    attitude:
      attitude_p: [6.5, 6.5, 2.8]        # MC_ROLL_P, MC_PITCH_P, MC_YAW_P
      rate_max_rad_s: [3.84, 3.84, 3.49] # MC_ROLLRATE_MAX, MC_PITCHRATE_MAX 220 deg/s, MC_YAWRATE_MAX 200 deg/s
      rate_p: [30.0, 30.0, 4.0]          # MC_*RATE_P 0.15, 0.15, 0.2 x A
      rate_i: [40.0, 40.0, 2.0]          # MC_*RATE_I 0.2, 0.2, 0.1 x A
      rate_d: [0.6, 0.6, 0.0]            # MC_*RATE_D 0.003, 0.003, 0 x A
      rate_i_max_rad_s2: [60.0, 60.0, 6.0]  # MC_*R_INT_LIM 0.3 x A
      rate_d_cutoff_hz: 30.0             # IMU_DGYRO_CUTOFF
plant:
  rotorpy:
    airframe: hummingbird        # rotorpy.vehicles.hummingbird_params
    mass_scale: 1.0
    inertia_scale: [1.0, 1.0, 1.0]
    aero_scale: 1.0              # every aerodynamic coefficient of the airframe x this
    aero: true                   # rotorpy's aerodynamics on (drag, rotor drag, inflow, translational lift)
    gravity_mps2: 9.81
    sensor_noise:                # as config/f450.yaml (motion-capture grade)
      position_m: 0.005
      velocity_mps: 0.02
      attitude_rad: 0.003
      rate_rad_s: 0.002
