"""Every plot of ``radar-avoid figures`` and the bench, drawn at the smallest grids the code runs, read at a glance:
one style per policy, legend outside the data, units on every axis, rates in %, texts inside the canvas."""

from __future__ import annotations

import re

import numpy as np
import pytest

pytest.importorskip("matplotlib")

from picture_checks import layout_problems, legends, renderer_of, visible_texts  # noqa: E402

from radar_avoid_gym.evaluation import evaluate  # noqa: E402
from radar_avoid_gym.figures import plots  # noqa: E402
from radar_avoid_gym.figures.style import (  # noqa: E402
    WILSON_NOTE,
    coinciding,
    policy_style,
    policy_styles,
    spread_positions,
)
from radar_avoid_gym.stats import wilson  # noqa: E402

#: The bench's policy names of one 2D panel (laws at two control periods, agents and their shields).
BENCH_NAMES = (
    [f"law:{n}" for n in ("nominal", "basic", "random", "turn", "safe")]
    + [f"law:{n}@dt=0.01" for n in ("nominal", "basic", "random", "turn", "safe")]
    + [f"{k}:{a}" for a in ("ppo-mix-2d", "ppo-wall-2d", "ppo-shielded-2d") for k in ("agent", "shielded", "memshield")]
)


def legend_text(fig) -> str:
    return "\n".join(t.get_text() for leg in legends(fig) for t in leg.texts)


def drawn_tick_labels(fig) -> list[str]:
    from matplotlib.axis import Tick

    ticks = set()
    for t in fig.findobj(Tick):
        ticks.update(id(x) for x in (t.label1, t.label2))
    return [t.get_text() for t in visible_texts(fig) if id(t) in ticks]


def _row(law, x, k, n, kind="", clear=1.5, collide=0):
    lo, hi = wilson(k, n)
    return {
        "study": "s",
        "kind": kind,
        "law": law,
        "x": x,
        "episodes": n,
        "success_rate": k / n,
        "success_lo": lo,
        "success_hi": hi,
        "collision_rate": collide / n,
        "timeout_rate": 0.0,
        "min_clearance_median": clear,
        "min_clearance_lo": clear - 0.3,
        "min_clearance_hi": clear + 0.2,
        "path_ratio_median": 1.0,
    }


def density_rows():
    d2 = [
        _row(law, x, k, 3, kind)
        for kind in ("points", "trees")
        for law, ks in (("random", (3, 2)), ("turn", (3, 2)))
        for x, k in zip((0.005, 0.04), ks)
    ]
    d3 = [_row("perpendicular", x, k, 3, "mixed") for x, k in ((0.5, 2), (5.0, 1))]
    return d2, d3


def rate_rows():
    # the random and the turn law agree in every cell: the two curves coincide
    return [
        _row(law, dt, k, 3, clear=1.6101 + 0.001 * i)
        for law in ("random", "turn")
        for i, (dt, k) in enumerate(((0.01, 3), (0.05, 2)))
    ]


def wall_rows():
    return [
        {
            "law": law,
            "bearing_deg": 42.0,
            "extent_m": e,
            "success": e < 10,
            "collision": False,
            "timeout": e >= 10,
            "time_s": 50.0,
            "min_clearance": 0.3,
            "predicted_pass": e < 10,
        }
        for law in ("turn", "turn_follow")
        for e in (5.0, 40.0)
    ]


@pytest.fixture(scope="module")
def episodes():
    """Short recorded episodes of the figure scenarios (5 s of flight each)."""
    _, t2 = evaluate(
        "random", "RadarAvoid2D-v0", {"scenario": "paper-fig5", "max_flight_time": 5.0}, seeds=[0], record=True
    )
    _, t6 = evaluate(
        "turn", "RadarAvoid2D-v0", {"scenario": "paper-fig6", "max_flight_time": 5.0}, seeds=[0], record=True
    )
    _, t3 = evaluate(
        "perpendicular", "RadarAvoid3D-v0", {"scenario": "paper-fig8", "max_flight_time": 5.0}, seeds=[0], record=True
    )
    return t2[0], t6[0], t3[0]


@pytest.fixture(scope="module")
def figures(episodes):
    """Every plot, built once for the module's tests."""
    t2, t6, t3 = episodes
    d2, d3 = density_rows()
    title = "Fig. 6 (paper-fig6): systematic right turn, gamma = 90 deg, same forest as fig. 5"
    return {
        "fig6": plots.trajectory_2d_figure([("turn", t6), ("random", t2)], title),
        "fig8": plots.trajectory_3d_figure(
            t3, "Fig. 8 (paper-fig8): perpendicular augmentation (eq. 13, gamma = 40 deg), sparse 3D field"
        ),
        "fig9": plots.history_figure(t3.times, t3.positions, "position", "m", "Fig. 9: position history (seed 0)"),
        "fig11": plots.history_figure(t3.times, t3.accelerations, "commanded acceleration", "m/s$^2$", "Fig. 11"),
        "density": plots.density_figure(d2, d3),
        "control_rate": plots.rates_figure(rate_rows()),
        "wall_map": plots.wall_map_figure(wall_rows()),
    }


@pytest.mark.slow
def test_every_figure_has_its_legend_outside_the_data_units_and_texts_inside(figures):
    for name, fig in figures.items():
        assert layout_problems(fig) == [], name


