"""The environments with moving obstacles: API checks, copies, the vector env, a user MovingField,
and static fields flying exactly as before moving obstacles existed."""

from __future__ import annotations

import copy
import importlib.util
import pickle
import warnings
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env, data_equivalence

import radar_avoid_gym  # noqa: F401  (registers the ids)
from radar_avoid_gym.envs.vector import RadarAvoidVectorEnv
from radar_avoid_gym.geometry.primitives import Circle, Sphere
from radar_avoid_gym.geometry.world import World
from radar_avoid_gym.moving import Linear, MovingField, MovingObstacle, RandomWalk

HERE = Path(__file__).parent

#: (env id, kwargs): moving fields of every kind
MOVING = [
    ("RadarAvoid2D-v0", dict(field="crossing")),
    ("RadarAvoid2D-v0", dict(field="patrol")),
    ("RadarAvoid2D-v0", dict(field="forest", moving=8)),
    ("RadarAvoid3D-v0", dict(field="crossing")),
    ("RadarAvoid3D-v0", dict(field="patrol")),
    ("RadarAvoid3D-v0", dict(field="mixed", moving=8)),
]
IDS = [f"{i[10:12]}-{k['field']}{'-moving' if 'moving' in k else ''}" for i, k in MOVING]


def _actions(env_id, n, seed=0, toward=None):
    rng = np.random.default_rng(seed)
    dim = 2 if "2D" in env_id else 3
    pull = np.zeros(dim) if toward is None else 0.7 * toward / np.linalg.norm(toward)
    return (pull + rng.uniform(-0.8, 0.8, (n, dim))).astype(np.float32)


# ---------------------------------------------------------------------- API checks
@pytest.mark.slow
@pytest.mark.parametrize("env_id,kw", MOVING, ids=IDS)
def test_gymnasium_and_sb3_check_env(env_id, kw):
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    env = gym.make(env_id, **kw)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped)
        sb3_check_env(gym.make(env_id, **kw).unwrapped, warn=True)
    env.reset(seed=0)
    assert env.unwrapped.field.moving is not None and len(env.unwrapped.field.moving) > 0
    env.close()


def _rollout(env, actions):
    out = []
    for a in actions:
        step = env.step(a)
        out.append(step)
        if step[2] or step[3]:
            break
    return out


@pytest.mark.parametrize("env_id,kw", MOVING, ids=IDS)
@pytest.mark.parametrize("clone", [lambda e: pickle.loads(pickle.dumps(e)), copy.deepcopy], ids=["pickle", "deepcopy"])
def test_copies_mid_episode_step_the_same(env_id, kw, clone):
    env = gym.make(env_id, **kw).unwrapped
    env.reset(seed=4)
    acts = _actions(env_id, 60, seed=1, toward=env.goal - env.start)
    _rollout(env, acts[:25])
    twin = clone(env)
    poses = env.core.dynamic.moving_poses(0)
    assert data_equivalence(twin.core.dynamic.moving_poses(0), poses, exact=True)
    a = _rollout(env, acts[25:])  # the original first: a copy sharing state would see its steps
    b = _rollout(twin, acts[25:])
    assert len(a) == len(b) > 0
    assert data_equivalence(a, b, exact=True)
    # the obstacles moved during those steps, identically
    after = env.core.dynamic.moving_poses(0)
    assert not np.array_equal(after[0], poses[0])
    assert data_equivalence(twin.core.dynamic.moving_poses(0), after, exact=True)
    # and the next episode too (random walks draw new keys at the reset)
    assert data_equivalence(env.reset(seed=9), twin.reset(seed=9), exact=True)
    assert data_equivalence(_rollout(env, acts), _rollout(twin, acts), exact=True)


# ---------------------------------------------------------------------- the vector env
VECTOR = [
    ("RadarAvoid2D-v0", dict(field="crossing", count=20, half_width=6.0, start=(0.0, 0.0), goal=(12.0, 0.0))),
    (
        "RadarAvoid2D-v0",
        dict(
            field="forest",
            moving=8,
            density=0.05,
            start=(0.0, 0.0),
            goal=(10.0, 0.0),
            moving_radius=1.5,
            moving_speed=(1.0, 4.0),
            padding=4.0,
        ),
    ),
    ("RadarAvoid3D-v0", dict(field="patrol", count=12, half_width=5.0, start=(0.0, 0.0, 4.0), goal=(10.0, 0.0, 4.0))),
    (
        "RadarAvoid3D-v0",
        dict(
            field="mixed",
            moving=8,
            density=2.0,
            start=(0.0, 0.0, 3.0),
            goal=(10.0, 0.0, 3.0),
            padding=4.0,
            moving_radius=1.5,
            moving_speed=(1.0, 4.0),
        ),
    ),
]


