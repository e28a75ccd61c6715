# The link from the autopilot to the companion goes silent at 8 s and stays silent. The node must
# notice within its telemetry timeout (0.3 s), stop streaming and hand back; PX4's own offboard-loss
# failsafe (COM_OF_LOSS_T) is the second line of defence.
name: telemetry_loss
description: Circle r = 1 m at 2 m; telemetry to the node stops at 8 s.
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
  - {name: before_loss, start_s: 4.0, end_s: 8.0}
link:
  telemetry_dropouts:
    - {start_s: 8.0}
