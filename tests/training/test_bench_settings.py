"""The bench's fair comparison: laws at dt = 0.01 s as cells of their own, their best setting, the
best policy of each field, and the memory-shielded agents."""

from __future__ import annotations

import csv
import json
import math

import pytest

pytest.importorskip("stable_baselines3")

from radar_avoid_gym.training import bench  # noqa: E402
from radar_avoid_gym.training.bench import Case, CellJob, cell_env, mark_best, policy_setting  # noqa: E402


def test_policy_setting_and_cell_env():
    assert policy_setting("law:turn") == ("law:turn", {})
    assert policy_setting("law:turn@dt=0.01") == ("law:turn", {"dt": 0.01})
    for bad in ("law:turn@tau=1", "law:turn@dt=fast", "law:turn@dt"):
        with pytest.raises(ValueError, match="dt"):
            policy_setting(bad)
    case = Case("c", "RadarAvoid2D-v0", {"density": 0.02}, max_steps=200)
    assert cell_env("law:turn", case) == ({"density": 0.02}, 200)
    assert cell_env("law:turn@dt=0.01", case) == ({"density": 0.02, "dt": 0.01}, 1000)  # same flight time
    # the cell key holds the setting's kwargs, so a dt=0.01 cell never reuses a dt=0.05 one
    k1, k2 = CellJob("law:turn", case).key, CellJob("law:turn@dt=0.01", case).key
    assert k1["kwargs"] == {"density": 0.02} and k2["kwargs"]["dt"] == 0.01 and k2["max_steps"] == 1000


def _row(field, policy, success, collision):
    return {
        "field": field,
        "policy": policy,
        "success": success,
        "collision": collision,
        "episodes": 10,
        "vehicle_collision": 0.0,
        "success_lo": 0.0,
        "success_hi": 1.0,
        "timeout": 1 - success - collision,
        "min_clearance_m": 0.1,
        "path_ratio": 1.1,
        "time_to_goal_s": 40.0,
        "cost": 3.0,
        "decision_ms": 0.1,
    }


def test_mark_best_rows_and_marks():
    rows = [
        _row("f", "law:turn", 0.3, 0.0),
        _row("f", "law:turn@dt=0.01", 0.6, 0.1),
        _row("f", "law:safe", 0.6, 0.0),
        _row("f", "agent:a", 0.6, 0.2),
        _row("g", "law:turn", 0.9, 0.0),
        _row("g", "law:turn@dt=0.01", 0.9, 0.0),
        _row("g", "memshield:a", 0.5, 0.0),
    ]
    out = mark_best(rows)
    by = {(r["field"], r["policy"]): r for r in out}
    best_turn = by[("f", "law:turn@best")]
    assert best_turn["success"] == 0.6 and best_turn["setting"] == "dt=0.01" and not best_turn["best"]
    assert by[("f", "law:turn")]["setting"] == "dt=0.05" and by[("f", "agent:a")]["setting"] == ""
    assert ("f", "law:safe@best") not in by  # one setting only: no @best copy
    assert [p for (f, p), r in by.items() if f == "f" and r["best"]] == ["law:safe"]  # success tie: fewer collisions
    assert {p for (f, p), r in by.items() if f == "g" and r["best"]} == {"law:turn", "law:turn@dt=0.01"}
    # idempotent: @best rows are rebuilt, not doubled
    assert len(mark_best(out)) == len(out)
    md = bench.markdown(
        sorted(out, key=lambda r: (r["field"], r["policy"])),
        None,
        "tiny",
        0.0,
        1,
        [Case("f", "RadarAvoid2D-v0", seeds=10)],
    )
    assert "| f | **law:safe** \u2605 | dt=0.05 |" in md and "| f | law:turn@best | dt=0.01 |" in md


@pytest.mark.slow
def test_tiny_bench_reads_the_new_cells(tmp_path):
    res = bench.bench(
        str(tmp_path),
        "tiny",
        seeds=1,
        workers=1,
        only=["law:turn", "memshield:ppo-mix-2d"],
        fields=["forest"],
        verbose=False,
    )
    pols = {r["policy"] for r in res["summary"]}
    assert {"law:turn", "law:turn@dt=0.01", "law:turn@best"} <= pols
    assert any(p.startswith("memshield:") for p in pols)
    with open(tmp_path / "bench.csv") as f:
        table = list(csv.DictReader(f))
    assert {"setting", "best"} <= set(table[0])
    assert sum(r["best"] == "True" for r in table) >= 1
    with open(tmp_path / "episodes.csv") as f:
        eps = {r["policy"]: r for r in csv.DictReader(f)}
    fast, slow = eps["law:turn"], eps["law:turn@dt=0.01"]
    # the dt=0.01 episode ran at that period: same flight time limit, about 5x the steps for the same flight
    assert math.isclose(float(slow["time_s"]), int(slow["steps"]) * 0.01, rel_tol=1e-6)
    assert math.isclose(float(fast["time_s"]), int(fast["steps"]) * 0.05, rel_tol=1e-6)
    data = json.loads((tmp_path / "bench.json").read_text())
    assert any(s["policy"] == "law:turn@best" for s in data["summary"])


def test_targets_per_field():
    rows = mark_best(
        [
            _row("f", "law:safe", 0.3, 0.0),
            _row("f", "law:safe@dt=0.01", 0.5, 0.0),
            _row("f", "agent:a", 0.65, 0.0),
            _row("f", "memshield:a", 0.55, 0.0),
            _row("g", "law:turn", 0.95, 0.0),
            _row("g", "agent:a", 0.95, 0.1),
            _row("h", "law:turn", 0.95, 0.1),
            _row("h", "memshield:a", 0.95, 0.0),
        ]
    )
    t = {x["field"]: x for x in bench.targets(rows)}
    # f: the law's best setting (dt=0.01, 50%) is the reference: +15 points at no more collisions
    assert t["f"]["best_law"] == "law:safe@dt=0.01" and t["f"]["needed_points"] == 10 and t["f"]["met"]
    assert not t["g"]["met"]  # as good, but more collisions
    assert t["h"]["met"] and t["h"]["best_learned"] == "memshield:a"
    # the answer is the most successful policy within the law's collision rate, not the most successful overall
    krows = mark_best(
        [
            _row("k", "law:safe", 0.2, 0.0),
            _row("k", "agent:a", 0.9, 0.05),
            _row("k", "memshield:a", 0.6, 0.0),
            _row("k", "memshield:b", 0.4, 0.0),
        ]
    )
    (tk,) = bench.targets(krows)
    assert tk["met"] and tk["best_learned"] == "memshield:a" and tk["gap_points"] == pytest.approx(40)
    aim = bench.aim_check([dict(r, field=bench.DENSE_FOREST) for r in krows])
    assert aim["met"] and aim["best_learned"] == "memshield:a"
    md = bench.markdown(rows, None, "default", 0.0, 1, [Case("f", "RadarAvoid2D-v0", seeds=10)], bench.Scope())
    assert "**Targets per field**" in md and "| g | law:turn |" in md and "| NO |" in md
    # the tiny suite (not the default one) is never judged against the targets
    md = bench.markdown(rows, None, "tiny", 0.0, 1, [Case("f", "RadarAvoid2D-v0", seeds=10)])
    assert "**Targets per field**" not in md and "No target verdicts" in md
