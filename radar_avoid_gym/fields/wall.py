"""``wall``: one long wall across the straight path from start to goal (paper fig. 7).

Default start (10, 0) (the paper's) and goal (10, 60); in 3D both at
z = ``altitude`` (default 10 m). The wall is perpendicular to the horizontal
start-goal direction, its centre line crosses that path at its midpoint
(shifted along the wall by a uniform draw in ``[-wall_shift, wall_shift]``,
default 0), and it spans ``wall_length`` metres including its rounded ends.
``n_gaps`` openings of clear width ``gap_width`` split it into ``n_gaps + 1``
pieces with random lengths (each at least ``max(2 * thickness, 1 m)``).

2D pieces are :class:`Segment` s of radius ``thickness / 2``; 3D pieces are
:class:`Box` es from the ground to ``wall_height``. With ``n_gaps = 0`` and
``wall_shift = 0`` the field draws nothing from the generator (it is fixed).
Metres, world frame.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from radar_avoid_gym.geometry.primitives import Box, Segment

from .base import (
    option_spec,
    CLEARANCE_MARGIN,
    Field,
    Option,
    altitude_option,
    check_dim,
    check_real,
    field_bounds,
    finish_field,
    integer,
    jitter_endpoints,
    jitter_option,
    padding_option,
    parse_options,
    real,
    resolve_endpoints,
)

NAME = "wall"
DIMS = frozenset({2, 3})
DEFAULT_START_XY = (10.0, 0.0)
DEFAULT_GOAL_XY = (10.0, 60.0)
#: Shortest wall piece between gaps, as ``max(MIN_PIECE_THICKNESSES * thickness, MIN_PIECE)`` m.
MIN_PIECE = 1.0
MIN_PIECE_THICKNESSES = 2.0


@option_spec
def _spec(dim: int) -> dict:
    spec = {
        "wall_length": Option(80.0, real(1.0, 2000.0)),
        "thickness": Option(0.5, real(0.0, 10.0, lo_open=True)),
        "n_gaps": Option(0, integer(0, 5)),
        "gap_width": Option(4.0, real(0.5, 100.0)),
        "wall_shift": Option(0.0, real(0.0, 1000.0)),
        "padding": padding_option(),
        "jitter": jitter_option(0.0),
    }
    if dim == 3:
        spec["wall_height"] = Option(30.0, real(0.0, 500.0, lo_open=True))
        spec["altitude"] = altitude_option(10.0)
    return spec


def _pieces(rng: np.random.Generator, length: float, n_gaps: int, gap: float, min_piece: float) -> np.ndarray:
    """``(n_gaps + 1, 2)`` intervals [a, b] (m along the wall, 0 = one end) of the solid pieces."""
    if n_gaps == 0:
        return np.array([[0.0, length]])
    spare = length - n_gaps * gap - (n_gaps + 1) * min_piece
    sizes = min_piece + spare * rng.dirichlet(np.ones(n_gaps + 1))
    ends = np.cumsum(sizes + np.append(np.full(n_gaps, gap), 0.0))
    stops = ends - np.append(np.full(n_gaps, gap), 0.0)
    starts = stops - sizes
    stops[-1] = length  # exact despite rounding
    return np.stack([starts, stops], axis=1)


def generate(dim: int, rng: np.random.Generator, start: Any = None, goal: Any = None, **options: Any) -> Field:
    """A wall between start and goal.

    Options: ``wall_length`` (m, default 80), ``thickness`` (m, default 0.5),
    ``n_gaps`` (0..5, default 0), ``gap_width`` (m, clear width, default 4),
    ``wall_shift`` (m, max random shift along the wall, default 0, less than
    ``wall_length / 2`` so the wall still crosses the path), ``padding`` (m,
    bounds, default 20), ``jitter`` (m, default 0); 3D: ``wall_height`` (m,
    default 30), ``altitude`` (m, default 10).
    """
    dim = check_dim(NAME, dim, DIMS)
    opt = parse_options(NAME, options, _spec(dim))
    s, g, s_free, g_free = resolve_endpoints(
        NAME, dim, start, goal, DEFAULT_START_XY, DEFAULT_GOAL_XY, opt.get("altitude", 0.0)
    )
    s, g = jitter_endpoints(
        NAME, dim, (), rng, s, g, opt["jitter"] if s_free else 0.0, opt["jitter"] if g_free else 0.0
    )
    length, thick, n_gaps, gap = opt["wall_length"], opt["thickness"], opt["n_gaps"], opt["gap_width"]
    check_real(NAME, "wall_shift", opt["wall_shift"], 0.0, length / 2.0, hi_open=True)
    min_piece = max(MIN_PIECE_THICKNESSES * thick, MIN_PIECE)
    needed = n_gaps * gap + (n_gaps + 1) * min_piece
    if needed > length:
        raise ValueError(
            f"{NAME} n_gaps={n_gaps} gaps of gap_width={gap:g} m need wall_length >= {needed:g} m "
            f"(pieces of at least {min_piece:g} m), got wall_length={length:g}"
        )
    path = g[:2] - s[:2]
    dist = float(np.hypot(*path))
    least = 2.0 * (thick / 2.0 + CLEARANCE_MARGIN)
    if dist < least:
        raise ValueError(
            f"{NAME} start and goal must be at least {least:g} m apart horizontally for a wall of "
            f"thickness {thick:g} m between them, got {dist:g} m"
        )
    along = path / dist  # unit start -> goal
    across = np.array([-along[1], along[0]])  # unit along the wall (left of the path)
    shift = rng.uniform(-opt["wall_shift"], opt["wall_shift"]) if opt["wall_shift"] > 0 else 0.0
    centre = s[:2] + along * dist / 2.0 + across * shift
    first_end = centre - across * length / 2.0
    r = thick / 2.0
    shapes: list[Segment | Box] = []
    yaw = math.atan2(across[1], across[0])
    for a, b in _pieces(rng, length, n_gaps, gap, min_piece).tolist():
        if dim == 2:
            p, q = first_end + across * (a + r), first_end + across * (b - r)
            shapes.append(Segment(tuple(p), tuple(q), r))
        else:
            h = opt["wall_height"]
            mid = first_end + across * (a + b) / 2.0
            shapes.append(Box((mid[0], mid[1], h / 2.0), ((b - a) / 2.0, r, h / 2.0), yaw))
    ends = np.stack([s[:2], g[:2], first_end, first_end + across * length])
    lo, hi = ends.min(axis=0) - opt["padding"], ends.max(axis=0) + opt["padding"]
    top = opt.get("wall_height", 0.0)
    bounds = field_bounds(lo, hi, dim, s, g, top, opt["padding"])
    return finish_field(NAME, dim, tuple(shapes), s, g, bounds, CLEARANCE_MARGIN)
