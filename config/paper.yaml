# The paper's vehicle and controller (Wu, Ling & Shi 2025, Section 4), exactly as printed: no limits the
# paper does not have (see limits below).
# Units are in the key names; angles in radians. See shared/docs/paper-math.md for the typos fixed.
name: paper
description: >
  Paper Section 4 numbers. Ixx = Iyy = Izz = 1.25 kg m^2 is the paper's value (40-100x a real
  F450); keep it here to reproduce the paper and never in f450.yaml.
vehicle:
  mass_kg: 1.2
  gravity_mps2: 9.81
  inertia_kgm2: [1.25, 1.25, 1.25]
  drag_translational_ns_m: [0.02, 0.02, 0.02]        # kx, ky, kz
  drag_rotational_nms_rad: [1.49e-3, 1.35e-2, 1.6e-4] # k1, k2, k3
  hover_thrust_normalised: 0.5
loops:
  position_hz: 50       # paper Sec. 4.2
  attitude_hz: 200      # paper Sec. 4.2
  physics_dt_s: 0.001
limits:
  # The paper has no actuator limits. The schema needs a value for each, so each is set where no
  # controller reaches it on paper_helix (largest commanded, any controller: tilt 0.96 rad, thrust 66 N,
  # torque 4.3 kN m; test_papers_printed_gains_fly_the_helix_without_limits in tests/test_rasmc.py
  # checks RASMC's margin). The limits this project flew before (torque 50 N m) are paper_limited.yaml.
  tilt_max_rad: 1.4               # 80 deg: the schema's ceiling is 1.5
  thrust_min_n: 0.0
  thrust_max_n: 100.0             # 8.5x weight; also the bridge's full thrust (hover = 0.118) on this profile
  torque_max_nm: [10000.0, 10000.0, 10000.0]   # 8000 rad/s^2 on 1.25 kg m^2
  vertical_accel_min_mps2: 0.001  # u_z > 0 only: Eq. 48-49 need it (the paper divides by u_z)
command_filter:
  natural_frequency_rad_s: 80.0   # paper silent; critically damped; lag 25 ms at the 1.5 Hz disturbance
  damping: 1.0
