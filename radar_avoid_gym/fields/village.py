"""``village``: low houses scattered at random (3D only).

Houses are :class:`Box` es standing on the ground (made as packed rows; the primitives on demand): footprint sides uniform in
[6, 12] m, heights uniform in [3, 8] m, yaw uniform in [0, pi), centres
uniform in the box around start and goal padded by ``padding`` (default
20 m); their number is ``round(density * area)``. Houses may overlap (a
cluster reads as one larger building).

Endpoints: default start (0, 35) and goal (100, 100) at a low altitude
(``altitude``, default 4 m, below most roofs), so flying over the houses is an
option. A house whose footprint could come within 1.5 m (plus the jitter
radius) of an endpoint, horizontally, is redrawn elsewhere. Metres, world frame.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from radar_avoid_gym.geometry.compiled import OBS_COLS
from radar_avoid_gym.geometry.kinds import BOX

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

NAME = "village"
DIMS = frozenset({3})
DEFAULT_START_XY = (0.0, 35.0)
DEFAULT_GOAL_XY = (100.0, 100.0)
#: Ranges of house footprint side and height, m.
SIDE_RANGE = (6.0, 12.0)
HEIGHT_RANGE = (3.0, 8.0)


@option_spec
def _spec(dim: int) -> dict:
    return {
        "density": Option(0.004, real(0.0, 0.02, "houses/m^2")),
        "padding": padding_option(),
        "jitter": jitter_option(0.0),
        "altitude": altitude_option(4.0),
    }


def generate(dim: int, rng: np.random.Generator, start: Any = None, goal: Any = None, **options: Any) -> Field:
    """A village of low houses.

    Options: ``density`` (houses/m^2, [0, 0.02], default 0.004), ``padding``
    (m, default 20), ``jitter`` (m, default 0), ``altitude`` (m, z of the
    default endpoints, default 4).
    """
    dim = check_dim(NAME, dim, DIMS)
    opt = parse_options(NAME, options, _spec(dim))
    s, g, s_free, g_free = resolve_endpoints(NAME, dim, start, goal, DEFAULT_START_XY, DEFAULT_GOAL_XY, opt["altitude"])
    j_s = opt["jitter"] if s_free else 0.0
    j_g = opt["jitter"] if g_free else 0.0
    lo, hi = region_around(s, g, opt["padding"])
    n = check_count(NAME, "houses", opt["density"] * float(np.prod(hi - lo)))
    half = rng.uniform(*SIDE_RANGE, size=(n, 2)) / 2.0
    height = rng.uniform(*HEIGHT_RANGE, n)
    yaw = rng.uniform(0.0, np.pi, n)
    keep = np.hypot(half[:, 0], half[:, 1]) + CLEARANCE_MARGIN + max(j_s, j_g)
    xy, ok = sample_away(rng, n, lo, hi, np.stack([s[:2], g[:2]]), keep)
    xy, half, height, yaw = xy[ok], half[ok], height[ok], yaw[ok]  # a house with no room is dropped
    # packed rows straight away (radar_avoid_gym.geometry.packed); primitives only when asked for
    rows = np.zeros((len(xy), OBS_COLS))
    rows[:, 0] = BOX
    rows[:, 1:3], rows[:, 3] = xy, height / 2.0
    rows[:, 4:6], rows[:, 6] = half, height / 2.0
    rows[:, 7], rows[:, 8] = np.cos(yaw), np.sin(yaw)
    bounds = field_bounds(lo, hi, dim, s, g, HEIGHT_RANGE[1], opt["padding"])
    if j_s > 0.0 or j_g > 0.0:
        s, g = jitter_endpoints(NAME, dim, rows_world(dim, rows, None, bounds), rng, s, g, j_s, j_g, bounds)
    return finish_rows(NAME, dim, rows, None, s, g, bounds, CLEARANCE_MARGIN)
