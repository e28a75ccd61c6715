# The paper's vehicle and RASMC structure with re-tuned gains (a named profile beside the paper's own).
# Why: under this project's limits (paper_limited.yaml, torque 50 N m) the paper's gains diverge on paper_helix:
# the start saturates the torque and the slow attitude surface (c = 1.5, a = 2) does not recover (README "Results").
# We keep every law as printed and re-tune only gains, by the procedure the baselines got
# (config/paper.yaml): a grid, picked by the lowest RMS position error in paper_helix's nominal phase
# among the points that stay stable (< 1 m) in its disturbance and fault phases:
#   position c in {1.5, 2.5, 3.5} x h in {1.5, 2.5, 3.5} x attitude (c, a) in {(20, 40), (30, 60)}.
# Pick: position c = 2.5, h = 3.5; attitude c = 30, a = 60 (error poles 30 and 60 rad/s, a fifth of the
# 200 Hz loop rate and above). c >= 3.5 with h >= 2.5 diverges from the 3.6 m start. Projection bounds
# on the disturbance-bound estimates sit just above the largest lumped disturbance paper_helix applies
# (2.6 m/s^2 and 2.6 rad/s^2).
base: paper_limited
name: paper_tuned
controllers:
  rasmc:
    position:
      c: [2.5, 2.5, 2.5]
      h: [3.5, 3.5, 3.5]
      sigma_max: [4.0, 4.0, 4.0]
    attitude:
      c: [30.0, 30.0, 30.0]
      a: [60.0, 60.0, 60.0]
      sigma_max: [4.0, 4.0, 4.0]
  ftrasmc:
    # Fault-tolerant RASMC (docs/ft-rasmc.md): the paper's surfaces and drag laws plus a disturbance observer,
    # leakage and saturation-frozen adaptation; every gain per unit of mass or inertia. Chosen by hand-run
    # grids on paper_helix (paper plant, this profile), judged by the worst ratio, over the three phases,
    # of its max and RMS position error to the best baseline's:
    # - position c = h = 3.5: the error dynamics (s + 3.5)^2 of LQR's pick; observer bandwidth in
    #   {12, 20, 30, 40, 60}: 12-20 cannot follow the 1.5 Hz disturbance (it loses the disturbance phase),
    #   60 loses the start transient; 40 picked;
    # - lag_lumped_max_rad in {0, 0.02, 0.05, 0.1} x lag_phase_in_s in {0.5, 1, 2}: 0 leaves the inner loop's
    #   lag uncompensated (nominal RMS 0.013 m against LQR's 0.010), 0.1 loses the fault phase; 0.05, 0.5 picked
    #   (this grid and the next line: with the attitude gains then, (30, 60));
    # - drag gamma 0.5 ran the z drag estimate to its projection in the 3.6 m start; 0.02 does not.
    # - attitude (c, a) in {(30, 60), (25, 50), (20, 60), (25, 40), (20, 40), (15, 30), (10, 20)} x observer
    #   {30, 50, 100}, each also flown with 5, 10, 15 and 20 ms of state latency (run_offline's sensor delay
    #   line): RASMC's (30, 60) wins without latency and diverges with 5 ms; (25, 40), observer 50 rad/s, is
    #   the fastest that beats every baseline without latency and survives 10 ms (LQR: 10 ms too).
    # - surface_authority in {0, 0.3, 0.5} per loop, by 20-draw campaigns (seed 0, paper_helix): with the
    #   paper's linear surface everywhere 18 of 20 draws crash in the start transient (the torque-limited
    #   attitude cannot brake from the sliding motion e' = -c e); 0.5 on both loops, 0 of 20, and paper_helix
    #   still beats every baseline. What still failed those draws was the position observer against the
    #   sensor noise (40 rad/s loses 8 of 10 draws to 0.5 mm of position noise; a fixed 10 rad/s,
    #   paper_tuned_noisy.yaml, cannot follow the 1.5 Hz disturbance):
    # - observer_noise_budget_mps2: the position observer is as fast as the measured noise allows, 40 rad/s
    #   at most (docs/ft-rasmc.md Sec. 3). Budget in {0.015, 0.03, 0.06} m/s^2 by 40-draw campaigns (seed 0,
    #   paper_helix, this profile): success 35, 34, 34 of 40; 0.03 picked (10 rad/s at 1.5 mm of noise).
    position:
      c: [3.5, 3.5, 3.5]
      h: [3.5, 3.5, 3.5]
      b: [0.5, 0.5, 0.5]
      observer_bandwidth_rad_s: [40.0, 40.0, 40.0]   # the ceiling: what the noise-free helix gets
      observer_noise_budget_mps2: 0.03
      gamma: [0.02, 0.02, 0.02]
      drag_leak: 0.2
      drag_max_per_s: [0.1, 0.1, 0.1]   # 6x the paper's drag per unit mass (0.017 /s)
      lam: [0.3, 0.3, 0.3]
      sigma_leak: 1.0
      sigma_max: [2.0, 2.0, 2.0]
      lag_lumped_max_rad: 0.05
      lag_phase_in_s: 0.5
      # Behind an autopilot's attitude loop (docs/ft-rasmc.md Sec. 3, "the delivery gap"): T_g in {0.5, 1, 2, 4} s
      # over the bridge's PX4 on paper_helix, attitude and rate setpoints: lower than every baseline in 1 / 2 /
      # 3 / 2 of the 6 phases; 2 picked (0: none, fault phase 0.112 / 0.063 m with attitude setpoints, 0.077 /
      # 0.044 at 2).
      delivery_gap_time_constant_s: 2.0
      # The measured velocity loses its mean against the observers' (docs/ft-rasmc.md Sec. 3, "a velocity that
      # is not the position's derivative"): PX4 SIH's estimator reports one 0.06-0.27 m/s off, and its
      # fitted circle flew 0.708 / 0.342 m without this, 0.355-0.396 / 0.194-0.205 with it (five flights). Over
      # the bridge (no such bias) 2 s moves the tables by a few millimetres either way.
      velocity_bias_time_constant_s: 2.0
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
