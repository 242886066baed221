"""The sensor study: which radar change (wider cone, more bins, more range) the reactive laws need
in dense fields.

The paper's method "begins to break down" in dense fields, "pointing to a need for better sensor
resolution or a larger FOV angle". This package measures it: every reactive law is flown over the
2D forest (0.01-0.08 trees/m^2) and the 3D mixed field (density scale 0.5-3) with the radar's
field of view (20-120 deg), angular bins (1-8) and range (5-30 m) varied one at a time around the
paper's sensor (15 m, 40 deg, 1 bin), plus a small joint grid, on the same seeded fields in every
cell. With several bins the laws read the nearest bin's range and bearing (NOT the paper's, see
:class:`radar_avoid_gym.baselines.policy.Perception`); the min-range reading, what a one-bin radar
of the same cone reports, measures whether the laws use the extra bins at all.

>>> from radar_avoid_gym.sensorstudy import quick_plan, run_study
>>> res = run_study(quick_plan(), "out/sensors-quick/cells")   # cached: a rerun resumes

Modules: :mod:`.plan` (sensors, fields, cells, the full and quick sizes), :mod:`.runner` (running
and caching cells), :mod:`.report` (the Markdown tables), :mod:`.plots` (the PNGs), :mod:`.cli`
(``radar-avoid sensors``).
"""

from .plan import FOREST, MIXED, PAPER_SENSOR, Cell, Sensor, StudyField, StudyPlan, full_plan, make_plan, quick_plan
from .runner import CellResult, StudyResult, run_study

__all__ = [
    "FOREST",
    "MIXED",
    "PAPER_SENSOR",
    "Cell",
    "Sensor",
    "StudyField",
    "StudyPlan",
    "full_plan",
    "make_plan",
    "quick_plan",
    "CellResult",
    "StudyResult",
    "run_study",
]
