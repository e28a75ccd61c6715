# Paper Sec. 4.2's motor fault on the F450: one motor loses 30 % of its effectiveness (beta = 0.7).
# The paper flew it on the prototype circle and reports a 0.22 m altitude error (safe threshold
# 0.3 m); here it is flown in hover so the fault's effect is not mixed with tracking error.
# Motor 1 (PX4 numbering: front-right, CCW) loses thrust, so the fault also pushes roll, pitch and yaw.
name: motor_loss_30
description: Hover at 2.5 m; motor 1 loses 30 % effectiveness at 10 s (paper Sec. 4.2, beta = 0.7).
plant: f450
duration_s: 20.0
trajectory:
  kind: hover
  center_m: [0.0, 0.0, 2.5]
  yaw_rad: 0.0
initial:
  position_m: [0.0, 0.0, 2.5]
  yaw_rad: 0.0
phases:
  - {name: nominal, start_s: 2.0, end_s: 10.0}
  - {name: fault, start_s: 10.0, end_s: 20.0}
motor_faults:
  - {start_s: 10.0, motor: 1, kind: loss, effectiveness: 0.7}
sensor_noise: true
