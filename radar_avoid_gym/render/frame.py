"""What one rendered picture shows: the :class:`RenderFrame` value.

A frame is a plain snapshot of an episode (obstacles, vehicle state, radar
reading, start, goal, trail). It depends on numpy only, so environments can
build one without importing matplotlib; the renderers in this package turn it
into pixels.

Radar bin convention
--------------------
The radar sector (2D) or cone (3D) has full angle ``radar_fov_deg`` about
``radar_axis`` and is split into ``len(radar_ranges)`` bins. In 2D, bin ``i``
covers the angles ``[-fov/2 + i*w, -fov/2 + (i+1)*w]`` (``w = fov / bins``)
measured counter-clockwise from the axis, so bin 0 is the right-most
(clockwise-most) bin. A bin "sees something" when its range is below
``radar_range``; a non-finite range means nothing seen. In 3D the renderers
draw the cone as one volume at the nearest range of all bins and list every
bin in a small strip, since the angular layout of 3D bins is a property of the
sensor, not of the picture.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ["RenderFrame"]

#: Relative tolerance below ``radar_range`` at which a bin counts as seeing something.
_SEEN_RTOL = 1e-6


def _vector(value: Any, dim: int, name: str) -> np.ndarray:
    arr = np.array(value, dtype=float).reshape(-1)
    if arr.shape != (dim,):
        raise ValueError(f"RenderFrame.{name} must have shape ({dim},), got {np.shape(value)}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"RenderFrame.{name} must be finite, got {arr.tolist()}")
    return arr


@dataclass
class RenderFrame:
    """A snapshot of one episode step to draw; all lengths in metres, world frame.

    :param dim: 2 (top-down world, x-y) or 3 (x, y, z with z up).
    :param shapes: obstacle primitives of :mod:`radar_avoid_gym.geometry.primitives`
        (``Circle``/``Segment``/``Polygon`` in 2D, ``Sphere``/``Capsule``/``Cylinder``/``Box`` in 3D).
    :param ground: whether the 3D world has the ground plane z = 0 (ignored in 2D).
    :param position: vehicle position, shape ``(dim,)``, m.
    :param velocity: vehicle velocity, shape ``(dim,)``, m/s.
    :param radar_axis: unit vector of the sensor axis, shape ``(dim,)``. A zero
        vector means the radar is not pointed (e.g. at rest) and no sector is drawn;
        any other vector is normalised.
    :param radar_ranges: range per bin, shape ``(bins,)``, m; ``== radar_range`` (or
        non-finite) when the bin sees nothing. See the module docstring for the bin order.
    :param radar_range: sensor range, m (> 0).
    :param radar_fov_deg: full field-of-view angle, degrees, in (0, 360].
    :param goal: goal position, shape ``(dim,)``, m.
    :param start: start position, shape ``(dim,)``, m.
    :param trail: past positions, shape ``(T, dim)``, m (``T`` may be 0).
    :param goal_radius: radius of the goal region, m (>= 0).
    :param vehicle_radius: radius of the vehicle disc/ball, m (>= 0).
    :param title: text drawn above the picture.
    """

    dim: int
    shapes: tuple
    ground: bool
    position: np.ndarray
    velocity: np.ndarray
    radar_axis: np.ndarray
    radar_ranges: np.ndarray
    radar_range: float
    radar_fov_deg: float
    goal: np.ndarray
    start: np.ndarray
    trail: np.ndarray
    goal_radius: float
    vehicle_radius: float
    title: str = ""

    def __post_init__(self) -> None:
        if self.dim not in (2, 3):
            raise ValueError(f"RenderFrame.dim must be 2 or 3, got {self.dim!r}")
        self.dim = int(self.dim)
        d = self.dim
        self.shapes = tuple(self.shapes)
        self.ground = bool(self.ground)
        self.position = _vector(self.position, d, "position")
        self.velocity = _vector(self.velocity, d, "velocity")
        self.goal = _vector(self.goal, d, "goal")
        self.start = _vector(self.start, d, "start")
        axis = _vector(self.radar_axis, d, "radar_axis")
        norm = float(np.linalg.norm(axis))
        self.radar_axis = axis / norm if norm > 1e-12 else np.zeros(d)
        self.radar_range = float(self.radar_range)
        if not (np.isfinite(self.radar_range) and self.radar_range > 0.0):
            raise ValueError(f"RenderFrame.radar_range must be finite and > 0, got {self.radar_range!r}")
        self.radar_fov_deg = float(self.radar_fov_deg)
        if not (0.0 < self.radar_fov_deg <= 360.0):
            raise ValueError(f"RenderFrame.radar_fov_deg must be in (0, 360], got {self.radar_fov_deg!r}")
        ranges = np.array(self.radar_ranges, dtype=float).reshape(-1)
        if ranges.size == 0:
            raise ValueError("RenderFrame.radar_ranges needs at least one bin")
        # Non-finite (no return) and over-range readings both mean "nothing seen".
        ranges = np.where(np.isfinite(ranges), ranges, self.radar_range)
        self.radar_ranges = np.clip(ranges, 0.0, self.radar_range)
        trail = np.array(self.trail, dtype=float)
        if trail.size == 0:
            trail = np.zeros((0, d))
        if trail.ndim != 2 or trail.shape[1] != d:
            raise ValueError(f"RenderFrame.trail must have shape (T, {d}), got {np.shape(self.trail)}")
        self.trail = trail[np.all(np.isfinite(trail), axis=1)]
        self.goal_radius = float(self.goal_radius)
        self.vehicle_radius = float(self.vehicle_radius)
        for name in ("goal_radius", "vehicle_radius"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v >= 0.0):
                raise ValueError(f"RenderFrame.{name} must be finite and >= 0, got {v!r}")
        self.title = str(self.title)

    @property
    def bins(self) -> int:
        """Number of radar bins."""
        return int(self.radar_ranges.size)

    @property
    def seen(self) -> np.ndarray:
        """Boolean mask ``(bins,)``: the bins whose range is below ``radar_range``."""
        return self.radar_ranges < self.radar_range * (1.0 - _SEEN_RTOL)

    @property
    def radar_pointed(self) -> bool:
        """Whether the radar has an axis (``radar_axis`` was not the zero vector)."""
        return bool(np.any(self.radar_axis != 0.0))
