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

Moving obstacles and other vehicles
-----------------------------------
``moving`` holds the moving obstacles at the frame's time (``Circle``/``Segment`` in 2D,
``Sphere``/``Capsule`` in 3D) and ``moving_velocity`` their velocities; the renderers draw
them in the moving colour (:data:`~radar_avoid_gym.render.style.MOVING_FACE`, not the static
grey) with an arrow from each shape's reference point (a circle's or sphere's centre, a
segment's or capsule's midpoint) to where it will be 1 s later
(:data:`~radar_avoid_gym.render.style.MOVING_ARROW_S`). ``vehicles`` are the other vehicles
flying in the same field (discs or balls of ``vehicle_radius``, always at least a marker, in
:data:`~radar_avoid_gym.render.style.OTHER_VEHICLE`) and ``vehicle_trails`` their past paths.
With these fields empty a picture is exactly that of a frame without them.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Optional

import numpy as np

from radar_avoid_gym.geometry.primitives import Capsule, Circle, Segment, Sphere
from radar_avoid_gym.moving import reference_point  # noqa: F401 (re-exported)

__all__ = ["RenderFrame", "MOVING_KINDS", "reference_point"]

#: The primitives a moving obstacle may be, per dimension.
MOVING_KINDS = {2: (Circle, Segment), 3: (Sphere, Capsule)}

#: Relative tolerance below ``radar_range`` at which a bin counts as seeing something.
_SEEN_RTOL = 1e-6


def _vector(value: Any, dim: int, name: str) -> np.ndarray:
    arr = np.array(value, dtype=float).reshape(-1)
    if arr.shape != (dim,):
        raise ValueError(f"RenderFrame.{name} must have shape ({dim},), got {np.shape(value)}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"RenderFrame.{name} must be finite, got {arr.tolist()}")
    return arr


def _points(value: Any, dim: int, name: str, rows: Optional[int] = None) -> np.ndarray:
    """``value`` as a finite float ``(n, dim)`` array (``rows``: the n it must have)."""
    want = f"({'n' if rows is None else rows}, {dim})"
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"RenderFrame.{name} must be a real array of shape {want}, got {value!r:.80}") from None
    if arr.size == 0 and rows in (None, 0):
        arr = arr.reshape(0, dim)
    if arr.ndim != 2 or arr.shape[1] != dim or (rows is not None and arr.shape[0] != rows):
        raise ValueError(f"RenderFrame.{name} must have shape {want}, got {np.shape(value)}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"RenderFrame.{name} must be finite")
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
    :param moving: moving obstacles at the frame's time (``Circle``/``Segment`` in 2D,
        ``Sphere``/``Capsule`` in 3D; see the module docstring).
    :param moving_velocity: ``(len(moving), dim)`` velocity of each moving obstacle, m/s, or
        None (no arrows).
    :param vehicles: ``(k, dim)`` positions of the other vehicles in the field, m, or None.
    :param vehicle_trails: empty, or one ``(T, dim)`` past path per other vehicle, m (rows
        with a non-finite entry are dropped, as in ``trail``).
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
    moving: tuple = ()
    moving_velocity: Optional[np.ndarray] = None
    vehicles: Optional[np.ndarray] = None
    vehicle_trails: tuple = ()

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
        self._check_moving()
        self._check_vehicles()

    def _check_moving(self) -> None:
        d = self.dim
        try:
            moving = tuple(self.moving)
        except TypeError:
            raise ValueError(f"RenderFrame.moving must be a sequence of primitives, got {self.moving!r:.80}") from None
        kinds = MOVING_KINDS[d]
        for j, s in enumerate(moving):
            if not isinstance(s, kinds):
                names = " or ".join(k.__name__ for k in kinds)
                raise ValueError(f"RenderFrame.moving[{j}] must be a {names} in {d}D, got {type(s).__name__}")
        self.moving = moving
        if self.moving_velocity is not None:
            self.moving_velocity = _points(self.moving_velocity, d, "moving_velocity", len(moving))

    def _check_vehicles(self) -> None:
        d = self.dim
        if self.vehicles is not None:
            self.vehicles = _points(self.vehicles, d, "vehicles")
        try:
            trails = tuple(self.vehicle_trails)
        except TypeError:
            raise ValueError(
                f"RenderFrame.vehicle_trails must be a sequence of (T, {d}) arrays, got {self.vehicle_trails!r:.80}"
            ) from None
        k = 0 if self.vehicles is None else len(self.vehicles)
        if trails and len(trails) != k:
            raise ValueError(
                f"RenderFrame.vehicle_trails must hold one trail per other vehicle ({k}), got {len(trails)}"
            )
        out = []
        for j, t in enumerate(trails):
            try:
                arr = np.array(t, dtype=float)
            except (TypeError, ValueError):
                raise ValueError(f"RenderFrame.vehicle_trails[{j}] must be a real (T, {d}) array") from None
            if arr.size == 0:
                arr = arr.reshape(0, d)
            if arr.ndim != 2 or arr.shape[1] != d:
                raise ValueError(f"RenderFrame.vehicle_trails[{j}] must have shape (T, {d}), got {np.shape(t)}")
            out.append(arr[np.all(np.isfinite(arr), axis=1)])
        self.vehicle_trails = tuple(out)

    @property
    def bins(self) -> int:
        """Number of radar bins."""
        return int(self.radar_ranges.size)

    @property
    def seen(self) -> np.ndarray:
        """Boolean mask ``(bins,)``: the bins whose range is below ``radar_range``."""
        return self.radar_ranges < self.radar_range * (1.0 - _SEEN_RTOL)

    @property
    def moving_references(self) -> np.ndarray:
        """``(len(moving), dim)`` reference points of the moving obstacles (see :func:`reference_point`)."""
        if not self.moving:
            return np.zeros((0, self.dim))
        return np.stack([reference_point(s) for s in self.moving])

    @property
    def radar_pointed(self) -> bool:
        """Whether the radar has an axis (``radar_axis`` was not the zero vector)."""
        return bool(np.any(self.radar_axis != 0.0))