@pytest.mark.slow
@pytest.mark.parametrize("env_id,kw", VECTOR, ids=[f"{i[10:12]}-{k['field']}" for i, k in VECTOR])
def test_vector_sub_env_equals_single_env(env_id, kw):
    """Sub-env i of gym.make_vec (seed s) == gym.make (seed s + i) on the same moving field, step
    for step, across next-step autoresets (every reset redraws the field and the walk keys)."""
    n, steps, seed, limit = 3, 150, 21, 40
    vec = gym.make_vec(env_id, num_envs=n, max_episode_steps=limit, **kw)
    assert isinstance(vec, RadarAvoidVectorEnv)  # the native vector env by default
    singles = [gym.make(env_id, max_episode_steps=limit, **kw) for _ in range(n)]
    obs, _ = vec.reset(seed=seed)
    np.testing.assert_array_equal(obs, np.stack([e.reset(seed=seed + i)[0] for i, e in enumerate(singles)]))
    core = vec.core
    rng = np.random.default_rng(3)
    dim = 2 if "2D" in env_id else 3
    done = np.zeros(n, bool)
    ends = {"collision": 0, "success": 0, "truncated": 0}
    for t in range(steps):
        a = (np.eye(dim)[0] * 0.8 + rng.uniform(-0.7, 0.7, (n, dim))).astype(np.float32)
        obs, rew, term, trunc, info = vec.step(a)
        for i, e in enumerate(singles):
            if done[i]:
                o, _ = e.reset()
                r, te, tr = 0.0, False, False
            else:
                o, r, te, tr, inf = e.step(a[i])
                assert info["collision"][i] == inf["collision"] and info["clearance"][i] == inf["clearance"], (t, i)
            np.testing.assert_array_equal(obs[i], o, err_msg=f"step {t}, sub-env {i}")
            assert (rew[i], term[i], trunc[i]) == (r, te, tr), (t, i)
            mine = e.unwrapped.core.dynamic.moving_poses(0)
            theirs = core.dynamic.moving_poses(i)
            np.testing.assert_array_equal(theirs[0], mine[0], err_msg=f"step {t}, sub-env {i}")
            np.testing.assert_array_equal(theirs[1], mine[1])
        done = term | trunc
        ends["collision"] += int(info["collision"].sum())
        ends["success"] += int(info["is_success"].sum())
        ends["truncated"] += int((trunc & ~term).sum())
    assert ends["collision"] > 0 and ends["truncated"] + ends["success"] > 0, ends


# ---------------------------------------------------------------------- a user MovingField
def _head_on(dim, base):
    if dim == 2:
        shape, vel, start, goal = Circle((20.0, 0.0), 1.0), (-2.0, 0.0), (0.0, 0.0), (60.0, 0.0)
    else:  # high enough that the ground stays out of the radar cone
        shape, vel, start, goal = Sphere((20.0, 0.0, 12.0), 1.0), (-2.0, 0.0, 0.0), (0.0, 0.0, 12.0), (60.0, 0.0, 12.0)
    field = MovingField(base=base, obstacles=[MovingObstacle(shape, Linear(vel))])
    return gym.make(f"RadarAvoid{dim}D-v0", field=field, start=start, goal=goal)


