"""``empty``: no obstacles (2D and 3D).

Default start (0, 35) and goal (100, 100) -- the endpoints of the paper's
fig. 5 -- at z = ``altitude`` (default 20 m) in 3D. With ``jitter`` > 0 the
default endpoints are drawn uniformly within that horizontal radius (m) of
those points. Metres, world frame.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .base import (
    option_spec,
    CLEARANCE_MARGIN,
    Field,
    altitude_option,
    check_dim,
    field_bounds,
    finish_field,
    jitter_endpoints,
    padding_option,
    jitter_option,
    parse_options,
    region_around,
    resolve_endpoints,
)

NAME = "empty"
DIMS = frozenset({2, 3})
DEFAULT_START_XY = (0.0, 35.0)
DEFAULT_GOAL_XY = (100.0, 100.0)


@option_spec
def _spec(dim: int) -> dict:
    spec = {"padding": padding_option(), "jitter": jitter_option(0.0)}
    if dim == 3:
        spec["altitude"] = altitude_option(20.0)
    return spec


def generate(dim: int, rng: np.random.Generator, start: Any = None, goal: Any = None, **options: Any) -> Field:
    """A field without obstacles (the ground only, in 3D).

    Options: ``padding`` (m, bounds around start and goal, default 20),
    ``jitter`` (m, default 0), 3D ``altitude`` (m, default 20).
    """
    dim = check_dim(NAME, dim, DIMS)
    opt = parse_options(NAME, options, _spec(dim))
    s, g, s_free, g_free = resolve_endpoints(
        NAME, dim, start, goal, DEFAULT_START_XY, DEFAULT_GOAL_XY, opt.get("altitude", 0.0)
    )
    j = opt["jitter"]
    s, g = jitter_endpoints(NAME, dim, (), rng, s, g, j if s_free else 0.0, j if g_free else 0.0)
    lo, hi = region_around(s, g, opt["padding"])
    bounds = field_bounds(lo, hi, dim, s, g, 0.0, opt["padding"])
    return finish_field(NAME, dim, (), s, g, bounds, CLEARANCE_MARGIN)
