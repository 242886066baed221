"""Tests of the seeded obstacle-field generators (radar_avoid_gym.fields)."""

from __future__ import annotations

import math
import random
import time
from collections import Counter

import numpy as np
import pytest

from radar_avoid_gym.fields import FIELD_DIMS, GENERATORS, Field, PlacementError, generate_field
from radar_avoid_gym.fields.base import CLEARANCE_MARGIN, jitter_endpoints, place_clear
from radar_avoid_gym.geometry.primitives import Box, Capsule, Circle, Cylinder, Polygon, Segment, Sphere
from radar_avoid_gym.geometry.world import World

CASES = [(name, dim) for name, dims in FIELD_DIMS.items() for dim in sorted(dims)]
RANDOM_CASES = [
    ("empty", 2, {"jitter": 5.0}),
    ("empty", 3, {"jitter": 5.0}),
    ("forest", 2, {}),
    ("forest", 3, {}),
    ("wall", 2, {"n_gaps": 2}),
    ("wall", 3, {"wall_shift": 10.0}),
    ("urban", 2, {}),
    ("urban", 3, {}),
    ("village", 3, {}),
    ("mixed", 3, {}),
]


def endpoint_clearance(field: Field) -> np.ndarray:
    world = World(dim=field.dim, shapes=list(field.shapes), ground=field.dim == 3)
    return world.clearance(np.stack([field.start, field.goal]))


def rng(seed: int = 0) -> np.random.Generator:
    return np.random.default_rng(seed)


# ------------------------------------------------------------------ registry
def test_registry() -> None:
    assert set(GENERATORS) == {"empty", "forest", "wall", "urban", "village", "mixed", "crossing", "patrol"}
    assert set(FIELD_DIMS) == set(GENERATORS)
    assert FIELD_DIMS["village"] == {3} and FIELD_DIMS["mixed"] == {3}
    for name in ("empty", "forest", "wall", "urban"):
        assert FIELD_DIMS[name] == {2, 3}


@pytest.mark.parametrize("name,dim", CASES)
def test_field_types(name: str, dim: int) -> None:
    f = generate_field(name, dim, rng())
    assert isinstance(f, Field)
    assert f.dim == dim and f.ground == (dim == 3)
    assert f.start.shape == (dim,) and f.goal.shape == (dim,)
    assert f.bounds is not None and f.bounds.shape == (2, dim)
    allowed = (Circle, Segment, Polygon) if dim == 2 else (Sphere, Capsule, Cylinder, Box)
    assert all(isinstance(s, allowed) for s in f.shapes)
    with pytest.raises(ValueError):
        f.start[0] = 1.0  # read-only


# ------------------------------------------------------------------ determinism
@pytest.mark.parametrize("name,dim", CASES)
def test_same_seed_same_field(name: str, dim: int) -> None:
    a = generate_field(name, dim, rng(7))
    b = generate_field(name, dim, rng(7))
    assert a == b
    assert a.shapes == b.shapes
    assert np.array_equal(a.start, b.start) and np.array_equal(a.goal, b.goal)


@pytest.mark.parametrize("name,dim,opts", RANDOM_CASES)
def test_other_seed_other_field(name: str, dim: int, opts: dict) -> None:
    a = generate_field(name, dim, rng(1), **opts)
    b = generate_field(name, dim, rng(2), **opts)
    assert a != b


def test_only_the_given_rng_is_used() -> None:
    np_state, py_state = np.random.get_state(), random.getstate()
    fields = [generate_field(n, d, rng(3)) for n, d in CASES]
    assert random.getstate() == py_state
    after = np.random.get_state()
    assert after[0] == np_state[0] and np.array_equal(after[1], np_state[1]) and after[2:] == np_state[2:]
    np.random.seed(12345)
    random.seed(12345)
    assert fields == [generate_field(n, d, rng(3)) for n, d in CASES]


def test_paper_defaults() -> None:
    f = generate_field("forest", 2, rng())
    assert f.start.tolist() == [0.0, 35.0] and f.goal.tolist() == [100.0, 100.0]
    f = generate_field("wall", 2, rng())
    assert f.start.tolist() == [10.0, 0.0]
    f = generate_field("mixed", 3, rng())
    assert f.start[2] == 20.0 and f.goal[2] == 20.0
    assert np.hypot(f.start[0], f.start[1] - 35.0) <= 5.0 + 1e-9
    assert generate_field("mixed", 3, rng(), jitter=0.0).start.tolist() == [0.0, 35.0, 20.0]
    f = generate_field("village", 3, rng())
    assert f.start[2] == 4.0


