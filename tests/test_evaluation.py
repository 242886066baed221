"""The evaluation harness (radar_avoid_gym.evaluation)."""

from __future__ import annotations

import math

import numpy as np
import pytest

import radar_avoid_gym  # noqa: F401
from radar_avoid_gym.baselines import make_policy
from radar_avoid_gym.evaluation import (
    EpisodeResult,
    evaluate,
    make_env,
    policy_seed,
    read_rows,
    rows_to_dicts,
    summarize,
    write_rows,
)
from radar_avoid_gym.geometry.primitives import Circle
from radar_avoid_gym.geometry.world import World

ENV2 = "RadarAvoid2D-v0"
EMPTY = {"field": "empty", "start": (0.0, 0.0), "goal": (30.0, 0.0)}
TREE = {"field": World(2, [Circle((12.0, 0.0), 0.5)]), "start": (0.0, 0.0), "goal": (25.0, 0.0)}
FOREST = {"field": "forest", "density": 0.03, "start": (0.0, 0.0), "goal": (30.0, 0.0)}


def _strip(rows):
    nan = lambda v: None if isinstance(v, float) and math.isnan(v) else v  # noqa: E731
    return [{k: nan(v) for k, v in d.items() if k != "decision_ms"} for d in rows_to_dicts(rows)]


def test_metrics_of_a_free_flight():
    (row,) = evaluate("nominal", ENV2, EMPTY, seeds=[0])
    assert isinstance(row, EpisodeResult)
    assert row.success and not row.collision and not row.timeout
    assert row.straight_line == pytest.approx(30.0)
    # straight flight that stops at the 1 m goal radius
    assert 29.0 <= row.path_length <= 29.2
    assert row.path_ratio == pytest.approx(row.path_length / 30.0)
    assert row.time_to_goal == pytest.approx(row.steps * 0.05) == pytest.approx(row.time_s)
    assert row.min_clearance == pytest.approx(15.0)  # nothing within radar range
    assert row.sum_cost == 0.0 and row.decision_ms > 0.0
    assert row.final_goal_distance <= 1.0
    assert row.policy == "nominal" and row.env_id == ENV2 and row.seed == 0


def test_collision_and_timeout_rows():
    (hit,) = evaluate("nominal", ENV2, TREE, seeds=[0])
    assert hit.collision and not hit.success and hit.min_clearance == 0.0 and math.isnan(hit.time_to_goal)
    assert hit.sum_cost > 0  # it flew inside r_avoid before the contact
    (stall,) = evaluate("basic", ENV2, TREE, seeds=[0], max_episode_steps=150)
    assert stall.timeout and stall.steps == 150 and not stall.success and not stall.collision


def test_seeds_and_reproducibility():
    a = evaluate("random", ENV2, FOREST, seeds=[3, 4])
    b = evaluate("random", ENV2, FOREST, seeds=[3, 4])
    assert _strip(a) == _strip(b)
    assert [r.seed for r in a] == [3, 4] and [r.episode for r in a] == [0, 1]
    rows = evaluate("turn", ENV2, FOREST, n_episodes=3, seeds=[5])
    assert [r.seed for r in rows] == [5, 6, 7]
    assert len(evaluate("nominal", ENV2, EMPTY, n_episodes=2)) == 2
    assert policy_seed(3) != 3 and policy_seed(3) == policy_seed(3) and policy_seed(None) is None


