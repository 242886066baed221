"""Pure-numpy geometry of the renderers (no matplotlib needed)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from radar_avoid_gym.geometry.primitives import Box, Capsule, Cylinder, Sphere
from radar_avoid_gym.render.geometry import (
    along_track_basis,
    box_footprint,
    capsule_outline,
    cone_points,
    distance_to_polyline,
    fit_aspect,
    projected_hull,
    side_outlines,
    top_outlines,
)


def test_capsule_outline_is_the_stadium() -> None:
    pts = capsule_outline((0.0, 0.0), (10.0, 0.0), 1.0)
    assert np.isclose(pts[:, 0].min(), -1.0) and np.isclose(pts[:, 0].max(), 11.0)
    assert np.isclose(np.abs(pts[:, 1]).max(), 1.0)
    # Every vertex is exactly one radius from the segment.
    d = distance_to_polyline(pts, [(np.array([0.0, 0.0]), np.array([10.0, 0.0]))])
    assert np.allclose(d, 1.0)


def test_box_footprint_rotates_about_its_centre() -> None:
    foot = box_footprint(Box((5.0, 5.0, 1.0), (2.0, 1.0, 1.0), math.pi / 2))
    assert np.allclose(sorted(foot[:, 0]), [4, 4, 6, 6])
    assert np.allclose(sorted(foot[:, 1]), [3, 3, 7, 7])


def test_side_outlines_project_along_track() -> None:
    origin, u = along_track_basis(np.array([0.0, 0.0, 5.0]), np.array([10.0, 10.0, 5.0]))
    assert np.allclose(u, [math.sqrt(0.5)] * 2)
    ((kind, verts),) = side_outlines(Cylinder((10.0, 10.0), 1.0, 2.0, 8.0), origin, u)
    assert kind == "poly"
    s_c = math.hypot(10.0, 10.0)
    assert np.allclose([verts[:, 0].min(), verts[:, 0].max()], [s_c - 1, s_c + 1])
    assert np.allclose([verts[:, 1].min(), verts[:, 1].max()], [2.0, 8.0])
    ((kind, c, r),) = side_outlines(Sphere((3.0, 3.0, 7.0), 0.5), origin, u)
    assert kind == "circle" and np.allclose(c, [math.hypot(3, 3), 7.0]) and r == 0.5
    outs = side_outlines(Capsule((0, 0, 1), (0, 0, 9), 0.0), origin, u)
    assert [o[0] for o in outs] == ["line"]
    assert [o[0] for o in top_outlines(Capsule((0, 0, 1), (5, 0, 1), 0.2))] == ["poly", "line"]


def test_along_track_falls_back_to_x_when_vertical() -> None:
    _, u = along_track_basis(np.array([1.0, 1.0, 0.0]), np.array([1.0, 1.0, 30.0]))
    assert np.allclose(u, [1.0, 0.0])


@pytest.mark.parametrize("anchor", [False, True])
def test_fit_aspect_only_grows_to_the_pixel_ratio(anchor: bool) -> None:
    win = (0.0, 100.0, 0.0, 10.0)
    x0, x1, y0, y1 = fit_aspect(win, 400, 200, anchor_bottom=anchor)
    assert np.isclose((y1 - y0) / (x1 - x0), 0.5)
    assert x0 <= 0 and x1 >= 100 and y0 <= 0 and y1 >= 10
    if anchor:
        assert y0 == 0.0
    x0, x1, y0, y1 = fit_aspect((0.0, 10.0, 0.0, 100.0), 400, 200)
    assert np.isclose((y1 - y0) / (x1 - x0), 0.5) and y0 == 0 and y1 == 100


def test_cone_projection_contains_the_sector() -> None:
    apex = np.array([0.0, 0.0, 10.0])
    axis = np.array([1.0, 0.0, 0.0])
    pts = cone_points(apex, axis, math.radians(20), 15.0)
    assert np.allclose(np.linalg.norm(pts[1:] - apex, axis=1), 15.0)
    hull = projected_hull(pts[:, :2])
    assert np.isclose(hull[:, 0].max(), 15.0)
    assert np.isclose(hull[:, 1].max(), 15.0 * math.sin(math.radians(20)), rtol=1e-3)
    # A vertical axis works too (no degenerate basis).
    up = cone_points(apex, np.array([0.0, 0.0, 1.0]), math.radians(20), 15.0)
    assert np.all(np.isfinite(up))
