# A DJI F450-class quadrotor with Pixhawk + companion computer: nominal model, loops, limits, RASMC
# gains scaled for its inertia, and the true plant for the f450 simulator. Units are in the key names.
# Every number's source is given beside it; "f450-params" is shared/docs/f450-params.md (a survey of
# simulator models and PX4 source, not a measured system identification), "derived" is computed from
# the numbers above it, "assumed" has no source and is the first thing a robustness campaign should vary.
name: f450
description: >
  F450-class quad X, 1.5 kg, 3S, 10-inch props. Nominal model = the plant's own numbers (the plant's
  model error is structural: lag, rotor limits, quadratic drag, full rigid body, wind).
vehicle:
  mass_kg: 1.5                            # f450-params: 1.2-1.7 kg all-up (AirSim 1.635, ctu-mrs 1.7); mid value
  gravity_mps2: 9.81
  inertia_kgm2: [0.015, 0.015, 0.027]     # f450-params: Ixx, Iyy 0.013-0.029 (AirSim derived 0.0135/0.0153); Izz 1.8 x Ixx
  drag_translational_ns_m: [0.25, 0.25, 0.25]   # f450-params: linear 0.2-0.3 N s/m whole vehicle (Gazebo rotorDragCoefficient)
  drag_rotational_nms_rad: [0.01, 0.01, 0.012]  # as plant.f450.drag_rotational_nms_rad (see there)
  # Normalised thrust here is linear in thrust (rasmc_offboard.core.frames): hover / full thrust =
  # 14.72 N / 39.7 N (plant below). Not PX4's throttle, which is not linear in thrust (0.46-0.58, f450-params).
  hover_thrust_normalised: 0.37
  # Quad-X geometry for ftrasmc's motor-fault estimate: as plant.f450 (arm; torque/thrust = 1.87e-7 / 1.1e-5).
  arm_length_m: 0.225
  rotor_torque_ratio_m: 0.017
loops:
  position_hz: 50       # paper Sec. 4.2
  attitude_hz: 200      # paper Sec. 4.2
  physics_dt_s: 0.001   # 1/30 of the motor time constant: RK4 is accurate to well below the sensor noise
limits:
  # The same for every controller. The plant's own ceiling is 4 x 9.93 N = 39.7 N (plant below).
  tilt_max_rad: 0.6                  # 34 deg
  thrust_min_n: 0.0
  thrust_max_n: 36.0                 # 90 % of the rotors' 39.7 N, leaving each motor room for roll/pitch
  # Roll/pitch: at hover two motors can go from 3.68 N to 0 and two to 7.36 N: 4 x 3.68 N x 0.159 m = 2.3 N m.
  # Yaw: 0.017 m x 14.7 N = 0.25 N m at hover (yaw is what the mixer gives up first).
  torque_max_nm: [2.0, 2.0, 0.25]
  vertical_accel_min_mps2: 1.0
command_filter:
  natural_frequency_rad_s: 40.0      # critically damped; a little above the motors' 33 rad/s (tau 0.03 s)
  damping: 1.0
