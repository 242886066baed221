"""``mixed``: a truly 3D field of trees, buildings, floating spheres and wires (3D only).

At ``density`` = 1 the expected counts per square metre of the populated
region (the box around start and goal padded by ``padding``, default 20 m) are

* trees, :class:`Cylinder` trunks from the ground, radius [0.2, 0.5] m, height [8, 25] m: 0.003;
* buildings, :class:`Box` es from the ground, sides [8, 20] m, height [10, 40] m, any yaw: 0.0004;
* spheres, :class:`Sphere` radius [0.5, 3] m, centre height [3, 35] m: 0.002;
* wire spans, 0.0005: two poles (:class:`Cylinder` radius 0.15 m) 20-60 m apart
  with a wire (:class:`Capsule` radius 0.05 m) between the pole tops, at a height
  drawn per span in [5, 30] m;

(all ranges uniform; counts are ``round(density * rate * area)``, so they scale
with ``density`` and area). ``density`` about 0.5 is the sparse field of the
paper's fig. 8.

Endpoints: default start (0, 35) and goal (100, 100) at z = ``altitude``
(default 20 m, fig. 8 starts at (0, 35, 20)), each drawn within ``jitter``
(default 5 m) horizontally of those points, clear of all obstacles. Trees,
buildings, poles and spheres are drawn away from the endpoints; a wire that
still passes within 1.5 m of a user-given endpoint is removed (its poles stay).
Metres, world frame.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from radar_avoid_gym.geometry.compiled import OBS_COLS, crowded
from radar_avoid_gym.geometry.kinds import BOX, CAPSULE, CYLINDER, SPHERE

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

NAME = "mixed"
DIMS = frozenset({3})
DEFAULT_START_XY = (0.0, 35.0)
DEFAULT_GOAL_XY = (100.0, 100.0)

#: Objects per m^2 at density 1.
TREE_RATE, BUILDING_RATE, SPHERE_RATE, SPAN_RATE = 0.003, 0.0004, 0.002, 0.0005
TREE_RADIUS, TREE_HEIGHT = (0.2, 0.5), (8.0, 25.0)
BUILDING_SIDE, BUILDING_HEIGHT = (8.0, 20.0), (10.0, 40.0)
SPHERE_RADIUS, SPHERE_Z = (0.5, 3.0), (3.0, 35.0)
SPAN_LENGTH, WIRE_Z = (20.0, 60.0), (5.0, 30.0)
POLE_RADIUS, WIRE_RADIUS = 0.15, 0.05


@option_spec
def _spec(dim: int) -> dict:
    return {
        "density": Option(1.0, real(0.0, 5.0, "")),
        "padding": padding_option(),
        "jitter": jitter_option(5.0),
        "altitude": altitude_option(20.0),
    }


def _spans(
    rng: np.random.Generator, n: int, lo: np.ndarray, hi: np.ndarray, avoid: np.ndarray, keep: float, rounds: int = 32
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Pole pairs ``(p, q)`` (m, x-y) with both poles at least ``keep`` from ``avoid``, and the wire heights."""
    p, ok = sample_away(rng, n, lo, hi, avoid, keep)
    length = rng.uniform(*SPAN_LENGTH, n)
    height = rng.uniform(*WIRE_Z, n)

    keep_all = np.full(n, float(keep))
    avoid = np.ascontiguousarray(avoid, dtype=float)

    def other_end(idx: np.ndarray) -> np.ndarray:
        a = rng.uniform(0.0, 2.0 * np.pi, len(idx))
        return p[idx] + length[idx, None] * np.stack([np.cos(a), np.sin(a)], axis=1)

    q = np.empty_like(p)
    todo = np.arange(n)
    for _ in range(rounds):
        if len(todo) == 0:
            break
        q[todo] = other_end(todo)
        todo = crowded(q, avoid, keep_all, todo)
    ok[todo] = False
    return p[ok], q[ok], height[ok]


