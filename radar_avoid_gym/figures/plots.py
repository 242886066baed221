"""Every plot that ``radar-avoid figures`` (and the bench's ``success_vs_density.png``) writes.

Each ``*_figure`` function builds a :class:`matplotlib.figure.Figure` (Agg canvas, constrained
layout, no pyplot) and each ``_plot_*`` writes one to a PNG. Every plot follows
:mod:`radar_avoid_gym.figures.style`: one colour, marker and line style per policy in every plot,
one legend right of the panels (inside the figure, over no data), every axis labelled with its
unit, rates in percent with their 95 % interval drawn as bars and named in the legend, curves
drawn at the same x moved apart by small horizontal offsets, and curves equal at every point
named in the legend.
"""

from __future__ import annotations

import os
import textwrap
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from radar_avoid_gym.evaluation import EpisodeResult, Trajectory
from radar_avoid_gym.figures.style import (
    PERCENT_LABEL,
    WILSON_NOTE,
    coinciding,
    coinciding_note,
    legend_right,
    new_figure,
    percent_axis,
    policy_style,
    policy_styles,
    spread_positions,
    value_ticks,
    with_header,
)
from radar_avoid_gym.figures.theory import (
    V_MIN,
    cycle_speed,
    rest_angle_deg,
    rest_extent,
)

__all__ = [
    "DENSITY_2D_LABEL",
    "DENSITY_3D_LABEL",
    "density_figure",
    "history_figure",
    "rates_figure",
    "save_figure",
    "success_vs_density_figure",
    "trajectory_2d_figure",
    "trajectory_3d_figure",
    "wall_map_figure",
]

#: x labels of the density axes.
DENSITY_2D_LABEL = "forest density (trees/m²)"
DENSITY_3D_LABEL = "mixed-field density (× reference counts/m²)"
#: A curve point: (x, y, interval low, interval high), y and the interval in the plotted unit.
Point = tuple[float, float, float | None, float | None]
#: Dots per inch of the written PNGs.
DPI = 110
#: Width of the maps of figs. 5-7 (inches).
MAP_WIDTH_IN = 7.4


def _figure(width: float, height: float, ncols: int = 1, projection: str | None = None) -> tuple[Any, list[Any]]:
    """A figure of ``width`` x ``height`` inches with ``ncols`` axes (see :func:`.style.new_figure`)."""
    return new_figure(width, height, ncols=ncols, projection=projection, dpi=DPI)


def _style(law: str) -> dict[str, Any]:
    """``ax.plot`` keyword arguments of policy ``law`` (colour, marker, line style)."""
    return policy_style(law).plot_kwargs()


def save_figure(fig: Any, path: str | os.PathLike) -> Path:
    """Write ``fig`` as a PNG (the whole figure: the layout already keeps every text inside it)."""
    fig.savefig(os.fspath(path), dpi=DPI)
    return Path(path)


def _outcome(r: EpisodeResult | None) -> str:
    if r is None:
        return ""
    what = "goal reached" if r.success else ("collision" if r.collision else "time-out")
    return f"seed {r.seed}, {what}, min clearance {r.min_clearance:.2f} m"


def _wrap(text: str, width: int) -> str:
    """``text`` wrapped at spaces to lines of at most ``width`` characters (titles that fit their axes)."""
    return textwrap.fill(text, width, break_long_words=False)


def _dt_ticks(ax: Any, dts: Sequence[float]) -> None:
    """Log x ticks at exactly the control periods ``dts`` (s)."""
    value_ticks(ax, dts, log=True)


def _legend_outside(fig: Any, ax: Any, notes: Sequence[str] = ()) -> Any:
    """The legend of ``ax`` right of it (see :func:`.style.legend_right`)."""
    return legend_right(fig, [ax], notes)


def _legend_below(fig: Any, axes: Sequence[Any], notes: Sequence[str] = ()) -> Any:
    """One legend for all panels, right of them (the name is kept; it no longer sits below)."""
    return legend_right(fig, axes, notes)


