"""Pure-numpy geometry for the renderers: outlines, projections and view windows.

Nothing here imports matplotlib. Every function works in metres. A *window*
is ``(xmin, xmax, ymin, ymax)`` in the plane of one view. An *outline* is one
of three drawable kinds:

* ``("circle", (cx, cy), r)`` -- a disc,
* ``("poly", vertices)`` -- a filled polygon, ``vertices`` of shape ``(N, 2)``,
* ``("line", a, b)`` -- the centre line of a thick segment (also emitted for
  segments and capsules so that zero-thickness walls and wires stay visible).
"""

from __future__ import annotations

import math
from typing import Iterable, Sequence

import numpy as np
from numpy.typing import ArrayLike

from radar_avoid_gym.geometry.primitives import (
    Box,
    Capsule,
    Circle,
    Cylinder,
    Polygon,
    Segment,
    Sphere,
    convex_hull,
)

__all__ = [
    "Outline",
    "Window",
    "capsule_outline",
    "box_footprint",
    "top_outlines",
    "side_outlines",
    "shape_xy_extent",
    "shape_z_extent",
    "along_track_basis",
    "points_window",
    "pad_window",
    "clip_segment",
    "fit_aspect",
    "windows_overlap",
    "cone_points",
    "projected_hull",
    "distance_to_polyline",
]

Outline = tuple
Window = tuple[float, float, float, float]


def capsule_outline(a: Sequence[float], b: Sequence[float], radius: float, cap_points: int = 9) -> np.ndarray:
    """Closed outline ``(N, 2)`` of the 2D capsule (stadium) around segment ``a``-``b``.

    :param a: first end point (x, y), m.
    :param b: second end point (x, y), m.
    :param radius: half thickness, m (>= 0; 0 gives a degenerate sliver).
    :param cap_points: vertices per semicircular end cap.
    """
    pa = np.asarray(a, dtype=float)
    pb = np.asarray(b, dtype=float)
    d = pb - pa
    length = float(np.hypot(d[0], d[1]))
    heading = math.atan2(d[1], d[0]) if length > 1e-12 else 0.0
    # End cap at b sweeps from the right side (-90 deg) to the left (+90 deg), then cap at a.
    t = np.linspace(-0.5 * math.pi, 0.5 * math.pi, cap_points) + heading
    cap_b = pb + radius * np.stack([np.cos(t), np.sin(t)], axis=1)
    cap_a = pa + radius * np.stack([np.cos(t + math.pi), np.sin(t + math.pi)], axis=1)
    return np.concatenate([cap_b, cap_a], axis=0)


def box_footprint(box: Box) -> np.ndarray:
    """Corners ``(4, 2)`` of the horizontal footprint of a yawed :class:`Box`, CCW, m."""
    cx, cy, _ = box.center
    hx, hy, _ = box.half_extents
    c, s = math.cos(box.yaw), math.sin(box.yaw)
    local = np.array([[-hx, -hy], [hx, -hy], [hx, hy], [-hx, hy]])
    rot = np.array([[c, -s], [s, c]])
    return local @ rot.T + np.array([cx, cy])


def top_outlines(shape: object) -> list[Outline]:
    """Outlines of ``shape`` seen from above (projected onto the x-y plane)."""
    if isinstance(shape, Circle):
        return [("circle", shape.center, shape.radius)]
    if isinstance(shape, Polygon):
        return [("poly", np.asarray(shape.vertices, dtype=float))]
    if isinstance(shape, Segment):
        out: list[Outline] = [("line", shape.a, shape.b)]
        if shape.radius > 0.0:
            out.insert(0, ("poly", capsule_outline(shape.a, shape.b, shape.radius)))
        return out
    if isinstance(shape, Sphere):
        return [("circle", shape.center[:2], shape.radius)]
    if isinstance(shape, Cylinder):
        return [("circle", shape.center, shape.radius)]
    if isinstance(shape, Box):
        return [("poly", box_footprint(shape))]
    if isinstance(shape, Capsule):
        a, b = shape.a[:2], shape.b[:2]
        out = [("line", a, b)]
        if shape.radius > 0.0:
            out.insert(0, ("poly", capsule_outline(a, b, shape.radius)))
        return out
    raise TypeError(f"cannot render obstacle of type {type(shape).__name__}")


