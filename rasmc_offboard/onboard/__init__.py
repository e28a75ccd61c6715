"""What runs on the companion computer: the offboard node, its MAVLink link, telemetry checks,
setpoints, the autopilot client and `--auto` mission, fault plans, the flight log and systemd
integration. Imports `core` only: never `lab`, the simulator, Numba, matplotlib or SciPy."""