def _bases(dim):
    return [World(dim, [], ground=dim == 3), "empty"]


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("base", [0, 1], ids=["World", "empty"])
def test_user_moving_field_approaches_at_its_speed(dim, base):
    env = _head_on(dim, _bases(dim)[base])
    u = env.unwrapped
    dt, r_max, vr = u.config.vehicle.dt, u.config.radar.range, u.config.vehicle.radius
    _, info = env.reset(seed=0)
    start = info["position"].copy()
    ranges = [float(np.min(info["radar"]))]
    zero = np.zeros(dim, np.float32)
    for k in range(1, 400):
        _, _, term, trunc, info = env.step(zero)
        ranges.append(float(np.min(info["radar"])))
        np.testing.assert_array_equal(info["position"], start)  # the vehicle stays put
        if term or trunc:
            break
    ranges = np.array(ranges)
    steps = np.arange(len(ranges))
    gap = 20.0 - 2.0 * dt * steps - 1.0  # the obstacle's surface, straight ahead
    seen = gap < r_max - 1e-6
    assert seen.sum() > 50
    np.testing.assert_allclose(ranges[seen], np.maximum(gap[seen], 0.0), rtol=0, atol=1e-9)
    np.testing.assert_allclose(np.diff(ranges)[seen[1:] & seen[:-1]][:-1], -2.0 * dt, rtol=0, atol=1e-9)
    assert np.all(ranges[gap > r_max + 1e-6] == r_max)  # out of range before
    # it runs into the vehicle standing still: a collision at the step its surface reaches it
    assert term and not trunc and info["collision"] and not info["is_success"]
    assert k == int(np.ceil((19.0 - vr) / (2.0 * dt) - 1e-9))


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("base", [0, 1], ids=["World", "empty"])
def test_flying_head_on_into_it_collides(dim, base):
    env = _head_on(dim, _bases(dim)[base])
    dt = env.unwrapped.config.vehicle.dt
    _, info = env.reset(seed=0)
    ahead = np.eye(dim, dtype=np.float32)[0]
    clear = [info["clearance"]]
    for k in range(1, 400):
        _, reward, term, trunc, info = env.step(ahead)
        clear.append(info["clearance"])
        if term or trunc:
            break
    assert term and not trunc and info["collision"] and not info["is_success"]
    assert info["reward_terms"]["collision"] < 0.0
    assert k < int(19.0 / (2.0 * dt))  # before it would have reached the vehicle at rest
    x = info["position"][0]
    # the contact happened during the last step: between the obstacle's surface before and after it
    assert 20.0 - 2.0 * dt * k - 1.0 - 1e-6 <= x <= 20.0 - 2.0 * dt * (k - 1) - 1.0 + 1e-6
    assert np.all(np.array(clear[:-1]) > 0.0)
    with pytest.raises(RuntimeError):
        env.step(ahead)


@pytest.mark.parametrize("dim", [2, 3])
def test_start_or_goal_inside_a_moving_obstacle_is_refused(dim):
    z = (12.0,) if dim == 3 else ()
    start, goal = (0.0, 0.0) + z, (60.0, 0.0) + z
    mk = (lambda c, r: Circle(c[:2], r)) if dim == 2 else (lambda c, r: Sphere(c, r))
    for base in _bases(dim):
        for where in (start, goal):
            field = MovingField(base, [MovingObstacle(mk(where, 2.0), Linear((1.0,) + (0.0,) * (dim - 1)))])
            with pytest.raises(ValueError, match="moving obstacle"):
                gym.make(f"RadarAvoid{dim}D-v0", field=field, start=start, goal=goal)
        # touching the vehicle's hull counts too
        field = MovingField(base, [MovingObstacle(mk((3.0, 0.0) + z, 1.0), Linear((1.0,) + (0.0,) * (dim - 1)))])
        with pytest.raises(ValueError, match="moving obstacle"):
            gym.make(f"RadarAvoid{dim}D-v0", field=field, start=start, goal=goal, vehicle_radius=2.5)
        gym.make(f"RadarAvoid{dim}D-v0", field=field, start=start, goal=goal, vehicle_radius=1.5)


def test_moving_field_of_the_wrong_dimension_or_options_is_refused():
    field = MovingField("empty", [MovingObstacle(Circle((20.0, 0.0), 1.0), Linear((-2.0, 0.0)))])
    with pytest.raises(ValueError, match="3D"):
        gym.make("RadarAvoid3D-v0", field=field)
    for bad, name in (
        (dict(moving=-1), "moving"),
        (dict(moving_speed=(3, 1)), "moving_speed"),
        (dict(moving_radius=0), "moving_radius"),
    ):
        with pytest.raises(ValueError, match=name):
            gym.make("RadarAvoid2D-v0", field="forest", **bad)


def test_random_walk_keys_come_from_the_reset_seed():
    walk = MovingField("empty", [MovingObstacle(Circle((20.0, 5.0), 1.0), RandomWalk((1.0, 3.0), 2.0))])
    env = gym.make("RadarAvoid2D-v0", field=walk, start=(0.0, 0.0), goal=(60.0, 0.0))
    zero = np.zeros(2, np.float32)

    def path(seed):
        env.reset(seed=seed)
        out = []
        for _ in range(30):
            env.step(zero)
            out.append(env.unwrapped.core.dynamic.moving_poses(0)[0][0, 1:3].copy())
        return np.array(out)

    a, b, c = path(1), path(1), path(2)
    np.testing.assert_array_equal(a, b)
    assert not np.allclose(a, c)


