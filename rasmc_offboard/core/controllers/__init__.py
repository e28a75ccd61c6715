"""Controllers: RASMC (the paper), its baselines ADRC and LQR, and a PX4-style cascaded PID."""
