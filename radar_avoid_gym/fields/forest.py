"""``forest``: trees at uniformly random positions (the paper's "random points" field, fig. 5).

2D trees are :class:`~radar_avoid_gym.geometry.Circle` s, 3D trees are vertical
:class:`~radar_avoid_gym.geometry.Cylinder` trunks (made as packed rows; the primitives on demand)
from the ground (z = 0) to ``tree_height``. Metres, world frame.

Endpoints: by default the paper's fixed start (0, 35) and goal (100, 100)
(at z = ``altitude``, default 5 m -- among the trunks -- in 3D); ``jitter`` > 0
draws the default endpoints within that horizontal radius of those points.
The trees fill the box around start and goal padded by ``padding`` (default
20 m); their number is ``round(density * area)``, so it scales with the area.
A tree whose centre falls within ``tree_radius + 1.5 m`` (plus the jitter
radius) of an endpoint is redrawn elsewhere, so the count is kept.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from radar_avoid_gym.geometry.compiled import OBS_COLS
from radar_avoid_gym.geometry.kinds import CIRCLE, CYLINDER

from .base import (
    option_spec,
    CLEARANCE_MARGIN,
    Field,
    Option,
    altitude_option,
    check_count,
    check_dim,
    field_bounds,
    finish_rows,
    jitter_endpoints,
    jitter_option,
    padding_option,
    parse_options,
    real,
    region_around,
    resolve_endpoints,
    rows_world,
    sample_away,
)

NAME = "forest"
DIMS = frozenset({2, 3})
DEFAULT_START_XY = (0.0, 35.0)
DEFAULT_GOAL_XY = (100.0, 100.0)


@option_spec
def _spec(dim: int) -> dict:
    spec = {
        "density": Option(0.01, real(0.0, 0.2, "trees/m^2")),
        "tree_radius": Option(0.25, real(0.0, 3.0, "m")),
        "padding": padding_option(),
        "jitter": jitter_option(0.0),
    }
    if dim == 3:
        spec["tree_height"] = Option(15.0, real(0.0, 200.0, "m", lo_open=True))
        spec["altitude"] = altitude_option(5.0)
    return spec


def generate(dim: int, rng: np.random.Generator, start: Any = None, goal: Any = None, **options: Any) -> Field:
    """A random forest.

    Options: ``density`` (trees/m^2, [0, 0.2], default 0.01 = 100 per hectare),
    ``tree_radius`` (m, [0, 3], default 0.25; 0 gives point trees in 2D, see :class:`Circle`), ``padding`` (m, default 20),
    ``jitter`` (m, default 0); 3D: ``tree_height`` (m, default 15),
    ``altitude`` (m, z of the default endpoints, default 5).
    """
    dim = check_dim(NAME, dim, DIMS)
    opt = parse_options(NAME, options, _spec(dim))
    s, g, s_free, g_free = resolve_endpoints(
        NAME, dim, start, goal, DEFAULT_START_XY, DEFAULT_GOAL_XY, opt.get("altitude", 0.0)
    )
    j_s = opt["jitter"] if s_free else 0.0
    j_g = opt["jitter"] if g_free else 0.0
    lo, hi = region_around(s, g, opt["padding"])
    area = float(hi[0] - lo[0]) * float(hi[1] - lo[1])
    n = check_count(NAME, "trees", opt["density"] * area)
    r = opt["tree_radius"]
    # redraw trees that crowd an endpoint; the jitter radius is added per endpoint
    avoid = np.stack([s[:2], g[:2]])
    keep = r + CLEARANCE_MARGIN + max(j_s, j_g)
    xy, ok = sample_away(rng, n, lo, hi, avoid, keep)
    if not ok.all():
        xy = xy[ok]
    # packed rows straight away (radar_avoid_gym.geometry.packed); primitives only when asked for
    rows = np.zeros((len(xy), OBS_COLS))
    rows[:, 1:3] = xy
    if dim == 2:
        rows[:, 0] = CIRCLE
        rows[:, 3] = r
        top = 0.0
    else:
        h = opt["tree_height"]
        rows[:, 0] = CYLINDER
        rows[:, 3:6] = (r, 0.0, h)
        top = h
    bounds = field_bounds(lo, hi, dim, s, g, top, opt["padding"])
    if j_s > 0.0 or j_g > 0.0:
        s, g = jitter_endpoints(NAME, dim, rows_world(dim, rows, None, bounds), rng, s, g, j_s, j_g, bounds)
    return finish_rows(NAME, dim, rows, None, s, g, bounds, CLEARANCE_MARGIN)
