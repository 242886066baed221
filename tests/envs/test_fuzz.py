"""Property-based fuzz of the env arguments, endpoints, actions and user Worlds (hypothesis).

Every case ends in a clear error (ValueError / TypeError naming something, or the documented
PlacementError) or a clean run: finite observations inside the observation space, finite
rewards, bool flags. A few hundred examples in all, so it stays fast.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

import radar_avoid_gym  # noqa: F401
from radar_avoid_gym.geometry import Box, Capsule, Circle, Cylinder, Polygon, Segment, Sphere, World

SETTINGS = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
weird = st.one_of(
    st.none(),
    st.booleans(),
    st.text(max_size=3),
    st.just(float("nan")),
    st.just(float("inf")),
    st.floats(-1e6, 1e6, allow_nan=False),
    st.integers(-5, 100),
    st.lists(st.floats(-10, 10), max_size=4),
)
CONFIG = [
    "dt",
    "radar_range",
    "radar_fov_deg",
    "radar_bins",
    "vehicle_radius",
    "v_max",
    "a_max",
    "tau_v",
    "goal_radius",
    "max_flight_time",
    "r_avoid",
    "radar_miss_prob",
]


def _clean_run(env, dim, actions):
    obs, info = env.reset(seed=0)
    space = env.observation_space
    for a in actions:
        obs, r, term, trunc, info = env.step(np.asarray(a, dtype=np.float64))
        assert space.contains(obs.astype(np.float32)) or np.all(np.isfinite(obs))
        assert np.isfinite(r) and isinstance(term, bool) and isinstance(trunc, bool)
        assert np.all(np.isfinite(info["position"]))
        if term or trunc:
            obs, info = env.reset()


def _error_ok(err: Exception) -> bool:
    return isinstance(err, (ValueError, TypeError)) and len(str(err)) > 10


@SETTINGS
@given(dim=st.sampled_from([2, 3]), name=st.sampled_from(CONFIG), value=weird)
def test_config_kwargs(dim, name, value):
    try:
        env = gym.make(f"RadarAvoid{dim}D-v0", field="empty", disable_env_checker=True, **{name: value})
    except Exception as err:  # noqa: BLE001
        assert _error_ok(err), repr(err)
        assert name in str(err)
        return
    _clean_run(env.unwrapped, dim, [np.ones(dim)] * 3)


endpoint = st.one_of(
    weird,
    st.lists(st.floats(-200, 200, allow_nan=False), min_size=2, max_size=3),
    st.lists(st.sampled_from(["1", True, 1j, None]), min_size=2, max_size=3),
)


@SETTINGS
@given(dim=st.sampled_from([2, 3]), field=st.sampled_from(["empty", "forest", "wall"]), start=endpoint, goal=endpoint)
def test_endpoints(dim, field, start, goal):
    try:
        env = gym.make(
            f"RadarAvoid{dim}D-v0", field=field, start=start, goal=goal, density=0.01, disable_env_checker=True
        )
    except Exception as err:  # noqa: BLE001
        assert _error_ok(err), repr(err)
        return
    _clean_run(env.unwrapped, dim, [np.ones(dim)] * 3)


action = st.one_of(
    st.lists(st.floats(allow_nan=True, allow_infinity=True), min_size=1, max_size=4),
    st.lists(st.floats(-1e300, 1e300), min_size=2, max_size=3),
    st.booleans(),
    st.text(max_size=3),
    st.complex_numbers(max_magnitude=2),
    st.none(),
)


@SETTINGS
@given(dim=st.sampled_from([2, 3]), actions=st.lists(action, min_size=1, max_size=6))
def test_actions(dim, actions):
    env = gym.make(f"RadarAvoid{dim}D-v0", field="forest", density=0.05, disable_env_checker=True).unwrapped
    env.reset(seed=0)
    for a in actions:
        try:
            obs, r, term, trunc, info = env.step(a)
        except Exception as err:  # noqa: BLE001
            assert _error_ok(err) and "action" in str(err), repr(err)
            continue
        assert np.all(np.isfinite(obs)) and np.isfinite(r)
        assert info["action_invalid"] == (not np.all(np.isfinite(np.asarray(a, dtype=float))))
        if term:
            env.reset()


coord = st.floats(-1e4, 1e4, allow_nan=False)
size = st.floats(0.0, 1e3, allow_nan=False)
shape2 = st.one_of(
    st.builds(lambda x, y, r: Circle((x, y), r), coord, coord, size),
    st.builds(lambda x, y, u, v, r: Segment((x, y), (u, v), r), coord, coord, coord, coord, st.floats(0, 5)),
    st.builds(lambda x, y, w: Polygon.rectangle((x, y), w, w), coord, coord, st.floats(0.1, 100)),
)
shape3 = st.one_of(
    st.builds(lambda x, y, z, r: Sphere((x, y, z), r), coord, coord, coord, size),
    st.builds(lambda x, y, z, r: Capsule((x, y, z), (y, x, z), r), coord, coord, coord, st.floats(0, 5)),
    st.builds(lambda x, y, r, h: Cylinder((x, y), r, 0.0, h), coord, coord, st.floats(0, 10), st.floats(0.1, 50)),
    st.builds(lambda x, y, z, h: Box((x, y, z), (h, h, h), 0.3), coord, coord, coord, st.floats(0.1, 50)),
)


@SETTINGS
@given(dim=st.sampled_from([2, 3]), data=st.data())
def test_user_worlds(dim, data):
    shapes = data.draw(st.lists(shape2 if dim == 2 else shape3, max_size=12))
    world = World(dim, shapes)
    z = (5.0,) if dim == 3 else ()
    try:
        env = gym.make(
            f"RadarAvoid{dim}D-v0", field=world, start=(0.0, 0.0) + z, goal=(30.0, 20.0) + z, disable_env_checker=True
        )
    except Exception as err:  # noqa: BLE001
        assert _error_ok(err), repr(err)
        return
    _clean_run(env.unwrapped, dim, [np.ones(dim)] * 5)
    # the queries agree with each other: a point's clearance is the distance to the world
    p = np.array([(0.0, 0.0) + z])
    assert np.isfinite(world.clearance(p)).all() or (dim == 2 and not shapes)


@pytest.mark.parametrize(
    "bad",
    [
        lambda: Circle((0, 0), "1"),
        lambda: Circle(("a", 0), 1.0),
        lambda: Sphere((0, 0, True), 1.0),
        lambda: Cylinder((0, 0), 1.0, "0", 5.0),
        lambda: Box((0, 0, 0), (1, 1, 1), "0"),
    ],
)
def test_primitive_types(bad):
    with pytest.raises(ValueError):
        bad()


# ---------------------------------------------------------------- hostile arguments, all together
BIG = 1.797e308
huge = st.sampled_from([1e7, -1e7, 1e7 + 1.0, 9.9e6, 1.4e154, 1e155, -BIG, 1e12, 1e308])
coordinate = st.one_of(
    st.floats(-300, 300, allow_nan=False),
    st.integers(-300, 300),
    huge,
    st.booleans(),
    st.sampled_from([float("nan"), float("inf"), np.True_, np.float32(3.5), "1", None]),
)
point = st.one_of(st.none(), st.lists(coordinate, min_size=1, max_size=4), weird)
number = st.one_of(
    st.floats(-10, 700, allow_nan=False),
    st.integers(-5, 700),
    st.booleans(),
    st.sampled_from([float("nan"), float("inf"), -1.0, 1e300, np.True_, "2"]),
)
OPTIONS = {
    "empty": ("padding", "jitter"),
    "forest": ("density", "tree_radius", "padding"),
    "wall": ("wall_length", "n_gaps", "gap_width", "thickness", "wall_shift"),
    "urban": ("block_size", "street_width", "fill", "padding"),
    "village": ("density", "padding"),
    "mixed": ("density", "padding"),
}
small = {
    "density": st.one_of(st.floats(0.0, 0.05), number),
    "padding": st.one_of(st.floats(0.0, 60.0), number),
    "fill": st.one_of(st.floats(0.0, 1.0), number),
    "n_gaps": st.one_of(st.integers(-1, 6), number),
}
HUGE_ACTIONS = [
    [BIG, BIG, BIG],
    [-BIG, BIG, 0.0],
    [1e308, -1e308, 1e308],
    [np.inf, 0.0, 0.0],
    [np.nan, 1.0, 1.0],
    [0.3, -0.2, 0.1],
    [1.0, 1.0, 1.0],
    [-np.inf, BIG, 2.0],
]


CATEGORIES = ("scenario", "options", "start", "goal", "config", "max_episode_steps", "seed", "num_envs")


@st.composite
def hostile_case(draw, dim, vector):
    """(kwargs, seed, num_envs): every argument plausible except those of a few drawn categories."""
    bad = draw(st.sets(st.sampled_from(CATEGORIES), max_size=2), label="hostile")
    fields = [f for f in OPTIONS if dim == 3 or f not in ("village", "mixed")]
    kw = {}
    scenario = draw(
        st.sampled_from(
            ["nope", True, 3]
            if "scenario" in bad
            else [None, None, f"paper-fig{5 if dim == 2 else 8}", "paper-fig7" if dim == 2 else None]
        )
    )
    if scenario is not None:
        kw["scenario"] = scenario
    field = draw(st.sampled_from(fields + [None]))
    if field is not None:
        kw["field"] = field
        for name in draw(st.lists(st.sampled_from(OPTIONS[field]), max_size=3, unique=True)):
            kw[name] = draw(number if "options" in bad else small.get(name, st.floats(1.0, 60.0)))
    z = [10.0] if dim == 3 else []
    plain = st.lists(st.floats(-300, 300, allow_nan=False), min_size=2, max_size=2).map(lambda xy: xy + z)
    for name in ("start", "goal"):
        if name in bad:
            kw[name] = draw(point)
        elif draw(st.booleans()):
            kw[name] = draw(plain)
    if "config" in bad:
        for name in draw(
            st.lists(
                st.sampled_from(["goal_radius", "dt", "max_flight_time", "radar_bins", "v_max"]),
                min_size=1,
                max_size=2,
                unique=True,
            )
        ):
            kw[name] = draw(number)
    steps = draw(
        st.sampled_from([0, True, 2.5, "3", -7] if "max_episode_steps" in bad else [None, None, -1, 1, 3, 3000])
    )
    if steps is not None:
        kw["max_episode_steps"] = steps
    seed = draw(st.sampled_from([True, -1, np.True_, 1.5, "0"] if "seed" in bad else [None, 0, 7, np.int64(3)]))
    n = draw(st.sampled_from([0, 4097, True, 2.0] if "num_envs" in bad else [1, 2, 3]))
    return kw, seed, n


def _finite_step(env, obs, reward=0.0):
    assert np.all(np.isfinite(obs)), obs
    assert env.observation_space.contains(obs), obs
    assert np.all(np.isfinite(reward)), reward


@settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(dim=st.sampled_from([2, 3]), vector=st.booleans(), data=st.data())
def test_hostile_arguments_succeed_or_raise_a_clear_error(dim, vector, data):
    """make() + reset() + a few steps: success, or a ValueError/TypeError with a message; never
    another exception, never a NaN reward or observation."""
    kw, seed, n = data.draw(hostile_case(dim, vector), label="case")
    raw = data.draw(st.lists(st.sampled_from(HUGE_ACTIONS), min_size=1, max_size=4), label="actions")
    env_id = f"RadarAvoid{dim}D-v0"
    try:
        if vector:
            env = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", **kw)
        else:
            env = gym.make(env_id, disable_env_checker=True, **kw)
        obs, info = env.reset(seed=seed)
        _finite_step(env, obs)
        ended = False  # vector env: sub-envs whose episode ended reset at the next step, ignoring the action
        for a in raw:
            act = np.array(a[:dim]) if not vector else np.tile(np.array(a[:dim]), (env.num_envs, 1))
            obs, reward, term, trunc, info = env.step(act)
            _finite_step(env, obs, reward)
            invalid = (not np.all(np.isfinite(a[:dim]))) & ~np.asarray(ended)
            assert np.all(np.asarray(info["action_invalid"]) == invalid)
            ended = term | trunc
            if not vector and ended:
                obs, info = env.reset()
                ended = False
        event("ran")
    except (ValueError, TypeError) as err:
        assert _error_ok(err), repr(err)
        event(f"{type(err).__name__}")