def side_outlines(shape: object, origin: np.ndarray, u: np.ndarray) -> list[Outline]:
    """Outlines of a 3D ``shape`` projected onto the vertical plane (s, z).

    ``s = (p_xy - origin) . u`` is the along-track coordinate (m) and ``z`` the
    altitude (m); the projection runs along the horizontal normal of ``u``.
    The orthographic projection of a sphere is a disc and that of a capsule a
    2D capsule of the same radius; boxes and cylinders project to rectangles.

    :param shape: a 3D primitive.
    :param origin: (x, y) of s = 0, m.
    :param u: horizontal unit vector (x, y) of the along-track direction.
    """

    def s_of(xy: Sequence[float]) -> float:
        return float((np.asarray(xy[:2], dtype=float) - origin) @ u)

    if isinstance(shape, Sphere):
        return [("circle", (s_of(shape.center), shape.center[2]), shape.radius)]
    if isinstance(shape, Cylinder):
        s = s_of(shape.center)
        r = shape.radius
        return [("poly", _rect(s - r, s + r, shape.z_min, shape.z_max))]
    if isinstance(shape, Box):
        s = (box_footprint(shape) - origin) @ u
        cz, hz = shape.center[2], shape.half_extents[2]
        return [("poly", _rect(float(s.min()), float(s.max()), cz - hz, cz + hz))]
    if isinstance(shape, Capsule):
        a = (s_of(shape.a), shape.a[2])
        b = (s_of(shape.b), shape.b[2])
        out: list[Outline] = [("line", a, b)]
        if shape.radius > 0.0:
            out.insert(0, ("poly", capsule_outline(a, b, shape.radius)))
        return out
    raise TypeError(f"cannot draw a side view of {type(shape).__name__}")


def _rect(x0: float, x1: float, y0: float, y1: float) -> np.ndarray:
    return np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], dtype=float)


def shape_xy_extent(shape: object) -> Window:
    """Horizontal bounding box ``(xmin, xmax, ymin, ymax)`` of a 2D or 3D primitive, m."""
    if isinstance(shape, (Circle, Cylinder)):
        (x, y), r = shape.center, shape.radius
        return (x - r, x + r, y - r, y + r)
    if isinstance(shape, Sphere):
        (x, y, _), r = shape.center, shape.radius
        return (x - r, x + r, y - r, y + r)
    if isinstance(shape, (Segment, Capsule)):
        r = shape.radius
        xs = (shape.a[0], shape.b[0])
        ys = (shape.a[1], shape.b[1])
        return (min(xs) - r, max(xs) + r, min(ys) - r, max(ys) + r)
    if isinstance(shape, Polygon):
        v = np.asarray(shape.vertices)
    elif isinstance(shape, Box):
        v = box_footprint(shape)
    else:
        raise TypeError(f"cannot render obstacle of type {type(shape).__name__}")
    return (float(v[:, 0].min()), float(v[:, 0].max()), float(v[:, 1].min()), float(v[:, 1].max()))


def shape_z_extent(shape: object) -> tuple[float, float]:
    """Vertical extent ``(z_min, z_max)`` of a 3D primitive, m."""
    if isinstance(shape, Sphere):
        return (shape.center[2] - shape.radius, shape.center[2] + shape.radius)
    if isinstance(shape, Cylinder):
        return (shape.z_min, shape.z_max)
    if isinstance(shape, Box):
        return (shape.center[2] - shape.half_extents[2], shape.center[2] + shape.half_extents[2])
    if isinstance(shape, Capsule):
        return (min(shape.a[2], shape.b[2]) - shape.radius, max(shape.a[2], shape.b[2]) + shape.radius)
    raise TypeError(f"{type(shape).__name__} has no vertical extent")


