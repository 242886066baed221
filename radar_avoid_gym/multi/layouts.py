"""Where the vehicles of one field start and where they fly: endpoint layouts (m, world frame).

Given the field's own start ``s`` and goal ``g`` (the generator's endpoints), the x-y route
direction ``u = (g - s) / |g - s|`` and its left normal ``n``:

``lanes``
    parallel lanes: vehicle ``k`` flies from ``s + o_k n`` to ``g + o_k n`` with
    ``o_k = (k - (N - 1) / 2) * spacing``; nobody's path crosses another's.
``swap``
    the hard case: the N starts are evenly spaced on the circle through ``s`` and ``g`` (centre
    their midpoint), and vehicle ``k`` flies to the start of vehicle ``(k + N // 2) mod N``, so
    every path crosses the others near the centre (two vehicles: head-on).
``random``
    starts and goals drawn uniformly in the field's region (from the field's generator), clear
    of the static obstacles and of each other.

Every layout keeps the endpoints at least ``2 * vehicle_radius + SEPARATION`` apart (starts
from starts, goals from goals) and clear of the field: static obstacles crowding an endpoint
(closer than ``CLEARANCE_MARGIN + vehicle_radius``) are removed from a generated field, and
moving obstacles starting closer than :func:`~radar_avoid_gym.fields.movers.keep_out` are
dropped.
"""

from __future__ import annotations

from typing import Optional

import numpy as np

from ..fields.base import CLEARANCE_MARGIN
from ..geometry.compiled import pair_sdf
from ..geometry.world import World
from ..moving import MovingSet

LAYOUTS = ("lanes", "swap", "random")
#: Extra distance (m) between two vehicles' endpoints beyond their two radii.
SEPARATION = 1.0


