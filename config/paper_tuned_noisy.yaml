# paper_tuned with FT-RASMC's position observer set for sensor noise: for the campaign's draws (noise up to
# 2x the F450 profile's, 0-20 ms latency) rather than the noise-free paper_helix of the benchmarks.
# By 20-draw campaigns (rasmc-offboard campaign --scenario paper_helix --plant paper --config C --runs 20
# --seed 0), position observer bandwidth {10, 15, 20, 30, 40} rad/s with the attitude's 50: success 65, 35,
# 20, 5, 5 % (LQR: 60 %); the price on the noise-free paper_helix (README "Results"): 10 rad/s cannot follow
# the 1.5 Hz disturbance. Everything else is paper_tuned's.
base: paper_tuned
name: paper_tuned_noisy
controllers:
  ftrasmc:
    position:
      observer_bandwidth_rad_s: [10.0, 10.0, 10.0]
