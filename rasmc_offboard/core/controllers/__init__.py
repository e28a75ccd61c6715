"""Controllers: RASMC (the paper), its baselines ADRC and LQR, and a PX4-style cascaded PID.

``CONTROLLERS`` names them without importing them (numpy and all), so the CLI can parse its
arguments, and ``sitl`` start its bridge, before any controller is loaded (``factory`` builds them)."""

CONTROLLERS = ("rasmc", "ftrasmc", "adrc", "lqr", "pid")
