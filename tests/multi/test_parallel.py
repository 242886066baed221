"""The multi-vehicle ParallelEnv against PettingZoo's own tests and closed forms."""

from __future__ import annotations

import copy
import pickle
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import data_equivalence
from pettingzoo.test import api_test, parallel_api_test, parallel_seed_test

import radar_avoid_gym  # noqa: F401  (registers the single envs)
from radar_avoid_gym.multi import RadarAvoidParallelEnv, env, parallel_env


@pytest.fixture(autouse=True)
def _quiet():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # parallel_api_test resets with options={"options": 1}
        yield


@pytest.mark.slow
@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("n", [1, 2, 8])
def test_pettingzoo_parallel_api_and_seed_tests(dim, n):
    parallel_api_test(parallel_env(dim=dim, num_vehicles=n, max_episode_steps=300), num_cycles=300)
    parallel_seed_test(lambda: parallel_env(dim=dim, num_vehicles=n, max_episode_steps=300))


@pytest.mark.parametrize("dim", [2, 3])
def test_pettingzoo_aec_api_test(dim):
    api_test(env(dim=dim, num_vehicles=3, max_episode_steps=200), num_cycles=100)


@pytest.mark.parametrize("dim", [2, 3])
def test_agents_are_named_and_spaces_are_the_single_envs(dim):
    e = parallel_env(dim=dim, num_vehicles=5)
    single = gym.make(f"RadarAvoid{dim}D-v0")
    assert e.possible_agents == [f"uav_{k}" for k in range(5)]
    for a in e.possible_agents:
        assert e.observation_space(a) == single.observation_space
        assert e.action_space(a) == single.action_space
    with pytest.raises(ValueError, match="unknown agent"):
        e.observation_space("uav_5")


def _head_on(dim):
    z = (5.0,) if dim == 3 else ()
    e = parallel_env(dim=dim, num_vehicles=2, field="empty", layout="swap", start=(0.0, 0.0) + z, goal=(40.0, 0.0) + z)
    e.reset(seed=0)
    return e


@pytest.mark.parametrize("dim", [2, 3])
def test_two_vehicles_head_on_see_each_other_at_the_closed_form_range(dim):
    e = _head_on(dim)
    r = e.core.vehicle.radius
    seen = 0
    ahead = {"uav_0": np.eye(dim)[0], "uav_1": -np.eye(dim)[0]}
    while e.agents:
        _, _, terms, _, infos = e.step({a: ahead[a] for a in e.agents})
        p0, p1 = infos["uav_0"]["position"], infos["uav_1"]["position"]
        gap = float(np.linalg.norm(p1 - p0)) - r  # from one centre to the other's surface
        # in 3D, level flight: the cone's lower rim meets the ground at z / sin(half angle)
        floor = p0[2] / np.sin(e.core.radar_config.half_angle) if dim == 3 else np.inf
        for a in infos:
            if gap < min(e.core.radar_config.range, floor) and not terms[a]:
                assert infos[a]["radar"][0] == pytest.approx(gap, abs=1e-9)
                seen += 1
            ground = infos[a]["position"][2] if dim == 3 else np.inf
            np.testing.assert_allclose(
                infos[a]["clearance"], min(gap, e.core.radar_config.range, ground) - r, atol=1e-9
            )
    assert seen > 10
    # the contact ends both, in the same step, symmetrically
    assert terms == {"uav_0": True, "uav_1": True}
    assert infos["uav_0"]["collision"] and infos["uav_1"]["collision"]
    d = float(np.linalg.norm(infos["uav_1"]["position"] - infos["uav_0"]["position"]))
    assert 2 * r - 1e-6 <= d <= 2 * r + 1e-6


def test_a_finished_vehicle_leaves_the_field():
    # uav_0 flies to its goal in lane 0; once it is done its body no longer shows on uav_1's radar
    e = parallel_env(dim=2, num_vehicles=2, field="empty", layout="swap", start=(0.0, 0.0), goal=(12.0, 0.0))
    e.reset(seed=0)
    r = e.core.vehicle.radius
    # uav_1 hovers at its start (uav_0's goal) facing uav_0; uav_0 stops short: it hovers too
    hover = {a: np.zeros(2) for a in e.agents}
    _, _, _, _, infos = e.step(hover)
    assert infos["uav_1"]["radar"][0] == pytest.approx(12.0 - r, abs=1e-6)
    e.core.live[0] = False  # as if uav_0 had finished
    e.agents = ["uav_1"]
    _, _, _, _, infos = e.step({"uav_1": np.zeros(2)})
    assert infos["uav_1"]["radar"][0] == e.core.radar_config.range


