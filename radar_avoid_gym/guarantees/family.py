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
from .fields import BallBatch, BallField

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
        if (
            isinstance(self.n_obstacles, bool)
            or not isinstance(self.n_obstacles, int)
            or not 0 <= self.n_obstacles <= MAX_OBSTACLES
        ):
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
        th = np.asarray(theta, dtype=float)
        if th.shape != (self.n_params,):
            raise ValueError(f"theta must be {self.n_params} finite reals, got shape {th.shape}")
        b = self.decode_batch(th[None], corridor, half_angle)
        return BallField(self.dim, b.centers[0], b.radii[0], b.start[0], b.goal[0])

    def decode_batch(
        self, thetas: np.ndarray, corridor: Optional[Corridor] = None, half_angle: float = 0.0
    ) -> BallBatch:
        """The fields of the rows of ``thetas`` (N, n_params) as a :class:`~.fields.BallBatch` (see :meth:`decode`)."""
        th = np.asarray(thetas, dtype=float)
        if th.ndim != 2 or th.shape[1] != self.n_params or not np.all(np.isfinite(th)):
            raise ValueError(f"thetas must be finite reals of shape (N, {self.n_params}), got shape {th.shape}")
        n, k = len(th), self.n_obstacles
        x = unit_interval(th)
        r = x[:, self.route_params :].reshape(n, k, self.ball_params)
        if self.dim == 2:
            length = LENGTH[0] + (LENGTH[1] - LENGTH[0]) * x[:, 0]
            heading = 2.0 * np.pi * x[:, 1] - np.pi
            u = np.stack([np.cos(heading), np.sin(heading)], axis=1)
            normals = np.stack([-u[:, 1], u[:, 0]], axis=1)[:, None, :]
            start = np.zeros((n, 2))
        else:
            z0 = ALTITUDE[0] + (ALTITUDE[1] - ALTITUDE[0]) * x[:, 0]
            length = LENGTH[0] + (LENGTH[1] - LENGTH[0]) * x[:, 1]
            heading = 2.0 * np.pi * x[:, 2] - np.pi
            climb = np.radians(CLIMB_DEG) * (2.0 * x[:, 3] - 1.0)
            u = np.stack([np.cos(climb) * np.cos(heading), np.cos(climb) * np.sin(heading), np.sin(climb)], axis=1)
            h = np.stack([-np.sin(heading), np.cos(heading), np.zeros(n)], axis=1)
            normals = np.stack([h, np.cross(u, h)], axis=1)
            start = np.zeros((n, 3))
            start[:, 2] = z0
        goal = start + length[:, None] * u
        along = ALONG[0] + (ALONG[1] - ALONG[0]) * r[:, :, 0]
        lateral = LATERAL * (2.0 * r[:, :, 1 : 1 + normals.shape[1]] - 1.0)
        radii = RADIUS[0] + (RADIUS[1] - RADIUS[0]) * r[:, :, -1]
        offsets = np.einsum("nkj,njd->nkd", lateral, normals)
        centers = start[:, None] + (along * length[:, None])[..., None] * u[:, None] + offsets
        for p in (start, goal):
            centers = _push_off(centers, radii, p, ENDPOINT_CLEARANCE, offsets, u)
        if corridor is not None:
            centers, start, goal = _inside(centers, radii, start, goal, u, offsets, corridor, half_angle, self.dim)
        return BallBatch(centers, radii, start, goal)


def _unit(d: np.ndarray, fallback: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Rows of ``d`` (N, K, dim) made unit; where ``d`` vanishes, ``fallback`` made unit, or a vector
    perpendicular to the route ``u`` (N, dim) where that vanishes too."""
    n = np.linalg.norm(d, axis=2, keepdims=True)
    nf = np.linalg.norm(fallback, axis=2, keepdims=True)
    perp = _perpendicular(u)[:, None, :] * np.ones_like(d)
    fb = np.where(nf > 1e-9, fallback / np.where(nf > 1e-9, nf, 1.0), perp)
    return np.where(n > 1e-9, d / np.where(n > 1e-9, n, 1.0), fb)


def _push_off(
    centers: np.ndarray, radii: np.ndarray, p: np.ndarray, clearance: float, offsets: np.ndarray, u: np.ndarray
) -> np.ndarray:
    """Each ball (N, K) moved radially away from the point ``p`` (N, dim) until its surface is ``clearance`` m from it."""
    d = centers - p[:, None]
    need = radii + clearance
    close = np.linalg.norm(d, axis=2) < need
    moved = p[:, None] + _unit(d, offsets, u) * need[..., None]
    return np.where(close[..., None], moved, centers)


def _perpendicular(u: np.ndarray) -> np.ndarray:
    """(N, dim) unit vectors perpendicular to the unit rows of ``u``."""
    e = np.zeros_like(u)
    e[np.arange(len(u)), np.argmin(np.abs(u), axis=1)] = 1.0
    p = e - np.einsum("nd,nd->n", e, u)[:, None] * u
    return p / np.linalg.norm(p, axis=1)[:, None]


def _inside(centers, radii, start, goal, u, offsets, corridor: Corridor, half_angle: float, dim: int):
    """Centres (and, in 3D, lifted endpoints) pushed inside ``corridor`` (see the module docstring)."""
    c = centers
    slack = 2.0 * CORRIDOR_SLACK
    if corridor.start_reach is not None and math.isfinite(corridor.start_reach):
        q = c - start[:, None]
        rho = np.linalg.norm(q, axis=2)
        s = np.einsum("nkd,nd->nk", q, u)
        lat = np.sqrt(np.maximum(rho * rho - s * s, 0.0))
        phi = np.arctan2(lat, s)
        dc = np.where(
            phi <= half_angle,
            0.0,
            np.where(phi >= half_angle + math.pi / 2, rho, rho * np.sin(np.minimum(phi - half_angle, math.pi / 2))),
        )
        hit = np.maximum(dc, rho - corridor.start_reach) - radii <= slack
        moved = start[:, None] + _unit(q, offsets, u) * (corridor.start_reach + radii + slack)[..., None]
        c = np.where(hit[..., None], moved, c)
    if math.isfinite(corridor.half_width):
        end = goal + corridor.extension * u
        ab = end - start
        t = np.clip(np.einsum("nkd,nd->nk", c - start[:, None], ab) / np.einsum("nd,nd->n", ab, ab)[:, None], 0.0, 1.0)
        foot = start[:, None] + t[..., None] * ab[:, None]
        d = c - foot
        need = corridor.half_width + radii + slack
        close = np.linalg.norm(d, axis=2) < need
        c = np.where(close[..., None], foot + _unit(d, offsets, u) * need[..., None], c)
        if dim == 3:
            lift = corridor.half_width + slack - np.minimum(start[:, 2], end[:, 2])
            if corridor.start_reach is not None and math.isfinite(corridor.start_reach):
                low = np.arcsin(np.clip(u[:, 2], -1.0, 1.0)) - half_angle
                drop = np.where(low < 0, corridor.start_reach * np.sin(np.maximum(low, -math.pi / 2)), 0.0)
                lift = np.maximum(lift, slack - drop - start[:, 2])
            lift = np.maximum(lift, 0.0)
            shift = np.zeros_like(start)
            shift[:, 2] = lift
            c, start, goal = c + shift[:, None], start + shift, goal + shift
    return c, start, goal
