"""The sensor study: determinism, the resumable cache, the multi-bin reading of the laws, validation, outputs."""

from __future__ import annotations

import json

import gymnasium as gym
import numpy as np
import pytest

import radar_avoid_gym  # noqa: F401
from radar_avoid_gym.baselines import laws_for, make_policy
from radar_avoid_gym.evaluation import evaluate
from radar_avoid_gym.sensorstudy import PAPER_SENSOR, Sensor, StudyPlan, make_plan, quick_plan, run_study
from radar_avoid_gym.sensorstudy.report import BEGIN, END, markdown, replace_section
from radar_avoid_gym.sensorstudy.runner import run_cell


def tiny_plan(**over) -> StudyPlan:
    """Three cells of the random law (it draws from its generator): paper sensor, 2 bins by bearing, by min range."""
    kw = dict(
        fovs=(40.0,),
        bins=(1, 2),
        ranges=(15.0,),
        joint=(),
        min_range=(Sensor(15.0, 40.0, 2),),
        forest_densities=(0.04,),
        mixed_densities=(),
        laws_2d=("random",),
        laws_3d=(),
        agents=(),
        episodes=3,
        max_steps=150,
    )
    kw.update(over)
    return StudyPlan(**kw)


def rows_of(res):
    return [(r.cell.policy, r.cell.sensor.key, r.cell.density, r.rows) for r in res.cells]


# ---------------------------------------------------------------------------- determinism and cache
def test_study_is_deterministic_under_its_seed():
    a, b = run_study(tiny_plan()), run_study(tiny_plan())
    assert len(a.cells) == 3 and rows_of(a) == rows_of(b)
    assert a.computed == 3 and a.reused == 0
    c = run_study(tiny_plan(seed=4_000_000))
    assert [r["seed"] for r in c.cells[0].rows] == [4_000_000, 4_000_001, 4_000_002]
    # other seeds, other forests: the least clearances differ
    assert [r["min_clearance"] for r in c.cells[0].rows] != [r["min_clearance"] for r in a.cells[0].rows]


def test_cache_resumes_without_recomputing(tmp_path):
    cache = tmp_path / "cells"
    first = run_study(tiny_plan(), cache)
    assert first.computed == 3 and len(list(cache.glob("*.json"))) == 3

    def refuse(cell, plan):
        raise AssertionError(f"recomputed {cell}")

    again = run_study(tiny_plan(), cache, runner=refuse)
    assert again.computed == 0 and again.reused == 3
    assert rows_of(again) == rows_of(first)

    # a torn file and a file of another cell are computed again, the rest are reused
    files = sorted(cache.glob("*.json"))
    files[0].write_text(files[0].read_text()[:40])
    data = json.loads(files[1].read_text())
    data["key"]["seeds"] = [1, 3]
    files[1].write_text(json.dumps(data))
    calls = []

    def counting(cell, plan):
        calls.append(cell)
        return run_cell(cell, plan)

    third = run_study(tiny_plan(), cache, runner=counting)
    assert len(calls) == 2 and third.computed == 2 and third.reused == 1
    assert rows_of(third) == rows_of(first)
    # a larger study reuses the finished cells and computes only the new ones
    calls.clear()
    bigger = run_study(tiny_plan(fovs=(40.0, 90.0)), cache, runner=counting)
    assert [c.sensor.key for c in calls] == ["r15-f90-b1"] and bigger.reused == 3


# ---------------------------------------------------------------------------- the multi-bin reading
def _observations(env, n, rng):
    """Observations of a few steps of random flight in the env's forest (obstacles in sight)."""
    obs, _ = env.reset(seed=int(rng.integers(1000)))
    out = [obs]
    for _ in range(n - 1):
        obs, _, term, trunc, _ = env.step(env.action_space.sample())
        out.append(obs)
        if term or trunc:
            obs, _ = env.reset(seed=int(rng.integers(1000)))
    return np.array(out)


