# An ablation, not a profile to fly: paper_tuned's FT-RASMC without its horizontal disturbance cancellation
# (docs/ft-rasmc.md Sec. 7, "What is left on paper_helix"). The x and y observers run at 0.01 rad/s, so their
# estimate stays near zero; the noise schedule, which would speed them up, and the velocity-bias correction,
# which reads their velocity, are off. The vertical observer keeps its 40 rad/s.
base: paper_tuned
name: ablation_ftrasmc_no_horizontal_cancellation
controllers:
  ftrasmc:
    position:
      observer_noise_budget_mps2: 0.0
      observer_bandwidth_rad_s: [0.01, 0.01, 40.0]
      velocity_bias_time_constant_s: 0.0