@pytest.mark.parametrize("dim", [2, 3])
def test_pickle_and_deepcopy_continue_the_episode(dim):
    e = parallel_env(dim=dim, num_vehicles=4, field="crossing" if dim == 2 else "patrol", max_episode_steps=400)
    e.reset(seed=3)
    rng = np.random.default_rng(0)
    for _ in range(20):
        e.step({a: rng.uniform(-1, 1, dim) for a in e.agents})
    acts = [{a: rng.uniform(-1, 1, dim) for a in e.possible_agents} for _ in range(30)]

    def run(x):
        out = []
        for act in acts:
            if not x.agents:
                break
            out.append(x.step({a: act[a] for a in x.agents}))
        return out

    for clone in (pickle.loads(pickle.dumps(e)), copy.deepcopy(e)):
        assert data_equivalence(run(clone), run(copy.deepcopy(e)), exact=True)


def test_starts_and_goals_are_clear_of_each_other_and_the_field():
    for layout in ("lanes", "swap", "random"):
        e = parallel_env(dim=2, num_vehicles=8, field="forest", layout=layout)
        e.reset(seed=1)
        core = e.core
        for pts in (core.start, core.goal):
            d = np.linalg.norm(pts[:, None] - pts[None], axis=2) + np.eye(8) * 1e9
            assert d.min() >= 2 * core.vehicle.radius + 1.0
        assert np.all(e.world.clearance(np.concatenate([core.start, core.goal])) > core.vehicle.radius)


@pytest.mark.parametrize(
    "kwargs,needle",
    [
        ({"num_vehicles": 0}, "num_vehicles"),
        ({"num_vehicles": 257}, "num_vehicles"),
        ({"num_vehicles": True}, "num_vehicles"),
        ({"layout": "ring"}, "layout"),
        ({"spacing": 0.0}, "spacing"),
        ({"spacing": float("nan")}, "spacing"),
        ({"vehicle_radius": 0.0}, "vehicle_radius"),
        ({"num_vehicles": 8, "spacing": 0.6}, "spacing"),
        ({"bogus": 1}, "bogus"),
        ({"dim": 4}, "dim"),
        ({"max_episode_steps": 0}, "max_episode_steps"),
        ({"render_mode": "human"}, "render_mode"),
    ],
)
def test_bad_arguments_are_value_errors_naming_them(kwargs, needle):
    with pytest.raises(ValueError, match=needle):
        RadarAvoidParallelEnv(**kwargs)


def test_step_refuses_actions_for_agents_not_in_flight():
    e = parallel_env(num_vehicles=2)
    with pytest.raises(RuntimeError, match="reset"):
        e.step({})
    e.reset(seed=0)
    with pytest.raises(ValueError, match="uav_7"):
        e.step({"uav_7": np.zeros(2)})
    with pytest.raises(ValueError, match="shape"):
        e.step({"uav_0": np.zeros(3)})


def test_a_single_env_policy_flies_each_vehicle_unchanged():
    from radar_avoid_gym.baselines import make_policy
    from radar_avoid_gym.multi.evaluate import evaluate_law

    nominal = evaluate_law("nominal", [0, 1], dim=2, num_vehicles=4, field="empty", layout="swap")
    turn = evaluate_law("turn", [0, 1], dim=2, num_vehicles=4, field="empty", layout="swap")
    # flying straight at each other, the nominal law meets the other vehicles; the avoidance law does not
    assert nominal["vehicle_contact"] > 0.5
    assert turn["success"] > nominal["success"] and turn["vehicle_contact"] < nominal["vehicle_contact"]
    e = parallel_env(num_vehicles=3)
    pol = make_policy(
        "turn", observation_space=e.observation_space("uav_0"), action_space=e.action_space("uav_0"), config=e.config
    )
    obs, _ = e.reset(seed=0)
    act, _ = pol.predict(np.stack([obs[a] for a in e.agents]))
    assert act.shape == (3, 2)


@pytest.mark.slow
def test_render_draws_the_other_vehicles():
    e = parallel_env(num_vehicles=3, render_mode="rgb_array")
    e.reset(seed=0)
    frame = e.render_frame("uav_1")
    assert frame.vehicles is not None and len(frame.vehicles) == 2
    rgb = e.render()
    assert rgb.ndim == 3 and rgb.shape[2] == 3


def test_radar_avoid_multi_command(capsys, tmp_path):
    pytest.importorskip("matplotlib")  # --picture (the render extra)
    from radar_avoid_gym.cli import main

    assert (
        main(
            [
                "multi",
                "--law",
                "nominal",
                "--vehicles",
                "2",
                "--layout",
                "swap",
                "--field",
                "empty",
                "--seeds",
                "1",
                "--picture",
                str(tmp_path / "swap.png"),
            ]
        )
        == 0
    )
    out = capsys.readouterr().out
    row = [line for line in out.splitlines() if line.startswith("| nominal")][0]
    assert row.split("|")[2].strip() == "2" and (tmp_path / "swap.png").stat().st_size > 1000
    with pytest.raises(SystemExit) as e:
        main(["multi", "--vehicles", "0"])
    assert e.value.code == 2
