# Hold where control began for 30 s: the default of `rasmc-offboard fly` in the field. In the
# field the point is where the pilot handed over; with --auto (sitl) the autopilot's own takeoff
# brings the vehicle to the start height of 2.5 m first.
name: hover
description: Hold position and heading where the node took control.
plant: paper
duration_s: 30.0
trajectory:
  kind: hover
  center_m: [0.0, 0.0, 2.5]
initial:
  position_m: [0.0, 0.0, 2.5]
phases:
  - {name: hold, start_s: 5.0, end_s: 30.0}