def along_track_basis(start: np.ndarray, goal: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Origin (x, y) and horizontal unit vector ``u`` from ``start`` towards ``goal``.

    Falls back to the x axis when start and goal are (nearly) vertically aligned.
    """
    origin = np.asarray(start[:2], dtype=float).copy()
    d = np.asarray(goal[:2], dtype=float) - origin
    n = float(np.hypot(d[0], d[1]))
    u = d / n if n > 1e-6 else np.array([1.0, 0.0])
    return origin, u


def points_window(points: np.ndarray) -> Window:
    """Bounding box of ``points`` ``(N, 2)``, N >= 1."""
    p = np.asarray(points, dtype=float).reshape(-1, 2)
    return (float(p[:, 0].min()), float(p[:, 0].max()), float(p[:, 1].min()), float(p[:, 1].max()))


def pad_window(window: Window, pad: float) -> Window:
    """``window`` grown by ``pad`` metres on every side."""
    x0, x1, y0, y1 = window
    return (x0 - pad, x1 + pad, y0 - pad, y1 + pad)


def clip_segment(a: ArrayLike, b: ArrayLike, window: Window) -> tuple[np.ndarray, np.ndarray] | None:
    """The part of segment ``a``-``b`` (2D or 3D points, m) whose x-y lies in ``window``, or None.

    Liang-Barsky clipping on x and y; a 3D segment keeps its z along the clipped part.
    """
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    d = b - a
    t0, t1 = 0.0, 1.0
    for p, q in (
        (-d[0], a[0] - window[0]),
        (d[0], window[1] - a[0]),
        (-d[1], a[1] - window[2]),
        (d[1], window[3] - a[1]),
    ):
        if p == 0.0:
            if q < 0.0:
                return None
            continue
        t = q / p
        if p < 0.0:
            t0 = max(t0, t)
        else:
            t1 = min(t1, t)
        if t0 > t1:
            return None
    return a + t0 * d, a + t1 * d


def windows_overlap(a: Window, b: Window) -> bool:
    """Whether two axis-aligned windows intersect (touching counts)."""
    return a[0] <= b[1] and b[0] <= a[1] and a[2] <= b[3] and b[2] <= a[3]


def fit_aspect(window: Window, width_px: float, height_px: float, anchor_bottom: bool = False) -> Window:
    """Grow ``window`` so that one metre spans the same number of pixels on both axes.

    The window is only ever enlarged, about its centre; with ``anchor_bottom``
    a vertical enlargement goes upwards only (keeps the ground at the bottom).

    :param width_px: drawing width of the axes, pixels.
    :param height_px: drawing height of the axes, pixels.
    """
    x0, x1, y0, y1 = window
    w = max(x1 - x0, 1e-6)
    h = max(y1 - y0, 1e-6)
    target = height_px / max(width_px, 1e-6)  # wanted h / w
    if h / w < target:
        extra = w * target - h
        if anchor_bottom:
            y1 += extra
        else:
            y0 -= extra / 2
            y1 += extra / 2
    else:
        extra = h / target - w
        x0 -= extra / 2
        x1 += extra / 2
    return (x0, x1, y0, y1)


def cone_points(
    apex: np.ndarray, axis: np.ndarray, half_angle: float, length: float, rings: int = 4, per_ring: int = 24
) -> np.ndarray:
    """Sample points ``(M, 3)`` of a spherical sector (the 3D radar volume), apex included.

    The points lie on the spherical cap at distance ``length`` (m) within
    ``half_angle`` (rad) of the unit ``axis``; the convex hull of their
    projection, with the apex, approximates the projection of the sector.
    """
    axis = np.asarray(axis, dtype=float)
    helper = np.array([0.0, 0.0, 1.0]) if abs(axis[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    e1 = np.cross(axis, helper)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(axis, e1)
    betas = np.linspace(0.0, min(half_angle, math.pi), rings + 1)[1:]
    alphas = np.linspace(0.0, 2 * math.pi, per_ring, endpoint=False)
    b, a = np.meshgrid(betas, alphas, indexing="ij")
    b, a = b.reshape(-1, 1), a.reshape(-1, 1)
    dirs = np.cos(b) * axis + np.sin(b) * (np.cos(a) * e1 + np.sin(a) * e2)
    pts = np.asarray(apex, dtype=float) + length * np.concatenate([axis[None, :], dirs], axis=0)
    return np.concatenate([np.asarray(apex, dtype=float)[None, :], pts], axis=0)


def projected_hull(points_2d: np.ndarray) -> np.ndarray:
    """Convex hull ``(K, 2)`` (CCW) of projected points; the input if fewer than 3 distinct."""
    hull = convex_hull(np.round(np.asarray(points_2d, dtype=float), 9))
    return hull if len(hull) >= 3 else np.asarray(points_2d, dtype=float)


def distance_to_polyline(points: np.ndarray, segments: Iterable[tuple[np.ndarray, np.ndarray]]) -> np.ndarray:
    """Distance (m) of each point ``(N, 2)`` to the nearest of the given 2D segments ``(a, b)``."""
    p = np.asarray(points, dtype=float).reshape(-1, 2)
    seg = [(np.asarray(a, float), np.asarray(b, float)) for a, b in segments]
    if not seg or len(p) == 0:
        return np.full(len(p), np.inf)
    a = np.stack([s[0] for s in seg])  # (S, 2)
    b = np.stack([s[1] for s in seg])
    ab = b - a
    denom = np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-12)
    ap = p[:, None, :] - a[None, :, :]  # (N, S, 2)
    t = np.clip(np.einsum("nsj,sj->ns", ap, ab) / denom, 0.0, 1.0)
    closest = a[None] + t[..., None] * ab[None]
    return np.sqrt(((p[:, None, :] - closest) ** 2).sum(-1)).min(axis=1)
