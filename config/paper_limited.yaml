# The paper's vehicle and printed gains (config/paper.yaml) under the limits this project adds for a fair
# comparison on a real vehicle; not in the paper. What the printed gains do under them: README "Results".
base: paper
name: paper_limited
description: Paper Section 4 numbers with tilt, thrust and torque limits the paper does not have.
limits:
  tilt_max_rad: 0.7               # 40 deg
  thrust_min_n: 0.0
  thrust_max_n: 30.0              # 2.5x weight
  torque_max_nm: [50.0, 50.0, 50.0]   # 40 rad/s^2 on the paper's 1.25 kg m^2
  vertical_accel_min_mps2: 1.0    # never command less than 1 m/s^2 of upward specific thrust
