"""``make demo``: the paper scenario, all four controllers, metrics tables and figures.

Flies ``paper_helix`` on the paper plant with the paper's own gains and with the named
re-tuned profile, and writes everything under ``out/demo/``.
"""

from __future__ import annotations

import sys

from rasmc_offboard import cli


def main() -> int:
    for profile in ("paper", "paper_tuned"):
        print(f"\n## paper_helix, paper plant, profile {profile}\n", flush=True)
        code = cli.main(["compare", "--scenario", "paper_helix", "--plant", "paper", "--config", profile,
                         "--json", f"out/demo/{profile}/compare.json", "--out", f"out/demo/{profile}"])
        if code != 0:
            return code
    print("\nMetrics JSON and figures: out/demo/")
    return 0


if __name__ == "__main__":
    sys.exit(main())
