# Paper Sec. 4.2's prototype test: a circle of radius 1 m at 2.5 m height in wind below 5 m/s
# (the paper reports a maximum deviation of 0.15 m). The paper gives neither the circle's speed
# nor the wind's make-up: we fly it at 1 rad/s (1 m/s, the helix's rate) in a 3 m/s steady wind
# from the west plus turbulence of 0.6 m/s per axis (3 sigma: 4.8 m/s peak), 2 s correlation time.
# The vehicle starts hovering at the circle's start point, (1, 0, 2.5).
name: prototype_circle
description: Circle r = 1 m at 2.5 m, 1 rad/s; steady wind 3 m/s east + turbulence 0.6 m/s (paper Sec. 4.2).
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
  - {name: tracking, start_s: 5.0, end_s: 30.0}
wind:
  steady_mps: [3.0, 0.0, 0.0]
  turbulence_std_mps: 0.6
  turbulence_time_constant_s: 2.0
sensor_noise: true
