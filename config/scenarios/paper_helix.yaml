# Paper Section 4, Figures 3-8: the helix under disturbances from 5 s and actuator faults from 10 s.
# The paper gives neither the initial state nor the duration: we start at rest at the origin and run 20 s.
name: paper_helix
description: Helix x=3cos t, y=3sin t, z=2+0.5t, psi_d=0.5; d_i=sin(3 pi t) from 5 s; f_i=2 sin(3 pi t) from 10 s.
plant: paper
duration_s: 20.0
trajectory:
  kind: helix
  center_m: [0.0, 0.0, 2.0]
  radius_m: 3.0
  omega_rad_s: 1.0
  climb_mps: 0.5
  yaw_rad: 0.5
initial:
  position_m: [0.0, 0.0, 0.0]
  yaw_rad: 0.0
phases:
  - {name: nominal, start_s: 2.0, end_s: 5.0}
  - {name: disturbance, start_s: 5.0, end_s: 10.0}
  - {name: fault, start_s: 10.0, end_s: 20.0}
disturbances:
  - start_s: 5.0
    signal: {amplitude: 1.0, frequency_hz: 1.5}     # sin(3 pi t) on all six channels
    axes: [x, y, z, roll, pitch, yaw]
actuator_faults:
  - start_s: 10.0
    effectiveness: 1.0
    bias: {amplitude: 2.0, frequency_hz: 1.5}       # f_1..f_4 = 2 sin(3 pi t)
    inputs: [thrust, roll, pitch, yaw]
