"""Bad arguments to the public geometry entry points raise ValueError naming the argument and the
allowed range, before any kernel runs (the hostile-input cases, one by one)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from radar_avoid_gym.geometry import Circle, Segment, Sphere, World
from radar_avoid_gym.geometry.packed import SlotTable
from radar_avoid_gym.geometry.world import MAX_BINS, pack_shapes

W2 = World(2, [Circle((5.0, 0.0), 1.0), Segment((10.0, -5.0), (10.0, 5.0), 0.0)])
W3 = World(3, [Sphere((5.0, 0.0, 3.0), 1.0)])
P2 = np.array([[0.0, 0.0], [1.0, 2.0]])
P3 = np.array([[0.0, 0.0, 3.0], [1.0, 2.0, 3.0]])

BAD_POINTS = [
    ([0.0, 0.0], r"points must be a real array of shape \(M, 2\).*single point is \[\[x, y\]\].*shape \(2,\)"),
    (np.zeros(2), r"shape \(2,\)"),
    ([[math.nan, 0.0]], r"points must be finite.*row 0 is \[nan, 0\.0\], not finite"),
    ([[0.0, 0.0], [1.0, math.inf]], r"points must be finite.*row 1 is \[1\.0, inf\], not finite"),
    ([[-math.inf, 0.0]], r"not finite"),
    ([[1e300, 0.0]], r"row 0 is \[1e\+300, 0\.0\], not in \[-1e\+07, 1e\+07\] m"),
    ([[True, False]], r"points must be a real array"),
    ([[1.0, True]], r"points must be a real array"),
    ([["1", "2"]], r"dtype <U1"),
    ([[1j, 0.0]], r"dtype complex"),
    ([[0.0, 0.0, 0.0]], r"shape \(1, 3\)"),
    (np.zeros((2, 2, 1)), r"shape \(2, 2, 1\)"),
    ([[0.0], [0.0, 1.0]], r"points must be a real array"),
    (None, r"points must be a real array"),
    (3.0, r"shape \(\)"),
]


@pytest.mark.parametrize("points, match", BAD_POINTS)
def test_clearance_refuses_bad_points_by_name(points, match):
    with pytest.raises(ValueError, match=match):
        W2.clearance(points)


@pytest.mark.parametrize("which", ["start", "end"])
@pytest.mark.parametrize("points, match", BAD_POINTS[:6])
def test_swept_collision_refuses_bad_points_by_name(which, points, match):
    args = {"start": P2[:1], "end": P2[:1]}
    args[which] = points
    with pytest.raises(ValueError, match=match.replace("points", which)):
        W2.swept_collision(args["start"], args["end"], 0.1)


def test_a_single_point_is_one_row():
    assert W2.clearance([[1.0, 0.0]]).shape == (1,)
    assert W2.clearance(np.zeros((0, 2))).shape == (0,)
    with pytest.raises(ValueError, match=r"start and end must have the same shape \(M, 2\)"):
        W2.swept_collision(P2, P2[:1], 0.1)


@pytest.mark.parametrize(
    "radius, match",
    [
        (math.nan, r"radius must be in \[0, 1e\+07\] m, got nan"),
        (-0.1, r"radius must be in \[0, 1e\+07\] m"),
        (math.inf, r"radius must be in"),
        (True, r"radius must be a real number"),
        ("0.1", r"radius must be a real number"),
        (None, r"radius must be a real number"),
        (np.array([0.1]), r"radius must be a real number"),
    ],
)
def test_swept_collision_refuses_bad_radius(radius, match):
    with pytest.raises(ValueError, match=match):
        W2.swept_collision(P2, P2 + 1.0, radius)


@pytest.mark.parametrize(
    "cap, match",
    [
        (math.nan, r"max_distance must be in \[0, inf\] m"),
        (-1.0, r"max_distance must be in"),
        (True, r"max_distance must be a real number"),
        ("5", r"max_distance must be a real number"),
    ],
)
def test_clearance_refuses_bad_max_distance(cap, match):
    with pytest.raises(ValueError, match=match):
        W2.clearance(P2, max_distance=cap)
    assert W2.clearance(P2, max_distance=math.inf).shape == (2,)


@pytest.mark.parametrize(
    "kw, match",
    [
        ({"bins": 0}, rf"bins must be an integer in \[1, {MAX_BINS}\], got 0"),
        ({"bins": 2.5}, r"bins must be an integer in \[1, 4096\], got 2\.5"),
        ({"bins": 3.0}, r"bins must be an integer"),
        ({"bins": True}, r"bins must be an integer"),
        ({"bins": -1}, r"bins must be an integer"),
        ({"bins": 10**9}, r"bins must be an integer in \[1, 4096\]"),
        ({"half_angle": math.nan}, r"half_angle must be in \(0, 1\.5708\) rad, got nan"),
        ({"half_angle": -0.3}, r"half_angle must be in \(0, 1\.5708\) rad, got -0\.3"),
        ({"half_angle": 0.0}, r"half_angle must be in \(0, 1\.5708\) rad"),
        ({"half_angle": math.pi / 2}, r"half_angle must be in \(0, 1\.5708\) rad"),
        ({"half_angle": False}, r"half_angle must be a real number"),
        ({"max_range": 0.0}, r"max_range must be in \(0, 1e\+07\] m, got 0\.0"),
        ({"max_range": -5.0}, r"max_range must be in \(0, 1e\+07\] m"),
        ({"max_range": math.nan}, r"max_range must be in"),
        ({"max_range": math.inf}, r"max_range must be in"),
        ({"max_range": True}, r"max_range must be a real number"),
        ({"axes": [[2.0, 0.0], [0.0, 1.0]]}, r"axes must be unit vectors .* row 0 has norm 2"),
        ({"axes": [[0.0, 0.0], [0.0, 1.0]]}, r"axes must be unit vectors"),
        ({"axes": [[math.nan, 0.0], [0.0, 1.0]]}, r"axes must be finite"),
        ({"axes": [[1.0, 0.0]]}, r"axes must have the shape of positions"),
        ({"positions": [0.0, 0.0]}, r"positions must be a real array of shape \(M, 2\)"),
    ],
)
@pytest.mark.parametrize("world", ["2d", "3d"])
def test_radar_scan_refuses_bad_arguments_by_name(kw, match, world):
    w, p = (W2, P2) if world == "2d" else (W3, P3)
    args = {"positions": p, "axes": np.eye(w.dim)[:2], "max_range": 15.0, "half_angle": 0.3, "bins": 2}
    if world == "3d" and ("axes" in kw or "positions" in kw):
        kw = {k: [list(r) + [0.0] for r in v] if isinstance(v[0], list) else list(v) + [3.0] for k, v in kw.items()}
        match = match.replace(r"\(M, 2\)", r"\(M, 3\)")
    args.update(kw)
    with pytest.raises(ValueError, match=match):
        w.radar_scan(args.pop("positions"), args.pop("axes"), **args)


@pytest.mark.parametrize(
    "index, match",
    [
        (2.5, r"world_index must be integers in \[0, 1\].*got 2\.5"),
        (np.array([0.0, 1.0]), r"world_index must be integers"),
        (True, r"world_index must be integers"),
        ([True, False], r"world_index must be integers"),
        (math.nan, r"world_index must be integers"),
        ("0", r"world_index must be integers"),
        (2, r"world_index must be integers in \[0, 1\].*got values from 2 to 2"),
        (-1, r"got values from -1 to -1"),
        ([0, 1, 0], r"got shape \(3,\)"),
        ([[0, 1]], r"got shape \(1, 2\)"),
        (None, r"world_index is required for a stacked World"),
    ],
)
def test_world_index_is_checked(index, match):
    stacked = World.stack([W2, W2])
    with pytest.raises(ValueError, match=match):
        stacked.clearance(P2, world_index=index)
    np.testing.assert_array_equal(stacked.clearance(P2, world_index=1), W2.clearance(P2))
    np.testing.assert_array_equal(stacked.clearance(P2, world_index=[1]), W2.clearance(P2))
    np.testing.assert_array_equal(stacked.clearance(P2, world_index=np.array([0, 1])), W2.clearance(P2))


@pytest.mark.parametrize(
    "make, match",
    [
        (lambda: World(2.0, []), r"dim must be the integer 2 or 3, got 2\.0"),
        (lambda: World(True, []), r"dim must be the integer 2 or 3"),
        (lambda: World(4, []), r"dim must be the integer 2 or 3, got 4"),
        (lambda: World(2, None), r"shapes must be a sequence of obstacle primitives"),
        (lambda: World(2, "circle"), r"shapes must be a sequence"),
        (lambda: World(2, [Sphere((0.0, 0.0, 0.0), 1.0)]), r"shapes\[0\] is a Sphere; a 2D world accepts"),
        (lambda: World(3, [], ground="yes"), r"ground must be True, False or None"),
        (lambda: World(3, [], ground=1), r"ground must be True, False or None"),
        (lambda: World(2, [], ground=True), r"ground=True is only meaningful for a 3D world"),
        (lambda: World(2, [], cell_size=0.0), r"cell_size must be in \(0, 1e\+07\] m"),
        (lambda: World(2, [], cell_size=math.nan), r"cell_size must be in"),
        (lambda: World(2, [], cell_size=1e300), r"cell_size must be in \(0, 1e\+07\] m"),
        (lambda: World(2, [], cell_size=True), r"cell_size must be a real number"),
        (lambda: World(2, [], region=((0.0, 0.0), (math.nan, 1.0))), r"region must be \(lo, hi\) corners"),
        (lambda: World(2, [], region=((0.0, 0.0), (-1.0, 1.0))), r"region must be \(lo, hi\) corners with lo <= hi"),
        (lambda: World(2, [], region=((0.0, 0.0), (2e7, 1.0))), r"region corners must lie in \[-1e\+07, 1e\+07\] m"),
        (lambda: World(2, [], region=5), r"region must be \(lo, hi\) corners"),
        (lambda: World(2, [], region=((0.0, True), (1.0, 1.0))), r"region must be \(lo, hi\) corners"),
        (lambda: World(2, [], region="ab"), r"region must be \(lo, hi\) corners"),
        (lambda: World.stack([]), r"World.stack needs at least one world"),
        (lambda: World.stack([W2, "w"]), r"World.stack takes Worlds; worlds\[1\] is a str"),
        (lambda: World.stack([W2, W3]), r"one dimension"),
        (lambda: World.from_pymunk("space"), r"from_pymunk takes a pymunk.Space, got str"),
        (lambda: World.from_rows(2, np.zeros((2, 5))), r"obs must be a real array of rows \(13,\)"),
        (lambda: World.from_rows(2, [["a"] * 13]), r"obs must be a real array"),
        (lambda: World.from_rows(2, np.zeros((1, 13))), r"rows\[0\]: kind 0\.0 is not a 2D obstacle"),
        (
            lambda: World.from_rows(3, np.full((1, 13), 5.0)),
            r"rows\[0\]: kind 5\.0 is not a 3D obstacle; a 3D world holds Sphere \(0\)",
        ),
    ],
)
def test_world_construction_refuses_bad_arguments_by_name(make, match):
    with pytest.raises(ValueError, match=match):
        make()


def test_packed_rows_are_checked_like_primitives():
    obs, poly = pack_shapes(3, [Sphere((0.0, 0.0, 3.0), 1.0)])
    bad = obs.copy()
    bad[0, 4] = -1.0
    with pytest.raises(ValueError, match=r"rows\[0\] \(Sphere\): radius = -1\.0 must be finite and in \[0, 1e\+07\] m"):
        World.from_rows(3, bad, poly)
    # given bounding-box columns must hold the obstacle
    stale = obs.copy()
    stale[0, 1] = 50.0  # moved, box not updated
    with pytest.raises(ValueError, match=r"rows\[0\]: its bounding-box columns .* do not hold the obstacle"):
        World.from_rows(3, stale, poly, boxes=True)
    w = World.from_rows(3, obs.copy(), poly, boxes=True)
    assert w.clearance([[0.0, 0.0, 6.0]])[0] == pytest.approx(2.0)
    # a polygon row must point at real vertices before the compiled fill reads them
    obs2, poly2 = pack_shapes(2, [W2.shapes[0]])
    obs2[0, 0] = 12.0  # POLYGON, index 0 into an empty table
    with pytest.raises(
        ValueError,
        match=r"rows\[0\] \(Polygon\): polygon index 5\.0 must be an integer in \[0, P - 1\] \(P = 0 polygons",
    ):
        World.from_rows(2, obs2, poly2)


def test_slot_table_arguments():
    with pytest.raises(ValueError, match=r"n >= 1"):
        SlotTable(0, 2, False)
    with pytest.raises(ValueError, match=r"dim must be 2 or 3"):
        SlotTable(2, 4, False)
    t = SlotTable(2, 2, False)
    with pytest.raises(ValueError, match=r"slot index must be an integer in \[0, 1\], got 2"):
        t.set(2, W2)
    with pytest.raises(ValueError, match=r"slot 0 takes a single-field World of dim 2"):
        t.set(0, W3)
    with pytest.raises(ValueError, match=r"1 fields|2 fields"):
        t.set(0, World.stack([W2, W2]))
    t.set(1, W2)
