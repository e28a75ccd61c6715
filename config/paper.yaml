# The paper's vehicle and controller (Wu, Ling & Shi 2025, Section 4), exactly as printed.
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
  # Not in the paper; the same for every controller so the comparison is fair.
  tilt_max_rad: 0.7               # 40 deg
  thrust_min_n: 0.0
  thrust_max_n: 30.0              # 2.5x weight
  torque_max_nm: [50.0, 50.0, 50.0]   # 40 rad/s^2 on the paper's 1.25 kg m^2
  vertical_accel_min_mps2: 1.0    # never command less than 1 m/s^2 of upward specific thrust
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
