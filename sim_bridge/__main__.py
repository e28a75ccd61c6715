"""``python -m sim_bridge``: the same as ``rasmc-sim-bridge``."""

import sys

from sim_bridge.cli import main

sys.exit(main())