def test_policy_objects_and_trajectories():
    env = make_env(ENV2, EMPTY)
    law = make_policy("safe", env, seed=0)
    rows, trajs = evaluate(law, ENV2, FOREST, seeds=[1], record=True)
    t = trajs[0]
    assert t.positions.shape == (rows[0].steps + 1, 2) and t.accelerations.shape == (rows[0].steps, 2)
    assert np.all(np.linalg.norm(t.accelerations, axis=1) <= 3.0 + 1e-9)  # a_max
    assert np.all(np.linalg.norm(t.velocities, axis=1) <= 3.0 + 1e-9)  # v_max
    assert t.clearance.min() == pytest.approx(rows[0].min_clearance)
    np.testing.assert_allclose(t.positions[0], t.start)

    class Stub:  # anything with an SB3-style predict
        def predict(self, obs, state=None, episode_start=None, deterministic=True):
            return np.tile([1.0, 0.0], (1, 1))[0], state

    (row,) = evaluate(Stub(), ENV2, EMPTY, seeds=[0])
    assert row.success and row.policy == "Stub"
    with pytest.raises(ValueError):
        evaluate(Stub(), ENV2, EMPTY, seeds=[0], law_params={"v_mag": 1.0})


def test_sb3_model_runs():
    sb3 = pytest.importorskip("stable_baselines3")
    model = sb3.PPO("MlpPolicy", make_env(ENV2, EMPTY), n_steps=64, seed=0, device="cpu")
    rows = evaluate(model, ENV2, EMPTY, seeds=[0, 1], max_episode_steps=50)
    assert len(rows) == 2 and rows[0].policy == "PPO" and all(r.steps <= 50 for r in rows)


@pytest.mark.parametrize("law", ["turn", "safe"])
def test_batched_evaluation_matches_single(law):
    seeds = [0, 1, 2]
    single = evaluate(law, ENV2, FOREST, seeds=seeds, max_episode_steps=400)
    batched = evaluate(law, ENV2, FOREST, seeds=seeds, max_episode_steps=400, num_envs=2)
    keys = ("seed", "success", "collision", "timeout", "steps")
    assert [[getattr(r, k) for k in keys] for r in single] == [[getattr(r, k) for k in keys] for r in batched]
    for s, b in zip(single, batched):
        assert b.path_length == pytest.approx(s.path_length, rel=1e-9)
        assert b.min_clearance == pytest.approx(s.min_clearance, rel=1e-9)
        assert b.sum_cost == s.sum_cost and b.sum_reward == pytest.approx(s.sum_reward, rel=1e-9)


def test_write_and_read_rows(tmp_path):
    rows = evaluate("nominal", ENV2, TREE, seeds=[0]) + evaluate("nominal", ENV2, EMPTY, seeds=[1], label="free")
    for name in ("rows.csv", "rows.json"):
        path = write_rows(rows, tmp_path / name)
        back = read_rows(path)
        assert len(back) == 2
        for got, want in zip(back, rows_to_dicts(rows)):
            for k, v in want.items():
                if isinstance(v, float) and math.isnan(v):
                    assert math.isnan(got[k])
                else:
                    assert got[k] == (pytest.approx(v) if isinstance(v, float) else v), k
    with pytest.raises(ValueError):
        write_rows(rows, tmp_path / "rows.txt")


def test_summarize():
    rows = evaluate("nominal", ENV2, TREE, seeds=[0]) + evaluate("nominal", ENV2, EMPTY, seeds=[0])
    s = summarize(rows)
    assert s["episodes"] == 2 and s["success_rate"] == 0.5 and s["collision_rate"] == 0.5
    assert s["path_ratio_median"] == pytest.approx(rows[1].path_ratio)
    assert summarize([]) == {"episodes": 0}


@pytest.mark.parametrize("mode", ["NEXT_STEP", "SAME_STEP"])
def test_batched_evaluation_on_the_package_vector_env(mode):
    import gymnasium as gym

    if gym.spec(ENV2).vector_entry_point is None:
        pytest.skip("no vector entry point registered")
    single = evaluate("safe", ENV2, FOREST, seeds=[0, 1, 2], max_episode_steps=300)
    batched = evaluate(
        "safe", ENV2, {**FOREST, "autoreset_mode": mode}, seeds=[0, 1, 2], max_episode_steps=300, num_envs=2
    )
    assert [(r.success, r.steps, r.timeout) for r in single] == [(r.success, r.steps, r.timeout) for r in batched]
    for s, b in zip(single, batched):
        assert b.path_length == pytest.approx(s.path_length, rel=1e-9)
        assert b.min_clearance == pytest.approx(s.min_clearance, rel=1e-9)