def _draw_curves(
    ax: Any, curves: Mapping[str, Sequence[Point]], styles: Mapping[str, Any], log: bool, panel: str
) -> list[str]:
    """Draw one curve per policy (markers, line, interval bars); return the notes of coinciding curves."""
    names = list(curves)
    for k, name in enumerate(names):
        pts = sorted(curves[name], key=lambda p: p[0])
        xs = [p[0] for p in pts]
        ys = np.array([p[1] for p in pts], dtype=float)
        lo = np.array([p[2] if p[2] is not None else p[1] for p in pts], dtype=float)
        hi = np.array([p[3] if p[3] is not None else p[1] for p in pts], dtype=float)
        yerr = np.vstack([np.clip(ys - lo, 0.0, None), np.clip(hi - ys, 0.0, None)])
        yerr = np.nan_to_num(yerr, nan=0.0)
        ax.errorbar(
            spread_positions(xs, k, len(names), log=log),
            ys,
            yerr=yerr,
            label=name,
            ms=5.0,
            lw=1.3,
            elinewidth=0.8,
            capsize=2.0,
            alpha=0.95,
            **styles[name].plot_kwargs(),
        )
    ordered = {n: sorted(c, key=lambda p: p[0]) for n, c in curves.items()}
    same = coinciding({n: ([p[0] for p in c], [p[1] for p in c]) for n, c in ordered.items()})
    return coinciding_note(panel, same)


def _law_curves(
    rows: Sequence[Mapping[str, Any]], col: str, lo: str | None = None, hi: str | None = None, scale: float = 1.0
) -> dict[str, list[Point]]:
    """Curves per law from study rows: ``col`` (and its interval columns) times ``scale`` against ``x``."""
    out: dict[str, list[Point]] = {}
    for r in rows:
        out.setdefault(r["law"], []).append(
            (
                float(r["x"]),
                scale * float(r[col]),
                scale * float(r[lo]) if lo else None,
                scale * float(r[hi]) if hi else None,
            )
        )
    return out


def _episodes_note(rows: Sequence[Mapping[str, Any]]) -> str:
    ns = sorted({int(r["episodes"]) for r in rows if "episodes" in r})
    if not ns:
        return ""
    return f"{ns[0]} episodes per point" if len(ns) == 1 else f"{ns[0]}-{ns[-1]} episodes per point"


