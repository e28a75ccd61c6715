# The paper's vehicle and RASMC structure with re-tuned gains (a named profile beside the paper's own).
# Procedure: with the paper's gains the attitude loop (c = 1.5, a = 2: error poles at 1.5 and 2 rad/s)
# is no faster than the position loop (c = h = 1.5), and the cascade diverges on paper_helix (see README
# "Results"). We keep every law as printed and change only what the cascade needs: attitude surfaces
# ten times faster (c = 20, a = 40: error poles 20 and 40 rad/s, still < 0.2 of the 200 Hz loop rate),
# and projection bounds on the disturbance-bound estimates just above the largest lumped disturbance
# paper_helix applies (2.6 m/s^2, 2.6 rad/s^2). Chosen by hand from a small grid
# (c_att in {10, 20}, a_att = 2 c_att, sigma_max in {2, 4}) on paper_helix's disturbance phase.
base: paper
name: paper_tuned
controllers:
  rasmc:
    position:
      sigma_max: [4.0, 4.0, 4.0]
    attitude:
      c: [20.0, 20.0, 20.0]
      a: [40.0, 40.0, 40.0]
      sigma_max: [4.0, 4.0, 4.0]
