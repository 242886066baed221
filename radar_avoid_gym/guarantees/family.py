"""The falsification family: K balls, a start and a goal placed by continuous parameters.

A parameter vector ``theta`` (any real numbers, as CMA-ES proposes them) maps to a
:class:`~.fields.BallField` through ``x = (1 - cos(pi theta)) / 2`` in [0, 1] per entry (smooth
and periodic, so the search needs no bounds). Entries, world frame, metres:

* 2D: route length L in [20, 35] m, heading in [-pi, pi); the start is the origin.
  3D: start altitude in [6, 20] m, L, heading, climb angle in [-8, 8] deg.
* per ball: position along the route in [-0.15, 1.25] L, lateral offset in [-6, 6] m (3D: two,
  horizontal and in the vertical plane of the route), radius in [0.05, 2] m.

Every ball is then pushed off the start and the goal (their clearance at least
:data:`ENDPOINT_CLEARANCE`), so each field is a valid env field. With a
:class:`~.envelope.Corridor` (the inside map of a condition), each ball that reaches into the
start cone is pushed radially away from the start until it clears it, then each ball closer to
the corridor segment than its half-width is pushed radially away from its nearest point of the
segment to the half-width (plus :data:`~.envelope.CORRIDOR_SLACK`), and in 3D the whole field is
lifted where the corridor comes closer to the ground: the boundary cases of the envelope are in
the family. The caller checks each result with the condition's predicate and rejects failures.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional

import numpy as np

from .envelope import CORRIDOR_SLACK, Corridor
from .fields import BallField

__all__ = ["FieldFamily", "ENDPOINT_CLEARANCE"]

#: Least clearance (m) of the start and the goal from every ball in the family.
ENDPOINT_CLEARANCE = 0.3
LENGTH = (20.0, 35.0)
ALONG = (-0.15, 1.25)
LATERAL = 6.0
RADIUS = (0.05, 2.0)
ALTITUDE = (6.0, 20.0)
CLIMB_DEG = 8.0
MAX_OBSTACLES = 64


def unit_interval(theta: np.ndarray) -> np.ndarray:
    """``(1 - cos(pi theta)) / 2``: any real -> [0, 1], smooth and periodic (period 2)."""
    return 0.5 - 0.5 * np.cos(np.pi * np.asarray(theta, dtype=float))


@dataclass(frozen=True)
class FieldFamily:
    """Fields of ``n_obstacles`` balls in ``dim`` D (see the module docstring)."""

    dim: int
    n_obstacles: int = 6

    def __post_init__(self) -> None:
        if isinstance(self.dim, bool) or self.dim not in (2, 3):
            raise ValueError(f"dim must be 2 or 3, got {self.dim!r}")
        if isinstance(self.n_obstacles, bool) or not isinstance(self.n_obstacles, int) or not 0 <= self.n_obstacles <= MAX_OBSTACLES:
            raise ValueError(f"n_obstacles must be an integer in [0, {MAX_OBSTACLES}], got {self.n_obstacles!r}")

    @property
    def route_params(self) -> int:
        return 2 if self.dim == 2 else 4

    @property
    def ball_params(self) -> int:
        return 3 if self.dim == 2 else 4

    @property
    def n_params(self) -> int:
        """Length of a parameter vector."""
        return self.route_params + self.n_obstacles * self.ball_params

    def to_dict(self) -> dict:
        return {"dim": self.dim, "n_obstacles": self.n_obstacles}

    def decode(self, theta: np.ndarray, corridor: Optional[Corridor] = None, half_angle: float = 0.0) -> BallField:
        """The field of ``theta`` (n_params reals); with ``corridor``, pushed inside it (module docstring).

        :param half_angle: the radar's half FOV (rad), for the corridor's start cone.
        """
        th = np.asarray(theta, dtype=float).reshape(-1)
        if th.shape != (self.n_params,) or not np.all(np.isfinite(th)):
            raise ValueError(f"theta must be {self.n_params} finite reals, got shape {th.shape}")
        x = unit_interval(th)
        r = x[self.route_params:].reshape(self.n_obstacles, self.ball_params)
        if self.dim == 2:
            length = LENGTH[0] + (LENGTH[1] - LENGTH[0]) * x[0]
            heading = 2.0 * math.pi * x[1] - math.pi
            u = np.array([math.cos(heading), math.sin(heading)])
            normals = np.array([[-u[1], u[0]]])
            start = np.zeros(2)
        else:
            z0 = ALTITUDE[0] + (ALTITUDE[1] - ALTITUDE[0]) * x[0]
            length = LENGTH[0] + (LENGTH[1] - LENGTH[0]) * x[1]
            heading = 2.0 * math.pi * x[2] - math.pi
            climb = math.radians(CLIMB_DEG) * (2.0 * x[3] - 1.0)
            u = np.array([math.cos(climb) * math.cos(heading), math.cos(climb) * math.sin(heading), math.sin(climb)])
            h = np.array([-math.sin(heading), math.cos(heading), 0.0])
            normals = np.stack([h, np.cross(u, h)])
            start = np.array([0.0, 0.0, z0])
        goal = start + length * u
        along = ALONG[0] + (ALONG[1] - ALONG[0]) * r[:, 0]
        lateral = LATERAL * (2.0 * r[:, 1:1 + len(normals)] - 1.0)
        radii = RADIUS[0] + (RADIUS[1] - RADIUS[0]) * r[:, -1]
        centers = start + (along * length)[:, None] * u + lateral @ normals
        centers = _push_off_points(centers, radii, np.stack([start, goal]), ENDPOINT_CLEARANCE, u)
        if corridor is not None:
            centers, start, goal = _inside(centers, radii, start, goal, u, lateral @ normals, corridor, half_angle, self.dim)
        return BallField(self.dim, centers, radii, start, goal)


def _push_off_points(centers: np.ndarray, radii: np.ndarray, points: np.ndarray, clearance: float,
                     fallback: np.ndarray) -> np.ndarray:
    """Each ball moved radially away from each point until its surface is ``clearance`` m from it."""
    c = centers.copy()
    for p in points:
        d = c - p
        n = np.linalg.norm(d, axis=1)
        need = radii + clearance
        close = n < need
        if close.any():
            w = np.where((n > 1e-9)[:, None], d / np.where(n > 1e-9, n, 1.0)[:, None], _perpendicular(fallback))
            c[close] = p + w[close] * need[close, None]
    return c


def _perpendicular(u: np.ndarray) -> np.ndarray:
    """A unit vector perpendicular to ``u``."""
    e = np.zeros_like(u)
    e[int(np.argmin(np.abs(u)))] = 1.0
    p = e - (e @ u) * u
    return p / np.linalg.norm(p)


def _inside(centers, radii, start, goal, u, offsets, corridor: Corridor, half_angle: float, dim: int):
    """Centres (and, in 3D, lifted endpoints) pushed inside ``corridor`` (see the module docstring)."""
    c = centers.copy()
    if corridor.start_reach is not None and math.isfinite(corridor.start_reach):
        from .fields import cone_distance

        q = c - start
        rho = np.linalg.norm(q, axis=1)
        inside_cone = np.maximum(cone_distance(q, u, half_angle), rho - corridor.start_reach) - radii <= CORRIDOR_SLACK
        if inside_cone.any():
            w = q / np.where(rho > 1e-9, rho, 1.0)[:, None]
            c[inside_cone] = start + w[inside_cone] * (corridor.start_reach + radii[inside_cone] + 2 * CORRIDOR_SLACK)[:, None]
    if math.isfinite(corridor.half_width):
        end = goal + corridor.extension * u
        ab = end - start
        t = np.clip((c - start) @ ab / float(ab @ ab), 0.0, 1.0)
        foot = start + t[:, None] * ab
        d = c - foot
        n = np.linalg.norm(d, axis=1)
        need = corridor.half_width + radii + 2 * CORRIDOR_SLACK
        close = n < need
        if close.any():
            off = offsets / np.maximum(np.linalg.norm(offsets, axis=1), 1e-12)[:, None]
            off = np.where((np.linalg.norm(offsets, axis=1) > 1e-9)[:, None], off, _perpendicular(u))
            w = np.where((n > 1e-9)[:, None], d / np.where(n > 1e-9, n, 1.0)[:, None], off)
            c[close] = foot[close] + w[close] * need[close, None]
        if dim == 3:
            low = min(start[2], end[2])
            lift = corridor.half_width + 2 * CORRIDOR_SLACK - low
            if corridor.start_reach is not None and math.isfinite(corridor.start_reach):
                elevation = math.asin(max(-1.0, min(1.0, float(u[2]))))
                if elevation - half_angle < 0:
                    lift = max(lift, -corridor.start_reach * math.sin(max(elevation - half_angle, -math.pi / 2))
                               + 2 * CORRIDOR_SLACK - start[2])
            if lift > 0:
                shift = np.array([0.0, 0.0, lift])
                c, start, goal = c + shift, start + shift, goal + shift
    return c, start, goal
