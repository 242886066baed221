"""Frames shared by the renderer tests (a plain module, so its name cannot clash with other test folders)."""

from __future__ import annotations

from typing import Any

import numpy as np
from radar_avoid_gym.geometry.primitives import Box, Capsule, Circle, Cylinder, Polygon, Segment, Sphere
from radar_avoid_gym.render import RenderFrame

RADAR_RANGE = 15.0


def make_frame_2d(shapes: tuple = (), ranges: Any = (RADAR_RANGE,), **kw: Any) -> RenderFrame:
    """A 2D frame: vehicle at (40, 50) heading +x, start (0, 50), goal (100, 50)."""
    trail = np.c_[np.linspace(0.0, 40.0, 30), np.full(30, 50.0)]
    args = dict(
        dim=2,
        shapes=tuple(shapes),
        ground=False,
        position=np.array([40.0, 50.0]),
        velocity=np.array([2.5, 0.0]),
        radar_axis=np.array([1.0, 0.0]),
        radar_ranges=np.asarray(ranges, dtype=float),
        radar_range=RADAR_RANGE,
        radar_fov_deg=40.0,
        goal=np.array([100.0, 50.0]),
        start=np.array([0.0, 50.0]),
        trail=trail,
        goal_radius=2.0,
        vehicle_radius=0.3,
        title="test 2D",
    )
    args.update(kw)
    return RenderFrame(**args)


def make_frame_3d(shapes: tuple = (), ranges: Any = (RADAR_RANGE,), **kw: Any) -> RenderFrame:
    """A 3D frame: vehicle at (40, 50, 20) heading +x, start (0, 50, 20), goal (100, 50, 20)."""
    n = 30
    trail = np.c_[np.linspace(0.0, 40.0, n), np.full(n, 50.0), np.full(n, 20.0)]
    args = dict(
        dim=3,
        shapes=tuple(shapes),
        ground=True,
        position=np.array([40.0, 50.0, 20.0]),
        velocity=np.array([2.5, 0.0, 0.0]),
        radar_axis=np.array([1.0, 0.0, 0.0]),
        radar_ranges=np.asarray(ranges, dtype=float),
        radar_range=RADAR_RANGE,
        radar_fov_deg=40.0,
        goal=np.array([100.0, 50.0, 20.0]),
        start=np.array([0.0, 50.0, 20.0]),
        trail=trail,
        goal_radius=2.0,
        vehicle_radius=0.3,
        title="test 3D",
    )
    args.update(kw)
    return RenderFrame(**args)


def forest_2d(n: int = 100, seed: int = 0) -> tuple:
    """``n`` mixed 2D obstacles over a 100 m x 100 m field."""
    rng = np.random.default_rng(seed)
    shapes: list = [Circle(tuple(rng.uniform(0, 100, 2)), rng.uniform(0.3, 1.5)) for _ in range(n - 4)]
    shapes += [
        Segment((20, 60), (45, 75), 0.3),
        Segment((70, 20), (90, 25), 0.0),
        Polygon.rectangle((60, 70), 8, 5, 0.4),
        Polygon(((10, 10), (16, 9), (18, 14), (12, 17))),
    ]
    return tuple(shapes)


def field_3d(n: int = 100, seed: int = 0) -> tuple:
    """``n`` mixed 3D obstacles (cylinders, boxes, spheres, capsules) over 100 m x 100 m."""
    rng = np.random.default_rng(seed)
    shapes: list = []
    for i in range(n):
        c = rng.uniform(0, 100, 2)
        kind = i % 4
        if kind == 0:
            shapes.append(Cylinder(tuple(c), rng.uniform(0.3, 1.2), 0.0, rng.uniform(8, 30)))
        elif kind == 1:
            h = rng.uniform(3, 15)
            shapes.append(Box((c[0], c[1], h), (rng.uniform(2, 6), rng.uniform(2, 6), h), rng.uniform(0, 3)))
        elif kind == 2:
            shapes.append(Sphere((c[0], c[1], rng.uniform(5, 35)), rng.uniform(0.5, 2.5)))
        else:
            a = np.r_[c, rng.uniform(10, 30)]
            shapes.append(Capsule(tuple(a), tuple(a + rng.uniform([-20, -20, -2], [20, 20, 2])), 0.05))
    return tuple(shapes)
