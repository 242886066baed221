"""The reproduction of the paper's simulation section (radar_avoid_gym.figures), CI size."""

from __future__ import annotations

import json

import pytest

pytest.importorskip("matplotlib")
from radar_avoid_gym.figures import CRITERIA, main  # noqa: E402

#: Claims that hold in the quick (CI-sized) run, 3 seeds per claim. The full run (10 seeds,
#: ``main(out, quick=False)``) also confirms fig5_miss, fig6_longer and fig6_reaches.
HOLDS = ("fig5_straight", "fig8_avoided", "fig8_dense", "conclusion_ms")
#: Claims this run does not confirm (see the claims table and the issue-3 notes): on seeds 0
#: and 1 a tree sits on the straight path and the random law creeps into it (the turn stalls
#: on one of them), so the paired fig. 6 comparison has no pair; the turn laws stall against
#: the 80 m wall (fig. 7) whatever the seed, and the random law hits it.
NOT_REPRODUCED = ("fig5_miss", "fig5_reaches", "fig6_longer", "fig6_reaches", "fig7_wall", "fig7_random_oscillates")


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    out = tmp_path_factory.mktemp("figures")
    return main(out, quick=True, workers=2)


def test_files_are_written(report):
    names = [f"fig{i}" for i in range(5, 12)] + ["density_png", "claims_md", "claims_csv", "claims_json", "episodes_csv",
                                                 "density_2d_csv", "density_3d_csv", "density_md", "decision_csv"]
    for name in names:
        path = report.files[name]
        assert path.exists() and path.stat().st_size > 0, name
        if path.suffix == ".png":
            assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    claims = json.loads(report.files["claims_json"].read_text())
    assert {c["key"] for c in claims} == set(HOLDS) | set(NOT_REPRODUCED)
    md = report.files["claims_md"].read_text()
    assert "holds" in md and "fig" in md


def test_every_claim_is_measured_over_several_seeds(report):
    for c in report.claims:
        assert c.measured and c.criterion and c.verdict in ("holds", "does not hold")
        if c.key != "conclusion_ms":
            assert c.seeds >= 3, c.key


@pytest.mark.parametrize("key", HOLDS)
def test_claims_that_hold(report, key):
    claim = next(c for c in report.claims if c.key == key)
    assert claim.holds, f"{claim.claim}: measured {claim.measured}, criterion {claim.criterion}"


def test_density_sweep_covers_every_law(report):
    d2 = {(r["law"], r["density"]) for r in report.density[2]}
    d3 = {(r["law"], r["density"]) for r in report.density[3]}
    assert {law for law, _ in d2} == {"nominal", "random", "turn", "safe"}
    assert {law for law, _ in d3} == {"nominal", "random", "turn", "perpendicular", "climb", "combined"}
    assert len(d2) == 4 * 3 and len(d3) == 6 * 3
    for r in report.density[2] + report.density[3]:
        assert 0.0 <= r["success_rate"] <= 1.0 and r["episodes"] == 3


def test_decision_time_per_law(report):
    assert set(report.decision_ms) >= {"random (2D)", "turn (2D)", "perpendicular (3D)", "safe (2D)"}
    assert all(0.0 < v < CRITERIA["milliseconds"] for v in report.decision_ms.values())
