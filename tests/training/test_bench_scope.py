"""The bench speaks to the user: target verdicts only for the default suite, a target rule that never
names a 0 %-success policy, geometric notes on fields that defeat a law, and one meaning of --resume."""

from __future__ import annotations

import json
import math

import pytest

pytest.importorskip("stable_baselines3")

from radar_avoid_gym.training import bench  # noqa: E402
from radar_avoid_gym.training.bench import Case, Scope  # noqa: E402
from radar_avoid_gym.stats import fmt_cell, wilson  # noqa: E402


def row(field, policy, k, n, collisions):
    lo, hi = wilson(k, n)
    return {
        "field": field,
        "env": "RadarAvoid2D-v0",
        "density": math.nan,
        "policy": policy,
        "episodes": n,
        "success": k / n,
        "success_lo": lo,
        "success_hi": hi,
        "collision": collisions / n,
        "vehicle_collision": 0.0,
        "timeout": (n - k - collisions) / n,
        "min_clearance_m": 0.1,
        "mean_min_clearance_m": 0.5,
        "path_ratio": 1.1,
        "time_to_goal_s": 40.0,
        "cost": 3.0,
        "decision_ms": 0.1,
    }


def dense_rows():
    """forest-dense as measured: the best law at 16 %, an agent at 75 % with 12 % collisions, a 0 % run that never collides."""
    return bench.mark_best(
        [
            row("forest-dense", "law:safe", 5, 32, 0),
            row("forest-dense", "agent:ppo-mix-2d", 24, 32, 4),
            row("forest-dense", "memshield-run:tiny", 0, 32, 0),
        ]
    )


def test_a_zero_success_policy_never_answers_the_target():
    (t,) = bench.targets(dense_rows())
    assert t["best_learned"] == "agent:ppo-mix-2d"  # not memshield-run:tiny, which "wins" on collisions alone
    assert not t["met"]  # 12% collisions against the law's 0%
    aim = bench.aim_check(dense_rows())
    assert aim["best_learned"] == "agent:ppo-mix-2d" and not aim["met"]


def test_the_safe_successful_policy_answers_before_a_more_successful_colliding_one():
    rows = bench.mark_best(dense_rows() + [row("forest-dense", "memshield:ppo-mix-2d", 21, 32, 0)])
    (t,) = bench.targets(rows)
    assert t["best_learned"] == "memshield:ppo-mix-2d" and t["met"]
    assert t["gap_points"] == pytest.approx(100 * (21 - 5) / 32)


def test_no_learned_success_at_all_names_no_policy():
    rows = bench.mark_best([row("f", "law:safe", 3, 16, 0), row("f", "agent:a", 0, 16, 2), row("f", "run:b", 0, 16, 0)])
    (t,) = bench.targets(rows)
    assert t["best_learned"] == "-" and t["learned_success"] == 0.0 and not t["met"]
    assert t["learned_collision"] == 0.0 and 0.0 < t["learned_hi"] <= 1.0
    assert "0 %" not in bench.TARGET_RULE and "never the answer" in bench.TARGET_RULE


def test_only_the_default_suite_as_it_is_is_judged():
    assert Scope().judged and Scope().title(11) == "default suite"
    assert Scope(runs_ok := "default").judged  # (--run folders may be added: the scope ignores them)
    for narrowed in (
        Scope(fields=("forest",)),
        Scope(seeds=4),
        Scope(only=("law:",)),
        Scope(laws=False),
        Scope(agents=False),
        Scope("tiny"),
        Scope("full"),
    ):
        assert not narrowed.judged, narrowed
    for custom in (Scope(fields=("forest",)), Scope(seeds=4), Scope("tiny")):
        assert "default suite" != custom.title(3) and not custom.title(3).startswith("default suite"), custom
    assert "narrowed to 5 field(s) by --fields forest" in Scope(fields=("forest",)).title(5)
    assert runs_ok == "default"


def test_a_narrowed_suite_prints_no_verdicts_and_is_not_the_default_suite(tmp_path):
    cases = [Case("forest-dense", "RadarAvoid2D-v0", {"density": 0.08}, "forest-2D", 0.08, 32)]
    cells = [
        {
            "key": {"field": s["field"], "policy": s["policy"]},
            "rows": [
                {
                    "field": s["field"],
                    "policy": s["policy"],
                    "success": i < round(s["success"] * 32),
                    "collision": False,
                    "timeout": i >= round(s["success"] * 32),
                    "seed": 2_000_000 + i,
                    "env_id": "RadarAvoid2D-v0",
                    "steps": 10,
                    "time_s": 1.0,
                    "path_length": 10.0,
                    "path_ratio": 1.0,
                    "time_to_goal": 1.0,
                    "min_clearance": 1.0,
                    "sum_cost": 0.0,
                    "sum_reward": 0.0,
                    "decision_ms": 0.1,
                    "label": "",
                    "episode": i,
                }
                for i in range(32)
            ],
            "wall_s": 1.0,
        }
        for s in dense_rows()
        if not s["policy"].endswith("@best")
    ]
    narrowed = Scope(fields=("forest-dense",))
    res = bench._write_results(tmp_path, "default", cases, cells, len(cells), 1.0, 1, scope=narrowed)
    md = (tmp_path / "bench.md").read_text()
    assert "(default suite)" not in md and "narrowed to 1 field(s) by --fields forest-dense" in md
    assert "Targets per field" not in md and "aim" not in md.lower().replace("no target verdicts", "")
    assert "No target verdicts" in md and res["aim"] is None
    data = bench.read_results(tmp_path)
    assert data["targets"] == [] and data["aim"] is None
    assert json.loads((tmp_path / "bench.json").read_text())["scope"]["judged"] is False
    bench._write_results(tmp_path, "default", cases, cells, len(cells), 1.0, 1, scope=Scope())
    md = (tmp_path / "bench.md").read_text()
    # (these cells hold no collisions: the agent's 75% answers, the 0% run never does)
    assert "(default suite)" in md and "Targets per field" in md and "`agent:ppo-mix-2d` 75% success" in md
    target_table = md.split("Targets per field")[1].split("**One policy on every field**")[0]
    assert "-> aim MET" in md and "memshield-run:tiny |" not in target_table
    # the per-policy table judges every policy, the 0% run too
    assert "| memshield-run:tiny | 0 of 1 | forest-dense -" in md
    assert bench.TARGET_RULE in md


