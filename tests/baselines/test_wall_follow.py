"""``wall_follow`` (not the paper's): registry, parameters, memory, batching, and the forest at CI size.

Its study (fig. 7, the wall family) is tested in ``tests/test_wall_follow_study.py``.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from radar_avoid_gym.baselines import LAWS, laws_for, make_policy
from radar_avoid_gym.baselines import wall_follow as wf

import radar_avoid_gym  # noqa: F401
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


def test_the_law_module_imports_only_the_baselines():
    import ast
    from pathlib import Path

    tree = ast.parse(Path(wf.__file__).read_text(encoding="utf-8"))
    siblings = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            assert node.level <= 1 and not (node.module or "").startswith("radar_avoid_gym"), node.module
            if node.level == 1:
                siblings.add(node.module)
        elif isinstance(node, ast.Import):
            assert not any(a.name.startswith("radar_avoid_gym") for a in node.names)
    assert "policy" in siblings  # only modules of the baselines: nothing of the study, the evaluation or the figures
    assert not hasattr(wf, "wall_family") and not hasattr(wf, "run_study")


def test_forest_of_figs_5_6_no_collision():
    rows = evaluate("wall_follow", ENV, {"scenario": "paper-fig6"}, seeds=[0, 1, 2], num_envs=3)
    assert all(r.success and not r.collision for r in rows)
