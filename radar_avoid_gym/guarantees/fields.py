"""Ball fields: K circles (2D) or spheres (3D), a start and a goal, and their route geometry.

The guarantee conditions (:mod:`.envelope`) and the falsification family (:mod:`.family`)
describe a field as a :class:`BallField`; :meth:`BallField.world` builds the
:class:`~radar_avoid_gym.geometry.world.World` the env and the batched core accept. Units:
metres, world frame (x east, y north, z up); in 3D the ground is the half-space z <= 0.

The *route* is the straight segment from the start to the goal, the path of every law while
it commands the nominal velocity (or eq. 6 along it); ``u`` is its unit direction.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from radar_avoid_gym.geometry import kinds as K
from radar_avoid_gym.geometry.compiled import OBS_COLS
from radar_avoid_gym.geometry.world import World

__all__ = ["BallField", "BallBatch", "segment_distance", "cone_distance"]

#: Largest coordinate or radius a ball field may hold, m (far inside the geometry's extent cap).
MAX_COORDINATE = 1e5


def _array(value: Any, name: str, shape: tuple[int, ...]) -> np.ndarray:
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a real array of shape {shape}, got {value!r:.80}") from None
    if arr.shape != shape:
        raise ValueError(f"{name} must have shape {shape}, got {arr.shape}")
    if not np.all(np.isfinite(arr)) or np.any(np.abs(arr) > MAX_COORDINATE):
        raise ValueError(f"{name} must be finite, each entry in [-{MAX_COORDINATE:g}, {MAX_COORDINATE:g}] m")
    return arr


@dataclass(frozen=True, eq=False)
class BallField:
    """A static field of circles / spheres with the route from ``start`` to ``goal``.

    :param dim: 2 or 3.
    :param centers: (K, dim) ball centres, m.
    :param radii: (K,) radii, m, in [0, 1e5] (0: a point obstacle).
    :param start, goal: (dim,) endpoints, m, at least 1e-3 m apart.
    """

    dim: int
    centers: np.ndarray
    radii: np.ndarray
    start: np.ndarray
    goal: np.ndarray

    def __post_init__(self) -> None:
        if getattr(self, "_trusted", False):
            return
        if isinstance(self.dim, bool) or self.dim not in (2, 3):
            raise ValueError(f"dim must be 2 or 3, got {self.dim!r}")
        c = (
            np.array(self.centers, dtype=float).reshape(-1, self.dim)
            if np.size(self.centers)
            else np.zeros((0, self.dim))
        )
        centers = _array(c, "centers", (len(c), self.dim))
        radii = _array(np.array(self.radii, dtype=float).reshape(-1), "radii", (len(centers),))
        if np.any(radii < 0):
            raise ValueError("radii must be in [0, 1e5] m")
        start = _array(self.start, "start", (self.dim,))
        goal = _array(self.goal, "goal", (self.dim,))
        if not np.linalg.norm(goal - start) >= 1e-3:
            raise ValueError("start and goal must be at least 1e-3 m apart")
        for name, v in (("centers", centers), ("radii", radii), ("start", start), ("goal", goal)):
            v.setflags(write=False)
            object.__setattr__(self, name, v)

    # ------------------------------------------------------------------ route
    @property
    def length(self) -> float:
        """Route length |goal - start|, m."""
        return float(np.linalg.norm(self.goal - self.start))

    @property
    def direction(self) -> np.ndarray:
        """Unit route direction u = (goal - start) / |goal - start|."""
        return (self.goal - self.start) / self.length

    def batch(self) -> "BallBatch":
        """This field as a batch of one."""
        return BallBatch(self.centers[None], self.radii[None], self.start[None], self.goal[None])

    def corridor_clearance(self, extension: float) -> float:
        """Least distance (m) from the obstacles (and, in 3D, the ground) to the route extended past the
        goal by ``extension`` m: the segment [start, goal + extension u]. Negative inside a ball."""
        return float(self.batch().corridor_clearance(extension)[0])

    def start_cone_clearance(self, half_angle: float, reach: float) -> float:
        """A lower bound (m) on the distance from the obstacles (and the ground) to the cone of half-angle
        ``half_angle`` (rad, < pi/2) about u with apex at the start, cut at ``reach`` m from it.

        It contains every radar cone of range ``reach - s`` seen from a point up to ``s`` m along the route.
        """
        return float(self.batch().start_cone_clearance(half_angle, reach)[0])

    def clearance(self, points: np.ndarray) -> np.ndarray:
        """Distance (m) from points (M, dim) to the nearest obstacle surface or the ground (negative inside)."""
        p = np.asarray(points, dtype=float).reshape(-1, self.dim)
        out = np.full(len(p), np.inf)
        if len(self.radii):
            d = np.linalg.norm(p[:, None, :] - self.centers[None], axis=2) - self.radii[None]
            out = d.min(axis=1)
        if self.dim == 3:
            out = np.minimum(out, p[:, 2])
        return out

    def route_clearance(self) -> float:
        """Least distance (m) from the obstacles (and the ground) to the route segment [start, goal]."""
        return self.corridor_clearance(0.0)

    # ------------------------------------------------------------------ worlds and records
    def rows(self) -> np.ndarray:
        """Packed world rows (K, 13) of the balls (:mod:`radar_avoid_gym.geometry.packed`)."""
        obs = np.zeros((len(self.radii), OBS_COLS))
        if self.dim == 2:
            obs[:, 0] = K.CIRCLE
            obs[:, 1:3] = self.centers
            obs[:, 3] = self.radii
        else:
            obs[:, 0] = K.SPHERE
            obs[:, 1:4] = self.centers
            obs[:, 4] = self.radii
        return obs

    def world(self) -> World:
        """The field as a World (3D: with the ground), covering start and goal."""
        pts = np.stack([self.start, self.goal])
        region = (pts[:, :2].min(axis=0) - 1.0, pts[:, :2].max(axis=0) + 1.0)
        return World.from_rows(self.dim, self.rows(), region=region)

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready dict (lists of floats)."""
        return {
            "dim": self.dim,
            "centers": self.centers.tolist(),
            "radii": self.radii.tolist(),
            "start": self.start.tolist(),
            "goal": self.goal.tolist(),
        }

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> "BallField":
        """The field of :meth:`to_dict` (validated: a bad entry raises ``ValueError`` naming it)."""
        if not isinstance(d, Mapping):
            raise ValueError(f"a field record must be a mapping, got {type(d).__name__}")
        missing = {"dim", "centers", "radii", "start", "goal"} - set(d)
        if missing:
            raise ValueError(f"field record lacks {sorted(missing)}")
        dim = d["dim"]
        if isinstance(dim, bool) or not isinstance(dim, int):
            raise ValueError(f"dim must be 2 or 3, got {dim!r}")
        return cls(dim, d["centers"], d["radii"], d["start"], d["goal"])


