"""``urban``: square city blocks on a street grid (street canyons), 2D and 3D.

The grid is anchored at the start: street intersections (the centres of the
crossings) lie at ``start + P * (i, j)`` with period
``P = block_size + street_width``, and block ``(i, j)`` fills the square
between four intersections, leaving streets ``street_width`` wide. Each block
is built with probability ``fill``. A built block may be turned by a random
yaw in ``[-yaw_jitter, yaw_jitter]`` rad; a turned block is shrunk so that
its turned footprint still fits its square, so streets keep their width.
2D blocks are :class:`Polygon` rectangles; 3D blocks are :class:`Box` es from
the ground with heights uniform in [10, 40] m (made as packed rows; the primitives on demand,
so a field of many blocks costs no Python object per block).

Endpoints: default start (0, 0); default goal the intersection nearest to
start + (80, 60) (about 100 m away: (90, 60) with the default 30 m period), or, when
that nearest intersection is the start itself (a period of 160 m or more), the next one
east, start + (period, 0). In 3D both
at z = ``altitude`` (default 5 m, below every roof). Both therefore lie in
streets. A user-given goal need not be an intersection: blocks closer than
1.5 m to it are removed. The blocks cover every grid square that meets the
box around start and goal padded by ``padding`` (default 20 m). Metres, world frame.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from radar_avoid_gym.geometry.compiled import OBS_COLS
from radar_avoid_gym.geometry.kinds import BOX, POLYGON
from radar_avoid_gym.geometry.primitives import MAX_POLYGON_VERTICES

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


@option_spec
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


def _cell_range(lo: float, hi: float, origin: float, period: float, offset: float, size: float) -> tuple[int, int]:
    """``(first, count)``: the indices i of the cells [origin + i P + offset, ... + size] that
    overlap [lo, hi] are ``first .. first + count - 1`` (plain ints: nothing is allocated)."""
    first = math.floor((lo - origin - offset - size) / period) + 1
    last = math.ceil((hi - origin - offset) / period) - 1
    return first, max(0, last - first + 1)


def default_goal_offset(period: float) -> np.ndarray:
    """x-y offset (m) of the default goal from the start: the intersection nearest to
    :data:`NOMINAL_GOAL_OFFSET`, or the next intersection east, ``(period, 0)``, when that
    nearest one is the start itself (periods of 160 m and more)."""
    k = np.round(np.asarray(NOMINAL_GOAL_OFFSET) / period)
    if not k.any():
        k = np.array([1.0, 0.0])
    return period * k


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
        snapped = s[:2] + default_goal_offset(period)
        g = np.concatenate([snapped, [opt["altitude"]] if dim == 3 else []])
    else:
        g = resolve_point(NAME, "goal", goal, dim, ())
    lo, hi = region_around(s, g, opt["padding"])
    x0, nx = _cell_range(lo[0], hi[0], s[0], period, w / 2.0, b)
    y0, ny = _cell_range(lo[1], hi[1], s[1], period, w / 2.0, b)
    check_count(
        NAME,
        "blocks",
        float(nx) * float(ny),
        "raise block_size or street_width, lower padding, or bring start and goal closer",
    )
    gx, gy = np.meshgrid(np.arange(x0, x0 + nx), np.arange(y0, y0 + ny), indexing="ij")
    centres = s[:2] + period * (np.stack([gx.ravel(), gy.ravel()], axis=1) + 0.5)
    n = len(centres)
    built = rng.random(n) < opt["fill"]
    yaw = rng.uniform(-opt["yaw_jitter"], opt["yaw_jitter"], n)
    side = b / (np.abs(np.cos(yaw)) + np.abs(np.sin(yaw)))
    if dim == 3:
        height = rng.uniform(*HEIGHT_RANGE, n)
    # packed rows straight away (radar_avoid_gym.geometry.packed); primitives only when asked for
    k = np.flatnonzero(built)
    c, sn, half = np.cos(yaw[k]), np.sin(yaw[k]), side[k] / 2.0
    rows = np.zeros((len(k), OBS_COLS))
    if dim == 2:
        rows[:, 0] = POLYGON
        rows[:, 1], rows[:, 2] = np.arange(len(k)), 4
        poly = _rectangles(centres[k], half, c, sn)
    else:
        h = height[k]
        rows[:, 0] = BOX
        rows[:, 1:3], rows[:, 3] = centres[k], h / 2.0
        rows[:, 4], rows[:, 5], rows[:, 6] = half, half, h / 2.0
        rows[:, 7], rows[:, 8] = c, sn
        poly = None
    bounds = field_bounds(lo, hi, dim, s, g, HEIGHT_RANGE[1], opt["padding"])
    return finish_rows(NAME, dim, rows, poly, s, g, bounds, CLEARANCE_MARGIN)


def _rectangles(centre: np.ndarray, half: np.ndarray, c: np.ndarray, s: np.ndarray) -> np.ndarray:
    """The polygon table (N, 8, 5) of squares of half side ``half`` (m) turned by the angles of
    cosine ``c`` and sine ``s``, as :func:`~radar_avoid_gym.geometry.world.pack_polygons` packs
    them: counter-clockwise edges ``[vx, vy, nx, ny, d]`` from the lowest (x, then y) corner,
    the padding repeating the first corner with a zero normal and d = 1."""
    n = len(centre)
    local = np.array([(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)])  # counter-clockwise
    lx, ly = local[None, :, 0] * half[:, None], local[None, :, 1] * half[:, None]
    v = np.stack(
        [
            centre[:, None, 0] + c[:, None] * lx - s[:, None] * ly,
            centre[:, None, 1] + s[:, None] * lx + c[:, None] * ly,
        ],
        axis=2,
    )  # (N, 4, 2)
    first = np.lexsort((v[:, :, 1], v[:, :, 0]), axis=1)[:, 0]  # lowest x, then lowest y
    v = v[np.arange(n)[:, None], (first[:, None] + np.arange(4)) % 4]
    edge = np.roll(v, -1, axis=1) - v
    nrm = np.stack([edge[:, :, 1], -edge[:, :, 0]], axis=2)
    nrm /= np.linalg.norm(nrm, axis=2, keepdims=True)
    out = np.zeros((n, MAX_POLYGON_VERTICES, 5))
    out[:, :, 4] = 1.0
    out[:, :4, :2] = v
    out[:, 4:, :2] = v[:, :1]
    out[:, :4, 2:4] = nrm
    out[:, :4, 4] = np.einsum("nij,nij->ni", nrm, v)
    return out