# ------------------------------------------------------------------ clearance of the endpoints
DENSE = {
    "forest": {"density": 0.2, "tree_radius": 1.0},
    "urban": {"fill": 1.0, "yaw_jitter": 0.3},
    "village": {"density": 0.02},
    "mixed": {"density": 5.0},
    "wall": {"n_gaps": 5, "thickness": 2.0},
    "empty": {"jitter": 10.0},
    "crossing": {"trees": 0.05, "count": 40},
    "patrol": {"trees": 0.05, "count": 40},
}


@pytest.mark.parametrize("name,dim", CASES)
@pytest.mark.parametrize("dense", [False, True])
def test_endpoints_clear(name: str, dim: int, dense: bool) -> None:
    opts = DENSE[name] if dense else {}
    for seed in range(5):
        f = generate_field(name, dim, rng(seed), **opts)
        assert np.all(endpoint_clearance(f) >= CLEARANCE_MARGIN), (name, dim, seed)


@pytest.mark.parametrize("name,dim", CASES)
def test_user_endpoints_inside_obstacles_are_cleared(name: str, dim: int) -> None:
    start = np.array([40.0, 40.0] + ([3.0] if dim == 3 else []))
    goal = np.array([160.0, 95.0] + ([6.0] if dim == 3 else []))
    opts = DENSE[name]
    for seed in range(3):
        f = generate_field(name, dim, rng(seed), start=start, goal=goal, **opts)
        assert np.array_equal(f.start, start) and np.array_equal(f.goal, goal)
        assert np.all(endpoint_clearance(f) >= CLEARANCE_MARGIN)
        # the field covers the padded box around the endpoints
        assert np.all(f.bounds[0, :2] <= np.minimum(start, goal)[:2] - 20.0 + 1e-9)
        assert np.all(f.bounds[1, :2] >= np.maximum(start, goal)[:2] + 20.0 - 1e-9)


def test_urban_goal_inside_block_is_an_error_not_a_removal() -> None:
    # fill=1: the goal at a block centre lies inside a building: refused, naming the goal
    with pytest.raises(ValueError, match="given goal .* inside or touching"):
        generate_field("urban", 2, rng(), start=(0.0, 0.0), goal=(45.0, 45.0), fill=1.0)


@pytest.mark.parametrize("dim", [2, 3])
def test_generated_endpoints_clear_the_vehicle_hull(dim) -> None:
    for seed in range(5):
        f = generate_field("forest", dim, rng(seed), density=0.1, tree_radius=1.0, jitter=5.0, vehicle_radius=3.0)
        assert np.all(
            World(dim=dim, shapes=list(f.shapes), ground=False).clearance(np.stack([f.start, f.goal]))
            >= 3.0 + CLEARANCE_MARGIN - 1e-9
        )


def test_point_trees_are_allowed() -> None:
    for dim in (2, 3):
        f = generate_field("forest", dim, rng(), tree_radius=0.0)
        assert len(f.shapes) > 50 and all(s.radius == 0.0 for s in f.shapes)


def test_urban_endpoints_in_streets() -> None:
    for dim in (2, 3):
        for seed in range(3):
            f = generate_field("urban", dim, rng(seed), fill=1.0, yaw_jitter=0.3)
            # intersections: at least half a street width from every block
            assert np.all(endpoint_clearance(f) >= 5.0 - 1e-9)
            # a street line through the start stays street_width / 2 clear despite the yaw jitter
            xs = np.linspace(-20.0, 110.0, 500)
            pts = np.stack([xs, np.zeros_like(xs)] + ([np.full_like(xs, 5.0)] if dim == 3 else []), axis=1)
            world = World(dim=dim, shapes=list(f.shapes), ground=False)
            assert world.clearance(pts).min() >= 5.0 - 1e-6


