"""The bench's per-policy verdicts: one policy against the best law on every field, and held-out families."""

from __future__ import annotations

import pytest

from radar_avoid_gym.training.bench import case_families, markdown, targets
from radar_avoid_gym.training.fieldmix import FIELD_MIXES
from radar_avoid_gym.training.generalisation import (
    allround,
    family,
    held_out,
    meets,
    trained_as,
    trained_families,
)
from radar_avoid_gym.training.suites import Case, suite


def _row(field: str, policy: str, success: float, collision: float = 0.0) -> dict:
    return {
        "field": field,
        "policy": policy,
        "success": success,
        "success_lo": max(0.0, success - 0.2),
        "success_hi": min(1.0, success + 0.1),
        "collision": collision,
    }


def _summary() -> list[dict]:
    return [
        # an easy field: the law 100 %; matching it is enough
        _row("forest-0.01", "law:safe", 1.0),
        _row("forest-0.01", "law:safe@dt=0.01", 0.9),
        _row("forest-0.01", "law:safe@best", 1.0),
        _row("forest-0.01", "agent:a", 1.0),
        _row("forest-0.01", "memshield:a", 1.0),
        _row("forest-0.01", "agent:b", 0.94),
        # a hard field: the best law is the 0.01 s setting at 50 %; +10 points needed
        _row("urban", "law:safe", 0.3),
        _row("urban", "law:safe@dt=0.01", 0.5),
        _row("urban", "agent:a", 0.56),
        _row("urban", "memshield:a", 0.62),
        _row("urban", "agent:b", 0.9, collision=0.05),
    ]


def test_meets_needs_ten_points_below_ninety_percent_and_no_more_collisions():
    law = {"success": 0.5, "collision": 0.0}
    assert meets({"success": 0.6, "collision": 0.0}, law) == (True, pytest.approx(0.1))
    assert meets({"success": 0.59, "collision": 0.0}, law)[0] is False
    assert meets({"success": 0.9, "collision": 0.01}, law)[0] is False
    high = {"success": 0.9, "collision": 0.02}
    assert meets({"success": 0.9, "collision": 0.02}, high) == (True, 0.0)
    assert meets({"success": 0.88, "collision": 0.0}, high)[0] is False
    # a policy that never leaves the start collides with nothing, and never answers
    assert meets({"success": 0.0, "collision": 0.0}, {"success": 0.0, "collision": 0.0})[0] is False


def test_allround_judges_each_policy_alone_against_the_best_setting_of_the_best_law():
    rows = {a["policy"]: a for a in allround(_summary())}
    assert set(rows) == {"agent:a", "memshield:a", "agent:b"}  # laws and @best copies are not policies here
    assert rows["memshield:a"]["met"] == 2 and rows["memshield:a"]["missed"] == []
    assert rows["agent:a"]["met"] == 1
    (miss,) = rows["agent:a"]["missed"]
    assert miss["field"] == "urban" and miss["gap_points"] == pytest.approx(6.0) and miss["needed_points"] == 10.0
    # b wins urban by 40 points but collides more than the law; it is also 6 points short on the easy field
    assert rows["agent:b"]["met"] == 0 and {m["field"] for m in rows["agent:b"]["missed"]} == {"forest-0.01", "urban"}
    assert list(rows)[0] == "memshield:a"  # most fields met first


def test_targets_and_allround_agree_on_the_rule():
    """The targets take the best learned row per field; where that row is one policy's, both verdicts agree."""
    summary = _summary()
    by_policy = {a["policy"]: {m["field"] for m in a["missed"]} for a in allround(summary)}
    for t in targets(summary):
        assert t["met"] == (t["field"] not in by_policy[t["best_learned"]])