@pytest.mark.parametrize("dim", [2, 3])
def test_readings_equal_the_one_bin_law_when_bins_is_one(dim):
    env_id = f"RadarAvoid{dim}D-v0"
    env = gym.make(env_id, field="forest", density=0.08)
    env.action_space.seed(0)
    obs = _observations(env, 60, np.random.default_rng(0))
    assert (obs[:, 0] < 1.0).any()  # some detections
    for law in laws_for(dim, include_variants=True):
        for reading in ("bearing", "min_range"):
            paper = make_policy(law, env, seed=3)
            other = make_policy(law, env, seed=3, bin_reading=reading)
            st_a = st_b = None
            for o in obs:  # one step at a time, the recurrent state carried
                a, st_a = paper.predict(o, st_a)
                b, st_b = other.predict(o, st_b)
                np.testing.assert_array_equal(a, b, err_msg=f"{law} {reading}")


def test_min_range_reading_is_the_one_bin_radar_and_bearing_differs():
    env1 = gym.make("RadarAvoid2D-v0", radar_fov_deg=90.0)
    env4 = gym.make("RadarAvoid2D-v0", radar_fov_deg=90.0, radar_bins=4)
    one, mn, br = (
        make_policy("turn", env1),
        make_policy("turn", env4, bin_reading="min_range"),
        make_policy("turn", env4),
    )
    lay1, lay4 = one.layout, mn.layout
    # an obstacle 3 m away in the leftmost bin, none elsewhere; flying along +x toward a goal 50 m on +x
    state = dict(
        axis=np.array([[1.0, 0.0]]),
        velocity=np.array([[2.0, 0.0]]),
        position=np.zeros((1, 2)),
        goal=np.array([[50.0, 0.0]]),
    )
    o4 = lay4.build(np.array([[15.0, 15.0, 15.0, 3.0]]), **state)[0]
    o1 = lay1.build(np.array([[3.0]]), **state)[0]
    np.testing.assert_array_equal(mn.predict(o4)[0], one.predict(o1)[0])
    assert not np.allclose(br.predict(o4)[0], one.predict(o1)[0])  # the bearing is used
    # and in flight: k bins read as min range fly the one-bin radar's episodes (2D: exactly)
    kw = {"density": 0.04, "radar_fov_deg": 90.0}
    a = evaluate("turn", "RadarAvoid2D-v0", kw, seeds=[5, 6], num_envs=2, max_episode_steps=400)
    b = evaluate(
        "turn",
        "RadarAvoid2D-v0",
        {**kw, "radar_bins": 4},
        seeds=[5, 6],
        num_envs=2,
        max_episode_steps=400,
        law_params={"bin_reading": "min_range"},
    )
    assert [(r.steps, r.path_length, r.min_clearance) for r in a] == [
        (r.steps, r.path_length, r.min_clearance) for r in b
    ]


# ---------------------------------------------------------------------------- validation
@pytest.mark.parametrize(
    "over, name",
    [
        ({"episodes": 0}, "episodes"),
        ({"episodes": 2.5}, "episodes"),
        ({"seed": -1}, "seed"),
        ({"fovs": (200.0,)}, "fovs"),
        ({"fovs": ()}, "fovs"),
        ({"bins": (0,)}, "bins"),
        ({"ranges": (float("nan"),)}, "ranges"),
        ({"forest_densities": (0.5,)}, "forest_densities"),
        ({"mixed_densities": (-1.0,)}, "mixed_densities"),
        ({"laws_2d": ("climb",)}, "laws_2d"),
        ({"laws_3d": ("safe",)}, "laws_3d"),
        ({"max_steps": 0}, "max_steps"),
        ({"min_range": (Sensor(15.0, 40.0, 1),)}, "min_range"),
        ({"agents": (3,)}, "agents"),
        ({"forest_densities": (), "mixed_densities": ()}, "forest_densities"),
    ],
)
def test_bad_study_parameter_raises_naming_it(over, name):
    with pytest.raises(ValueError, match=name):
        tiny_plan(**over)


