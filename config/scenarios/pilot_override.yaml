# The pilot flips the mode switch to POSCTL at 6 s. The node must see the mode leave OFFBOARD without
# having asked, stop streaming, log it, and never ask for OFFBOARD again in this flight.
name: pilot_override
description: Circle r = 1 m at 2 m; the pilot switches to POSCTL at 6 s.
plant: paper
duration_s: 15.0
trajectory:
  kind: circle
  center_m: [0.0, 0.0, 2.0]
  radius_m: 1.0
  omega_rad_s: 0.5
initial:
  position_m: [1.0, 0.0, 0.0]
phases:
  - {name: before_override, start_s: 4.0, end_s: 6.0}
pilot_switch:
  t_s: 6.0
  mode: POSCTL