def test_trained_families_read_the_field_mix_or_the_field():
    assert trained_families({"dim": 2, "env_kwargs": {}}) == {"forest"}
    assert trained_families({"env_id": "RadarAvoid3D-v0", "env_kwargs": {"density": 1.0}}) == {"mixed"}
    assert trained_families({"dim": 2, "env_kwargs": {"field": "wall", "n_gaps": 2}}) == {"wall"}
    every = trained_families({"dim": 2, "env_kwargs": {"field_mix": "allround2d"}})
    assert every == {"forest", "wall", "crossing"}
    assert "urban" not in every  # the family the all-round mix holds out
    assert "village" not in trained_families({"dim": 3, "env_kwargs": {"field_mix": "allround3d"}})
    for name, stages in FIELD_MIXES.items():
        fams = trained_families({"dim": 2, "env_kwargs": {"field_mix": name}})
        assert fams == {s["field"] for st in stages for s in st}
    with pytest.raises(ValueError, match="unknown field_mix 'nowhere'"):
        trained_families({"dim": 2, "env_kwargs": {"field_mix": "nowhere"}})
    for bad in (["field_mix"], "suite2d"):
        with pytest.raises(ValueError, match="env_kwargs must be an object"):
            trained_families({"dim": 2, "env_kwargs": bad})
    with pytest.raises(ValueError, match="unknown field_mix"):
        trained_families({"dim": 2, "env_kwargs": {"field_mix": ["suite2d"]}})
    with pytest.raises(ValueError, match="no dim"):
        trained_families({"env_kwargs": {}})


def test_family_of_the_default_suite_fields():
    fams = case_families(suite("default"))
    assert fams["forest-0.04"] == "forest" and fams["forest-wanderers"] == "forest"
    assert fams["urban"] == "urban" and fams["wall"] == "wall" and fams["crossing-2"] == "crossing"
    assert fams["swap-4"] == "empty" and fams["forest-8-vehicles"] == "forest"
    assert fams["mixed-3D-1"] == "mixed" and fams["village-3D"] == "village"
    assert family({}, 3) == "mixed" and family({"field": "wall"}, 2) == "wall"


def test_held_out_lists_only_the_families_a_policy_never_trained_on():
    summary = _summary()
    fams = {"forest-0.01": "forest", "urban": "urban"}
    rows = held_out(
        summary, fams, {"agent:a": frozenset({"forest", "wall"}), "agent:b": frozenset({"forest", "urban"})}
    )
    assert [(r["policy"], r["field"]) for r in rows] == [("agent:a", "urban"), ("memshield:a", "urban")]
    assert rows[0]["law"] == "law:safe@dt=0.01" and rows[0]["law_success"] == 0.5
    assert [r["met"] for r in rows] == [False, True]
    assert held_out(summary, fams, {}) == []  # unknown training fields: nothing claimed
    # a specialist of one family is left out (everything else would be "held out")
    assert held_out(summary, fams, {"agent:a": frozenset({"forest"})}) == []
    assert len(held_out(summary, fams, {"agent:a": frozenset({"forest"})}, min_families=1)) == 2
    assert trained_as("memshield-run:x") == "run:x" and trained_as("shielded:y") == "agent:y"


def test_the_judged_bench_page_carries_both_tables():
    cases = [
        Case("forest-0.01", "RadarAvoid2D-v0", {"density": 0.01}, "forest-2D", 0.01, 16),
        Case("urban", "RadarAvoid2D-v0", {"field": "urban"}, "", float("nan"), 16),
    ]
    summary = [dict(s, episodes=16, timeout=0.0, vehicle_collision=0.0) for s in _summary()]
    for s in summary:
        for k in ("min_clearance_m", "path_ratio", "time_to_goal_s", "cost", "decision_ms"):
            s[k] = 0.0
    md = markdown(summary, None, "default", 1.0, 1, cases, trained={"agent:a": frozenset({"forest", "wall"})})
    assert "**One policy on every field**" in md and "| memshield:a | 2 of 2 | - |" in md
    assert "**Held-out field families**" in md and "| agent:a | urban (urban) | 56% " in md
