"""``python -m sim_bridge``: the same as ``rasmc-sim-bridge``."""

from sim_bridge.cli import run

run()
