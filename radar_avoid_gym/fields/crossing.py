"""``crossing``: a flow of moving obstacles crossing the route (2D circles, 3D spheres).

The route runs from the start (default (0, 0)) to the goal (default (80, 0)), at z =
``altitude`` (default 5 m) in 3D. ``count`` obstacles of ``radius`` sit at evenly spaced
stations along the middle of the route (from 15 % to 85 % of its length) and cross it at right
angles, each at a speed drawn from ``speed`` (m/s) and in a random direction, with a
:class:`~radar_avoid_gym.moving.Linear` motion that wraps where its crossing line leaves the
axis-aligned box of the band ``half_width`` (m) either side of the route, reappearing on the
same line at the other side, so the flow never dries up. The field's region is that box grown
to the endpoints padded by 20 m. Each starts at a random point of its
crossing line at least the keep-out distance of :func:`~.movers.keep_out` from the endpoints;
in 3D within 1 m of the route's altitude. ``trees`` static circles (2D) or trunks (3D, 15 m)
of 0.25 m per hectare can be added (density, trees/m^2, default 0). Metres, seconds.

Any generator's ``moving=K`` walkers may be added as well (see :mod:`.movers`).
"""

from __future__ import annotations

from typing import Any, Mapping

import numpy as np

from ..geometry.compiled import OBS_COLS
from ..geometry.kinds import CIRCLE, CYLINDER
from ..geometry.primitives import Circle, Sphere
from ..moving import Linear, MovingObstacle, MovingSet
from .base import (
    option_spec,
    CLEARANCE_MARGIN,
    DEFAULT_PADDING,
    Field,
    Option,
    altitude_option,
    check_dim,
    finish_rows,
    integer,
    parse_options,
    real,
    resolve_endpoints,
    sample_away,
)
from .base import _ENDPOINTS  # the vehicle radius of the current generate_field call
from .movers import keep_out

NAME = "crossing"
DIMS = frozenset({2, 3})
DEFAULT_START_XY = (0.0, 0.0)
DEFAULT_GOAL_XY = (80.0, 0.0)


def speed_option(default: tuple[float, float]) -> Option:
    """A ``speed`` range option (lo, hi) in m/s."""
    from .movers import _speed

    return Option(default, _speed)


@option_spec
def band_spec(dim: int, count: int, speed: tuple[float, float], radius: float, half_width: float) -> dict:
    """The options of a field of moving obstacles across a route band, with these defaults."""
    spec = {
        "count": Option(count, integer(1, 256)),
        "speed": speed_option(speed),
        "radius": Option(radius, real(0.05, 10.0, "m")),
        "half_width": Option(half_width, real(2.0, 500.0, "m")),
        "trees": Option(0.0, real(0.0, 0.05, "trees/m^2")),
    }
    if dim == 3:
        spec["altitude"] = altitude_option(5.0)
    return spec


@option_spec
def _spec(dim: int) -> Mapping[str, Any]:
    return band_spec(dim, 12, (1.0, 3.0), 0.75, 20.0)


