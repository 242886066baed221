"""The reproduction of the paper's simulation section (radar_avoid_gym.figures), CI size."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

pytestmark = pytest.mark.slow  # one module fixture runs the whole CI-size reproduction
pytest.importorskip("matplotlib")
from radar_avoid_gym import figures  # noqa: E402
from radar_avoid_gym.evaluation import EpisodeResult  # noqa: E402
from radar_avoid_gym.figures import CRITERIA, bootstrap_median, main, rest_angle_deg, rest_extent, wilson  # noqa: E402
from radar_avoid_gym.figures.runner import DOCS_BEGIN, DOCS_END, replace_docs_section, write_docs  # noqa: E402

#: Claims that hold in the faithful settings (the presets), checked at CI size (3 seeds each).
HOLDS = ("fig5_straight", "fig5_miss", "fig5_reaches", "fig6_longer", "fig6_reaches", "fig8_avoided")
#: Every claim of the table (some do not hold in faithful settings; the table gives the reason).
ALL_CLAIMS = HOLDS + ("fig7_wall", "fig7_random_oscillates", "fig8_dense", "conclusion_ms")


#: a documentation page with the markers, as docs/paper.md's section 7 has them
DOCS_PAGE = f"# Page\n\nIntro.\n\n{DOCS_BEGIN}\n\nhand-copied tables\n\n{DOCS_END}\n\nReading. Kept.\n"


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    out = tmp_path_factory.mktemp("figures")
    docs = out / "page.md"
    docs.write_text(DOCS_PAGE)
    return main(out, quick=True, workers=2, docs=docs)


def test_docs_section_is_written_from_the_run(report):
    text = report.files["docs"].read_text()
    head, rest = text.split(DOCS_BEGIN + "\n")
    section, tail = rest.split(DOCS_END)
    assert head == "# Page\n\nIntro.\n\n" and tail == "\n\nReading. Kept.\n"
    assert "hand-copied" not in section
    assert (
        section.strip()
        .splitlines()[0]
        .startswith("Tables of the last `radar-avoid figures --docs` run: quick run (3 seeds)")
    )
    assert section.strip() == report.docs_markdown.strip()
    # the same Markdown as the files of the out folder
    claims_md = report.files["claims_md"].read_text()
    assert claims_md.split("\n\n", 2)[2].strip() in section  # the table under claims.md's title and intro
    assert claims_md.split("\n\n", 2)[1] in section  # its intro line
    for name in ("wall_map_md", "control_rate_md", "density_md"):
        assert report.files[name].read_text().strip() in section, name
    assert section.index("### Claims") < section.index("### Wall map") < section.index("### Control rate")


def test_docs_without_markers_is_refused_before_the_run(tmp_path):
    page = tmp_path / "page.md"
    page.write_text("# Page\n\nno markers\n")
    with pytest.raises(ValueError) as e:
        main(tmp_path / "out", quick=True, workers=1, docs=page)
    assert str(page) in str(e.value) and DOCS_BEGIN in str(e.value) and DOCS_END in str(e.value)
    assert page.read_text() == "# Page\n\nno markers\n"
    assert not (tmp_path / "out").exists()  # refused before anything ran or was written
    with pytest.raises(ValueError, match="page.md"):
        write_docs(page, "tables")


@pytest.mark.parametrize(
    "text",
    [
        f"{DOCS_END}\n{DOCS_BEGIN}\n",  # the end first
        f"{DOCS_BEGIN}\n{DOCS_BEGIN}\n{DOCS_END}\n",  # two begins
        f"{DOCS_BEGIN}\nno end\n",
    ],
)
def test_docs_markers_must_be_one_pair_in_order(text):
    with pytest.raises(ValueError, match="figures:begin"):
        replace_docs_section(text, "tables", "page.md")


def test_docs_section_replacement_keeps_the_page_and_repeats(tmp_path):
    page = tmp_path / "page.md"
    page.write_text(DOCS_PAGE)
    write_docs(page, "first\n")
    once = page.read_text()
    assert once == f"# Page\n\nIntro.\n\n{DOCS_BEGIN}\n\nfirst\n\n{DOCS_END}\n\nReading. Kept.\n"
    write_docs(page, "second")
    write_docs(page, "first")
    assert page.read_text() == once  # a rerun gives the same page
    assert [p.name for p in tmp_path.iterdir()] == ["page.md"]  # no temporary file left


def test_cli_passes_docs(monkeypatch, tmp_path):
    from radar_avoid_gym import cli

    seen = {}

    def fake_main(out, **kwargs):
        seen.update(kwargs, out=out)
        raise SystemExit(0)

    monkeypatch.setattr(figures, "main", fake_main)
    with pytest.raises(SystemExit):
        cli.main(["figures", "--quick", "--out", str(tmp_path), "--docs", "docs/paper.md"])
    assert seen["docs"] == "docs/paper.md" and seen["quick"]


def test_files_are_written(report):
    names = [f"fig{i}" for i in range(5, 12)] + [
        "density_png",
        "control_rate_png",
        "wall_map_png",
        "claims_md",
        "claims_csv",
        "claims_json",
        "episodes_csv",
        "density_md",
        "control_rate_md",
        "wall_map_md",
        "density_csv",
        "control_rate_csv",
        "wall_map_csv",
        "decision_csv",
    ]
    for name in names:
        path = report.files[name]
        assert path.exists() and path.stat().st_size > 0, name
        if path.suffix == ".png":
            assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    claims = json.loads(report.files["claims_json"].read_text())
    assert {c["key"] for c in claims} == set(ALL_CLAIMS)
    md = report.files["claims_md"].read_text()
    assert "95 % interval" in md and "reason" in md


def test_every_claim_is_measured_over_several_seeds_with_a_criterion(report):
    for c in report.claims:
        assert c.measured and c.criterion and c.verdict in ("holds", "does not hold")
        if c.key != "conclusion_ms":
            assert c.seeds >= 3, c.key
            assert c.interval and c.interval != "-", c.key
        if not c.holds:  # a claim that does not hold says why, with a number
            assert c.reason and any(ch.isdigit() for ch in c.reason), c.key


@pytest.mark.parametrize("key", HOLDS)
def test_claims_that_hold_in_faithful_settings(report, key):
    claim = next(c for c in report.claims if c.key == key)
    assert claim.holds, f"{claim.claim}: measured {claim.measured}, criterion {claim.criterion}"


def test_the_figure_scenarios_run_the_presets(report):
    rows = [r for r in report.rows if r.label in ("paper-fig5", "paper-fig6", "paper-fig8")]
    assert rows and all('"scenario"' in r.env_kwargs for r in rows)
    # the paper's control period: 0.01 s per step
    assert all(abs(r.time_s - 0.01 * r.steps) < 1e-9 for r in rows)


def test_fig5_straightness_uses_the_successful_seeds_only():
    def row(seed, success, ratio):
        return EpisodeResult(
            "random",
            "RadarAvoid2D-v0",
            seed,
            seed,
            success,
            not success,
            False,
            10,
            0.1,
            0.3,
            1.0,
            1.0,
            ratio,
            0.1,
            0.0,
            0.0,
            0.01,
            0.0,
        )

    ok = [row(0, True, 1.01), row(1, True, 1.02), row(2, True, 1.03)]
    failed = [row(3, False, 0.2), row(4, False, 0.3), row(5, False, 0.4), row(6, False, 0.5)]
    results = {k: (ok + failed, []) for k in ("paper-fig5", "paper-fig6", "paper-fig8")}
    from radar_avoid_gym.evaluation import Trajectory

    t = Trajectory(
        np.arange(3) * 0.1,
        np.zeros((3, 2)),
        np.zeros((3, 2)),
        np.zeros((2, 2)),
        np.zeros((2, 2)),
        np.full(3, 5.0),
        (),
        np.zeros(2),
        np.ones(2),
        2,
    )
    results["paper-fig7"] = (ok, [t] * 3)
    results["paper-fig7-random"] = (ok, [t] * 3)
    claims = {c.key: c for c in figures.evaluate_claims(results, [], {})}
    # the median over every seed would be 0.5; over the successful ones it is 1.02
    assert claims["fig5_straight"].measured.startswith("1.020")
    assert claims["fig5_straight"].holds


def test_decision_times_are_measured_per_law(report):
    """A load-independent check: every law's decision time is recorded, positive and finite (the
    speed itself is a benchmark printout in claims.md, not a timed assertion)."""
    assert set(report.decision_ms) >= {"random (2D)", "turn (2D)", "perpendicular (3D)"}
    assert all(math.isfinite(v) and v > 0.0 for v in report.decision_ms.values())
    claim = next(c for c in report.claims if c.key == "conclusion_ms")
    assert claim.criterion == f"every law < {CRITERIA['milliseconds']:g} ms"


def test_studies_cover_their_grids(report):
    kinds = {(r["kind"], r["law"]) for r in report.density if r["study"] == "density2"}
    assert kinds == {("points", "random"), ("points", "turn"), ("trees", "random"), ("trees", "turn")}
    assert {r["x"] for r in report.rates} == {0.01, 0.05}
    assert {r["law"] for r in report.wall_map} == {"turn", "turn_follow"}
    for r in report.density + report.rates:
        assert 0.0 <= r["success_lo"] <= r["success_rate"] <= r["success_hi"] <= 1.0


def test_wall_map_marks_the_rest_point_bound(report):
    md = report.files["wall_map_md"].read_text()
    assert "E* (m)" in md
    # the paper's turn passes the short wall where the bound predicts it and rests at the long one
    cell = {(r["law"], r["bearing_deg"], r["extent_m"]): r for r in report.wall_map}
    assert cell[("turn", 42.0, 5.0)]["success"] and cell[("turn", 42.0, 5.0)]["predicted_pass"]
    assert not cell[("turn", 42.0, 40.0)]["success"] and not cell[("turn", 42.0, 40.0)]["predicted_pass"]


def test_rest_point_closed_forms():
    assert rest_angle_deg(0.95) == pytest.approx(71.805, abs=1e-3)
    # head-on (beta = 0) the bound is negative: the law rests whatever the extent
    assert rest_extent(0.0, 50.0) < 0.0
    cot_phi = math.sqrt(1.0 - 0.95**2) / 0.95
    assert rest_extent(42.0, 50.0) == pytest.approx(50.0 * (math.tan(math.radians(42.0)) - cot_phi), rel=1e-9)


def test_interval_helpers():
    lo, hi = wilson(20, 20)
    assert 0.83 < lo < 0.84 and hi == 1.0
    lo, hi = wilson(0, 5)
    assert lo == 0.0 and 0.4 < hi < 0.5
    lo, hi = bootstrap_median([1.0, 2.0, 3.0, 4.0, 5.0])
    assert 1.0 <= lo <= 3.0 <= hi <= 5.0
    assert bootstrap_median([1.0, 2.0, 3.0]) == bootstrap_median([1.0, 2.0, 3.0])  # fixed generator
