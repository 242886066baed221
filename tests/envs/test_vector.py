"""The native vector environments: alignment with the single env, determinism, autoreset, infos."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

import radar_avoid_gym  # noqa: F401  (registers the ids)
from radar_avoid_gym import ENV_IDS, MAX_EPISODE_STEPS
from radar_avoid_gym.geometry.packed import SlotTable
from radar_avoid_gym.envs.vector import RadarAvoid2DVectorEnv, RadarAvoid3DVectorEnv, RadarAvoidVectorEnv
from radar_avoid_gym.fields import generate_field

# Dense fields and short episodes, so that a few dozen steps see collisions, successes and truncations.
FAST = {
    "RadarAvoid2D-v0": dict(density=0.2, tree_radius=0.6, start=(0.0, 0.0), goal=(3.5, 0.0), padding=6.0),
    "RadarAvoid3D-v0": dict(density=5.0, start=(0.0, 0.0, 3.0), goal=(3.5, 0.0, 3.0), padding=6.0),
}


def make_vec(env_id: str, n: int, **kwargs) -> RadarAvoidVectorEnv:
    kw = {**FAST[env_id], **kwargs}
    return gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", **kw)


def actions_for(env_id: str, n: int, steps: int, seed: int = 0) -> np.ndarray:
    """Float32 actions (steps, n, dim): even sub-envs fly at the goal (+x), odd ones in a fixed
    random direction, with jitter, so a few dozen steps see collisions, successes and truncations."""
    rng = np.random.default_rng(seed)
    dim = 2 if "2D" in env_id else 3
    angle = rng.uniform(np.pi / 3, 5 * np.pi / 3, n)  # away from the goal
    heading = np.zeros((n, dim))
    heading[:, 0], heading[:, 1] = np.cos(angle), np.sin(angle)
    if dim == 3:
        heading[1::4, 2] = -0.5  # into the ground
    heading[::2] = np.eye(dim)[0]
    a = heading[None] + rng.uniform(-0.3, 0.3, (steps, n, dim))
    a[::17, :1] = np.nan  # a few invalid actions
    return a.astype(np.float32)


def assert_tree_equal(a, b, path="info"):
    assert type(a) is type(b) or (isinstance(a, np.ndarray) and isinstance(b, np.ndarray)), path
    if isinstance(a, dict):
        assert sorted(a) == sorted(b), (path, sorted(set(a) ^ set(b)))
        for k in a:
            assert_tree_equal(a[k], b[k], f"{path}[{k!r}]")
    elif isinstance(a, np.ndarray) and a.dtype == object:
        for i, (x, y) in enumerate(zip(a, b)):
            if x is None or y is None:
                assert x is None and y is None, f"{path}[{i}]"
            else:
                np.testing.assert_array_equal(x, y, err_msg=f"{path}[{i}]")
    else:
        assert np.asarray(a).dtype == np.asarray(b).dtype, (path, np.asarray(a).dtype, np.asarray(b).dtype)
        np.testing.assert_array_equal(a, b, err_msg=path)


# ---------------------------------------------------------------------- construction
@pytest.mark.parametrize("env_id", ENV_IDS)
def test_make_vec_uses_the_native_vector_env(env_id):
    env = gym.make_vec(env_id, num_envs=3, vectorization_mode="vector_entry_point")
    assert isinstance(env, RadarAvoid2DVectorEnv if "2D" in env_id else RadarAvoid3DVectorEnv)
    assert env.num_envs == 3
    assert env.max_episode_steps == MAX_EPISODE_STEPS  # from the registered spec
    assert env.metadata["autoreset_mode"] is AutoresetMode.NEXT_STEP
    single = gym.make(env_id)
    assert env.single_observation_space == single.observation_space
    assert env.single_action_space == single.action_space
    assert env.observation_space.shape == (3,) + single.observation_space.shape
    obs, info = env.reset(seed=0)
    assert obs.dtype == np.float32 and env.observation_space.contains(obs)
    env.close()


def test_autoreset_mode_and_bad_arguments():
    env = make_vec("RadarAvoid2D-v0", 2, autoreset_mode="same_step")
    assert env.metadata["autoreset_mode"] is AutoresetMode.SAME_STEP
    with pytest.raises(ValueError, match="autoreset_mode"):
        make_vec("RadarAvoid2D-v0", 2, autoreset_mode="sometimes")
    with pytest.raises(ValueError, match="num_envs"):
        RadarAvoid2DVectorEnv(num_envs=0)
    with pytest.raises(ValueError, match="max_episode_steps"):
        RadarAvoid2DVectorEnv(num_envs=1, max_episode_steps=0)
    with pytest.raises(ValueError, match="densty"):
        RadarAvoid2DVectorEnv(num_envs=1, densty=0.1)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros((3, 2)))
    with pytest.raises(ValueError, match="seed"):
        env.reset(seed=[1, 2, 3])
    with pytest.raises(RuntimeError, match="reset"):
        RadarAvoid2DVectorEnv(num_envs=1).step(np.zeros((1, 2)))


# ---------------------------------------------------------------------- alignment and determinism
@pytest.mark.parametrize("env_id", ENV_IDS)
def test_sub_env_matches_single_env_step_by_step(env_id):
    """Sub-env i of a vector env reset with seed s == gym.make(id) reset with seed s + i, reset() after each end."""
    n, steps, seed = 3, 120, 11
    vec = make_vec(env_id, n, max_episode_steps=60)
    singles = [gym.make(env_id, max_episode_steps=60, **FAST[env_id]) for _ in range(n)]
    obs, _ = vec.reset(seed=seed)
    s_obs = [e.reset(seed=seed + i)[0] for i, e in enumerate(singles)]
    np.testing.assert_array_equal(obs, np.stack(s_obs))
    done = np.zeros(n, dtype=bool)
    ends = {"collision": 0, "success": 0, "truncated": 0}
    for t, a in enumerate(actions_for(env_id, n, steps)):
        obs, rew, term, trunc, info = vec.step(a)
        for i, e in enumerate(singles):
            if done[i]:  # NEXT_STEP: this step resets sub-env i and ignores its action
                o, _ = e.reset()
                r, te, tr = 0.0, False, False
            else:
                o, r, te, tr, inf = e.step(a[i])
                assert info["clearance"][i] == inf["clearance"], (t, i)
                assert info["is_success"][i] == inf["is_success"]
            np.testing.assert_array_equal(obs[i], o, err_msg=f"step {t}, sub-env {i}")
            assert rew[i] == r and term[i] == te and trunc[i] == tr, (t, i)
        done = term | trunc
        ends["collision"] += int(info["collision"].sum())
        ends["success"] += int(info["is_success"].sum())
        ends["truncated"] += int((trunc & ~term).sum())
    assert all(v > 0 for v in ends.values()), ends  # every kind of episode end was exercised


@pytest.mark.slow
@pytest.mark.parametrize("env_id", ENV_IDS)
@pytest.mark.parametrize("mode", [AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP])
def test_same_data_and_infos_as_gymnasium_sync_vector_env(env_id, mode):
    """Same seeds as SyncVectorEnv of single envs; observations, rewards, flags and infos all equal."""
    n, steps = 3, 100
    kw = dict(FAST[env_id], max_episode_steps=40)
    if "2D" in env_id:
        kw.update(radar_bins=3, radar_range_noise=0.2, radar_miss_prob=0.1, radar_false_alarm_prob=0.05)
    vec = gym.make_vec(
        env_id, num_envs=n, vectorization_mode="vector_entry_point", autoreset_mode=mode, episode_statistics=False, **kw
    )
    syn = gym.make_vec(env_id, num_envs=n, vectorization_mode="sync", vector_kwargs={"autoreset_mode": mode}, **kw)
    a_obs, a_info = vec.reset(seed=5)
    b_obs, b_info = syn.reset(seed=5)
    np.testing.assert_array_equal(a_obs, b_obs)
    assert_tree_equal(a_info, b_info)
    finals = 0
    for a in actions_for(env_id, n, steps, seed=1):
        ra, rb = vec.step(a), syn.step(a)
        for x, y in zip(ra[:4], rb[:4]):
            assert x.dtype == y.dtype
            np.testing.assert_array_equal(x, y)
        assert_tree_equal(ra[4], rb[4])
        finals += int("final_obs" in ra[4])
    assert (finals > 0) == (mode is AutoresetMode.SAME_STEP)


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_same_seed_same_data_other_seed_other_data(env_id):
    def rollout(seed):
        env = make_vec(env_id, 4, max_episode_steps=20)
        obs, _ = env.reset(seed=seed)
        out = [obs]
        for a in np.repeat(actions_for(env_id, 1, 45), 4, axis=1):  # one action for all sub-envs
            obs, rew, term, trunc, _ = env.step(a)
            out += [obs, rew[:, None].astype(np.float32)]
        starts = [env.world_of(i).n_obstacles for i in range(4)]
        return np.concatenate(out, axis=1), starts

    a, fa = rollout(3)
    b, fb = rollout(3)
    c, fc = rollout(4)
    np.testing.assert_array_equal(a, b)
    assert fa == fb
    assert not np.array_equal(a, c)
    # seed s + i convention: vector seed 4's sub-env 0 is vector seed 3's sub-env 1
    np.testing.assert_array_equal(a[1], c[0])
    # sub-environments have their own fields
    env = make_vec(env_id, 3)
    env.reset(seed=0)
    assert len({id(env.world_of(i)) for i in range(3)}) == 3
    assert not np.array_equal(env.world_of(0).box_lo, env.world_of(1).box_lo)


def test_seed_list_and_reset_without_seed_continue_each_generator():
    env = make_vec("RadarAvoid2D-v0", 3)
    o1, _ = env.reset(seed=[7, None, 9])
    single = gym.make("RadarAvoid2D-v0", **FAST["RadarAvoid2D-v0"])
    np.testing.assert_array_equal(o1[0], single.reset(seed=7)[0])
    np.testing.assert_array_equal(o1[2], single.reset(seed=9)[0])
    # reset() without a seed draws the next field from each sub-env's own generator
    env.reset()
    single.reset(seed=9)
    o_next, _ = single.reset()
    np.testing.assert_array_equal(env.core.observation()[2], o_next)
    np.testing.assert_array_equal(env.world_of(2).box_lo, single.unwrapped.world.box_lo)


# ---------------------------------------------------------------------- autoreset, truncation, infos
def test_next_step_autoreset_ignores_the_action_and_draws_a_new_field():
    env = make_vec("RadarAvoid2D-v0", 2, max_episode_steps=4)
    obs, _ = env.reset(seed=0)
    first_world = env.world_of(0)
    for _ in range(4):
        obs, rew, term, trunc, info = env.step(np.full((2, 2), 0.5))
    assert trunc.all() and not term.any()
    assert info["_episode"].all() and np.array_equal(info["episode"]["l"], [4, 4])
    obs, rew, term, trunc, info = env.step(np.full((2, 2), np.nan))  # ignored: the reset step
    assert np.array_equal(rew, [0.0, 0.0]) and not term.any() and not trunc.any()
    assert not info["action_invalid"].any()
    assert env.world_of(0) is not first_world
    np.testing.assert_array_equal(info["position"], env.core.start)
    np.testing.assert_array_equal(info["velocity"], 0.0)
    assert np.array_equal(env.elapsed_steps, [0, 0])
    obs, rew, term, trunc, info = env.step(np.full((2, 2), 0.5))
    assert np.array_equal(env.elapsed_steps, [1, 1]) and not trunc.any()


def test_same_step_autoreset_reports_final_obs_and_info():
    env = make_vec("RadarAvoid2D-v0", 3, max_episode_steps=5, autoreset_mode=AutoresetMode.SAME_STEP)
    obs, _ = env.reset(seed=2)
    start_obs = obs.copy()
    for t in range(5):
        prev = obs
        obs, rew, term, trunc, info = env.step(np.tile([0.5, 0.2], (3, 1)))
        if t < 4:
            assert "final_obs" not in info
    assert trunc.all()
    assert info["_final_obs"].all() and info["_final_info"].all()
    assert info["final_info"]["_position"].all()
    for i in range(3):
        assert info["final_obs"][i].shape == prev[i].shape
        assert not np.array_equal(info["final_obs"][i], obs[i])
        decoded = env.layout.decode(info["final_obs"][i])
        np.testing.assert_allclose(decoded["velocity"], info["final_info"]["velocity"][i], atol=1e-5)
    # the returned observation is the first one of the new episode, from a new field
    np.testing.assert_array_equal(info["position"], env.core.start)
    assert not np.array_equal(obs, start_obs)
    assert np.array_equal(info["episode"]["l"], [5, 5, 5])
    np.testing.assert_array_equal(env.elapsed_steps, 0)


@pytest.mark.parametrize("mode", [AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP])
def test_episode_statistics_match_the_steps(mode):
    n = 4
    env = make_vec("RadarAvoid2D-v0", n, max_episode_steps=30, autoreset_mode=mode)
    env.reset(seed=1)
    ret, length, cost = np.zeros(n), np.zeros(n, dtype=int), np.zeros(n)
    just_done = np.zeros(n, dtype=bool)
    seen = 0
    for a in actions_for("RadarAvoid2D-v0", n, 80):
        obs, rew, term, trunc, info = env.step(a)
        live = ~just_done if mode is AutoresetMode.NEXT_STEP else np.ones(n, dtype=bool)
        ret[live] += rew[live]
        length[live] += 1
        step_info = info["final_info"] if "final_info" in info else info
        cost[live] += np.where(term | trunc, step_info["cost"], info["cost"])[live]
        done = term | trunc
        if done.any():
            ep = info["episode"]
            np.testing.assert_array_equal(info["_episode"], done)
            np.testing.assert_allclose(ep["r"][done], ret[done], atol=1e-9)
            np.testing.assert_array_equal(ep["l"][done], length[done])
            np.testing.assert_allclose(ep["cost"][done], cost[done])
            np.testing.assert_array_equal(ep["success"][done], step_info["is_success"][done])
            np.testing.assert_array_equal(ep["collision"][done], step_info["collision"][done])
            ret[done], length[done], cost[done] = 0.0, 0, 0.0
            seen += int(done.sum())
        else:
            assert "episode" not in info
        just_done = done
    assert seen >= n


def test_compatible_with_record_episode_statistics():
    env = gym.wrappers.vector.RecordEpisodeStatistics(
        make_vec("RadarAvoid2D-v0", 2, max_episode_steps=6, episode_statistics=False)
    )
    env.reset(seed=0)
    for _ in range(7):
        _, _, _, _, info = env.step(np.full((2, 2), 0.3))
    assert len(env.length_queue) == 2 and list(env.length_queue) == [6, 6]


def test_info_masks_and_no_shared_memory():
    env = make_vec("RadarAvoid3D-v0", 2)
    obs0, info0 = env.reset(seed=0)
    obs1, _, _, _, info1 = env.step(np.zeros((2, 3)))

    def check(info):
        for k, v in info.items():
            if k.startswith("_"):
                continue
            assert f"_{k}" in info and info[f"_{k}"].dtype == np.bool_ and info[f"_{k}"].shape == (2,)
            if isinstance(v, dict):
                check(v)
            else:
                assert len(v) == 2

    check(info0)
    check(info1)
    assert not np.shares_memory(obs0, obs1)
    for k in ("position", "radar", "clearance"):
        assert not np.shares_memory(info0[k], info1[k])
        assert not np.shares_memory(info1[k], env.core.position) and not np.shares_memory(info1[k], env.core.ranges)


def test_reset_mask_and_disabled_autoreset():
    env = make_vec("RadarAvoid2D-v0", 3, max_episode_steps=3, autoreset_mode=AutoresetMode.DISABLED)
    env.reset(seed=0)
    for _ in range(3):
        *_, trunc, info = env.step(np.full((3, 2), 0.5))
    assert trunc.all()
    worlds = [env.world_of(i) for i in range(3)]
    obs, info = env.reset(options={"reset_mask": np.array([True, False, True])})
    np.testing.assert_array_equal(info["_position"], [True, False, True])
    assert env.world_of(1) is worlds[1] and env.world_of(0) is not worlds[0]
    np.testing.assert_array_equal(env.elapsed_steps, [0, 3, 0])
    with pytest.raises(ValueError, match="reset_mask"):
        env.reset(options={"reset_mask": [1, 0, 1]})


# ---------------------------------------------------------------------- worlds and policies
def test_slot_table_installs_one_slot_and_answers_like_each_world():
    """Autoresets write one slot of the table; every slot answers exactly like its own World."""
    rng = np.random.default_rng(0)
    worlds = [generate_field("forest", 2, rng).world() for _ in range(4)]
    table = SlotTable(4, 2, False)
    for i, w in enumerate(worlds):
        table.set(i, w)
    before = table.slots.copy()
    worlds[2] = generate_field("forest", 2, rng, density=0.02).world()
    table.set(2, worlds[2])
    changed = np.any(table.slots != before, axis=1)
    assert changed.tolist() == [False, False, True, False]
    from radar_avoid_gym.geometry import World
    from radar_avoid_gym.geometry.packed import PackedWorld

    pts = rng.uniform(-10, 110, (50, 2))
    for i, w in enumerate(worlds):
        view = World.stack([w])  # the same queries, through the table's arrays
        view.packed = PackedWorld(2, False, table.obs, table.poly, table.slots, table.cells, table.items)
        view.n_worlds = 4
        np.testing.assert_array_equal(view.clearance(pts, world_index=np.full(50, i)), w.clearance(pts))
    # churn: many installs keep the arrays bounded (compaction) and the answers right
    for k in range(60):
        i = k % 4
        worlds[i] = generate_field("forest", 2, rng).world()
        table.set(i, worlds[i])
    live = sum(len(w.packed.obs) for w in worlds)
    assert len(table.obs) <= 4 * live + 4096 and table.compactions > 0
    view.packed = PackedWorld(2, False, table.obs, table.poly, table.slots, table.cells, table.items)
    for i, w in enumerate(worlds):
        np.testing.assert_array_equal(view.clearance(pts, world_index=np.full(50, i)), w.clearance(pts))


def test_removed_restack_threshold_is_an_unknown_argument_and_episode_statistics_is_validated():
    for value in (None, 3):
        with pytest.raises(ValueError, match="restack_threshold"):
            RadarAvoid2DVectorEnv(num_envs=2, restack_threshold=value)
    for bad in ("no", 1, None):
        with pytest.raises(ValueError, match="episode_statistics"):
            RadarAvoid2DVectorEnv(num_envs=2, episode_statistics=bad)


def test_fixed_world_vector_env():
    world = generate_field("forest", 2, np.random.default_rng(3)).world()
    env = RadarAvoid2DVectorEnv(num_envs=4, field=world, start=(0.0, 35.0), goal=(100.0, 100.0), max_episode_steps=5)
    obs, _ = env.reset(seed=0)
    assert np.array_equal(obs[0], obs[3])
    for _ in range(7):
        env.step(np.full((4, 2), 0.5))
    # one fixed world shared by every vehicle is stored once in the table
    assert env.core.world is world and len(env.core.table.obs) <= 2 * world.n_obstacles + 16


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_batched_policy_drives_the_vector_env(env_id):
    """A batched predict(obs (N, n)) -> actions (N, d) from the observation alone reaches the goals."""
    env = gym.make_vec(
        env_id,
        num_envs=8,
        vectorization_mode="vector_entry_point",
        field="empty",
        start=(0.0, 0.0) + ((5.0,) if "3D" in env_id else ()),
        goal=(10.0, 0.0) + ((5.0,) if "3D" in env_id else ()),
        max_episode_steps=200,
    )
    layout = env.layout

    def predict(obs: np.ndarray) -> np.ndarray:
        f = layout.decode(obs)
        return f["goal_vector"] / 0.25 / layout.v_max  # the nominal law, saturated by the env

    obs, _ = env.reset(seed=0)
    successes = 0
    for _ in range(120):
        obs, rew, term, trunc, info = env.step(predict(obs))
        if "episode" in info:
            successes += int(info["episode"]["success"].sum())
    assert successes >= 8


def test_render_frame_of_a_sub_env():
    env = make_vec("RadarAvoid2D-v0", 2, render_mode="rgb_array")
    env.reset(seed=0)
    for _ in range(3):
        env.step(np.full((2, 2), 0.5))
    frame = env.render_frame(1)
    assert frame.trail.shape == (4, 2)
    np.testing.assert_array_equal(frame.position, env.core.position[1])
    view = env.sub_env(1)
    assert view.world is env.world_of(1) and view.np_random is env.rngs[1]
    assert view.observation_space == env.single_observation_space and view.config is env.config


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_reactive_laws_drive_the_vector_env_batched(env_id):
    """Every law of radar_avoid_gym.baselines runs batched: predict(obs (N, n)) -> actions (N, d)."""
    baselines = pytest.importorskip("radar_avoid_gym.baselines")
    n = 5
    env = make_vec(env_id, n, max_episode_steps=15)
    for name in baselines.laws_for(env.dim):
        policy = baselines.make_policy(name, env, seed=0)
        obs, _ = env.reset(seed=0)
        state, starts, ended = None, np.ones(n, dtype=bool), np.zeros(n, dtype=bool)
        for _ in range(20):
            actions, state = policy.predict(obs, state=state, episode_start=starts)
            assert actions.shape == (n, env.dim) and env.action_space.contains(actions.astype(np.float32)), name
            obs, _, term, trunc, _ = env.step(actions)
            starts, ended = ended, term | trunc  # NEXT_STEP: rows that ended last step now start anew


@pytest.mark.parametrize("mode", [AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP])
def test_trails_restart_with_the_episode(mode):
    env = make_vec("RadarAvoid2D-v0", 2, render_mode="rgb_array", max_episode_steps=3, autoreset_mode=mode)
    env.reset(seed=0)
    lengths = []
    for _ in range(5):
        env.step(np.full((2, 2), 0.5))
        lengths.append(len(env.render_frame(0).trail))
    assert lengths == ([2, 3, 4, 1, 2] if mode is AutoresetMode.NEXT_STEP else [2, 3, 1, 2, 3])
