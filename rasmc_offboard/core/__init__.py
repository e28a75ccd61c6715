"""What the vehicle and the laboratory share: controllers, trajectories, frames, types, the profile and
scenario schemas, safety limits and the autopilots' mode tables. Imports neither `onboard`, `lab`
nor the simulator."""