# ---------------------------------------------------------------------- static fields as before
def _reference_module():
    spec = importlib.util.spec_from_file_location("make_static_reference", HERE / "make_static_reference.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_static_trajectories_equal_the_reference_from_before_moving_obstacles():
    """tests/envs/static_reference.npz was recorded by make_static_reference.py with the code before
    moving obstacles were added: one vehicle with no moving obstacles flies exactly as then."""
    ref = np.load(HERE / "static_reference.npz")
    mod = _reference_module()
    now = mod.record_all()
    assert sorted(now) == sorted(ref.files)
    for k in sorted(now):
        assert now[k].dtype == ref[k].dtype and now[k].shape == ref[k].shape, k
        assert np.array_equal(now[k], ref[k]), k
    # the episodes see collisions, successes and a truncation
    names = [c[0] for c in mod.CASES]
    assert sum(bool(ref[f"{n}_terminated"].any()) for n in names) >= 3
    assert any(bool(ref[f"{n}_truncated"].any()) for n in names)
    assert min(float(ref[f"{n}_clearance"].min()) for n in names) < 1e-6  # a contact


# ---------------------------------------------------------------------- the swept test's gate
def _fly_gated(env_id, kw, ungated, n=6, steps=160, seed=13):
    """States of a vector env flown with the kernel's gate (a vehicle whose last clearance leaves
    no room for a contact skips the swept test) or with it forced open (every group's reach inf)."""
    from radar_avoid_gym.geometry import moving as MV

    vec = gym.make_vec(env_id, num_envs=n, max_episode_steps=60, **kw)
    vec.reset(seed=seed)
    core, rng = vec.core, np.random.default_rng(4)
    dim = 2 if "2D" in env_id else 3
    states, hits = [], 0
    for _ in range(steps):
        if ungated:
            groups = core.dynamic.groups
            assert np.shares_memory(groups, core.dynamic.kernel_arrays()[0])  # what the kernel reads
            groups[:, MV.G_REACH] = np.inf
        a = (np.eye(dim)[0] * 0.8 + rng.uniform(-0.7, 0.7, (n, dim))).astype(np.float32)
        _, _, _, _, info = vec.step(a)
        hits += int(info["collision"].sum())
        states.append(core.state.copy())
    return np.stack(states), hits


@pytest.mark.parametrize("env_id,kw", VECTOR, ids=[f"{i[10:12]}-{k['field']}" for i, k in VECTOR])
def test_gated_swept_test_flies_exactly_as_the_ungated_one(env_id, kw):
    """Skipping the swept test where the clearance and the obstacles' reach rule a contact out
    changes nothing: bit for bit the trajectories of testing every step, collisions included
    (crossing flows wrap, so their jumps are covered)."""
    gated, hits = _fly_gated(env_id, kw, ungated=False)
    ungated, hits_open = _fly_gated(env_id, kw, ungated=True)
    np.testing.assert_array_equal(gated, ungated)
    assert hits == hits_open > 0


@pytest.mark.parametrize("dim", [2, 3])
def test_gated_swept_test_between_vehicles_equals_the_ungated_one(dim):
    """The same for several vehicles in one field (their bodies move, and reset)."""
    from radar_avoid_gym.geometry import moving as MV
    from radar_avoid_gym.multi import parallel_env

    def fly(ungated):
        env = parallel_env(dim=dim, num_vehicles=6, field="forest", layout="swap", moving=4, max_episode_steps=400)
        obs, _ = env.reset(seed=3)
        rng, out, hits = np.random.default_rng(1), [], 0
        goal = env.core.layout.slices["goal_direction"]
        while env.agents:
            if ungated:
                env.core.dynamic.groups[:, MV.G_REACH] = np.inf
            acts = {a: (obs[a][goal] + rng.uniform(-0.3, 0.3, dim)).astype(np.float32) for a in env.agents}
            obs, _, _, _, infos = env.step(acts)
            hits += sum(bool(i["collision"]) for i in infos.values())
            out.append(env.core.state.copy())
        return np.stack(out), hits

    (gated, hits), (ungated, hits_open) = fly(False), fly(True)
    np.testing.assert_array_equal(gated, ungated)
    assert hits == hits_open > 0