controllers:
  rasmc:
    # Paper Sec. 4. "k_i = 5 (i = 2, 3, 4)" matches no symbol of the control laws (k1..k3 are the
    # drag coefficients being estimated): we read it as unused. a = 2 (printed a_eps, eps = x, y, z)
    # is the reaching gain of the attitude laws, the only place `a` appears.
    position:
      c: [1.5, 1.5, 1.5]
      h: [1.5, 1.5, 1.5]
      b: [0.5, 0.5, 0.5]
      gamma: [0.4, 2.0, 0.5]       # gamma_x, gamma_y, gamma_z (drag adaptation)
      lam: [1.2, 1.2, 1.5]         # lambda_x, lambda_y, lambda_z (bound adaptation)
      drag_initial: [0.0, 0.0, 0.0]
      drag_max: [1.0, 1.0, 1.0]    # projection: 50x the true 0.02
      sigma_initial: [0.0, 0.0, 0.0]
      sigma_max: [10.0, 10.0, 10.0]
      deadzone: 0.0
    attitude:
      c: [1.5, 1.5, 1.5]
      a: [2.0, 2.0, 2.0]
      b: [0.5, 0.5, 0.5]
      gamma: [0.05, 0.01, 0.01]    # gamma_phi, gamma_theta, gamma_psi
      lam: [0.01, 0.01, 0.01]      # lambda_phi, lambda_theta, lambda_psi
      drag_initial: [0.0, 0.0, 0.0]
      drag_max: [1.0, 1.0, 1.0]
      sigma_initial: [0.0, 0.0, 0.0]
      sigma_max: [10.0, 10.0, 10.0]
      deadzone: 0.0
  ftrasmc:
    # Not the paper's: the fault-tolerant RASMC beside it (docs/ft-rasmc.md), with the gains chosen on
    # config/paper_tuned.yaml (see there). Every gain is per unit of mass or inertia.
    position:
      c: [3.5, 3.5, 3.5]
      h: [3.5, 3.5, 3.5]
      b: [0.5, 0.5, 0.5]
      observer_bandwidth_rad_s: [40.0, 40.0, 40.0]   # the ceiling: the noise sets it (budget below)
      observer_noise_budget_mps2: 0.03
      gamma: [0.02, 0.02, 0.02]
      drag_leak: 0.2
      drag_max_per_s: [0.1, 0.1, 0.1]   # 6x the paper's drag per unit mass (0.017 /s)
      lam: [0.3, 0.3, 0.3]
      sigma_leak: 1.0
      sigma_max: [2.0, 2.0, 2.0]
      lag_lumped_max_rad: 0.05
      lag_phase_in_s: 0.5
      surface_authority: 0.5   # beyond the knee 2 A / c^2 the surface brakes with half the tilt authority
    attitude:
      c: [25.0, 25.0, 25.0]
      a: [40.0, 40.0, 40.0]
      b: [0.5, 0.5, 0.5]
      observer_bandwidth_rad_s: [50.0, 50.0, 50.0]
      gamma: [0.02, 0.02, 0.02]
      drag_leak: 0.2
      drag_max_per_s: [0.1, 0.1, 0.1]   # 10x the paper's largest, k2 / Iyy = 0.011 /s
      lam: [0.3, 0.3, 0.3]
      sigma_leak: 1.0
      sigma_max: [4.0, 4.0, 4.0]
      fault_time_constant_s: 0.1
      surface_authority: 0.5   # beyond the knee the surface brakes with half the torque authority
  # Baselines. Same limits, same command filter and the same reference feed-forward as RASMC where the
  # method has one (trajectory acceleration on position, the filter's angle/rate/acceleration on attitude;
  # the PX4-style PID uses neither filter nor attitude feed-forward, as PX4 does not).
  # ADRC and LQR are tuned by one procedure: a bandwidth per loop, w_p (position) and w_a (attitude),
  # searched on the grid w_p in {1.5, 2, 2.5, 3, 3.5, 4, 5} x w_a in {10, 15, 20, 25, 30, 40, 50} rad/s
  # with the cascade rule w_a >= 3 w_p; the pick is the lowest RMS position error over the nominal
  # phase (2-5 s) of paper_helix, among the points whose max error stays below 1 m in its disturbance
  # and fault phases (no divergence). w_a = 50 diverges for most w_p (the 200 Hz loop's delay).
  # RASMC's own nominal position error dynamics, (s + 1.5)^2, are the grid's first row; they lose to
  # faster loops for both baselines (nominal RMS 0.31 m), so matching them would make the baselines weak.
  adrc:
    # Gao 2003: kp = w_c^2, kd = 2 w_c; observer poles all at -w_o with w_o = 4 w_c (Gao: 3-10 x).
    # Picked (w_p, w_a) = (3, 25): nominal RMS 0.014 m. Sensitivity: w_p >= 3.5 makes the position
    # ESO (w_o >= 14 rad/s at 50 Hz) diverge under the 1.5 Hz disturbance or fault for several w_a.
    position_bandwidth_rad_s: [3.0, 3.0, 3.0]
    position_observer_bandwidth_rad_s: [12.0, 12.0, 12.0]
    attitude_bandwidth_rad_s: [25.0, 25.0, 25.0]
    attitude_observer_bandwidth_rad_s: [100.0, 100.0, 100.0]
  lqr:
    # R = 1 and Q = diag(w^4, 2 w^2) on [e, e'] make the optimal loop's poles a double pole at -w
    # (|p(j omega)|^2 = (omega^2 + w^2)^2), so the bandwidth grid above is a grid of Q. With the integral
    # state, Q = diag(w^4 wi^2, w^4 + 2 w^2 wi^2, 2 w^2 + wi^2) puts the poles at -w, -w, -wi; searched
    # with wi = w/4 it lost (best nominal RMS 0.16 m: it winds up in the 3.6 m start transient), so
    # the integral weight is 0 (no integral state). Picked (w_p, w_a) = (3.5, 30): nominal RMS 0.010 m.
    position_q_integral: [0.0, 0.0, 0.0]
    position_q_error: [150.0625, 150.0625, 150.0625]   # 3.5^4
    position_q_rate: [24.5, 24.5, 24.5]                # 2 x 3.5^2
    position_r: 1.0
    position_integral_max_mps2: 3.0
    attitude_q_error: [810000.0, 810000.0, 810000.0]   # 30^4
    attitude_q_rate: [1800.0, 1800.0, 1800.0]          # 2 x 30^2
    attitude_r: 1.0
  pid:
    # PX4 multicopter defaults (shared/docs/f450-params.md), untuned: what a user would otherwise fly.
    # Velocity gains are PX4's (already m/s^2 per m/s). Rate gains are PX4's normalised-torque gains
    # times A = (200, 200, 20) rad/s^2, the angular acceleration one unit of PX4's normalised torque
    # gives on an F450 (rasmc_offboard/core/controllers/pid.py): this keeps the closed-loop rate dynamics
    # PX4's defaults have on an F450, whatever the inertia (the paper's 1.25 kg m^2 included).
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

# The paper's fault (2 sin(3 pi t) N m on every axis from 10 s) forces a 1.5 Hz attitude swing of
# +-0.2-0.6 rad by design (ADRC: 1.2 rad peak to peak), and it goes on after the trajectory while the node brakes to rest: the
# oscillation guard is set to catch only a divergence here, not the scenario's own forcing.
safety:
  oscillation_max_rad: 2.0