def route_frame(s: np.ndarray, g: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """Unit x-y direction along the route, the unit normal to its left, and its x-y length (m)."""
    d = g[:2] - s[:2]
    length = float(np.linalg.norm(d))
    u = d / length if length > 0 else np.array([1.0, 0.0])
    return u, np.array([-u[1], u[0]]), length


def band_bounds(dim: int, s: np.ndarray, g: np.ndarray, half_width: float, z_top: float) -> np.ndarray:
    """The axis-aligned box around the route's band (x-y), z from 0 to ``z_top`` in 3D."""
    u, n, _ = route_frame(s, g)
    corners = np.array([p + k * half_width * n for p in (s[:2], g[:2]) for k in (-1.0, 1.0)])
    lo, hi = corners.min(0), corners.max(0)
    if dim == 3:
        return np.stack([np.append(lo, 0.0), np.append(hi, z_top)])
    return np.stack([lo, hi])


def padded_bounds(band: np.ndarray, s: np.ndarray, g: np.ndarray, padding: float = DEFAULT_PADDING) -> np.ndarray:
    """The field's region: the band's box grown to hold the endpoints padded by ``padding`` m (x-y)."""
    out = band.copy()
    pts = np.stack([s[:2], g[:2]])
    out[0, :2] = np.minimum(out[0, :2], pts.min(0) - padding)
    out[1, :2] = np.maximum(out[1, :2], pts.max(0) + padding)
    return out


def trees(
    dim: int, rng: np.random.Generator, density: float, bounds: np.ndarray, s: np.ndarray, g: np.ndarray
) -> np.ndarray:
    """Static rows: ``density`` trees/m^2 (radius 0.25 m) over the band, clear of the endpoints."""
    lo, hi = bounds[0][:2], bounds[1][:2]
    n = int(round(density * float(np.prod(hi - lo))))
    xy, ok = sample_away(rng, n, lo, hi, np.stack([s[:2], g[:2]]), 0.25 + CLEARANCE_MARGIN)
    xy = xy[ok]
    rows = np.zeros((len(xy), OBS_COLS))
    rows[:, 1:3] = xy
    if dim == 2:
        rows[:, 0], rows[:, 3] = CIRCLE, 0.25
    else:
        rows[:, 0] = CYLINDER
        rows[:, 3:6] = (0.25, 0.0, 15.0)
    return rows


def band_field(
    name: str, dim: int, rng: np.random.Generator, start: Any, goal: Any, options: dict, spec: Mapping[str, Any]
):
    """The static part of a field of moving obstacles across a route band: ``(options, start,
    goal, field, band box, keep-out distance of the moving obstacles from the endpoints)``."""
    opt = parse_options(name, options, spec)
    s, g, _, _ = resolve_endpoints(name, dim, start, goal, DEFAULT_START_XY, DEFAULT_GOAL_XY, opt.get("altitude", 0.0))
    z_top = max(float(s[2]), float(g[2])) + 20.0 if dim == 3 else 0.0
    band = band_bounds(dim, s, g, opt["half_width"], z_top)
    rows = trees(dim, rng, opt["trees"], band, s, g) if opt["trees"] > 0 else np.zeros((0, OBS_COLS))
    base = finish_rows(name, dim, rows, None, s, g, padded_bounds(band, s, g), CLEARANCE_MARGIN)
    return opt, s, g, base, band, keep_out(base, opt["radius"], _ENDPOINTS.get()[0])


def generate(dim: int, rng: np.random.Generator, start: Any = None, goal: Any = None, **options: Any) -> Field:
    """Obstacles crossing the route. Options: ``count`` (1-256, default 12), ``speed`` ((lo, hi)
    m/s, default (1, 3)), ``radius`` (m, default 0.75), ``half_width`` (m, default 20),
    ``trees`` (trees/m^2, default 0); 3D ``altitude`` (m, default 5)."""
    dim = check_dim(NAME, dim, DIMS)
    opt, s, g, base, band, gap = band_field(NAME, dim, rng, start, goal, options, _spec(dim))
    u, n, length = route_frame(s, g)
    hw, r, k = opt["half_width"], opt["radius"], opt["count"]
    stations = np.linspace(0.15, 0.85, k) * length
    lo_d, hi_d = -hw, hw
    obstacles = []
    for i, along in enumerate(stations):
        origin = s[:2] + along * u
        # the crossing line: origin + t n, t in [-hw, hw]; start clear of the endpoints
        for _ in range(256):
            t = float(rng.uniform(lo_d, hi_d))
            p = origin + t * n
            if min(np.linalg.norm(p - s[:2]), np.linalg.norm(p - g[:2])) >= gap:
                break
        else:
            p = origin + hw * n
        sign = 1.0 if rng.random() < 0.5 else -1.0
        v = sign * float(rng.uniform(*opt["speed"])) * n
        if dim == 2:
            shape: Circle | Sphere = Circle(tuple(p), r)
            vel = tuple(v)
        else:
            z = float(s[2] + (g[2] - s[2]) * along / max(length, 1e-9)) + float(rng.uniform(-1.0, 1.0))
            shape = Sphere((float(p[0]), float(p[1]), max(z, r + 0.1)), r)
            vel = (float(v[0]), float(v[1]), 0.0)
        obstacles.append(MovingObstacle(shape, Linear(vel, edge="wrap")))
    mb = band.copy()
    if dim == 3:
        mb[0, 2] = r
    return base.with_moving(MovingSet(tuple(obstacles), mb))
