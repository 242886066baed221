"""``patrol``: obstacles patrolling back and forth across the route (2D circles, 3D spheres).

Route and band as in :mod:`.crossing` (default start (0, 0), goal (80, 0), 3D altitude 5 m).
``count`` obstacles of ``radius`` each patrol a beat across the route at one of evenly spaced
stations (15 % to 85 % of the route): a :class:`~radar_avoid_gym.moving.Patrol` between the
two ends of the beat, ``half_width`` (m) either side of the route, at a speed drawn from
``speed`` (m/s), starting at a random point of the beat (at least the keep-out distance from
the endpoints) and heading to a random end. ``trees`` adds static trees as in ``crossing``.
Metres, seconds.
"""

from __future__ import annotations

from typing import Any, Mapping

import numpy as np

from ..geometry.primitives import Circle, Sphere
from ..moving import MovingObstacle, MovingSet, Patrol
from .base import Field, check_dim, option_spec
from .crossing import band_field, band_spec, route_frame

NAME = "patrol"
DIMS = frozenset({2, 3})


@option_spec
def _spec(dim: int) -> Mapping[str, Any]:
    return band_spec(dim, 6, (1.0, 2.5), 1.0, 12.0)


def generate(dim: int, rng: np.random.Generator, start: Any = None, goal: Any = None, **options: Any) -> Field:
    """Patrols across the route. Options: ``count`` (1-256, default 6), ``speed`` ((lo, hi) m/s,
    default (1, 2.5)), ``radius`` (m, default 1), ``half_width`` (m, default 12), ``trees``
    (trees/m^2, default 0); 3D ``altitude`` (m, default 5)."""
    dim = check_dim(NAME, dim, DIMS)
    opt, s, g, base, band, gap = band_field(NAME, dim, rng, start, goal, options, _spec(dim))
    u, n, length = route_frame(s, g)
    hw, r, k = opt["half_width"], opt["radius"], opt["count"]
    obstacles = []
    for along in np.linspace(0.15, 0.85, k) * length:
        origin = s[:2] + along * u
        z = float(s[2] + (g[2] - s[2]) * along / max(length, 1e-9)) if dim == 3 else 0.0
        ends = [origin - hw * n, origin + hw * n]
        for _ in range(256):
            p = origin + float(rng.uniform(-hw, hw)) * n
            if min(np.linalg.norm(p - s[:2]), np.linalg.norm(p - g[:2])) >= gap:
                break
        else:
            p = ends[1]
        if rng.random() < 0.5:
            ends.reverse()
        speed = float(rng.uniform(*opt["speed"]))
        if dim == 2:
            shape: Circle | Sphere = Circle(tuple(p), r)
            wps = tuple(tuple(e) for e in ends)
        else:
            shape = Sphere((float(p[0]), float(p[1]), z), r)
            wps = tuple((float(e[0]), float(e[1]), z) for e in ends)
        obstacles.append(MovingObstacle(shape, Patrol(wps, speed)))
    return base.with_moving(MovingSet(tuple(obstacles), band))
