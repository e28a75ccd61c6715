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