# ------------------------------------------------------------------ counts
def test_forest_count_is_density_times_area() -> None:
    f = generate_field("forest", 2, rng(), start=(0.0, 0.0), goal=(100.0, 100.0), density=0.01)
    assert len(f.shapes) == round(0.01 * 140.0 * 140.0)
    g = generate_field("forest", 2, rng(), start=(0.0, 0.0), goal=(100.0, 100.0), density=0.02)
    assert len(g.shapes) == 2 * len(f.shapes)
    assert len(generate_field("forest", 2, rng(), density=0.0).shapes) == 0


def test_large_forest_scales_and_is_fast() -> None:
    t0 = time.perf_counter()
    f = generate_field("forest", 2, rng(), start=(0.0, 0.0), goal=(1000.0, 1000.0))
    elapsed = time.perf_counter() - t0
    assert len(f.shapes) == round(0.01 * 1040.0**2)  # ~10,000 trees
    assert elapsed < 1.0
    g = generate_field("forest", 3, rng(), start=(0.0, 0.0, 5.0), goal=(1000.0, 1000.0, 5.0))
    assert len(g.shapes) == len(f.shapes)
    assert all(isinstance(s, Cylinder) and s.z_min == 0.0 and s.z_max == 15.0 for s in g.shapes[:50])


@pytest.mark.parametrize("name,key,lo,hi", [("village", "density", 0.002, 0.008), ("mixed", "density", 0.5, 2.0)])
def test_counts_scale_with_density_and_area(name: str, key: str, lo: float, hi: float) -> None:
    small = dict(start=(0.0, 0.0, 10.0), goal=(100.0, 100.0, 10.0))
    big = dict(start=(0.0, 0.0, 10.0), goal=(300.0, 300.0, 10.0))
    n_lo = len(generate_field(name, 3, rng(), **small, **{key: lo}).shapes)
    n_hi = len(generate_field(name, 3, rng(), **small, **{key: hi}).shapes)
    n_big = len(generate_field(name, 3, rng(), **big, **{key: lo}).shapes)
    assert n_hi == pytest.approx(n_lo * hi / lo, rel=0.1)
    assert n_big == pytest.approx(n_lo * (340.0 / 140.0) ** 2, rel=0.1)


@pytest.mark.parametrize("name,dim", CASES)
def test_field_pickles_and_deep_copies(name: str, dim: int) -> None:
    import copy
    import pickle

    for touch_shapes in (False, True):
        f = generate_field(name, dim, rng(3))
        if touch_shapes:
            f.shapes  # the lazily built primitives travel too
        for twin in (pickle.loads(pickle.dumps(f)), copy.deepcopy(f)):
            assert twin == f and twin is not f
            assert not twin.start.flags.writeable and not twin.goal.flags.writeable
            assert twin.bounds is None or not twin.bounds.flags.writeable
            with pytest.raises(AttributeError, match="immutable"):
                twin.start = np.zeros(dim)
            pts = np.stack([f.start, f.goal])
            np.testing.assert_array_equal(twin.world().clearance(pts), f.world().clearance(pts))


@pytest.mark.parametrize("dim", [2, 3])
def test_urban_rows_are_those_of_its_primitives(dim: int) -> None:
    # the generator packs its blocks directly; packing the primitives they stand for gives the same rows
    from radar_avoid_gym.geometry.world import pack_shapes

    for options in ({}, {"yaw_jitter": 0.7, "fill": 1.0}, {"block_size": 7.3, "street_width": 5.1, "yaw_jitter": 0.2}):
        f = generate_field("urban", dim, rng(1), **options)
        packed = f.world().packed
        obs, poly = pack_shapes(dim, f.shapes)
        assert len(obs) == len(packed.obs) > 0
        if dim == 2:
            assert all(isinstance(s, Polygon) and len(s.vertices) == 4 for s in f.shapes)
            np.testing.assert_array_equal(packed.poly[packed.obs[:, 1].astype(int)], poly)
            np.testing.assert_array_equal(packed.obs[:, 2:], obs[:, 2:])
        else:
            assert all(isinstance(s, Box) for s in f.shapes)
            np.testing.assert_allclose(packed.obs, obs, rtol=0, atol=1e-12)


def test_urban_big_grids_keep_a_default_goal_in_the_streets() -> None:
    # a period of 160 m or more used to snap the default goal onto the start
    for b, w in ((150.0, 10.0), (20.0, 140.0), (500.0, 200.0)):
        f = generate_field("urban", 2, rng(), block_size=b, street_width=w, fill=1.0)
        np.testing.assert_array_equal(f.goal - f.start, [b + w, 0.0])
        assert endpoint_clearance(f).min() >= w / 2.0 - 1e-9


