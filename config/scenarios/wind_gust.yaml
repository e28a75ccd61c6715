# Paper Sec. 4.2's strong-wind case: wind above 5 m/s on the prototype circle (the paper reports
# a 0.3 m oscillation). The paper does not describe the wind: we add 1-cosine gusts to a 3 m/s
# steady wind so that the total reaches 7 m/s along the wind, 5.8 m/s across it and carries a
# 1 m/s downdraft, each gust 2 s long, with light turbulence throughout.
name: wind_gust
description: Circle r = 1 m at 2.5 m in 3 m/s wind with 1-cosine gusts to 7 m/s (paper Sec. 4.2, wind > 5 m/s).
plant: f450
duration_s: 30.0
trajectory:
  kind: circle
  center_m: [0.0, 0.0, 2.5]
  radius_m: 1.0
  omega_rad_s: 1.0
  yaw_rad: 0.0
initial:
  position_m: [1.0, 0.0, 2.5]
  yaw_rad: 0.0
phases:
  - {name: transient, start_s: 0.0, end_s: 5.0}
  - {name: steady_wind, start_s: 5.0, end_s: 10.0}
  - {name: gusts, start_s: 10.0, end_s: 30.0}
wind:
  steady_mps: [3.0, 0.0, 0.0]
  turbulence_std_mps: 0.3
  turbulence_time_constant_s: 2.0
  gusts:
    - {start_s: 10.0, duration_s: 2.0, peak_mps: [4.0, 0.0, 0.0]}    # along the wind: 7 m/s
    - {start_s: 16.0, duration_s: 2.0, peak_mps: [0.0, 5.0, 0.0]}    # across it: |(3, 5)| = 5.8 m/s
    - {start_s: 22.0, duration_s: 2.0, peak_mps: [3.0, 0.0, -1.0]}   # 6 m/s with a 1 m/s downdraft
sensor_noise: true
