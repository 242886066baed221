"""``python -m radar_avoid_gym.guarantees`` = ``radar-avoid guarantees``."""

import sys

from .cli import main

sys.exit(main())
