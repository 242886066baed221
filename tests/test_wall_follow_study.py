"""The study of ``wall_follow`` (not the paper's): fig. 7 and the seeded wall family at CI size, its picture."""

from __future__ import annotations

import numpy as np
import pytest

import radar_avoid_gym  # noqa: F401
from radar_avoid_gym import wall_follow_study as study
from radar_avoid_gym.evaluation import evaluate

ENV = "RadarAvoid2D-v0"


@pytest.fixture(scope="module")
def fig7_runs():
    return study._fig7_runs("wall_follow", list(range(5)), record=True)


@pytest.mark.slow
def test_fig7_reaches_the_goal_following_the_wall_at_the_clearance_without_creeping(fig7_runs):
    rows, trajs = fig7_runs
    assert all(r.success and not r.collision for r in rows)
    assert max(r.time_s for r in rows) < 60.0  # the paper's turn reaches it in 6 of 20 runs within 100 s
    t = trajs[0]
    along = (t.clearance < 1.5) & (t.positions[:, 1] < 50.0)  # beside the wall, on the start side
    assert along.sum() * 0.01 > 3.0  # it did follow the wall for seconds
    assert np.median(t.clearance[along]) == pytest.approx(1.0, abs=0.1)  # at the set clearance
    speed = np.linalg.norm(t.velocities[along], axis=1)
    assert np.median(speed) > 0.8 * 2.4  # at the following speed: no creep
    assert t.clearance.min() > 0.5


def test_fig7_picture_uses_the_policy_style_a_legend_outside_the_axes_and_units(fig7_runs):
    pytest.importorskip("matplotlib")
    from radar_avoid_gym.figures.style import policy_style

    _, trajs = fig7_runs
    fig = study.fig7_figure([("wall_follow", trajs[0])])
    (ax,) = fig.axes
    assert (ax.get_xlabel(), ax.get_ylabel()) == ("x (m)", "y (m)")
    assert "wall_follow: goal at" in ax.get_title()
    want = policy_style("wall_follow").color
    assert any(line.get_label().startswith("wall_follow") and line.get_color() == want for line in ax.get_lines())
    fig.canvas.draw()
    r = fig.canvas.get_renderer()
    assert fig.legends and ax.get_legend() is None
    box, data = fig.legends[0].get_window_extent(r), ax.bbox
    assert box.x0 >= data.x1 - 1.0 or box.y1 <= data.y0 + 1.0  # beside (or below) the axes, over no data
    assert box.x1 <= fig.bbox.x1 + 1.0  # inside the figure


@pytest.mark.slow
def test_held_out_walls_reduced_count():
    cases = study.wall_family(study.HELD_OUT_DRAW, 3)
    assert cases != study.wall_family(study.TUNE_DRAW, 3)
    for i, case in enumerate(cases):
        kw = {"field": case.world, "start": case.start, "goal": case.goal, "dt": 0.01, "max_flight_time": 100.0}
        (row,) = evaluate("wall_follow", ENV, kw, seeds=[i])
        assert row.success and not row.collision, (i, case.params)


def test_family_is_seeded_and_inside_its_ranges():
    a, b = study.wall_family(5, 4), study.wall_family(5, 4)
    assert [c.params for c in a] == [c.params for c in b]
    for c in a:
        for key in ("approach_m", "beyond_m", "angle_deg", "length_m", "right_share", "thickness_m"):
            lo, hi = study.FAMILY_RANGES[key]
            assert lo <= c.params[key] <= hi
        assert len(c.params["openings_m"]) <= study.FAMILY_RANGES["openings"][1]
    with pytest.raises(ValueError, match="draw"):
        study.wall_family(-1)
    with pytest.raises(ValueError, match="n must"):
        study.wall_family(0, 0)


def test_command_line_rejects_an_unknown_law(capsys):
    with pytest.raises(SystemExit):
        study.main(["--laws", "nominal"])
    assert "invalid choice" in capsys.readouterr().err