@pytest.mark.parametrize(
    "kw, name",
    [
        ({"range_m": 0.0}, "radar range"),
        ({"fov_deg": 180.0}, "radar fov"),
        ({"bins": 65}, "radar bins"),
        ({"reading": "sideways", "bins": 2}, "reading"),
        ({"reading": "min_range"}, "reading"),
    ],
)
def test_bad_sensor_raises_naming_it(kw, name):
    with pytest.raises(ValueError, match=name):
        Sensor(**kw)


def test_bad_size_reading_and_agent_raise_naming_them():
    with pytest.raises(ValueError, match="size"):
        make_plan("huge")
    env = gym.make("RadarAvoid2D-v0")
    with pytest.raises(ValueError, match="bin_reading"):
        make_policy("turn", env, bin_reading="nearest")
    with pytest.raises(ValueError, match="agents"):
        run_study(tiny_plan(agents=("no-such-agent",)))
    from radar_avoid_gym.sensorstudy.cli import main

    with pytest.raises(SystemExit) as e:
        main(["--episodes", "0"])
    assert e.value.code == 2


# ---------------------------------------------------------------------------- plan, report, plots
def test_plans_vary_one_parameter_at_a_time_around_the_paper_sensor():
    full = make_plan("full")
    assert full.base == PAPER_SENSOR == Sensor(15.0, 40.0, 1)
    for p in ("fov", "bins", "range"):
        sweep = full.sweep(p)
        assert PAPER_SENSOR in sweep
        assert all(len(s.changes(PAPER_SENSOR)) <= 1 for s in sweep)
    assert [s.fov_deg for s in full.sweep("fov")] == [20.0, 40.0, 60.0, 90.0, 120.0]
    assert [s.bins for s in full.sweep("bins")] == [1, 2, 4, 8]
    assert [s.range_m for s in full.sweep("range")] == [5.0, 10.0, 15.0, 20.0, 30.0]
    assert len(set(full.sensors())) == len(full.sensors())
    q = quick_plan()
    assert len(q.law_cells()) < len(full.law_cells()) / 10


def test_report_and_plots(tmp_path):
    pytest.importorskip("matplotlib")
    from radar_avoid_gym.sensorstudy.cli import write_outputs

    plan = tiny_plan(mixed_densities=(1.0,), laws_3d=("climb",), max_steps=60, episodes=2)
    res = run_study(plan)
    docs = tmp_path / "docs" / "study.md"
    docs.parent.mkdir()
    docs.write_text(f"# Title\n\nhand text\n\n{BEGIN}\nold\n{END}\n\nafter\n")
    files = write_outputs(res, tmp_path / "out", docs)
    text = docs.read_text()
    assert text.startswith("# Title\n\nhand text\n\n" + BEGIN) and text.endswith(END + "\n\nafter\n")
    assert "old" not in text and "forest-2D" in text and "mixed-3D" in text
    assert "2 bins, min range" in text and "2 bins, bearing" in text
    for name in ("sensors_forest.png", "sensors_sweeps_forest.png", "sensors_mixed.png", "sensors_sweeps_mixed.png"):
        assert files[name].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert f"(pictures/{name})" in text
    assert (tmp_path / "out" / "cells.csv").read_text().count("\n") == 1 + len(res.cells)
    section = markdown(res)
    assert section.startswith(BEGIN) and section.rstrip().endswith(END)
    with pytest.raises(ValueError, match="marker"):
        replace_section("no markers here", section)


def test_docs_page_has_one_generated_section():
    from pathlib import Path

    text = (Path(__file__).resolve().parents[1] / "docs" / "sensors.md").read_text()
    assert text.count(BEGIN) == 1 and text.count(END) == 1 and text.index(BEGIN) < text.index(END)