controllers:
  rasmc:
    # Scaled from the paper (config/paper.yaml) as follows.
    # - Attitude surfaces: the paper's c = 1.5, a = 2 (error poles 1.5, 2 rad/s) are slower than the
    #   position loop; here poles at 10 and 20 rad/s, below the motors' 33 rad/s and 1/10 of the
    #   200 Hz loop. These gains are accelerations per unit error, so inertia does not enter.
    # - Drag adaptation: k_hat' = gamma w s / I and k_hat enters as (k_hat / I) w, so the damping per
    #   unit inertia adapts like gamma / I^2: gamma_att = paper gamma x (I_f450 / 1.25)^2 keeps the
    #   paper's adaptation speed (0.05 -> 7.2e-6, 0.01 -> 1.4e-6 on roll/pitch, 0.01 -> 4.7e-6 on yaw).
    #   Same rule on position with mass 1.2 -> 1.5 kg: gamma_pos x (1.5 / 1.2)^2.
    # - Bound adaptation: a torque of the same size is 1.25 / I times the angular acceleration on the
    #   F450, so lambda_att = paper 0.01 x 1.25 / I (0.83 roll/pitch, 0.46 yaw) learns it as fast. With
    #   the paper's 0.01, sigma_hat reaches 0.1 rad/s^2 in 10 s of motor_loss_30 against ~12 needed.
    # - Projection bounds: drag_max about 4x the plant's values; sigma_max above the steady lumped
    #   disturbance motor_loss_30 applies (0.3 x 3.68 N x 0.159 m / 0.015 = 12 rad/s^2 roll/pitch,
    #   0.7 rad/s^2 yaw, 0.74 m/s^2 z) and wind_gust's drag (about 2 m/s^2).
    # - Surfaces: by the baselines' procedure (below): grid position c in {1.5, 2.5, 3.5} x h in
    #   {1.5, 2.5, 3.5} x attitude (c, a) in {(10, 20), (15, 30), (20, 40)}, picked by the lowest RMS
    #   position error over paper_helix's nominal phase on this plant with sensor noise: c = 1.5, h = 3.5,
    #   attitude (10, 20). (Faster gains do better in motor_loss_30 but worse from the helix's start.)
    position:
      c: [1.5, 1.5, 1.5]
      h: [3.5, 3.5, 3.5]
      b: [0.5, 0.5, 0.5]
      gamma: [0.625, 3.125, 0.78]
      lam: [1.2, 1.2, 1.5]
      drag_initial: [0.0, 0.0, 0.0]
      drag_max: [1.0, 1.0, 1.0]
      sigma_initial: [0.0, 0.0, 0.0]
      sigma_max: [4.0, 4.0, 4.0]
      deadzone: 0.0
    attitude:
      c: [10.0, 10.0, 10.0]
      a: [20.0, 20.0, 20.0]
      b: [0.5, 0.5, 0.5]
      gamma: [7.2e-6, 1.4e-6, 4.7e-6]
      lam: [0.83, 0.83, 0.46]
      drag_initial: [0.0, 0.0, 0.0]
      drag_max: [0.04, 0.04, 0.05]
      sigma_initial: [0.0, 0.0, 0.0]
      sigma_max: [20.0, 20.0, 4.0]
      deadzone: 0.0
  ftrasmc:
    # Fault-tolerant RASMC (docs/ft-rasmc.md). Every gain is per unit of mass or inertia, so the position
    # surfaces, adaptation and leakage are config/paper_tuned.yaml's unchanged. What differs, and why:
    # - observer bandwidths: this profile's sensor noise (position 5 mm, attitude 3 mrad) sets them. Searched
    #   on position {6, 10, 14} x attitude {15, 20, 30} rad/s over motor_loss_30, wind_gust and
    #   prototype_circle (the issue's F450 benchmark set): every point with position <= 10 beats the best
    #   baseline in every phase; 14 loses motor_loss_30's nominal phase (noise). Picked 8 and 20 then.
    #   Attitude lowered to 8: with 15-20 ms of measurement latency (the campaign draws 0-20 ms) a 20 rad/s
    #   observer cancelled its own delayed response and went unstable, most before any fault (42 of 45 draws at
    #   15 ms failed). motor_loss_30 campaign, draws 0-99 (--runs 100 --seed 0 --controller ftrasmc),
    #   --config a profile of base: f450 with these two observers; attitude {6, 8, 10, 12, 20} x
    #   position {6, 8}: position 8 with attitude 6 / 8 / 10 / 12 / 20
    #   succeeds in 74 / 73 / 70 / 63 / 42 %; on the benchmark scenarios 8 costs motor_loss_30's fault phase
    #   0.039 -> 0.050 m max (still below every baseline); wind_gust and prototype_circle are unchanged.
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
      # Behind an autopilot's attitude loop (attitude / rate setpoints; docs/ft-rasmc.md Sec. 3, "the delivery
      # gap"): T_g in {0.5, 1, 2, 4} s over the bridge's PX4 on motor_loss_30, wind_gust and prototype_circle,
      # both modes, FT-RASMC lower than every baseline in 10 / 11 / 10 / 10 of their 14 phases (shorter takes
      # up the motor loss's tilt faster: its fault 0.238 / 0.084 m with none, 0.202 / 0.064 at 0.5, 0.214 /
      # 0.071 at 1, 0.221 / 0.076 at 2). Left at 2, paper_tuned's, twice as far below the position loop's
      # crossover: on real PX4 SIH FT-RASMC's fitted circle rang into the oscillation guard (0.5 Hz) in the one
      # flight at 1 s, in 1 of 9 at 2 s and in 2 of 6 without the gap, the same sitting: SIH's margin, which
      # one flight at 1 s cannot tell from the gap's (docs/real-sitl-results.md).
      delivery_gap_time_constant_s: 2.0
      # The measured velocity loses its mean against the observers' (docs/ft-rasmc.md Sec. 3, "a velocity that
      # is not the position's derivative"): PX4 SIH's estimator reports one 0.06-0.27 m/s off, and its
      # fitted circle flew 0.708 / 0.342 m without this, 0.355-0.396 / 0.194-0.205 with it (five flights). Over
      # the bridge (no such bias) 2 s moves the tables by a few millimetres either way.
      velocity_bias_time_constant_s: 2.0
      surface_authority: 0.5   # beyond the knee 2 A / c^2 the surface brakes with half the tilt authority
    attitude:
      c: [10.0, 10.0, 10.0]
      a: [20.0, 20.0, 20.0]
      b: [0.5, 0.5, 0.5]
      observer_bandwidth_rad_s: [8.0, 8.0, 8.0]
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
  f450:
    mass_kg: 1.5                                  # f450-params: 1.2-1.7 kg (AirSim Flamewheel 1.635, ctu-mrs 1.7)
    inertia_kgm2: [0.015, 0.015, 0.027]           # f450-params: Ixx/Iyy 0.013-0.029; Izz 0.015-0.055, 1.5-2 x Ixx
    arm_length_m: 0.225                           # f450-params: AirSim, ctu-mrs (0.23 in one model)
    rotor_thrust_coeff_n_per_rad2_s2: 1.1e-5      # f450-params: 10" prop, 0.93-1.42e-5 (ctu-mrs 1.2216e-7 N/rpm^2)
    rotor_torque_coeff_nm_per_rad2_s2: 1.87e-7    # f450-params: torque/thrust 0.017 m x 1.1e-5 (range 1.5-2.6e-7)
    rotor_speed_max_rad_s: 950.0                  # f450-params: 3S, 950-1000 rad/s (ctu-mrs 9068 rpm); 9.93 N a motor
    rotor_speed_min_rad_s: 0.0                    # assumed: no idle floor (PX4's idle is a throttle setting, not in f450-params)
    motor_time_constant_s: 0.03                   # f450-params: ctu-mrs 0.03 s (PX4 Gazebo 0.0125 up / 0.025 down)
    drag_linear_ns_m: [0.25, 0.25, 0.25]          # f450-params: 0.2-0.3 N s/m (4 rotors x 1e-4 x hover 578 rad/s = 0.23)
    drag_quadratic_ns2_m2: 0.03                   # f450-params: 0.01-0.05 N s^2/m^2 (ctu-mrs)
    # Yaw: derived from the same rotor drag (1e-4 N/(m/s)/(rad/s), f450-params) acting on each rotor's
    # in-plane speed r L: k3 = 4 x 578 rad/s x 1e-4 x 0.225^2 = 0.012. Roll/pitch: assumed, same order
    # (rotor drag does not act on axial motion; inflow damping is not in f450-params).
    drag_rotational_nms_rad: [0.01, 0.01, 0.012]
    gravity_mps2: 9.81
    sensor_noise:
      position_m: 0.005        # f450-params: motion capture 1-10 mm (GPS 0.5-1 m would hide the paper's 0.05 m claims)
      velocity_mps: 0.02       # assumed: an EKF velocity from motion capture; not in f450-params
      attitude_rad: 0.003      # assumed: EKF attitude; not in f450-params
      rate_rad_s: 0.002        # derived: gyro 2e-4 rad/s/sqrt(Hz) (Gazebo iris IMU) x sqrt(100 Hz Nyquist at 200 Hz)
