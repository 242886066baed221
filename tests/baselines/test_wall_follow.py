"""``wall_follow`` (not the paper's): registry, parameters, memory, batching, and its claims at CI size."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import radar_avoid_gym  # noqa: F401
from radar_avoid_gym.baselines import LAWS, laws_for, make_policy
from radar_avoid_gym.baselines import wall_follow as wf
from radar_avoid_gym.evaluation import evaluate

ENV = "RadarAvoid2D-v0"


def _env(**kw):
    return gym.make(ENV, **kw)


def test_registered_as_a_2d_variant_outside_the_paper_suite():
    info = LAWS["wall_follow"]
    assert not info.paper and info.dims == (2,) and "NOT the paper's" in info.summary
    assert "wall_follow" not in laws_for(2)  # the bench's default suite lists the paper's laws only
    assert "wall_follow" in laws_for(2, include_variants=True)
    with pytest.raises(ValueError, match="not 3D"):
        make_policy("wall_follow", gym.make("RadarAvoid3D-v0"))
    p = make_policy("wall_follow", _env())
    assert p.clearance == 1.0 and p.turn_direction == "right" and p.v_follow == pytest.approx(2.4)
    assert p.r_follow == pytest.approx(1.0 / np.sin(np.radians(20.0)))  # the range of a parallel wall 1 m away


@pytest.mark.parametrize("name,value", [
    ("clearance", 0.0), ("clearance", 5.0), ("clearance", float("nan")), ("clearance", True),
    ("v_follow", 0.0), ("v_follow", 3.5), ("gain", -1.0), ("gain", 11.0), ("max_steer_deg", 0.0),
    ("max_steer_deg", 91.0), ("leave_margin_deg", -1.0), ("leave_margin_deg", 45.0), ("orbit_gain", 0.0),
    ("lookahead", -0.5), ("rate_tau", 0.01), ("min_follow", 101.0), ("speed_floor", 0.0), ("speed_floor", 1.5),
    ("direction", "up"), ("clearance", "1"),
])
def test_bad_parameters_raise_naming_the_parameter_and_its_range(name, value):
    with pytest.raises(ValueError, match=name) as err:
        make_policy("wall_follow", _env(), **{name: value})
    if name != "direction":
        assert "[" in str(err.value) or "(" in str(err.value)  # the allowed interval


def test_memory_resets_at_episode_start():
    env = _env(scenario="paper-fig7")
    law = make_policy("wall_follow", env)
    obs, _ = env.reset(seed=0)
    first = obs
    state = None
    for _ in range(2400):  # 24 s: at the wall, following it
        a, state = law.predict(obs, state=state)
        obs, *_ = env.step(a)
    assert state[0, 0] == wf.FOLLOW and state[0, 6] == 1.0  # following, with a remembered return
    fresh_a, fresh_state = make_policy("wall_follow", env).predict(first)
    a, reset_state = law.predict(first, state=state, episode_start=np.array([True]))
    np.testing.assert_array_equal(a, fresh_a)
    np.testing.assert_array_equal(reset_state, fresh_state)
    assert reset_state[0, 0] == wf.GOAL


def test_batched_decisions_equal_per_row_decisions_on_real_episodes():
    seeds = (0, 1, 2)
    envs = [_env(scenario="paper-fig6") for _ in seeds]
    obs = np.stack([e.reset(seed=s)[0] for e, s in zip(envs, seeds)])
    batch, row = make_policy("wall_follow", envs[0]), make_policy("wall_follow", envs[0])
    b_state, r_states = None, [None] * len(seeds)
    follows = 0
    for t in range(1500):
        starts = np.array([t == 700 and i == 1 for i in range(len(seeds))])
        a_b, b_state = batch.predict(obs, state=b_state, episode_start=starts if starts.any() else None)
        for i in range(len(seeds)):
            a_i, r_states[i] = row.predict(obs[i], state=r_states[i], episode_start=starts[i:i + 1] if starts.any() else None)
            np.testing.assert_array_equal(a_i, a_b[i])
            np.testing.assert_array_equal(r_states[i][0], b_state[i])
        follows += int((b_state[:, 0] == wf.FOLLOW).sum())
        obs = np.stack([e.step(a)[0] for e, a in zip(envs, a_b)])
    assert follows > 50  # the comparison covered the FOLLOW mode


def test_fig7_reaches_the_goal_following_the_wall_at_the_clearance_without_creeping():
    rows, trajs = wf._fig7_runs("wall_follow", list(range(5)), record=True)
    assert all(r.success and not r.collision for r in rows)
    assert max(r.time_s for r in rows) < 60.0  # the paper's turn reaches it in 6 of 20 runs within 100 s
    t = trajs[0]
    along = (t.clearance < 1.5) & (t.positions[:, 1] < 50.0)  # beside the wall, on the start side
    assert along.sum() * 0.01 > 3.0  # it did follow the wall for seconds
    assert np.median(t.clearance[along]) == pytest.approx(1.0, abs=0.1)  # at the set clearance
    speed = np.linalg.norm(t.velocities[along], axis=1)
    assert np.median(speed) > 0.8 * 2.4  # at the following speed: no creep
    assert t.clearance.min() > 0.5


def test_held_out_walls_reduced_count():
    cases = wf.wall_family(wf.HELD_OUT_DRAW, 3)
    assert cases != wf.wall_family(wf.TUNE_DRAW, 3)
    for i, case in enumerate(cases):
        kw = {"field": case.world, "start": case.start, "goal": case.goal, "dt": 0.01, "max_flight_time": 100.0}
        (row,) = evaluate("wall_follow", ENV, kw, seeds=[i])
        assert row.success and not row.collision, (i, case.params)


def test_family_is_seeded_and_inside_its_ranges():
    a, b = wf.wall_family(5, 4), wf.wall_family(5, 4)
    assert [c.params for c in a] == [c.params for c in b]
    for c in a:
        for key in ("approach_m", "beyond_m", "angle_deg", "length_m", "right_share", "thickness_m"):
            lo, hi = wf.FAMILY_RANGES[key]
            assert lo <= c.params[key] <= hi
        assert len(c.params["openings_m"]) <= wf.FAMILY_RANGES["openings"][1]
    with pytest.raises(ValueError, match="draw"):
        wf.wall_family(-1)
    with pytest.raises(ValueError, match="n must"):
        wf.wall_family(0, 0)


def test_forest_of_figs_5_6_no_collision():
    rows = evaluate("wall_follow", ENV, {"scenario": "paper-fig6"}, seeds=[0, 1, 2], num_envs=3)
    assert all(r.success and not r.collision for r in rows)
