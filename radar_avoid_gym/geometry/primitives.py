"""Obstacle primitives.

All coordinates are in metres in the world frame (x east, y north, z up).
Every primitive is an immutable, validated value; a :class:`~radar_avoid_gym.geometry.world.World`
packs a list of them into flat arrays for batched queries. Coordinates must lie in
[-MAX_EXTENT, MAX_EXTENT] and sizes (radii, half extents) in [0, MAX_EXTENT]
(:data:`~radar_avoid_gym.geometry.packed.MAX_EXTENT`, 1e7 m, where float64 keeps the queries
exact); a World also refuses an obstacle whose coordinates plus size reach beyond it. Bad values
raise ``ValueError`` naming the parameter.

2D primitives: :class:`Circle` (tree, pillar), :class:`Segment` (wall, fence:
a segment with a half-thickness ``radius``, i.e. a capsule), :class:`Polygon`
(convex building footprint).

3D primitives: :class:`Sphere`, :class:`Capsule` (wire, power line: a segment
with radius), :class:`Cylinder` (vertical tree trunk or pillar with a height),
:class:`Box` (building, rotated about z by ``yaw``). The ground plane z = 0 is
a flag of the 3D world, not a primitive.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence, Union

import numpy as np

from . import packed as _packed

__all__ = [
    "Circle",
    "Segment",
    "Polygon",
    "Sphere",
    "Capsule",
    "Cylinder",
    "Box",
    "Shape2D",
    "Shape3D",
    "MAX_POLYGON_VERTICES",
]

#: Largest vertex count of a convex polygon (footprints are padded to this).
MAX_POLYGON_VERTICES = 8


def _is_real(v) -> bool:
    return isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, (bool, np.bool_))


def _holds_bool(value) -> bool:
    """Whether a nested sequence holds a bool (numpy reads ``[True, 2.0]`` as floats)."""
    if isinstance(value, (bool, np.bool_)):
        return True
    if isinstance(value, (list, tuple)):
        return any(_holds_bool(v) for v in value)
    return False


#: number types that :func:`_point` checks without numpy (bools are not among them)
_PLAIN_REALS = (float, int, np.float64)


def _point(value: Sequence[float], dim: int, name: str, coordinates: bool = True) -> tuple[float, ...]:
    """``dim`` finite reals; as ``coordinates`` (m) each must lie in [-MAX_EXTENT, MAX_EXTENT]."""
    if type(value) in (tuple, list) and len(value) == dim and all(type(v) in _PLAIN_REALS for v in value):
        out = tuple(float(v) for v in value)  # the common case, checked without numpy
        if all(math.isfinite(v) and (not coordinates or abs(v) <= _packed.MAX_EXTENT) for v in out):
            return out
    raw = np.asarray(value, dtype=object) if not isinstance(value, np.ndarray) else value
    if isinstance(value, np.ndarray):
        if value.dtype.kind not in "iuf":
            raise ValueError(f"{name} must be {dim} real coordinates (m), got dtype {value.dtype}")
    elif raw.shape != (dim,) or not all(_is_real(v) for v in raw.reshape(-1)):
        raise ValueError(f"{name} must be a point of {dim} real coordinates (m), got {value!r}")
    arr = np.asarray(value, dtype=float)
    if arr.shape != (dim,):
        raise ValueError(f"{name} must be a point of {dim} coordinates, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {arr.tolist()}")
    if coordinates and not np.all(np.abs(arr) <= _packed.MAX_EXTENT):
        raise ValueError(f"{name} coordinates must lie in {_packed.extent_interval()} (MAX_EXTENT), got {arr.tolist()}")
    return tuple(float(v) for v in arr)


def _coordinate(value: float, name: str) -> float:
    if not _is_real(value):
        raise ValueError(f"{name} must be a real number (m), got {value!r}")
    v = float(value)
    if not (math.isfinite(v) and abs(v) <= _packed.MAX_EXTENT):
        raise ValueError(f"{name} must be finite and in {_packed.extent_interval()} (MAX_EXTENT), got {value!r}")
    return v


def _positive(value: float, name: str, allow_zero: bool = False) -> float:
    if not _is_real(value):
        raise ValueError(f"{name} must be a real number (m), got {value!r}")
    v = float(value)
    ok = (v >= 0.0) if allow_zero else (v > 0.0)
    if not math.isfinite(v) or not ok or v > _packed.MAX_EXTENT:
        interval = f"{'[' if allow_zero else '('}0, {_packed.MAX_EXTENT:g}] m"
        raise ValueError(f"{name} must be finite and in {interval} (MAX_EXTENT), got {value!r}")
    return v


@dataclass(frozen=True)
class Circle:
    """A disc of ``radius`` metres centred at ``center`` (x, y).

    ``radius`` may be 0: a point obstacle (the paper's "random points"). A point
    collides when the vehicle's swept path comes within ``vehicle_radius`` (plus
    the contact tolerance) of it, its clearance is the distance to the point, and
    the radar sees it when it lies inside the sector.
    """

    center: tuple[float, float]
    radius: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "center", _point(self.center, 2, "Circle.center"))
        object.__setattr__(self, "radius", _positive(self.radius, "Circle.radius", allow_zero=True))


@dataclass(frozen=True)
class Segment:
    """A 2D segment from ``a`` to ``b`` with half-thickness ``radius`` (a capsule).

    ``radius`` may be 0 for an infinitely thin wall; the swept collision test
    still catches a vehicle crossing it.
    """

    a: tuple[float, float]
    b: tuple[float, float]
    radius: float = 0.1

    def __post_init__(self) -> None:
        object.__setattr__(self, "a", _point(self.a, 2, "Segment.a"))
        object.__setattr__(self, "b", _point(self.b, 2, "Segment.b"))
        object.__setattr__(self, "radius", _positive(self.radius, "Segment.radius", allow_zero=True))


@dataclass(frozen=True)
class Polygon:
    """A convex polygon given by its vertices (x, y), in any order.

    The vertices are replaced by their convex hull in counter-clockwise order;
    at most :data:`MAX_POLYGON_VERTICES` hull vertices and at least 3.
    """

    vertices: tuple[tuple[float, float], ...]

    def __post_init__(self) -> None:
        try:
            raw = np.asarray(self.vertices)
        except (TypeError, ValueError):  # ragged
            raise ValueError(
                f"Polygon.vertices must be at least 3 points (x, y) of real coordinates (m), got {self.vertices!r:.200}"
            ) from None
        if raw.dtype.kind not in "iuf":
            raise ValueError(
                f"Polygon.vertices must be real coordinates (m), got dtype {raw.dtype}: {self.vertices!r:.200}"
            )
        if not isinstance(self.vertices, np.ndarray) and _holds_bool(self.vertices):
            raise ValueError(f"Polygon.vertices must be real coordinates (m), not bools: {self.vertices!r:.200}")
        pts = raw.astype(float)
        if pts.ndim != 2 or pts.shape[1] != 2 or pts.shape[0] < 3:
            raise ValueError(f"Polygon.vertices must be at least 3 points (x, y), got shape {pts.shape}")
        if not np.all(np.isfinite(pts)):
            raise ValueError("Polygon.vertices must be finite")
        if not np.all(np.abs(pts) <= _packed.MAX_EXTENT):
            raise ValueError(
                f"Polygon.vertices must lie in {_packed.extent_interval()} (MAX_EXTENT), got {pts.tolist()!r:.200}"
            )
        hull = convex_hull(pts)
        if len(hull) < 3:
            raise ValueError("Polygon.vertices are degenerate (collinear); area must be > 0")
        if len(hull) > MAX_POLYGON_VERTICES:
            raise ValueError(f"Polygon has {len(hull)} hull vertices; at most {MAX_POLYGON_VERTICES} are supported")
        object.__setattr__(self, "vertices", tuple((float(x), float(y)) for x, y in hull))

    @staticmethod
    def rectangle(center: Sequence[float], width: float, depth: float, yaw: float = 0.0) -> "Polygon":
        """A ``width`` (along the rotated x axis) by ``depth`` rectangle rotated by ``yaw`` radians."""
        width = _positive(width, "rectangle width")
        depth = _positive(depth, "rectangle depth")
        if not (_is_real(yaw) and math.isfinite(float(yaw))):
            raise ValueError(f"rectangle yaw must be a finite real number (rad), got {yaw!r}")
        c, s = math.cos(yaw), math.sin(yaw)
        cx, cy = _point(center, 2, "rectangle center")
        corners = []
        for dx, dy in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
            lx, ly = dx * width / 2, dy * depth / 2
            corners.append((cx + c * lx - s * ly, cy + s * lx + c * ly))
        return Polygon(tuple(corners))


@dataclass(frozen=True)
class Sphere:
    """A ball of ``radius`` metres centred at ``center`` (x, y, z); ``radius`` 0 is a point obstacle (see Circle)."""

    center: tuple[float, float, float]
    radius: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "center", _point(self.center, 3, "Sphere.center"))
        object.__setattr__(self, "radius", _positive(self.radius, "Sphere.radius", allow_zero=True))


@dataclass(frozen=True)
class Capsule:
    """A 3D segment from ``a`` to ``b`` with ``radius`` (wire, power line, beam)."""

    a: tuple[float, float, float]
    b: tuple[float, float, float]
    radius: float = 0.05

    def __post_init__(self) -> None:
        object.__setattr__(self, "a", _point(self.a, 3, "Capsule.a"))
        object.__setattr__(self, "b", _point(self.b, 3, "Capsule.b"))
        object.__setattr__(self, "radius", _positive(self.radius, "Capsule.radius", allow_zero=True))


@dataclass(frozen=True)
class Cylinder:
    """A vertical cylinder: disc of ``radius`` at ``center`` (x, y), from ``z_min`` to ``z_max``.

    ``radius`` 0 is a vertical line (a point tree in 3D), with the semantics of a point Circle.
    """

    center: tuple[float, float]
    radius: float
    z_min: float = 0.0
    z_max: float = 10.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "center", _point(self.center, 2, "Cylinder.center"))
        object.__setattr__(self, "radius", _positive(self.radius, "Cylinder.radius", allow_zero=True))
        if not (_is_real(self.z_min) and _is_real(self.z_max)):
            raise ValueError(f"Cylinder z_min and z_max must be real numbers (m), got {self.z_min!r}, {self.z_max!r}")
        z0, z1 = _coordinate(self.z_min, "Cylinder.z_min"), _coordinate(self.z_max, "Cylinder.z_max")
        if not z1 > z0:
            raise ValueError(f"Cylinder needs z_min < z_max, got {self.z_min!r}, {self.z_max!r}")
        object.__setattr__(self, "z_min", z0)
        object.__setattr__(self, "z_max", z1)


@dataclass(frozen=True)
class Box:
    """A box centred at ``center`` (x, y, z) with ``half_extents`` (hx, hy, hz), rotated by ``yaw`` rad about z."""

    center: tuple[float, float, float]
    half_extents: tuple[float, float, float]
    yaw: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "center", _point(self.center, 3, "Box.center"))
        he = _point(self.half_extents, 3, "Box.half_extents", coordinates=False)
        for i, h in enumerate(he):
            _positive(h, f"Box.half_extents[{i}]")
        object.__setattr__(self, "half_extents", he)
        if not _is_real(self.yaw):
            raise ValueError(f"Box.yaw must be a real number (rad), got {self.yaw!r}")
        yaw = float(self.yaw)
        if not math.isfinite(yaw):
            raise ValueError(f"Box.yaw must be finite, got {self.yaw!r}")
        object.__setattr__(self, "yaw", yaw)


Shape2D = Union[Circle, Segment, Polygon]
Shape3D = Union[Sphere, Capsule, Cylinder, Box]


def convex_hull(points: np.ndarray) -> np.ndarray:
    """Counter-clockwise convex hull of 2D points (monotone chain), collinear points dropped."""
    pts = sorted(set(map(tuple, np.asarray(points, dtype=float).tolist())))
    if len(pts) < 3:
        return np.asarray(pts, dtype=float)

    def cross(o, a, b) -> float:
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower: list = []
    for p in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 1e-12:
            lower.pop()
        lower.append(p)
    upper: list = []
    for p in reversed(pts):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 1e-12:
            upper.pop()
        upper.append(p)
    return np.asarray(lower[:-1] + upper[:-1], dtype=float)