class BallBatch:
    """N ball fields of K balls each, as arrays: ``centers`` (N, K, d), ``radii`` (N, K), ``start`` and
    ``goal`` (N, d), m. The vectorised geometry of the conditions (one result per field)."""

    def __init__(self, centers: np.ndarray, radii: np.ndarray, start: np.ndarray, goal: np.ndarray) -> None:
        self.centers = np.asarray(centers, dtype=float)
        self.radii = np.asarray(radii, dtype=float)
        self.start = np.asarray(start, dtype=float)
        self.goal = np.asarray(goal, dtype=float)
        self.dim = self.start.shape[1]

    def __len__(self) -> int:
        return len(self.start)

    @property
    def direction(self) -> np.ndarray:
        """(N, d) unit route directions."""
        g = self.goal - self.start
        return g / np.linalg.norm(g, axis=1)[:, None]

    def corridor_clearance(self, extension: float) -> np.ndarray:
        """(N,) least distance (m) from the balls and the ground to [start, goal + extension u]."""
        u = self.direction
        b = self.goal + float(extension) * u
        ab = b - self.start
        t = np.clip(
            np.einsum("nkd,nd->nk", self.centers - self.start[:, None], ab) / np.einsum("nd,nd->n", ab, ab)[:, None],
            0.0,
            1.0,
        )
        foot = self.start[:, None] + t[..., None] * ab[:, None]
        d = np.linalg.norm(self.centers - foot, axis=2) - self.radii
        out = d.min(axis=1) if d.shape[1] else np.full(len(self), np.inf)
        if self.dim == 3:
            out = np.minimum(out, np.minimum(self.start[:, 2], b[:, 2]))
        return out

    def start_cone_clearance(self, half_angle: float, reach: float) -> np.ndarray:
        """(N,) lower bound (m) on the distance from the balls and the ground to the start cone
        (:meth:`BallField.start_cone_clearance`)."""
        u = self.direction
        q = self.centers - self.start[:, None]
        out = np.full(len(self), np.inf)
        if q.shape[1]:
            s = np.einsum("nkd,nd->nk", q, u)
            rho = np.linalg.norm(q, axis=2)
            lat = np.sqrt(np.maximum(rho * rho - s * s, 0.0))
            phi = np.arctan2(lat, s)
            dc = np.where(
                phi <= half_angle,
                0.0,
                np.where(phi >= half_angle + math.pi / 2, rho, rho * np.sin(np.minimum(phi - half_angle, math.pi / 2))),
            )
            out = (np.maximum(dc, rho - reach) - self.radii).min(axis=1)
        if self.dim == 3:
            low = np.arcsin(np.clip(u[:, 2], -1.0, 1.0)) - half_angle
            drop = np.where(low < 0, reach * np.sin(np.maximum(low, -math.pi / 2)), 0.0)
            out = np.minimum(out, self.start[:, 2] + drop)
        return out

    def endpoint_clearance(self, which: str = "start") -> np.ndarray:
        """(N,) clearance (m) of the start (or the goal) from the balls and the ground."""
        p = self.start if which == "start" else self.goal
        d = np.linalg.norm(self.centers - p[:, None], axis=2) - self.radii
        out = d.min(axis=1) if d.shape[1] else np.full(len(self), np.inf)
        if self.dim == 3:
            out = np.minimum(out, p[:, 2])
        return out

    def fields(self) -> list["BallField"]:
        """The N fields as :class:`BallField` (the arrays are taken as they are, not validated again)."""
        out = []
        for i in range(len(self)):
            f = object.__new__(BallField)
            for name, v in (
                ("dim", self.dim),
                ("centers", self.centers[i]),
                ("radii", self.radii[i]),
                ("start", self.start[i]),
                ("goal", self.goal[i]),
            ):
                object.__setattr__(f, name, v)
            object.__setattr__(f, "_trusted", True)
            out.append(f)
        return out


def segment_distance(points: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance (m) from each of ``points`` (M, d) to the segment [a, b]."""
    p = np.asarray(points, dtype=float)
    ab = np.asarray(b, dtype=float) - np.asarray(a, dtype=float)
    n2 = float(ab @ ab)
    t = np.zeros(len(p)) if n2 == 0.0 else np.clip((p - a) @ ab / n2, 0.0, 1.0)
    return np.linalg.norm(p - (a + t[:, None] * ab), axis=1)


def cone_distance(q: np.ndarray, axis: np.ndarray, half_angle: float) -> np.ndarray:
    """Distance (m) from points ``q`` (M, d), relative to the apex, to the infinite cone of half-angle
    ``half_angle`` (rad, in [0, pi/2)) about the unit ``axis`` (0 inside)."""
    q = np.asarray(q, dtype=float)
    s = q @ axis
    lat = np.linalg.norm(q - s[:, None] * axis, axis=1)
    rho = np.linalg.norm(q, axis=1)
    phi = np.arctan2(lat, s)
    return np.where(
        phi <= half_angle,
        0.0,
        np.where(phi >= half_angle + math.pi / 2, rho, rho * np.sin(np.minimum(phi - half_angle, math.pi / 2))),
    )