def test_urban_fill() -> None:
    empty = generate_field("urban", 2, rng(), fill=0.0)
    full = generate_field("urban", 2, rng(), fill=1.0)
    assert len(empty.shapes) == 0 and len(full.shapes) == 20  # 5 x 4 squares meet the padded box
    half = [len(generate_field("urban", 2, rng(s), fill=0.5, padding=200.0).shapes) for s in range(3)]
    n_squares = len(generate_field("urban", 2, rng(), fill=1.0, padding=200.0).shapes)
    assert all(0.4 * n_squares < h < 0.6 * n_squares for h in half)


# ------------------------------------------------------------------ bad options
BAD = [
    ("forest", 2, {"densty": 0.01}, "densty"),
    ("forest", 2, {"density": 0.5}, "density"),
    ("forest", 2, {"density": -0.1}, "density"),
    ("forest", 2, {"density": float("nan")}, "density"),
    ("forest", 2, {"density": "lots"}, "density"),
    ("forest", 2, {"tree_radius": -0.1}, "tree_radius"),
    ("forest", 2, {"tree_radius": 3.5}, "tree_radius"),
    ("forest", 2, {"tree_height": 10.0}, "tree_height"),  # 3D only
    ("forest", 3, {"tree_height": -1.0}, "tree_height"),
    ("forest", 3, {"altitude": 0.5}, "altitude"),
    ("forest", 2, {"padding": -1.0}, "padding"),
    ("forest", 2, {"jitter": 100.0}, "jitter"),
    ("wall", 2, {"n_gaps": 6}, "n_gaps"),
    ("wall", 2, {"n_gaps": 1.5}, "n_gaps"),
    ("wall", 2, {"n_gaps": True}, "n_gaps"),
    ("wall", 2, {"wall_length": 0.0}, "wall_length"),
    ("wall", 2, {"thickness": 0.0}, "thickness"),
    ("wall", 2, {"gap_width": 0.0}, "gap_width"),
    ("wall", 2, {"n_gaps": 5, "gap_width": 20.0}, "gap_width"),
    ("wall", 2, {"wall_shift": 40.0}, "wall_shift"),
    ("wall", 3, {"wall_height": 0.0}, "wall_height"),
    ("urban", 2, {"fill": 1.5}, "fill"),
    ("urban", 2, {"block_size": 1.0}, "block_size"),
    ("urban", 2, {"street_width": 2.0}, "street_width"),
    ("urban", 2, {"yaw_jitter": 1.0}, "yaw_jitter"),
    ("urban", 2, {"altitude": 5.0}, "altitude"),  # 3D only
    ("village", 3, {"density": 0.05}, "density"),
    ("mixed", 3, {"density": 6.0}, "density"),
    ("mixed", 3, {"colour": "red"}, "colour"),
    ("empty", 2, {"density": 0.1}, "density"),
]


@pytest.mark.parametrize("name,dim,opts,word", BAD)
def test_bad_option_raises(name: str, dim: int, opts: dict, word: str) -> None:
    with pytest.raises(ValueError, match=word):
        generate_field(name, dim, rng(), **opts)


def test_out_of_range_message_names_range() -> None:
    with pytest.raises(ValueError, match=r"forest density must be in \[0, 0.2\] trees/m\^2, got 0.5"):
        generate_field("forest", 2, rng(), density=0.5)


def test_unknown_option_lists_allowed() -> None:
    with pytest.raises(ValueError, match="allowed options: .*density.*tree_radius"):
        generate_field("forest", 2, rng(), densty=0.01)


@pytest.mark.parametrize(
    "kwargs,word",
    [
        ({"start": (0.0, 0.0, 0.0)}, "start"),  # wrong length in 2D
        ({"goal": (1.0,)}, "goal"),
        ({"start": (float("nan"), 0.0)}, "start"),
        ({"goal": (0.0, float("inf"))}, "goal"),
        ({"start": "here"}, "start"),
        ({"start": [[0.0, 0.0]]}, "start"),
    ],
)
@pytest.mark.parametrize("name", ["empty", "forest", "wall", "urban"])
def test_bad_endpoint_raises(name: str, kwargs: dict, word: str) -> None:
    with pytest.raises(ValueError, match=word):
        generate_field(name, 2, rng(), **kwargs)