def test_one_loop_serves_single_and_vector_envs_with_recordings():
    """``play`` is the harness's one episode loop: single env (a batch of one) and vector env give the
    same rows and trajectories for a deterministic law, and the demo has no loop of its own."""
    from radar_avoid_gym import cli, evaluation

    assert not hasattr(cli, "fly_episode") and not hasattr(evaluation, "_rollout_vector")
    kw = {"field": "forest", "start": (0.0, 0.0), "goal": (30.0, 5.0)}
    single, t1 = evaluation.evaluate("turn", "RadarAvoid2D-v0", kw, seeds=[0, 1], record=True)
    batched, t2 = evaluation.evaluate("turn", "RadarAvoid2D-v0", kw, seeds=[0, 1], num_envs=2, record=True)
    for a, b, ta, tb in zip(single, batched, t1, t2):
        assert (a.success, a.steps) == (b.success, b.steps)
        assert a.path_length == pytest.approx(b.path_length)
        np.testing.assert_allclose(ta.positions, tb.positions)
        np.testing.assert_allclose(ta.accelerations, tb.accelerations)
        assert ta.radar_axis.shape == (a.steps + 1, 2) and ta.radar_ranges.shape == (a.steps + 1, 1)
        assert len(ta.shapes) == len(tb.shapes) > 0
        np.testing.assert_allclose(tb.goal, [30.0, 5.0])
    frame = t1[0].frame(title="x")
    assert frame.trail.shape == t1[0].positions.shape and frame.title == "x"
    with pytest.raises(ValueError, match="num_envs"):
        env = evaluation.make_env("RadarAvoid2D-v0", kw)
        evaluation.play(evaluation._resolve_policy("turn", env, None), env, [0, 1])


def test_write_rows_killed_mid_way_leaves_the_old_file(tmp_path):
    import subprocess
    import sys

    rows = evaluate("nominal", ENV2, EMPTY, seeds=[0, 1, 2])
    path = write_rows(rows, tmp_path / "rows.csv")
    old = path.read_bytes()
    code = f"""
import os, signal
from radar_avoid_gym import atomic
from radar_avoid_gym.evaluation import read_rows, write_rows
def half_then_die(fd, data):
    os.write(fd, bytes(data[: len(data) // 2]))
    os.kill(os.getpid(), signal.SIGKILL)
atomic._write_all = half_then_die
rows = read_rows({str(path)!r})
write_rows(rows + rows, {str(path)!r})
"""
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, timeout=120)
    assert r.returncode == -9
    assert path.read_bytes() == old and len(read_rows(path)) == 3


def test_read_rows_refuses_truncated_or_damaged_files(tmp_path):
    rows = evaluate("nominal", ENV2, EMPTY, seeds=[0, 1, 2])
    text = write_rows(rows, tmp_path / "rows.csv").read_text()
    lines = text.splitlines(keepends=True)
    cut = tmp_path / "cut.csv"
    cut.write_text(text[: len(text) - len(lines[-1]) // 2])  # the last row cut half-way
    with pytest.raises(ValueError, match="truncated"):
        read_rows(cut)
    cut.write_text(text[: len(text) - len(lines[-1]) // 2] + "\n")  # ... even with a newline after it
    with pytest.raises(ValueError, match=r"cut.csv:4: \d+ fields, the header has \d+"):
        read_rows(cut)
    bad = tmp_path / "bad.csv"
    bad.write_text(lines[0] + lines[1].replace("True", "maybe", 1).replace("False", "maybe", 1))
    with pytest.raises(ValueError, match="not a bool"):
        read_rows(bad)
    js = write_rows(rows, tmp_path / "rows.json").read_text()
    (tmp_path / "cut.json").write_text(js[: len(js) // 2])
    with pytest.raises(ValueError, match="not complete JSON"):
        read_rows(tmp_path / "cut.json")
    assert read_rows(write_rows([], tmp_path / "none.csv")) == []