def test_the_ground_in_the_cone_is_a_computed_reason():
    tiny3d = next(c for c in bench.suite("tiny") if c.dim == 3)  # 5 m altitude, level flight
    (note,) = bench.geometry_notes(tiny3d)
    reach = 5.0 / math.sin(math.radians(20.0))
    assert f"{reach:.1f} m ahead" in note and "15 m range" in note and "at 5 m altitude" in note
    high = Case("high", "RadarAvoid3D-v0", {"field": "empty", "start": [0.0, 0.0, 6.0], "goal": [10.0, 0.0, 6.0]})
    assert bench.geometry_notes(high) == []  # 6 / sin 20 deg = 17.5 m > 15 m: the cone clears the ground
    narrow = Case(
        "narrow",
        "RadarAvoid3D-v0",
        {"field": "empty", "start": [0.0, 0.0, 5.0], "goal": [10.0, 0.0, 5.0], "radar_fov_deg": 30.0},
    )
    assert bench.geometry_notes(narrow) == []  # 5 / sin 15 deg = 19.3 m: the lower edge meets the ground past 15 m
    assert bench.geometry_notes(next(c for c in bench.suite("tiny") if c.dim == 2)) == []
    summary = bench.mark_best(
        [
            dict(row("empty-3D-tiny", "law:perpendicular", 0, 2, 0), env="RadarAvoid3D-v0"),
            dict(row("empty-3D-tiny", "law:turn", 2, 2, 0), env="RadarAvoid3D-v0"),
        ]
    )
    (line,) = bench.field_notes(summary, [tiny3d])
    assert line.startswith("- empty-3D-tiny: law:perpendicular fails (0% success); the ground is inside the radar cone")
    assert "law:turn" not in line
    md = bench.markdown(summary, None, "tiny", 1.0, 1, [tiny3d], Scope("tiny"))
    assert "Fields that defeat a law, and why" in md and line in md


def test_resume_refuses_another_bench_and_a_folder_without_one(tmp_path):
    s = bench.run_settings(Scope("tiny", seeds=1, laws=True, agents=False), {})
    with pytest.raises(ValueError, match="nothing to resume"):
        bench.check_resume(tmp_path, s)
    (tmp_path / bench.RUN_RECORD).write_text(json.dumps({"format": bench.RUN_FORMAT, "settings": s}))
    bench.check_resume(tmp_path, s)  # the same bench: fine
    other = bench.run_settings(Scope("tiny", seeds=2, laws=True, agents=False), {})
    with pytest.raises(ValueError, match="other settings.*seeds: 1 there, 2 now"):
        bench.check_resume(tmp_path, other)
    with pytest.raises(ValueError, match="--resume and --fresh"):
        bench.bench(str(tmp_path), "tiny", 1, 1, include_agents=False, resume=True, fresh=True, verbose=False)


def test_fmt_cell_is_the_one_formatter():
    assert fmt_cell(None) == fmt_cell(math.nan) == fmt_cell(math.nan, True) == "-"
    assert fmt_cell(0.254, True) == "25%" and fmt_cell(1.23456, nd=2) == "1.23" and fmt_cell(12.0, nd=0) == "12"
    assert fmt_cell(0.000123456) == "0.0001235" and fmt_cell(7) == "7" and fmt_cell("x") == "x"


def _row(field: str, policy: str, ok: int, hit: int, n: int = 16) -> dict:
    lo, hi = wilson(ok, n)
    return {
        "field": field,
        "policy": policy,
        "episodes": n,
        "success": ok / n,
        "success_lo": lo,
        "success_hi": hi,
        "collision": hit / n,
    }


def test_the_memory_shield_tables_sum_each_agent_and_list_each_field():
    summary = [
        _row("forest-0.01", "agent:a", 16, 0),
        _row("forest-0.01", "memshield:a", 15, 0),
        _row("forest-dense", "agent:a", 10, 4, n=32),
        _row("forest-dense", "memshield:a", 9, 0, n=32),
        _row("forest-dense", "agent:b", 2, 1, n=32),
        _row("forest-dense", "shielded:b", 3, 0, n=32),
        _row("forest-dense", "law:safe", 5, 0, n=32),
    ]
    lines = bench.shield_tables(summary)
    assert "| a | 48 | 26 (54%) | 4 (8%) | 24 (50%) | 0 (0%) |" in lines
    assert "| b | 32 | 2 (6%) | 1 (3%) | - | - |" in lines
    lo, hi = wilson(3, 32)
    assert (
        f"| forest-dense | 32 | b | 6% [{100 * wilson(2, 32)[0]:.0f}, {100 * wilson(2, 32)[1]:.0f}], 1 coll. | "
        f"9% [{100 * lo:.0f}, {100 * hi:.0f}], 0 coll. | - |" in lines
    )
    assert not any("law:safe" in x or "| safe |" in x for x in lines)
    assert bench.shield_tables([_row("wall", "law:basic", 0, 0)]) == []