@pytest.mark.parametrize("name", ["empty", "forest", "wall", "urban", "village", "mixed"])
def test_3d_endpoint_below_ground_raises(name: str) -> None:
    with pytest.raises(ValueError, match="start z"):
        generate_field(name, 3, rng(), start=(0.0, 0.0, 0.5))
    with pytest.raises(ValueError, match="goal"):
        generate_field(name, 3, rng(), goal=(0.0, 0.0))


def test_bad_name_and_dim() -> None:
    with pytest.raises(ValueError, match="allowed names: empty, forest, wall, urban, village, mixed"):
        generate_field("jungle", 2, rng())
    with pytest.raises(ValueError, match=r"village.*2D.*allowed names in 2D: empty, forest, wall, urban"):
        generate_field("village", 2, rng())
    with pytest.raises(ValueError, match="mixed"):
        generate_field("mixed", 2, rng())
    with pytest.raises(ValueError, match="dim"):
        generate_field("forest", 4, rng())
    with pytest.raises(ValueError, match="dim"):
        GENERATORS["village"](2, rng())
    with pytest.raises(TypeError, match="rng"):
        generate_field("forest", 2, 42)  # type: ignore[arg-type]


def test_wall_endpoints_too_close() -> None:
    with pytest.raises(ValueError, match="start and goal"):
        generate_field("wall", 2, rng(), start=(0.0, 0.0), goal=(0.0, 2.0))
    with pytest.raises(ValueError, match="start and goal"):
        generate_field("wall", 3, rng(), start=(0.0, 0.0, 5.0), goal=(0.0, 0.0, 50.0))  # vertical path


def test_huge_region_is_refused() -> None:
    with pytest.raises(ValueError, match="lower density or padding, or bring start and goal closer"):
        generate_field("forest", 2, rng(), start=(0.0, 0.0), goal=(1e6, 1e6))


# ------------------------------------------------------------------ placement failure
def test_placement_failure_is_clear() -> None:
    blocker = [Box((0.0, 35.0, 20.0), (30.0, 30.0, 30.0))]
    world = World(dim=3, shapes=blocker, ground=True)
    with pytest.raises(PlacementError, match="could not place start clear of obstacles.*lower density"):
        place_clear("mixed", "start", world, rng(), np.array([0.0, 35.0, 20.0]), 5.0)
    with pytest.raises(RuntimeError, match="could not place goal"):
        jitter_endpoints(
            "mixed", 3, blocker, rng(), np.array([200.0, 0.0, 20.0]), np.array([0.0, 35.0, 20.0]), 5.0, 5.0
        )
    assert issubclass(PlacementError, ValueError)


def test_placement_finds_a_gap() -> None:
    blocker = [Box((0.0, 35.0, 20.0), (3.0, 30.0, 30.0))]  # covers x in [-3, 3]
    world = World(dim=3, shapes=blocker, ground=True)
    p = place_clear("mixed", "start", world, rng(), np.array([0.0, 35.0, 20.0]), 10.0)
    assert world.clearance(p[None])[0] >= CLEARANCE_MARGIN and abs(p[0]) > 4.5 - 1e-9


# ------------------------------------------------------------------ wall
def segment_min_clearance(f: Field, n: int = 4001) -> float:
    t = np.linspace(0.0, 1.0, n)[:, None]
    pts = f.start[None, :] * (1.0 - t) + f.goal[None, :] * t
    return float(World(dim=f.dim, shapes=list(f.shapes), ground=False).clearance(pts).min())


@pytest.mark.parametrize("dim", [2, 3])
def test_wall_blocks_straight_path(dim: int) -> None:
    for seed, opts in enumerate([{}, {"wall_shift": 30.0}, {"thickness": 0.1}]):
        f = generate_field("wall", dim, rng(seed), **opts)
        assert len(f.shapes) == 1
        assert segment_min_clearance(f) < 0.0
    # any direction, user endpoints
    start = np.array([5.0, -7.0] + ([12.0] if dim == 3 else []))
    goal = np.array([-60.0, 40.0] + ([8.0] if dim == 3 else []))
    assert segment_min_clearance(generate_field("wall", dim, rng(), start=start, goal=goal)) < 0.0


