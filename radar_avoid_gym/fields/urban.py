"""``urban``: square city blocks on a street grid (street canyons), 2D and 3D.

The grid is anchored at the start: street intersections (the centres of the
crossings) lie at ``start + P * (i, j)`` with period
``P = block_size + street_width``, and block ``(i, j)`` fills the square
between four intersections, leaving streets ``street_width`` wide. Each block
is built with probability ``fill``. A built block may be turned by a random
yaw in ``[-yaw_jitter, yaw_jitter]`` rad; a turned block is shrunk so that
its turned footprint still fits its square, so streets keep their width.
2D blocks are :class:`Polygon` rectangles; 3D blocks are :class:`Box` es from
the ground with heights uniform in [10, 40] m.

Endpoints: default start (0, 0); default goal the intersection nearest to
start + (80, 60) (about 100 m away: (90, 60) with the default 30 m period). In 3D both
at z = ``altitude`` (default 5 m, below every roof). Both therefore lie in
streets. A user-given goal need not be an intersection: blocks closer than
1.5 m to it are removed. The blocks cover every grid square that meets the
box around start and goal padded by ``padding`` (default 20 m). Metres, world frame.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from radar_avoid_gym.geometry.primitives import Box, Polygon

from .base import (
    CLEARANCE_MARGIN,
    Field,
    Option,
    altitude_option,
    check_count,
    check_dim,
    field_bounds,
    finish_field,
    padding_option,
    parse_options,
    real,
    region_around,
    resolve_point,
)

NAME = "urban"
DIMS = frozenset({2, 3})
DEFAULT_START_XY = (0.0, 0.0)
NOMINAL_GOAL_OFFSET = (80.0, 60.0)
#: Range of 3D block heights, m.
HEIGHT_RANGE = (10.0, 40.0)


def _spec(dim: int) -> dict:
    spec = {
        "block_size": Option(20.0, real(2.0, 500.0)),
        # streets must leave the intersections clear of blocks by the 1.5 m endpoint margin
        "street_width": Option(10.0, real(2.0 * CLEARANCE_MARGIN + 1.0, 200.0)),
        "fill": Option(0.8, real(0.0, 1.0, "")),
        "yaw_jitter": Option(0.0, real(0.0, math.pi / 4.0, "rad")),
        "padding": padding_option(),
    }
    if dim == 3:
        spec["altitude"] = altitude_option(5.0)
    return spec


def _cell_range(lo: float, hi: float, origin: float, period: float, offset: float, size: float) -> np.ndarray:
    """Indices i of the cells [origin + i P + offset, ... + size] that overlap [lo, hi]."""
    first = math.floor((lo - origin - offset - size) / period) + 1
    last = math.ceil((hi - origin - offset) / period) - 1
    return np.arange(first, last + 1)


def generate(dim: int, rng: np.random.Generator, start: Any = None, goal: Any = None, **options: Any) -> Field:
    """A street grid of blocks.

    Options: ``block_size`` (m, default 20), ``street_width`` (m, >= 4, default 10),
    ``fill`` (probability a block is built, [0, 1], default 0.8), ``yaw_jitter``
    (rad, [0, pi/4], default 0), ``padding`` (m, default 20); 3D: ``altitude``
    (m, z of the default endpoints, default 5).
    """
    dim = check_dim(NAME, dim, DIMS)
    opt = parse_options(NAME, options, _spec(dim))
    b, w = opt["block_size"], opt["street_width"]
    period = b + w
    alt = (opt["altitude"],) if dim == 3 else ()
    s = resolve_point(NAME, "start", start, dim, DEFAULT_START_XY + alt)
    if goal is None:
        snapped = s[:2] + period * np.round(np.asarray(NOMINAL_GOAL_OFFSET) / period)
        g = np.concatenate([snapped, [opt["altitude"]] if dim == 3 else []])
    else:
        g = resolve_point(NAME, "goal", goal, dim, ())
    lo, hi = region_around(s, g, opt["padding"])
    ix = _cell_range(lo[0], hi[0], s[0], period, w / 2.0, b)
    iy = _cell_range(lo[1], hi[1], s[1], period, w / 2.0, b)
    check_count(NAME, "blocks", float(len(ix)) * float(len(iy)))
    gx, gy = np.meshgrid(ix, iy, indexing="ij")
    centres = s[:2] + period * (np.stack([gx.ravel(), gy.ravel()], axis=1) + 0.5)
    n = len(centres)
    built = rng.random(n) < opt["fill"]
    yaw = rng.uniform(-opt["yaw_jitter"], opt["yaw_jitter"], n)
    side = b / (np.abs(np.cos(yaw)) + np.abs(np.sin(yaw)))
    if dim == 3:
        height = rng.uniform(*HEIGHT_RANGE, n)
    shapes = []
    for k in np.flatnonzero(built).tolist():
        cx, cy = centres[k]
        if dim == 2:
            shapes.append(Polygon.rectangle((cx, cy), side[k], side[k], yaw[k]))
        else:
            h = height[k]
            shapes.append(Box((cx, cy, h / 2.0), (side[k] / 2.0, side[k] / 2.0, h / 2.0), yaw[k]))
    bounds = field_bounds(lo, hi, dim, s, g, HEIGHT_RANGE[1], opt["padding"])
    return finish_field(NAME, dim, tuple(shapes), s, g, bounds, CLEARANCE_MARGIN)
