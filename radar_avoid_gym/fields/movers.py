"""Moving obstacles for the generators: the ``moving=K`` wanderers any field takes, and the
placement helpers of the ``crossing`` and ``patrol`` fields. Metres, seconds, world frame.

Every generator accepts these options on top of its own (:data:`MOVING_OPTIONS`):

``moving``
    number of random walkers added to the field (int in [0, MAX_MOVING], default 0);
``moving_speed``
    their speed range (lo, hi) in m/s (default (0.5, 2.0));
``moving_radius``
    their radius, m ((0, 10], default 0.5): circles in 2D, spheres in 3D;
``moving_turn_rate``
    their largest turn rate, rad/s ([0, 100], default 1.0).

Walkers start uniformly in the field's region (3D: between 1 m above the ground and twice the
higher endpoint's altitude), at least ``radius + vehicle_radius + CLEARANCE_MARGIN + 2 m`` from
the start and the goal, with a uniform heading, and reflect at the region's bounds (3D: between
``radius`` above the ground and the region's top).
"""

from __future__ import annotations

from types import MappingProxyType
from typing import Any, Mapping

import numpy as np

from ..geometry.primitives import Circle, Sphere
from ..moving import MAX_MOVING, MAX_TURN_RATE, MovingObstacle, MovingSet, RandomWalk, speed_range
from .base import CLEARANCE_MARGIN, Field, Option, check_int, check_real, parse_options

#: Extra distance (m) between a moving obstacle's start and an endpoint, beyond the margins.
START_GAP = 2.0


def _count(generator: str, name: str, value: Any) -> int:
    return check_int(generator, name, value, 0, MAX_MOVING)


def _speed(generator: str, name: str, value: Any) -> tuple[float, float]:
    try:
        return speed_range(f"{generator}: {name}", value)
    except ValueError as err:
        raise ValueError(str(err)) from None


def _radius(generator: str, name: str, value: Any) -> float:
    return check_real(generator, name, value, 0.0, 10.0, "m", True, False)


def _turn(generator: str, name: str, value: Any) -> float:
    return check_real(generator, name, value, 0.0, MAX_TURN_RATE, "rad/s", False, False)


#: The moving-obstacle options of every generator.
MOVING_OPTIONS: Mapping[str, Option] = MappingProxyType(
    {
        "moving": Option(0, _count),
        "moving_speed": Option((0.5, 2.0), _speed),
        "moving_radius": Option(0.5, _radius),
        "moving_turn_rate": Option(1.0, _turn),
    }
)


def split_moving_options(options: Mapping[str, Any]) -> tuple[dict[str, Any], dict[str, Any]]:
    """(the generator's own options, the moving-obstacle ones)."""
    own = {k: v for k, v in options.items() if k not in MOVING_OPTIONS}
    mv = {k: v for k, v in options.items() if k in MOVING_OPTIONS}
    return own, mv


def motion_bounds(field: Field, radius: float) -> np.ndarray:
    """The box moving obstacles of ``radius`` keep to: the field's region (3D: z from ``radius``)."""
    if field.bounds is None:
        pts = np.stack([field.start, field.goal])
        lo, hi = pts.min(0) - 20.0, pts.max(0) + 20.0
        if field.dim == 3:
            lo[2], hi[2] = 0.0, max(hi[2], 20.0)
    else:
        lo, hi = np.array(field.bounds[0], float), np.array(field.bounds[1], float)
    if field.dim == 3:
        lo[2] = max(lo[2], radius)
        hi[2] = max(hi[2], lo[2] + 1.0)
    return np.stack([lo, hi])


def keep_out(field: Field, radius: float, vehicle_radius: float) -> float:
    """How far (m) a moving obstacle of ``radius`` starts from either endpoint."""
    return radius + vehicle_radius + CLEARANCE_MARGIN + START_GAP


def start_points(
    rng: np.random.Generator, n: int, lo: np.ndarray, hi: np.ndarray, field: Field, gap: float
) -> np.ndarray:
    """``n`` points uniform in [lo, hi], each at least ``gap`` from the start and the goal (redrawn)."""
    ends = np.stack([field.start, field.goal])[:, : len(lo)]
    pts = rng.uniform(lo, hi, size=(n, len(lo)))
    for _ in range(256):
        bad = np.min(np.linalg.norm(pts[:, None, :] - ends[None], axis=2), axis=1) < gap
        if not bad.any():
            break
        pts[bad] = rng.uniform(lo, hi, size=(int(bad.sum()), len(lo)))
    else:
        raise ValueError(f"no room for {n} moving obstacles {gap:g} m clear of the start and the goal")
    return pts


def add_wanderers(
    generator: str, field: Field, rng: np.random.Generator, options: Mapping[str, Any], vehicle_radius: float
) -> Field:
    """``field`` with the ``moving`` random walkers of ``options`` added to its moving set."""
    opt = parse_options(generator, options, MOVING_OPTIONS)
    n = opt["moving"]
    if n == 0:
        return field
    dim, r = field.dim, opt["moving_radius"]
    bounds = motion_bounds(field, r)
    lo, hi = bounds[0].copy(), bounds[1].copy()
    if dim == 3:
        lo[2] = max(lo[2], 1.0 + r)
        hi[2] = max(min(hi[2], 2.0 * max(float(field.start[2]), float(field.goal[2]))), lo[2])
    pts = start_points(rng, n, lo, hi, field, keep_out(field, r, vehicle_radius))
    heading = rng.uniform(-np.pi, np.pi, size=n)
    walk = [RandomWalk(opt["moving_speed"], opt["moving_turn_rate"], float(h)) for h in heading]
    shapes = [Circle(tuple(p), r) if dim == 2 else Sphere(tuple(p), r) for p in pts]
    new = [MovingObstacle(s, w) for s, w in zip(shapes, walk)]
    old = list(field.moving.obstacles) if field.moving is not None else []
    box = (
        bounds
        if field.moving is None
        else np.stack([np.minimum(bounds[0], field.moving.bounds[0]), np.maximum(bounds[1], field.moving.bounds[1])])
    )
    if len(old) + len(new) > MAX_MOVING:
        raise ValueError(f"{generator}: at most {MAX_MOVING} moving obstacles in one field, got {len(old) + len(new)}")
    return field.with_moving(MovingSet(tuple(old + new), box))
