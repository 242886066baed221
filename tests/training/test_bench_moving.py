"""The bench's fields with moving obstacles and with several vehicles (``suites.moving_cases``)."""

from __future__ import annotations

import csv
import json

import pytest

from radar_avoid_gym.baselines import laws_for
from radar_avoid_gym.evaluation import evaluate
from radar_avoid_gym.multi.evaluate import evaluate_vehicles
from radar_avoid_gym.training import bench
from radar_avoid_gym.training.agents import agent_info, list_agents
from radar_avoid_gym.training.suites import CROSSING_SPEEDS, heldout_eval, suite

NEW = {"crossing-0.5", "crossing-2", "forest-wanderers", "swap-4", "forest-8-vehicles"}


def test_the_default_suite_holds_the_moving_and_multi_vehicle_fields_in_2d_and_3d():
    cases = {c.label: c for c in suite("default")}
    for tag, dim in (("", 2), ("-3D", 3)):
        got = {label: cases[label + tag] for label in NEW}
        assert all(c.dim == dim for c in got.values())
        for v in CROSSING_SPEEDS:
            c = got[f"crossing-{v:g}"]
            assert c.kwargs == {"field": "crossing", "speed": [v, v]} and c.vehicles == 1
        assert got["forest-wanderers"].kwargs["moving"] > 0 and got["forest-wanderers"].vehicles == 1
        assert (got["swap-4"].vehicles, got["swap-4"].layout) == (4, "swap")
        assert (got["forest-8-vehicles"].vehicles, got["forest-8-vehicles"].layout) == (8, "lanes")
        assert got["forest-8-vehicles"].kwargs.get("density", 0) > 0
    assert sorted(CROSSING_SPEEDS) == [0.5, 2.0]


def test_every_law_and_every_shipped_agent_flies_every_new_field():
    cases, jobs = bench.plan("default")
    for c in cases:
        if c.label.split("-3D")[0] not in NEW:
            continue
        pols = {j.policy for j in jobs if j.case.label == c.label}
        laws = {f"law:{n}{s}" for n in laws_for(c.dim) for s in ("", *(f"@dt={dt:g}" for dt in bench.LAW_DT))}
        assert laws <= pols, c.label  # at both control periods
        agents = {f"agent:{a}" for a in list_agents() if int(agent_info(a)["dim"]) == c.dim}
        assert agents and agents <= pols, c.label


def test_heldout_evaluation_covers_the_single_vehicle_fields_only():
    rows = heldout_eval("nominal", "RadarAvoid2D-v0", "default", fields=["swap-4", "crossing-2"], episodes=1)
    assert [r["field"] for r in rows] == ["crossing-2"]


def test_one_row_per_vehicle_and_a_head_on_contact_is_a_vehicle_collision():
    # two vehicles swapping ends fly head-on; the nominal law does not avoid, so they meet
    rows = evaluate_vehicles(
        "nominal",
        [5, 6],
        {"dim": 2, "num_vehicles": 2, "layout": "swap", "field": "empty"},
        env_id="RadarAvoid2D-v0",
        label="head-on",
    )
    assert [(r.seed, r.vehicle) for r in rows] == [(5, 0), (5, 1), (6, 0), (6, 1)]
    assert all(r.collision and r.vehicle_collision and not r.success and r.min_clearance == 0.0 for r in rows)
    assert all(r.env_id == "RadarAvoid2D-v0" and r.label == "head-on" for r in rows)
    # the two of one episode met at the same step (the contact ends both)
    assert rows[0].steps == rows[1].steps and rows[2].steps == rows[3].steps
    # a single-vehicle episode is vehicle 0, and an obstacle is not a vehicle
    single = evaluate("nominal", "RadarAvoid2D-v0", {"density": 0.06}, seeds=[0, 1, 2, 3])
    assert all(r.vehicle == 0 and not r.vehicle_collision for r in single)
    assert any(r.collision for r in single)


def test_the_law_that_avoids_keeps_the_four_vehicle_swap_apart():
    rows = evaluate_vehicles("safe", [0, 1], {"dim": 2, "num_vehicles": 4, "layout": "swap", "field": "empty"})
    assert len(rows) == 8 and not any(r.vehicle_collision for r in rows)
    nominal = evaluate_vehicles("nominal", [0, 1], {"dim": 2, "num_vehicles": 4, "layout": "swap", "field": "empty"})
    assert all(r.vehicle_collision for r in nominal)  # all four meet at the centre