# ---------------------------------------------------------------------------- trajectories
def trajectory_2d_figure(runs: Sequence[tuple[str, Trajectory]], title: str) -> Any:
    """Figs. 5-7: the 2D paths of ``runs`` ((law, trajectory), the first with its obstacles) on one map."""
    from radar_avoid_gym.render import plot_trajectory
    from radar_avoid_gym.render import style as rstyle
    from radar_avoid_gym.render.geometry import fit_aspect, pad_window, points_window

    pts = np.vstack([t.positions[:, :2] for _, t in runs] + [runs[0][1].start[None, :2], runs[0][1].goal[None, :2]])
    window = pad_window(points_window(pts), 8.0)
    # the map is MAP_WIDTH_IN wide at equal aspect; the figure's height follows it (legend on the right)
    ratio = (window[3] - window[2]) / max(window[1] - window[0], 1e-9)
    fig, (ax,) = _figure(MAP_WIDTH_IN + 4.6, float(np.clip(MAP_WIDTH_IN * ratio + 1.3, 3.5, 11.0)))
    styles = policy_styles([law for law, _ in runs])
    # equal aspect by growing the limits to the axes' box (the layout keeps its margins); obstacles are
    # drawn over a wider window than the one shown, so the grown margins are not empty
    drawn = pad_window(window, 0.5 * max(window[1] - window[0], window[3] - window[2]))
    for k, (law, t) in enumerate(runs):
        frame = t.frame(radar_range=15.0)
        plot_trajectory(
            ax,
            frame,
            window=drawn,
            obstacles=(k == 0),
            endpoints=(k == 0),
            color=styles[law].color,
            label=f"{law}: {_outcome(t.result)}",
            set_limits=False,
        )
    ax.set_xlim(window[0], window[1])
    ax.set_ylim(window[2], window[3])
    ax.plot([], [], "o", color=rstyle.OBSTACLE_FACE, ms=3, ls="none", label="obstacle (point trees: dots; wall: line)")
    ax.plot([], [], "s", mfc="none", mec=rstyle.START, ls="none", label="start")
    ax.plot([], [], "*", color=rstyle.GOAL, ms=10, ls="none", label="goal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(_wrap(title, 100), fontsize=10)
    legend_right(fig, [ax])
    fig.canvas.draw()  # the layout's final axes box: grow the window to its shape (equal aspect)
    shown = fit_aspect(window, ax.bbox.width, ax.bbox.height)
    ax.set_xlim(shown[0], shown[1])
    ax.set_ylim(shown[2], shown[3])
    ax.set_aspect("equal", adjustable="box")
    return fig


def _plot_2d(path: Path, runs: Sequence[tuple[str, Trajectory]], title: str) -> None:
    save_figure(trajectory_2d_figure(runs, title), path)


def _seen_step(t: Trajectory) -> int:
    """A step where the radar sees an obstacle (for drawing the cone), else the middle one."""
    if t.radar_ranges is not None:
        seen = np.flatnonzero(np.min(t.radar_ranges, axis=1) < 15.0 * (1 - 1e-6))
        if len(seen):
            return int(seen[len(seen) // 2])
    return len(t.positions) // 2


def trajectory_3d_figure(t: Trajectory, title: str, law: str = "perpendicular") -> Any:
    """Fig. 8: the 3D path of ``t`` in perspective, with the radar cone at a step where it sees something."""
    from radar_avoid_gym.render import plot_trajectory
    from radar_avoid_gym.render import style as rstyle

    fig, (ax,) = _figure(10.5, 7.0, projection="3d")
    k = _seen_step(t)
    frame = t.frame(k, radar_range=15.0)
    full = t.frame(-1)
    plot_trajectory(
        ax,
        full,
        obstacles=True,
        trail=True,
        endpoints=True,
        color=policy_style(law).color,
        label=f"{law}: {_outcome(t.result)}",
    )
    plot_trajectory(
        ax, frame, obstacles=False, trail=False, endpoints=False, vehicle=True, radar=True, set_limits=False
    )
    seen = bool(frame.seen.any())
    ax.plot(
        [],
        [],
        [],
        color=rstyle.RADAR_HIT if seen else rstyle.RADAR_CLEAR,
        lw=4,
        alpha=0.6,
        label=f"radar cone at t = {t.times[k]:.1f} s (15 m, 40 deg){', obstacle seen' if seen else ''}",
    )
    ax.plot([], [], [], "s", mfc="none", mec=rstyle.START, ls="none", label="start")
    ax.plot([], [], [], "*", color=rstyle.GOAL, ms=10, ls="none", label="goal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")
    ax.set_box_aspect(ax.get_box_aspect(), zoom=0.86)  # the box, its ticks and labels inside the axes
    ax.set_title(_wrap(title, 80), fontsize=10)
    legend_right(fig, [ax])
    return fig


def _plot_3d(path: Path, t: Trajectory, title: str) -> None:
    save_figure(trajectory_3d_figure(t, title), path)


def history_figure(times: np.ndarray, values: np.ndarray, quantity: str, unit: str, title: str) -> Any:
    """Figs. 9-11: the components of ``values`` (one column per axis, in ``unit``) against time (s)."""
    fig, (ax,) = _figure(9.5, 4.5)
    for k, name in enumerate("xyz"[: values.shape[1]]):
        ax.plot(times[: len(values)], values[:, k], lw=1.3, ls=("-", "--", ":")[k], label=f"{quantity} {name}")
    ax.set_xlabel("time (s)")
    ax.set_ylabel(f"{quantity} ({unit})")
    ax.grid(alpha=0.3)
    ax.set_title(_wrap(title, 90), fontsize=10)
    legend_right(fig, [ax])
    return fig


def _plot_history(path: Path, times: np.ndarray, values: np.ndarray, quantity: str, unit: str, title: str) -> None:
    save_figure(history_figure(times, values, quantity, unit, title), path)


# ---------------------------------------------------------------------------- studies
def density_figure(density2: Sequence[Mapping[str, Any]], density3: Sequence[Mapping[str, Any]]) -> Any:
    """``density.png``: success (%) against density per law; point trees, 0.25 m trees, the 3D mixed field."""
    fig, axes = _figure(15.5, 4.6, ncols=3)
    panels = [
        ("point trees", [r for r in density2 if r["kind"] == "points"], DENSITY_2D_LABEL, "2D, point trees, dt 0.01 s"),
        (
            "0.25 m trees",
            [r for r in density2 if r["kind"] == "trees"],
            DENSITY_2D_LABEL,
            "2D, 0.25 m trees, dt 0.01 s",
        ),
        (
            "3D mixed",
            [r for r in density3 if r["kind"] == "mixed"],
            DENSITY_3D_LABEL,
            "3D mixed field, dt 0.01 s (fig. 8: scale 0.5)",
        ),
    ]
    styles = policy_styles([r["law"] for _, rows, _, _ in panels for r in rows])
    notes: list[str] = []
    for ax, (name, rows, xlabel, title) in zip(axes, panels):
        curves = _law_curves(rows, "success_rate", "success_lo", "success_hi", scale=100.0)
        notes += _draw_curves(ax, curves, styles, log=True, panel=name)
        if rows:
            value_ticks(ax, [r["x"] for r in rows], log=True)
        ax.set_xlabel(xlabel)
        percent_axis(ax)
        ax.grid(alpha=0.3)
        ax.set_title(title, fontsize=10)
    every = list(density2) + list(density3)
    legend_right(
        fig,
        axes,
        [WILSON_NOTE + (f" ({_episodes_note(every)})" if _episodes_note(every) else ""), *with_header(notes)],
        by_policy=True,
    )
    return fig


def _plot_density(path: Path, density2: Sequence[Mapping[str, Any]], density3: Sequence[Mapping[str, Any]]) -> None:
    save_figure(density_figure(density2, density3), path)


def rates_figure(rates: Sequence[Mapping[str, Any]]) -> Any:
    """``control_rate.png``: success, collisions (%) and median minimum clearance (m) against dt, and the
    period-2 cycle speed against v_min."""
    fig, axes = _figure(17.5, 4.4, ncols=4)
    styles = policy_styles([r["law"] for r in rates])
    dts = sorted({float(r["x"]) for r in rates})
    notes: list[str] = []
    panels = (
        ("success", _law_curves(rates, "success_rate", "success_lo", "success_hi", scale=100.0), PERCENT_LABEL),
        ("collisions", _law_curves(rates, "collision_rate", scale=100.0), "collisions (%)"),
        (
            "clearance",
            _law_curves(rates, "min_clearance_median", "min_clearance_lo", "min_clearance_hi"),
            "median minimum clearance (m)",
        ),
    )
    for ax, (name, curves, ylabel) in zip(axes[:3], panels):
        notes += _draw_curves(ax, curves, styles, log=True, panel=name)
        if dts:
            _dt_ticks(ax, dts)
        ax.set_xlabel("control period dt (s)")
        if ylabel.endswith("(%)"):
            percent_axis(ax, ylabel)
        else:
            tops = [p[3] if p[3] is not None and np.isfinite(p[3]) else p[1] for c in curves.values() for p in c]
            tops = [v for v in tops if np.isfinite(v)]
            ax.set_ylim(0.0, 1.15 * max(tops) if tops and max(tops) > 0 else 1.0)
            ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
        ax.set_title(name, fontsize=10)
    ax = axes[3]
    grid = np.geomspace(0.005, 0.1, 60)
    ax.plot(grid, [cycle_speed(d, 0.5) for d in grid], color="k", lw=1.5, label="period-2 cycle speed s(dt)")
    ax.axhline(V_MIN, color="tab:red", ls=":", label=f"v_min = {V_MIN:g} m/s (random trigger)")
    cross = next(d for d in grid if cycle_speed(d, 0.5) > V_MIN)
    ax.axvline(cross, color="grey", ls="--", lw=0.8, label=f"s = v_min near dt = {cross:.3f} s")
    _dt_ticks(ax, dts or [0.005, 0.01, 0.1])
    ax.set_xlim(0.005 / 1.1, 0.1 * 1.1)
    ax.set_xlabel("control period dt (s)")
    ax.set_ylabel("speed (m/s)")
    ax.set_ylim(0.0, None)
    ax.grid(alpha=0.3)
    ax.set_title("period-2 cycle of the sampled loop", fontsize=10)
    ep = _episodes_note(rates)
    legend_right(
        fig,
        axes,
        title="forest of 0.25 m trees, 0.01 trees/m²",
        notes=[
            f"{WILSON_NOTE} (success{', ' + ep if ep else ''})",
            "clearance bars: 95 % bootstrap interval of the median; axis from 0 m",
            *with_header(notes),
        ],
    )
    return fig


def _plot_rates(path: Path, rates: Sequence[Mapping[str, Any]]) -> None:
    save_figure(rates_figure(rates), path)


def wall_map_figure(wall: Sequence[Mapping[str, Any]]) -> Any:
    """``wall_map.png``: outcome per goal bearing (deg) and wall extent (m), per law, with the rest-point bound."""
    laws = list(dict.fromkeys(r["law"] for r in wall))
    fig, axes = _figure(5.2 * max(1, len(laws)) + 3.5, 4.8, ncols=max(1, len(laws)))
    for ax, law in zip(axes, laws):
        rows = [r for r in wall if r["law"] == law]
        for outcome, marker, face, name in (
            ("success", "o", "#222222", "reached the goal"),
            ("timeout", "s", "none", "at rest / time-out"),
            ("collision", "x", "#222222", "collision"),
        ):
            rs = [r for r in rows if r[outcome]]
            kw = {"facecolors": face, "edgecolors": "#222222"} if marker != "x" else {"c": face}
            ax.scatter(
                [r["bearing_deg"] for r in rs], [r["extent_m"] for r in rs], marker=marker, s=60, label=name, **kw
            )
        bs = np.linspace(0.0, max(r["bearing_deg"] for r in rows) + 2, 100)
        ax.plot(
            bs,
            [rest_extent(b, 50.0) for b in bs],
            "k--",
            lw=1.2,
            label=f"E*: rest point, sin(phi*) = v_mag/v_max (phi* = {rest_angle_deg():.1f} deg)",
        )
        ax.set_ylim(0.0, max(r["extent_m"] for r in rows) * 1.15)
        ax.set_xlim(-2.0, max(r["bearing_deg"] for r in rows) + 4.0)
        ax.set_xlabel("goal bearing off the wall normal (deg)")
        ax.set_ylabel("wall extent past the crossing (m)")
        st = policy_style(law)
        variant = st.linestyle != "-"
        ax.set_title(f"{law}{' (not the paper' + chr(39) + 's)' if variant else ''}", fontsize=10, color=st.color)
        ax.grid(alpha=0.3)
    legend_right(
        fig, axes, ["one episode per cell"], title="wall 50 m ahead, goal 50 m behind it;\nbearing toward the turn side"
    )
    return fig


def _plot_wall_map(path: Path, wall: Sequence[Mapping[str, Any]]) -> None:
    save_figure(wall_map_figure(wall), path)


# ---------------------------------------------------------------------------- the bench
def _family_label(family: str) -> str:
    if family.startswith("forest"):
        return DENSITY_2D_LABEL
    if family.startswith("mixed"):
        return DENSITY_3D_LABEL
    return f"{family} density (generator units)"


def success_vs_density_figure(
    panels: Sequence[tuple[str, Mapping[str, Sequence[Point]]]], episodes: Sequence[int] | None = None
) -> Any:
    """The bench's ``success_vs_density.png``: success (%) against density per policy, one panel per field family.

    :param panels: ``(family, {policy: [(density, success, lo, hi), ...]})`` with rates in [0, 1]
        (``lo``/``hi``: the 95 % Wilson interval).
    :param episodes: the episodes per point (named in the legend).
    :raises ValueError: no panel, or a rate outside [0, 1].
    """
    if not panels:
        raise ValueError("success_vs_density_figure needs at least one panel")
    for fam, curves in panels:
        for name, pts in curves.items():
            for p in pts:
                if not all(v is None or (0.0 <= float(v) <= 1.0) or np.isnan(float(v)) for v in p[1:]):
                    raise ValueError(f"success_vs_density_figure: {fam} {name}: rates must be in [0, 1], got {p!r}")
    fig, axes = _figure(5.6 * len(panels) + 5.0, 5.2, ncols=len(panels))
    styles = policy_styles([n for _, curves in panels for n in curves])
    notes: list[str] = []
    for ax, (fam, curves) in zip(axes, panels):
        pct = {
            n: [
                (p[0], 100.0 * p[1], None if p[2] is None else 100.0 * p[2], None if p[3] is None else 100.0 * p[3])
                for p in pts
            ]
            for n, pts in sorted(curves.items())
        }
        notes += _draw_curves(ax, pct, styles, log=True, panel=fam)
        xs = [p[0] for pts in curves.values() for p in pts]
        if xs:
            value_ticks(ax, xs, log=min(xs) > 0)
        ax.set_xlabel(_family_label(fam))
        percent_axis(ax)
        ax.grid(alpha=0.3)
        ax.set_title(f"success vs density: {fam}", fontsize=10)
    ns = sorted(set(episodes or []))
    ep = "" if not ns else (f"{ns[0]} episodes per point" if len(ns) == 1 else f"{ns[0]}-{ns[-1]} episodes per point")
    legend_right(
        fig, axes, [WILSON_NOTE + (f" ({ep})" if ep else ""), *with_header(notes)], fontsize=7.0, by_policy=True
    )
    return fig