def route_frame(s: np.ndarray, g: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    d = g[:2] - s[:2]
    length = float(np.linalg.norm(d))
    u = d / length if length > 0 else np.array([1.0, 0.0])
    return u, np.array([-u[1], u[0]])


def endpoints(
    layout: str,
    n: int,
    s: np.ndarray,
    g: np.ndarray,
    spacing: float,
    rng: Optional[np.random.Generator] = None,
    world: Optional[World] = None,
    region: Optional[np.ndarray] = None,
    vehicle_radius: float = 0.0,
    goal_radius: float = 1.0,
) -> tuple[np.ndarray, np.ndarray]:
    """(starts, goals), each (n, dim), of ``layout`` around the field's start ``s`` and goal ``g``."""
    dim = len(s)
    u, nrm = route_frame(s, g)
    if layout == "lanes":
        off = (np.arange(n) - (n - 1) / 2.0) * spacing
        starts = np.repeat(s[None], n, 0).astype(float)
        goals = np.repeat(g[None], n, 0).astype(float)
        starts[:, :2] += off[:, None] * nrm
        goals[:, :2] += off[:, None] * nrm
        return starts, goals
    if layout == "swap":
        c = (s + g) / 2.0
        rad = float(np.linalg.norm((g - s)[:2])) / 2.0
        a0 = np.arctan2(*(s[:2] - c[:2])[::-1])
        ang = a0 + 2.0 * np.pi * np.arange(n) / n
        starts = np.repeat(s[None], n, 0).astype(float)
        starts[:, 0] = c[0] + rad * np.cos(ang)
        starts[:, 1] = c[1] + rad * np.sin(ang)
        if dim == 3:
            starts[:, 2] = c[2]
        goals = starts[(np.arange(n) + n // 2) % n].copy() if n > 1 else g[None].astype(float)
        return starts, goals
    if layout == "random":
        if rng is None or region is None:
            raise ValueError("the random layout needs a generator and the field's region")
        return _random_endpoints(n, dim, rng, world, np.asarray(region, float), vehicle_radius, goal_radius)
    raise ValueError(f"layout must be one of {', '.join(LAYOUTS)}, got {layout!r}")


def _random_endpoints(
    n: int, dim: int, rng: np.random.Generator, world: Optional[World], region: np.ndarray, r: float, goal_radius: float
) -> tuple[np.ndarray, np.ndarray]:
    lo, hi = region[0].copy(), region[1].copy()
    if dim == 3:  # flight altitudes: between 2 and 10 m (or the region's top)
        lo[2], hi[2] = 2.0 + r, max(min(hi[2], 10.0), 2.0 + r)
    need = 2.0 * r + SEPARATION
    out: list[np.ndarray] = []
    for which in ("starts", "goals"):
        pts: list[np.ndarray] = []
        for _ in range(200 * n):
            p = rng.uniform(lo, hi)
            if pts and np.min(np.linalg.norm(np.array(pts) - p, axis=1)) < need:
                continue
            if out and np.linalg.norm(p - out[0][len(pts)]) <= goal_radius + need:
                continue  # a goal well away from its own start
            if (
                world is not None
                and world.n_obstacles
                and not float(world.clearance(p[None])[0]) > CLEARANCE_MARGIN + r
            ):
                continue
            pts.append(p)
            if len(pts) == n:
                break
        if len(pts) < n:
            raise ValueError(
                f"no room for {n} random {which} {need:g} m apart in the field's region; "
                "lower num_vehicles or choose another layout"
            )
        out.append(np.array(pts))
    return out[0], out[1]


def check_separation(
    starts: np.ndarray, goals: np.ndarray, vehicle_radius: float, goal_radius: float, what: str
) -> None:
    """ValueError unless starts (and goals) are ``2 r + SEPARATION`` apart and no start lies within
    ``goal_radius`` of its goal."""
    need = 2.0 * vehicle_radius + SEPARATION
    for name, pts in (("starts", starts), ("goals", goals)):
        if len(pts) > 1:
            d = np.linalg.norm(pts[:, None] - pts[None], axis=2)
            d[np.diag_indices(len(pts))] = np.inf
            if d.min() < need:
                raise ValueError(
                    f"{what}: two vehicles' {name} are {d.min():.3g} m apart, closer than "
                    f"2 * vehicle_radius + {SEPARATION:g} = {need:g} m; raise spacing or lower num_vehicles"
                )
    close = np.linalg.norm(goals - starts, axis=1)
    if np.any(close <= goal_radius):
        raise ValueError(f"{what}: a vehicle's start lies within goal_radius {goal_radius:g} m of its goal")


def clear_world(world: World, points: np.ndarray, vehicle_radius: float) -> World:
    """``world`` without the static obstacles closer than ``CLEARANCE_MARGIN + vehicle_radius`` to any point."""
    if world.n_obstacles == 0:
        return world
    pw = world.packed
    d = np.empty((len(pw.obs), len(points)))
    pair_sdf(pw.obs, pw.poly, world.dim, np.ascontiguousarray(points, float), d)
    keep = d.min(axis=1) >= CLEARANCE_MARGIN + vehicle_radius
    if keep.all():
        return world
    ox, oy, nx, ny, cs = (float(v) for v in pw.slots[0, [6, 7, 4, 5, 8]])
    region = ((ox, oy), (ox + nx * cs, oy + ny * cs))  # the grid keeps the field's extent
    return World.from_rows(world.dim, pw.obs[keep].copy(), pw.poly, ground=world.ground, region=region, boxes=True)


def clear_moving(moving: Optional[MovingSet], points: np.ndarray, vehicle_radius: float) -> Optional[MovingSet]:
    """``moving`` without the obstacles that start within their keep-out distance of any point."""
    if moving is None or len(moving) == 0:
        return moving
    rows = moving.pack()
    poses = rows.poses(rows.ref)
    d = np.empty((len(poses), len(points)))
    pair_sdf(poses, np.zeros((0, 8, 5)), moving.dim, np.ascontiguousarray(points, float), d)
    keep = [i for i, o in enumerate(moving.obstacles) if d[i].min() >= CLEARANCE_MARGIN + vehicle_radius + 2.0]
    if len(keep) == len(moving):
        return moving
    return MovingSet(tuple(moving.obstacles[i] for i in keep), moving.bounds)