@pytest.mark.slow
def test_a_bench_of_the_multi_vehicle_swap_reports_vehicle_collisions_apart_and_resumes(tmp_path):
    args = dict(
        kind="default",
        seeds=2,
        workers=1,
        include_agents=False,
        only=["law:nominal", "law:safe"],
        fields=["swap-4"],
        verbose=False,
    )
    out = tmp_path / "b"
    res = bench.bench(str(out), **args)
    assert res["cells_done"] == res["cells_total"] == 6  # (nominal, safe in 2D; nominal in 3D) x 2 periods
    summary = {(s["field"], s["policy"]): s for s in bench.read_results(out)["summary"]}
    nominal = summary[("swap-4", "law:nominal")]
    assert nominal["episodes"] == 8 and nominal["vehicle_collision"] == nominal["collision"] == 1.0
    assert summary[("swap-4", "law:safe")]["vehicle_collision"] == 0.0
    with open(out / "episodes.csv", newline="") as f:
        eps = [r for r in csv.DictReader(f) if r["field"] == "swap-4" and r["policy"] == "law:safe"]
    assert sorted((int(r["seed"]), int(r["vehicle"])) for r in eps) == [
        (s, k) for s in (2_000_000, 2_000_001) for k in range(4)
    ]
    assert "of which vehicle" in (out / "bench.md").read_text()
    # a shipped agent flies every vehicle of the field too (one batched call)
    agent = next(a for a in list_agents() if int(agent_info(a)["dim"]) == 2)
    cells_agent = bench.bench(
        str(tmp_path / "a"),
        kind="default",
        seeds=1,
        workers=1,
        include_laws=False,
        only=[f"agent:{agent}"],
        fields=["swap-4"],
        verbose=False,
    )
    row = next(s for s in cells_agent["summary"] if s["policy"] == f"agent:{agent}" and s["field"] == "swap-4")
    assert row["episodes"] == 4
    # a rerun reads every finished cell back (one row per vehicle and seed) instead of flying it again
    cells = sorted((out / bench.CELLS_DIR).glob("*.json"))
    before = {p: p.stat().st_mtime_ns for p in cells}
    bench.bench(str(out), **args)
    assert {p: p.stat().st_mtime_ns for p in cells} == before
    # a cell that lost a vehicle's row is broken: it runs again
    doc = json.loads(cells[0].read_text())
    doc["rows"] = doc["rows"][:-1]
    cells[0].write_text(json.dumps(doc))
    job = next(
        j
        for j in bench.plan(**{k: v for k, v in args.items() if k not in ("workers", "verbose")})[1]
        if bench.cell_path(out, j) == cells[0]
    )
    with pytest.raises(ValueError, match="of 4 vehicles each"):
        bench.read_cell(cells[0], job)


@pytest.mark.slow
@pytest.mark.parametrize("label", sorted(NEW | {f"{n}-3D" for n in NEW}))
def test_a_tiny_training_run_on_each_new_field(tmp_path, label):
    from radar_avoid_gym.training import train
    from radar_avoid_gym.training.spec import RunSpec

    case = next(c for c in suite("default") if c.label == label)
    env_kwargs = {**case.kwargs, "max_episode_steps": 40}
    multi = {}
    if case.vehicles > 1:
        env_kwargs["layout"] = case.layout
        multi = {"vehicles": case.vehicles}
    steps = max(256, 32 * 2 * case.vehicles)  # one rollout: n_steps x 2 fields x the vehicles of each
    spec = RunSpec(
        algo="ppo",
        env_id=case.env_id,
        backend="sb3",
        env_kwargs=env_kwargs,
        timesteps=steps,
        seed=0,
        n_envs=2,
        eval_freq=steps,
        eval_episodes=1,
        curriculum=False,
        hyperparams={"n_steps": 32, "batch_size": 64, "n_epochs": 1, "policy_kwargs": "dict(net_arch=[8])"},
        **multi,
    )
    meta = train.run(
        spec, out=str(tmp_path / "run"), progress_bar=False, tensorboard=False, verbose=0, log=lambda *a, **k: None
    )
    assert meta["timesteps"] >= steps and meta["eval"]["timesteps"]
    assert meta.get("vehicles", 1) == case.vehicles
