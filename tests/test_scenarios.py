"""The paper's presets (radar_avoid_gym.scenarios): the documented settings, the env hook, the time limit."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import radar_avoid_gym  # noqa: F401
from radar_avoid_gym.geometry.primitives import Segment
from radar_avoid_gym.geometry.world import World
from radar_avoid_gym.scenarios import (
    PAPER_WALL,
    SCENARIOS,
    get_scenario,
    paper_wall,
    preset_table_markdown,
    scenario_kwargs,
    scenario_names,
    wall_crossing_x,
)

ENV = {2: "RadarAvoid2D-v0", 3: "RadarAvoid3D-v0"}


def test_presets_equal_the_documented_settings():
    fig5 = scenario_kwargs("paper-fig5", 2)
    assert fig5 == {
        "field": "forest",
        "tree_radius": 0.0,
        "density": 0.01,
        "start": (0.0, 35.0),
        "goal": (100.0, 100.0),
        "dt": 0.01,
        "max_flight_time": 100.0,
    }
    assert scenario_kwargs("paper-fig6", 2) == fig5
    fig7 = scenario_kwargs("paper-fig7", 2)
    assert fig7.pop("field").shapes == (Segment((35.0, 50.0), (75.0, 50.0), 0.0),)
    assert fig7 == {"start": (10.0, 0.0), "goal": (100.0, 100.0), "dt": 0.01, "max_flight_time": 100.0}
    fig8 = scenario_kwargs("paper-fig8", 3)
    assert fig8 == {
        "field": "mixed",
        "density": 0.5,
        "start": (0.0, 35.0, 20.0),
        "goal": (100.0, 100.0, 20.0),
        "dt": 0.01,
        "max_flight_time": 100.0,
    }
    for n in ("paper-fig9", "paper-fig10", "paper-fig11"):
        assert scenario_kwargs(n, 3) == fig8
    # each preset names its law (the paper's), figure and claim
    assert [get_scenario(f"paper-fig{i}").law for i in (5, 6, 7, 8)] == ["random", "turn", "turn", "perpendicular"]
    assert get_scenario("paper-fig6").law_params == {"gamma_deg": 90.0, "direction": "right"}
    assert get_scenario("paper-fig8").law_params == {"gamma_deg": 40.0, "direction": "ccw"}
    assert all(s.claim and s.figure for s in SCENARIOS.values())


def test_the_preset_table_documents_every_preset():
    md = preset_table_markdown()
    for name in SCENARIOS:
        assert f"`{name}`" in md
    assert "tree_radius=0" in md and "dt=0.01" in md and "x in [35, 75] m" in md


def test_unknown_or_wrong_dimension_presets_are_errors():
    with pytest.raises(ValueError, match="known scenarios: paper-fig5"):
        scenario_kwargs("paper-fig12", 2)
    with pytest.raises(ValueError, match="3D preset, not 2D"):
        scenario_kwargs("paper-fig8", 2)
    with pytest.raises(ValueError, match="known scenarios"):
        gym.make(ENV[2], scenario="nope")
    assert scenario_names(2) == ("paper-fig5", "paper-fig6", "paper-fig7")


def test_fig7_wall_crosses_the_start_goal_line():
    xc = wall_crossing_x((10.0, 0.0), (100.0, 100.0), PAPER_WALL.y)
    assert xc == pytest.approx(55.0)
    assert PAPER_WALL.x_min < xc < PAPER_WALL.x_max and PAPER_WALL.length == 40.0
    with pytest.raises(ValueError, match="x_max > x_min"):
        paper_wall(x_min=5.0, x_max=5.0)
    with pytest.raises(ValueError, match="thickness"):
        paper_wall(thickness=-1.0)
    assert isinstance(paper_wall(), World)


@pytest.mark.parametrize("name", ["paper-fig5", "paper-fig7", "paper-fig8"])
def test_envs_take_a_preset_and_explicit_arguments_win(name):
    sc = get_scenario(name)
    env = gym.make(ENV[sc.dim], scenario=name)
    base = env.unwrapped
    assert base.config.vehicle.dt == 0.01
    assert base.max_episode_steps == 10_000  # 100 s of flight at 0.01 s
    _, info = env.reset(seed=3)
    np.testing.assert_allclose(info["position"], sc.settings["start"])
    env = gym.make(ENV[sc.dim], scenario=name, dt=0.05)
    assert env.unwrapped.config.vehicle.dt == 0.05 and env.unwrapped.max_episode_steps == 2000


def test_point_trees_of_the_forest_preset():
    env = gym.make(ENV[2], scenario="paper-fig5")
    env.reset(seed=0)
    shapes = env.unwrapped.world.shapes
    assert len(shapes) > 50 and all(s.radius == 0.0 for s in shapes)
    # the clearance to a point obstacle is the distance to the point
    p = np.asarray(shapes[0].center) + np.array([0.3, 0.4])
    assert env.unwrapped.world.clearance(p[None])[0] <= 0.5 + 1e-9


def test_time_limit_follows_dt():
    for dt in (0.01, 0.05, 0.1):
        env = gym.make(ENV[2], dt=dt)
        assert env.unwrapped.max_episode_steps == round(100.0 / dt)
    env = gym.make(ENV[2], dt=0.01, max_episode_steps=50)
    env.reset(seed=0)
    steps = 0
    done = False
    while not done:
        _, _, term, trunc, _ = env.step(np.zeros(2, dtype=np.float32))
        steps += 1
        done = term or trunc
    assert steps == 50 and trunc  # the explicit limit wins
    assert math.isclose(gym.make(ENV[2], scenario="paper-fig5", max_flight_time=20.0).unwrapped.max_episode_steps, 2000)