def generate(dim: int, rng: np.random.Generator, start: Any = None, goal: Any = None, **options: Any) -> Field:
    """A mixed 3D field.

    Options: ``density`` (scale of all counts, [0, 5], default 1), ``padding``
    (m, default 20), ``jitter`` (m, default 5), ``altitude`` (m, z of the
    default endpoints, default 20).
    """
    dim = check_dim(NAME, dim, DIMS)
    opt = parse_options(NAME, options, _spec(dim))
    s, g, s_free, g_free = resolve_endpoints(NAME, dim, start, goal, DEFAULT_START_XY, DEFAULT_GOAL_XY, opt["altitude"])
    j_s = opt["jitter"] if s_free else 0.0
    j_g = opt["jitter"] if g_free else 0.0
    j = max(j_s, j_g)
    lo, hi = region_around(s, g, opt["padding"])
    area = float(np.prod(hi - lo))
    scale = opt["density"] * area
    # every row at once (a wire span is three: two poles and the wire), before anything is drawn
    check_count(NAME, "obstacles", (TREE_RATE + BUILDING_RATE + SPHERE_RATE + 3 * SPAN_RATE) * scale)
    avoid_xy = np.stack([s[:2], g[:2]])
    parts: list = []  # packed rows (radar_avoid_gym.geometry.packed), primitives only on demand

    n = check_count(NAME, "trees", TREE_RATE * scale)
    r = rng.uniform(*TREE_RADIUS, n)
    h = rng.uniform(*TREE_HEIGHT, n)
    xy, ok = sample_away(rng, n, lo, hi, avoid_xy, r + CLEARANCE_MARGIN + j)
    rows = np.zeros((int(ok.sum()), OBS_COLS))
    rows[:, 0] = CYLINDER
    rows[:, 1:3], rows[:, 3], rows[:, 5] = xy[ok], r[ok], h[ok]
    parts.append(rows)

    n = check_count(NAME, "buildings", BUILDING_RATE * scale)
    half = rng.uniform(*BUILDING_SIDE, size=(n, 2)) / 2.0
    h = rng.uniform(*BUILDING_HEIGHT, n)
    yaw = rng.uniform(0.0, np.pi, n)
    keep = np.hypot(half[:, 0], half[:, 1]) + CLEARANCE_MARGIN + j
    xy, ok = sample_away(rng, n, lo, hi, avoid_xy, keep)
    rows = np.zeros((int(ok.sum()), OBS_COLS))
    rows[:, 0] = BOX
    rows[:, 1:3], rows[:, 3] = xy[ok], h[ok] / 2.0
    rows[:, 4:6], rows[:, 6] = half[ok], h[ok] / 2.0
    rows[:, 7], rows[:, 8] = np.cos(yaw[ok]), np.sin(yaw[ok])
    parts.append(rows)

    n = check_count(NAME, "spheres", SPHERE_RATE * scale)
    r = rng.uniform(*SPHERE_RADIUS, n)
    box_lo, box_hi = np.append(lo, SPHERE_Z[0]), np.append(hi, SPHERE_Z[1])
    c, ok = sample_away(rng, n, box_lo, box_hi, np.stack([s, g]), r + CLEARANCE_MARGIN + j)
    rows = np.zeros((int(ok.sum()), OBS_COLS))
    rows[:, 0] = SPHERE
    rows[:, 1:4], rows[:, 4] = c[ok], r[ok]
    parts.append(rows)

    n = check_count(NAME, "wire spans", SPAN_RATE * scale)
    p, q, wz = _spans(rng, n, lo, hi, avoid_xy, POLE_RADIUS + CLEARANCE_MARGIN + j)
    rows = np.zeros((3 * len(p), OBS_COLS))  # per span: pole, pole, wire
    rows[0::3, 0] = CYLINDER
    rows[0::3, 1:3], rows[0::3, 3], rows[0::3, 5] = p, POLE_RADIUS, wz
    rows[1::3, 0] = CYLINDER
    rows[1::3, 1:3], rows[1::3, 3], rows[1::3, 5] = q, POLE_RADIUS, wz
    rows[2::3, 0] = CAPSULE
    rows[2::3, 1:3], rows[2::3, 3] = p, wz
    rows[2::3, 4:6], rows[2::3, 6], rows[2::3, 7] = q, wz, WIRE_RADIUS
    parts.append(rows)

    rows = np.concatenate(parts)
    bounds = field_bounds(lo, hi, dim, s, g, BUILDING_HEIGHT[1], opt["padding"])
    if j_s > 0.0 or j_g > 0.0:
        s, g = jitter_endpoints(NAME, dim, rows_world(dim, rows, None, bounds), rng, s, g, j_s, j_g, bounds)
    return finish_rows(NAME, dim, rows, None, s, g, bounds, CLEARANCE_MARGIN)
