# paper_tuned with FT-RASMC's position observer fixed at 10 rad/s: the earlier answer to sensor noise, kept as
# the comparison for paper_tuned's noise-scheduled observer (docs/ft-rasmc.md Sec. 3). By 20-draw campaigns
# (rasmc-offboard campaign --scenario paper_helix --plant paper --config C --runs 20 --seed 0), a fixed
# position observer bandwidth of {10, 15, 20, 30, 40} rad/s with the attitude's 50: success 65, 35, 20, 5, 5 %
# (LQR: 60 %); on the noise-free paper_helix 10 rad/s cannot follow the 1.5 Hz disturbance (README "Results").
base: paper_tuned
name: paper_tuned_noisy
controllers:
  ftrasmc:
    position:
      observer_bandwidth_rad_s: [10.0, 10.0, 10.0]
      observer_noise_budget_mps2: 0.0   # fixed
