"""``python -m radar_avoid_gym.figures [OUT] [--quick]``: the same run as ``radar-avoid figures``."""

from __future__ import annotations

import sys

from radar_avoid_gym.figures.runner import main

if __name__ == "__main__":  # pragma: no cover
    args = [a for a in sys.argv[1:] if a != "--quick"]
    rep = main(args[0] if args else "figures_out", quick="--quick" in sys.argv)
    print(rep.claims_markdown())
