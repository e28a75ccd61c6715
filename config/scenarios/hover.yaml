# Hold where control began for 30 s: the default of `rasmc-offboard fly` in the field.
name: hover
description: Hold position and heading where the node took control.
plant: paper
duration_s: 30.0
trajectory:
  kind: hover
  center_m: [0.0, 0.0, 0.0]
initial:
  position_m: [0.0, 0.0, 0.0]
phases:
  - {name: hold, start_s: 5.0, end_s: 30.0}
