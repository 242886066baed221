"""Property-based fuzz of World construction and the public geometry queries (hypothesis).

Junk everywhere (NaN, inf, huge, just beyond the extent cap, bools, strings, None, complex,
ragged lists, wrong shapes): every call either answers, with an answer of the documented shape
and range, or raises ValueError / TypeError with a message, never another exception (no
IndexError, ZeroDivisionError, numba error or crash deep in numpy).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from radar_avoid_gym.config import RadarConfig
from radar_avoid_gym.geometry import Box, Capsule, Circle, Cylinder, Polygon, Segment, Sphere, World
from radar_avoid_gym.geometry.packed import MAX_EXTENT
from radar_avoid_gym.geometry.world import pack_shapes
from radar_avoid_gym.radar import Radar, update_axis

SETTINGS = settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.too_slow])
BEYOND = float(np.nextafter(MAX_EXTENT, math.inf))

junk = st.one_of(
    st.none(),
    st.booleans(),
    st.text(max_size=3),
    st.complex_numbers(max_magnitude=2),
    st.sampled_from([math.nan, math.inf, -math.inf, 1e300, -1e300, BEYOND, -BEYOND, MAX_EXTENT, 0.0, -0.0, 1e-300]),
    st.integers(-(10**30), 10**30),
    st.floats(allow_nan=True, allow_infinity=True),
)
number = st.one_of(st.floats(-30.0, 30.0), junk)
pos_number = st.one_of(st.floats(0.0, 5.0), junk)


def _error_ok(err: Exception) -> bool:
    return isinstance(err, (ValueError, TypeError)) and len(str(err)) > 10


def _call(fn):
    """(result, None) or (None, error) for a ValueError / TypeError with a message; anything else fails."""
    try:
        out = fn()
    except Exception as err:  # noqa: BLE001
        assert _error_ok(err), repr(err)
        event(f"refused: {str(err)[:40]}")
        return None, err
    event("answered")
    return out, None


def point_of(dim: int):
    return st.one_of(
        st.tuples(*([number] * dim)), st.lists(number, max_size=4), junk, st.tuples(*([st.floats(-20.0, 20.0)] * dim))
    )


def points_of(dim: int):
    good = st.lists(st.lists(st.floats(-40.0, 40.0), min_size=dim, max_size=dim), min_size=1, max_size=5)
    return st.one_of(
        good,
        good.map(np.array),
        st.lists(st.lists(number, min_size=dim, max_size=dim), max_size=4),  # junk values, right shape
        st.lists(number, max_size=4),  # 1-D
        st.lists(st.lists(number, max_size=4), max_size=3),  # ragged / wrong width
        st.lists(st.lists(st.booleans(), min_size=dim, max_size=dim), min_size=1, max_size=2),
        junk,
        st.just(np.zeros((2, dim, 1))),
        st.just(np.zeros((0, dim))),
        st.just(np.array([["1"] * dim])),
    )


def shape_2d():
    return st.one_of(
        st.builds(lambda c, r: Circle(c, r), point_of(2), pos_number),
        st.builds(lambda a, b, r: Segment(a, b, r), point_of(2), point_of(2), pos_number),
        st.builds(lambda vs: Polygon(vs), st.one_of(st.lists(point_of(2), max_size=9), junk)),
        st.builds(lambda c, w, d, y: Polygon.rectangle(c, w, d, y), point_of(2), pos_number, pos_number, number),
    )


def shape_3d():
    return st.one_of(
        st.builds(lambda c, r: Sphere(c, r), point_of(3), pos_number),
        st.builds(lambda a, b, r: Capsule(a, b, r), point_of(3), point_of(3), pos_number),
        st.builds(lambda c, r, z0, z1: Cylinder(c, r, z0, z1), point_of(2), pos_number, number, number),
        st.builds(lambda c, h, y: Box(c, h, y), point_of(3), point_of(3), number),
    )


@pytest.mark.slow
@SETTINGS
@given(dim=st.sampled_from([2, 3]), data=st.data())
def test_world_construction(dim, data):
    shapes = []
    for _ in range(data.draw(st.integers(0, 5))):
        made, err = _call(lambda: data.draw(shape_2d() if dim == 2 else shape_3d()))
        if err is None:
            shapes.append(made)
    extra = data.draw(st.sampled_from([None, "other-dim", "junk"]))
    if extra == "other-dim":
        shapes.append(Sphere((0.0, 0.0, 0.0), 1.0) if dim == 2 else Circle((0.0, 0.0), 1.0))
    elif extra == "junk":
        shapes.append(data.draw(junk))
    kwargs = {}
    if data.draw(st.booleans()):
        kwargs["ground"] = data.draw(st.one_of(st.none(), st.booleans(), junk))
    if data.draw(st.booleans()):
        kwargs["region"] = data.draw(st.one_of(junk, st.tuples(point_of(2), point_of(2))))
    if data.draw(st.booleans()):
        kwargs["cell_size"] = data.draw(pos_number)
    world, err = _call(
        lambda: World(data.draw(st.one_of(st.just(dim), junk)) if extra == "junk" else dim, shapes, **kwargs)
    )
    if err is not None:
        return
    p = np.array([[1.0, -2.0, 3.0][:dim], [35.0, 12.0, 40.0][:dim]])
    c = world.clearance(p)
    assert c.shape == (2,) and not np.any(np.isnan(c))
    hit, frac = world.swept_collision(p, p[::-1], 0.1)
    assert hit.dtype == bool and np.all((frac >= 0.0) & (frac <= 1.0))
    e = np.eye(dim)[:2]
    r = world.radar_scan(p, e, 15.0, 0.3, 3)
    assert r.shape == (2, 3) and np.all((r >= 0.0) & (r <= 15.0))


@pytest.mark.slow
@SETTINGS
@given(dim=st.sampled_from([2, 3]), data=st.data())
def test_packed_rows(dim, data):
    base = (
        [Circle((0.0, 0.0), 1.0), Segment((2.0, 0.0), (4.0, 1.0), 0.2), Polygon(((5.0, 5.0), (7.0, 5.0), (6.0, 7.0)))]
        if dim == 2
        else [
            Sphere((0.0, 0.0, 3.0), 1.0),
            Capsule((2.0, 0.0, 3.0), (4.0, 1.0, 2.0), 0.1),
            Cylinder((6.0, 6.0), 0.5, 0.0, 4.0),
            Box((9.0, 0.0, 2.0), (1.0, 2.0, 1.0), 0.4),
        ]
    )
    obs, poly = pack_shapes(dim, base)
    for _ in range(data.draw(st.integers(1, 4))):
        i = data.draw(st.integers(0, len(obs) - 1))
        j = data.draw(st.integers(0, 8))
        v = data.draw(
            st.one_of(
                st.sampled_from([math.nan, math.inf, -1.0, BEYOND, 1e300, 0.0, 7.0, 12.0, 2.5, 99.0]),
                st.floats(-50.0, 50.0),
            )
        )
        obs[i, j] = v
    if data.draw(st.booleans()) and len(poly):
        poly[0, data.draw(st.integers(0, 7)), data.draw(st.integers(0, 4))] = data.draw(
            st.sampled_from([math.nan, math.inf, BEYOND, 3.0])
        )
    boxes = data.draw(st.sampled_from([None, True]))
    world, err = _call(lambda: World.from_rows(dim, obs, poly, ground=dim == 3, boxes=boxes))
    if err is not None:
        assert "rows[" in str(err) or "poly" in str(err), str(err)  # names the row (the slow path found it)
        return
    pts = np.array([[0.5, 0.5, 3.0][:dim], [20.0, -3.0, 1.0][:dim]])
    c = world.clearance(pts)
    assert c.shape == (2,) and not np.any(np.isnan(c))
    r = world.radar_scan(pts, np.eye(dim)[:2], 15.0, 0.3, 2)
    assert np.all((r >= 0.0) & (r <= 15.0))
    assert len(world.shapes) == len(obs)  # every accepted row is a valid primitive


def good_points(dim: int, n: int):
    return st.lists(st.lists(st.floats(-40.0, 40.0), min_size=dim, max_size=dim), min_size=n, max_size=n).map(
        lambda v: np.array(v, dtype=float).reshape(-1, dim)
    )


def unit_axes(dim: int, n: int):
    def norm(a: np.ndarray) -> np.ndarray:
        nrm = np.linalg.norm(a, axis=1, keepdims=True)
        return np.where(nrm > 1e-3, a / np.maximum(nrm, 1e-3), np.eye(dim)[:1])

    return good_points(dim, n).map(norm)


@pytest.mark.slow
@SETTINGS
@given(dim=st.sampled_from([2, 3]), which=st.sampled_from(["clearance", "swept", "scan", "candidates"]), data=st.data())
def test_queries(dim, which, data):
    """Valid arguments, then one or two of them replaced by junk."""
    shapes = (
        [Circle((0.0, 0.0), 1.0), Segment((3.0, -5.0), (3.0, 5.0), 0.0)]
        if dim == 2
        else [Sphere((0.0, 0.0, 3.0), 1.0), Capsule((3.0, -5.0, 3.0), (3.0, 5.0, 3.0), 0.05)]
    )
    worlds = [World(dim, shapes), World(dim, shapes[:1])]
    stacked = data.draw(st.booleans())
    world = World.stack(worlds) if stacked else worlds[0]
    n = data.draw(st.integers(0, 4))
    args = {
        "clearance": {
            "points": good_points(dim, n),
            "world_index": st.just(0 if stacked else None),
            "max_distance": st.one_of(st.none(), st.floats(0.0, 50.0), st.just(math.inf)),
        },
        "swept": {
            "start": good_points(dim, n),
            "end": good_points(dim, n),
            "radius": st.floats(0.0, 2.0),
            "world_index": st.just(np.zeros(n, np.int64) if stacked else None),
        },
        "scan": {
            "positions": good_points(dim, n),
            "axes": unit_axes(dim, n),
            "max_range": st.floats(0.5, 50.0),
            "half_angle": st.floats(0.01, 1.5),
            "bins": st.integers(1, 8),
            "world_index": st.just(np.ones(n, np.int64) if stacked else None),
        },
        "candidates": {
            "world": st.just(np.zeros(n, np.int64)),
            "lo": good_points(2, n).map(lambda a: a - 1.0),
            "hi": good_points(2, n).map(lambda a: a * 0 + 100.0),
        },
    }[which]
    kw = {k: data.draw(v) for k, v in args.items()}
    bad = data.draw(st.lists(st.sampled_from(sorted(kw)), min_size=0, max_size=2, unique=True))
    for k in bad:
        kw[k] = data.draw(st.one_of(points_of(dim), junk, st.just(2.5), st.just(10**9), st.just(np.array([0.0]))))
    fn = {
        "clearance": world.clearance,
        "swept": world.swept_collision,
        "scan": world.radar_scan,
        "candidates": world.candidates,
    }[which]
    out, err = _call(lambda: fn(**kw))
    if err is not None:
        return
    if which == "clearance":
        assert out.shape == (len(kw["points"]),) and not np.any(np.isnan(out))
        if kw["max_distance"] is not None:
            assert np.all(out <= float(kw["max_distance"]))
    elif which == "swept":
        hit, frac = out
        assert hit.dtype == bool and np.all((frac >= 0.0) & (frac <= 1.0))
    elif which == "scan":
        assert out.shape == (len(kw["positions"]), kw["bins"])
        assert np.all((out >= 0.0) & (out <= float(kw["max_range"])))
    else:
        q, ids = out
        assert q.shape == ids.shape and np.all((ids >= 0) & (ids < world.n_obstacles))


@pytest.mark.slow
@SETTINGS
@given(data=st.data())
def test_radar_module(data):
    dim = data.draw(st.sampled_from([2, 3]))
    axis = data.draw(points_of(dim))
    vel = data.draw(st.one_of(st.just(axis), points_of(dim)))
    speed = data.draw(st.one_of(st.floats(0.01, 1.0), junk))
    out, err = _call(lambda: update_axis(axis, vel, speed))
    if err is None:
        assert out.shape == np.asarray(axis).shape and np.all(np.isfinite(out))
    radar = Radar(RadarConfig(bins=3))
    ranges = data.draw(st.one_of(st.just(np.full((2, 3), 7.0)), points_of(3), junk))
    rngs = data.draw(
        st.one_of(st.just([np.random.default_rng(0), np.random.default_rng(1)]), st.lists(junk, max_size=2))
    )
    out, err = _call(lambda: radar.add_noise(ranges, rngs))
    if err is None:
        assert out.shape == np.asarray(ranges).shape


@pytest.mark.parametrize("bad", [None, 3, "radar", RadarConfig])
def test_radar_needs_a_config(bad):
    with pytest.raises(ValueError, match="RadarConfig"):
        Radar(bad)