def test_rates_are_percent_with_their_interval_named_and_ticks_formatted(figures):
    figs = figures
    for name in ("density", "control_rate"):
        fig = figs[name]
        renderer_of(fig)
        assert WILSON_NOTE in legend_text(fig), name
        percent_axes = [ax for ax in fig.axes if ax.get_ylabel().endswith("(%)")]
        assert percent_axes, name
        for ax in percent_axes:
            lo, hi = ax.get_ylim()
            assert lo < 0.0 and 100.0 < hi < 110.0  # 0..100 %, not 0..1
        for label in drawn_tick_labels(fig):
            digits = re.sub(r"[^0-9]", "", label)
            assert len(digits) <= 4, f"{name}: tick label {label!r}"
    # the clearance panel starts at zero and shows the median's interval
    ax = next(a for a in figs["control_rate"].axes if "clearance" in a.get_ylabel())
    assert ax.get_ylim()[0] == 0.0
    assert "bootstrap interval of the median" in legend_text(figs["control_rate"]).replace("\n", " ")


def test_coinciding_curves_are_named_and_drawn_side_by_side(figures):
    fig = figures["control_rate"]
    text = legend_text(fig).replace("\n", " ")
    assert "random = turn" in text and "side by side" in text
    # the two laws' markers sit at different x in every panel they share
    for ax in fig.axes[:3]:
        xs = {line.get_label(): tuple(line.get_xdata()) for line in ax.lines if line.get_label() in ("random", "turn")}
        if len(xs) == 2:
            assert xs["random"] != xs["turn"]


def test_one_style_per_policy_in_every_plot():
    a = policy_styles(BENCH_NAMES)
    pairs = {(s.color, s.marker) for s in a.values()}
    assert len(BENCH_NAMES) >= 15 and len(pairs) == len(BENCH_NAMES)  # no two share colour and marker
    assert policy_styles(reversed(BENCH_NAMES)) == a  # the order of the names does not matter
    # a law keeps its style whatever else the plot holds, and "turn" is the bench's "law:turn"
    assert policy_styles(["turn", "random"])["turn"] == a["law:turn"] == policy_style("turn")
    # the same law at another control period: its colour, another marker, dotted
    assert a["law:turn@dt=0.01"].color == a["law:turn"].color and a["law:turn@dt=0.01"].marker != a["law:turn"].marker
    # a network's wrappers share its colour and differ by marker
    assert len({a[f"{k}:ppo-mix-2d"].color for k in ("agent", "shielded", "memshield")}) == 1
    assert len({a[f"{k}:ppo-mix-2d"].marker for k in ("agent", "shielded", "memshield")}) == 3
    # paper laws solid, the project's variants dashed
    assert policy_style("turn").linestyle == "-" and policy_style("turn_follow").linestyle == "--"
    # many unknown names still get distinct colour-marker pairs
    many = policy_styles([f"run:r{i}" for i in range(40)])
    assert len({(s.color, s.marker) for s in many.values()}) == 40
    with pytest.raises(ValueError, match="policy name"):
        policy_style("")


def test_offsets_and_coincidence_helpers():
    xs = [0.01, 0.02, 0.04]
    moved = [spread_positions(xs, k, 3) for k in range(3)]
    assert moved[1] == pytest.approx(xs)  # the middle curve stays put
    assert all(a < b for a, b in zip(moved[0], moved[2]))
    assert all(b / a < 2**0.2 for a, b in zip(moved[0], moved[2]))  # within a fifth of the gap (log x)
    assert coinciding({"a": ([1, 2], [0.5, 1.0]), "b": ([1, 2], [0.5, 1.0]), "c": ([1, 2], [0.5, 0.9])}) == [["a", "b"]]


def test_bench_plot_of_many_policies():
    rng = np.random.default_rng(0)
    panels = []
    for fam, xs in (("forest-2D", (0.01, 0.02, 0.04, 0.08)), ("mixed-3D", (0.5, 1.0, 2.0))):
        curves = {}
        for name in BENCH_NAMES:
            ks = rng.integers(0, 17, len(xs))
            curves[name] = [(x, k / 16, *wilson(int(k), 16)) for x, k in zip(xs, ks)]
        curves["law:basic"] = curves["law:nominal"] = [(x, 0.0, 0.0, wilson(0, 16)[1]) for x in xs]
        panels.append((fam, curves))
    fig = plots.success_vs_density_figure(panels, episodes=[16])
    assert layout_problems(fig) == []
    assert [ax.get_xlabel() for ax in fig.axes] == [plots.DENSITY_2D_LABEL, plots.DENSITY_3D_LABEL]
    text = legend_text(fig).replace("\n", " ")
    assert "law:basic = law:nominal" in text and "16 episodes per point" in text
    handles = {t.get_text() for t in legends(fig)[0].texts}
    assert set(BENCH_NAMES) <= handles
    with pytest.raises(ValueError, match="rates must be in"):
        plots.success_vs_density_figure([("forest-2D", {"law:turn": [(0.01, 1.5, 1.0, 1.0)]})])
    with pytest.raises(ValueError, match="at least one panel"):
        plots.success_vs_density_figure([])
