"""Seeded obstacle-field generators.

``generate_field(name, dim, rng, start=None, goal=None, **options)`` returns a
:class:`~radar_avoid_gym.fields.base.Field`: obstacle primitives plus a start
and a goal that are clear of every obstacle (and of the ground in 3D) by at
least :data:`~radar_avoid_gym.fields.base.CLEARANCE_MARGIN` (1.5 m). All
randomness comes from ``rng``: the same seed gives the same field. Units are
metres, world frame (x east, y north, z up).

=========  ======  ===============================================================
name       dims    what
=========  ======  ===============================================================
empty      2, 3    no obstacles
forest     2, 3    trees at uniformly random positions (paper fig. 5)
wall       2, 3    a long wall across the start-goal path, optional gaps (fig. 7)
urban      2, 3    city blocks on a street grid (street canyons)
village    3       low houses (3-8 m); flying over them is an option
mixed      3       trees, buildings, floating spheres and wires (fig. 8)
crossing   2, 3    a flow of moving obstacles crossing the route
patrol     2, 3    moving obstacles patrolling back and forth across the route
=========  ======  ===============================================================

Every generator also takes ``moving=K`` random walkers (with ``moving_speed``,
``moving_radius``, ``moving_turn_rate``; see :mod:`radar_avoid_gym.fields.movers`); a field's
moving obstacles are its ``moving`` set (:class:`~radar_avoid_gym.moving.MovingSet`).

See each module's docstring for its options and defaults.
"""

from __future__ import annotations

from typing import Any, Callable

import numpy as np

from . import crossing, empty, forest, mixed, patrol, urban, village, wall
from .base import CLEARANCE_MARGIN, Field, PlacementError, endpoint_context
from .movers import MOVING_OPTIONS, add_wanderers, split_moving_options

__all__ = [
    "GENERATORS",
    "FIELD_DIMS",
    "generate_field",
    "Field",
    "PlacementError",
    "CLEARANCE_MARGIN",
    "MOVING_OPTIONS",
]

_MODULES = (empty, forest, wall, urban, village, mixed, crossing, patrol)

#: name -> generator ``(dim, rng, start=None, goal=None, **options) -> Field``.
GENERATORS: dict[str, Callable[..., Field]] = {m.NAME: m.generate for m in _MODULES}

#: name -> the dimensions (2 and/or 3) the generator supports.
FIELD_DIMS: dict[str, frozenset[int]] = {m.NAME: m.DIMS for m in _MODULES}


def generate_field(
    name: str,
    dim: int,
    rng: np.random.Generator,
    start: Any = None,
    goal: Any = None,
    *,
    vehicle_radius: float = 0.0,
    **options: Any,
) -> Field:
    """Generate the obstacle field ``name`` in ``dim`` dimensions, drawing only from ``rng``.

    :param start: optional start (m), ``dim`` finite numbers; in 3D z >= 1.5 m.
    :param goal: optional goal (m), same rules. A given endpoint inside or touching an obstacle
        (clearance <= ``vehicle_radius``) is a ``ValueError``; obstacles merely crowding it are removed.
    :param vehicle_radius: m; endpoints are kept clear of the vehicle hull plus the margin.
    :param options: generator options (see the generator module), plus the moving-obstacle
        options every generator takes (:data:`~radar_avoid_gym.fields.movers.MOVING_OPTIONS`).
    :raises ValueError: unknown name, a name not available in ``dim``, a bad option or endpoint.
    :raises PlacementError: (a ``RuntimeError`` and ``ValueError``) when no clear endpoint is found.
    :raises TypeError: when ``rng`` is not a :class:`numpy.random.Generator`.
    """
    if not isinstance(name, str) or name not in GENERATORS:
        raise ValueError(f"unknown field {name!r}; allowed names: {', '.join(GENERATORS)}")
    if isinstance(dim, bool) or dim not in (2, 3):
        raise ValueError(f"dim must be 2 or 3, got {dim!r}")
    if dim not in FIELD_DIMS[name]:
        ok = ", ".join(n for n, dims in FIELD_DIMS.items() if dim in dims)
        raise ValueError(f"field {name!r} is not available in {dim}D; allowed names in {dim}D: {ok}")
    if not isinstance(rng, np.random.Generator):
        raise TypeError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
    own, moving = split_moving_options(options)
    with endpoint_context(vehicle_radius, start is not None, goal is not None):
        field = GENERATORS[name](int(dim), rng, start=start, goal=goal, **own)
    return add_wanderers(name, field, rng, moving, vehicle_radius)