@pytest.mark.parametrize("dim", [2, 3])
def test_wall_geometry(dim: int) -> None:
    f = generate_field("wall", dim, rng(), wall_length=80.0, thickness=0.5)
    s = f.shapes[0]
    if dim == 2:
        assert isinstance(s, Segment) and s.radius == 0.25
        assert math.dist(s.a, s.b) + 2 * s.radius == pytest.approx(80.0)
        assert s.a[1] == pytest.approx(30.0) and s.b[1] == pytest.approx(30.0)  # perpendicular, at the midpoint
    else:
        assert isinstance(s, Box)
        assert s.half_extents == pytest.approx((40.0, 0.25, 15.0)) and s.center[2] == pytest.approx(15.0)


@pytest.mark.parametrize("n_gaps", [1, 3, 5])
def test_wall_gaps(n_gaps: int) -> None:
    for seed in range(4):
        f = generate_field("wall", 2, rng(seed), n_gaps=n_gaps, gap_width=4.0)
        assert len(f.shapes) == n_gaps + 1
        # along the wall line y = 30: solid length is 80 - n_gaps * 4, gaps 4 m clear
        xs = np.linspace(-40.0, 60.0, 20001)
        pts = np.stack([xs, np.full_like(xs, 30.0)], axis=1)
        solid = World(dim=2, shapes=list(f.shapes)).clearance(pts) <= 0.0
        dx = xs[1] - xs[0]
        assert solid.sum() * dx == pytest.approx(80.0 - 4.0 * n_gaps, abs=0.05)
        runs = np.diff(solid.astype(int))
        assert (runs == 1).sum() == n_gaps + 1  # n_gaps + 1 separate pieces
        assert np.all(endpoint_clearance(f) >= CLEARANCE_MARGIN)
    f = generate_field("wall", 3, rng(), n_gaps=n_gaps)
    assert len(f.shapes) == n_gaps + 1 and all(isinstance(s, Box) for s in f.shapes)


# ------------------------------------------------------------------ village and mixed
def test_village_houses_are_low() -> None:
    for seed in range(5):
        f = generate_field("village", 3, rng(seed))
        assert len(f.shapes) > 0 and all(isinstance(s, Box) for s in f.shapes)
        tops = np.array([s.center[2] + s.half_extents[2] for s in f.shapes])
        bottoms = np.array([s.center[2] - s.half_extents[2] for s in f.shapes])
        sides = np.array([s.half_extents[:2] for s in f.shapes]) * 2.0
        assert tops.max() <= 8.0 and tops.min() >= 3.0
        assert np.allclose(bottoms, 0.0)
        assert sides.min() >= 6.0 and sides.max() <= 12.0
        assert f.start[2] == 4.0 and f.goal[2] == 4.0
    # flying above the roofs is clear
    high = np.array([[x, y, 9.6] for x in np.linspace(-20, 120, 50) for y in np.linspace(15, 120, 50)])
    assert World(dim=3, shapes=list(f.shapes)).clearance(high).min() >= 1.5


@pytest.mark.parametrize("density", [0.5, 1.0, 5.0])
def test_mixed_has_all_primitive_types(density: float) -> None:
    f = generate_field("mixed", 3, rng(), density=density)
    kinds = Counter(type(s) for s in f.shapes)
    assert {Sphere, Capsule, Cylinder, Box} <= set(kinds)
    wires = [s for s in f.shapes if isinstance(s, Capsule)]
    assert all(s.radius == 0.05 and 5.0 <= s.a[2] <= 30.0 and s.a[2] == s.b[2] for s in wires)
    spheres = [s for s in f.shapes if isinstance(s, Sphere)]
    assert all(0.5 <= s.radius <= 3.0 and 3.0 <= s.center[2] <= 35.0 for s in spheres)
    assert len(set(round(w.a[2], 3) for w in wires)) > 1  # wires at several heights


def test_mixed_sparse_is_sparser() -> None:
    sparse = generate_field("mixed", 3, rng(), density=0.5)
    full = generate_field("mixed", 3, rng(), density=1.0)
    assert len(sparse.shapes) < len(full.shapes)
