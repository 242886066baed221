"""Matplotlib drawing blocks shared by the top, side and figure views.

Every function draws into a given 2D axes in data units (metres) and assumes
the caller already imported matplotlib through
:func:`~radar_avoid_gym.render._backend.require_matplotlib`. ``ui`` scales
line widths, marker and font sizes (1.0 for a 640-pixel picture).
"""

from __future__ import annotations

import math
from typing import Any, Sequence

import numpy as np

from radar_avoid_gym.render import style
from radar_avoid_gym.render.geometry import Outline

#: Discs of a smaller radius (m) are drawn as dots: point obstacles (radius 0) stay visible.
POINT_OBSTACLE_M = 0.05

__all__ = [
    "POINT_OBSTACLE_M",
    "place",
    "clear_axes",
    "add_outlines",
    "draw_trail",
    "draw_vehicle",
    "draw_velocity",
    "draw_moving_velocities",
    "draw_other_vehicles",
    "draw_other_trails",
    "draw_endpoints",
    "draw_sector_bins",
    "draw_volume",
    "draw_bin_strip",
    "draw_info",
]


def place(ax: Any, patch: Any) -> Any:
    """Add ``patch`` to ``ax`` without updating the data limits (``add_patch`` does, and is slow for arcs)."""
    return ax.add_artist(patch)


def clear_axes(ax: Any) -> None:
    """Remove every data artist from ``ax`` but keep its limits, ticks and styling.

    Cheaper than ``ax.cla()``, which rebuilds the axis machinery each frame.
    """
    for group in (ax.collections, ax.patches, ax.lines, ax.texts, ax.images, ax.artists):
        for artist in list(group):
            artist.remove()


def add_outlines(
    ax: Any,
    outlines: Sequence[Outline],
    face: Any,
    edge: str = style.OBSTACLE_EDGE,
    ui: float = 1.0,
    alpha: float = 1.0,
    zorder: float = 2.0,
    gid: str | None = None,
) -> None:
    """Draw outlines (see :mod:`~radar_avoid_gym.render.geometry`) as one patch and one line collection.

    :param face: a colour, or one colour per outline; the centre lines of thin shapes take the
        wire colour of their face (:data:`_WIRE_OF`; others the light wire colour).
    :param gid: matplotlib group id of the artists (lets tests and figure scripts find them).
    """
    from matplotlib.collections import LineCollection, PatchCollection
    from matplotlib.patches import Circle as CirclePatch
    from matplotlib.patches import Polygon as PolygonPatch

    faces = [face] * len(outlines) if isinstance(face, str) else list(face)
    patches: list[Any] = []
    patch_faces, lines, line_colors, points, point_faces = [], [], [], [], []
    for outline, fc in zip(outlines, faces):
        kind = outline[0]
        if kind == "circle" and outline[2] < POINT_OBSTACLE_M:
            # a point obstacle (radius 0, or too small to see at any map scale): a dot
            points.append(outline[1])
            point_faces.append(fc)
        elif kind == "circle":
            patches.append(CirclePatch(outline[1], outline[2]))
            patch_faces.append(fc)
        elif kind == "poly":
            patches.append(PolygonPatch(outline[1], closed=True))
            patch_faces.append(fc)
        else:
            lines.append((outline[1], outline[2]))
            line_colors.append(_WIRE_OF.get(fc, style.WIRE_OFF))
    if patches:
        coll = PatchCollection(
            patches, facecolors=patch_faces, edgecolors=edge, linewidths=0.6 * ui, alpha=alpha, zorder=zorder
        )
        coll.set_gid(gid)
        ax.add_collection(coll, autolim=False)
    if lines:
        wires = LineCollection(lines, colors=line_colors, linewidths=1.4 * ui, alpha=alpha, zorder=zorder + 0.1)
        wires.set_gid(gid)
        ax.add_collection(wires, autolim=False)
    if points:
        pts = np.asarray(points, dtype=float).reshape(-1, 2)
        dots = ax.scatter(
            pts[:, 0], pts[:, 1], s=6.0 * ui * ui, c=point_faces, marker="o", linewidths=0, alpha=alpha, zorder=zorder
        )
        dots.set_gid(gid)


def draw_trail(ax: Any, points: np.ndarray, ui: float = 1.0, color: str = style.TRAIL, label: str | None = None) -> Any:
    """Draw the past path ``points`` ``(T, 2)`` (m) as a line; returns the Line2D (or None)."""
    if len(points) < 1:
        return None
    (line,) = ax.plot(
        points[:, 0],
        points[:, 1],
        color=color,
        lw=1.8 * ui,
        zorder=4,
        label=label,
        solid_capstyle="round",
        solid_joinstyle="round",
    )
    return line


def draw_vehicle(ax: Any, p: np.ndarray, radius: float, ui: float = 1.0) -> None:
    """Draw the vehicle at ``p`` (m) as a disc of ``radius`` (m) with a marker that stays visible when zoomed out."""
    from matplotlib.patches import Circle as CirclePatch

    if radius > 0.0:
        place(
            ax,
            CirclePatch(
                p,  # type: ignore[arg-type]
                radius,
                facecolor=style.VEHICLE,
                edgecolor=style.VEHICLE_EDGE,
                lw=0.8 * ui,
                alpha=0.55,
                zorder=7,
            ),
        )
    ax.plot(
        [p[0]],
        [p[1]],
        marker="o",
        ms=7.5 * ui,
        mfc=style.VEHICLE,
        mec=style.VEHICLE_EDGE,
        mew=1.2 * ui,
        zorder=8,
        ls="none",
    )


def draw_velocity(ax: Any, p: np.ndarray, v: np.ndarray, ui: float = 1.0) -> None:
    """Draw the velocity ``v`` (m/s) at ``p`` as an arrow of length ``|v| * VELOCITY_ARROW_S`` metres."""
    from matplotlib.patches import FancyArrowPatch

    if float(np.hypot(v[0], v[1])) < 1e-9:
        return
    tip = p + v * style.VELOCITY_ARROW_S
    place(
        ax,
        FancyArrowPatch(
            tuple(p),
            tuple(tip),
            arrowstyle="-|>",
            mutation_scale=11 * ui,
            color=style.VELOCITY,
            lw=1.6 * ui,
            zorder=9,
            shrinkA=0,
            shrinkB=0,
        ),
    )


def draw_moving_velocities(ax: Any, refs: np.ndarray, velocities: np.ndarray, ui: float = 1.0) -> list:
    """Draw each moving obstacle's velocity (m/s) as an arrow from its reference point ``refs``
    ``(n, 2)`` (m) of length ``|v| * MOVING_ARROW_S`` metres (view-plane components ``(n, 2)``;
    a still obstacle gets none). Returns the arrows (gid ``"moving_velocity"``)."""
    from matplotlib.patches import FancyArrowPatch

    out = []
    for p, v in zip(np.asarray(refs, dtype=float), np.asarray(velocities, dtype=float)):
        if float(np.hypot(v[0], v[1])) < 1e-9:
            continue
        tip = p + v * style.MOVING_ARROW_S
        arrow = FancyArrowPatch(
            tuple(p),
            tuple(tip),
            arrowstyle="-|>",
            mutation_scale=9 * ui,
            color=style.MOVING_VELOCITY,
            lw=1.3 * ui,
            zorder=6.5,
            shrinkA=0,
            shrinkB=0,
        )
        arrow.set_gid("moving_velocity")
        out.append(place(ax, arrow))
    return out


def draw_other_vehicles(ax: Any, points: np.ndarray, radius: float, ui: float = 1.0) -> None:
    """Draw the other vehicles of the field at ``points`` ``(k, 2)`` (m): discs of ``radius`` (m)
    and a marker each that stays visible when zoomed out (gid ``"other_vehicles"``)."""
    from matplotlib.collections import PatchCollection
    from matplotlib.patches import Circle as CirclePatch

    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    if not len(pts):
        return
    if radius > 0.0:
        discs = PatchCollection(
            [CirclePatch(tuple(p), radius) for p in pts],
            facecolors=style.OTHER_VEHICLE,
            edgecolors=style.OTHER_VEHICLE_EDGE,
            linewidths=0.8 * ui,
            alpha=0.55,
            zorder=6.8,
        )
        discs.set_gid("other_vehicles")
        ax.add_collection(discs, autolim=False)
    (marks,) = ax.plot(
        pts[:, 0],
        pts[:, 1],
        marker="o",
        ms=6.5 * ui,
        mfc=style.OTHER_VEHICLE,
        mec=style.OTHER_VEHICLE_EDGE,
        mew=1.1 * ui,
        zorder=6.9,
        ls="none",
    )
    marks.set_gid("other_vehicles")


def draw_other_trails(ax: Any, trails: Sequence[np.ndarray], ui: float = 1.0) -> None:
    """Draw the other vehicles' past paths (each ``(T, 2)``, m) as one line collection (gid ``"other_trails"``)."""
    from matplotlib.collections import LineCollection

    lines = [np.asarray(t, dtype=float) for t in trails if len(t) > 1]
    if not lines:
        return
    coll = LineCollection(
        lines, colors=style.OTHER_TRAIL, linewidths=1.4 * ui, zorder=3.8, capstyle="round", joinstyle="round"
    )
    coll.set_gid("other_trails")
    ax.add_collection(coll, autolim=False)


def draw_endpoints(ax: Any, start: np.ndarray, goal: np.ndarray, goal_radius: float, ui: float = 1.0) -> None:
    """Draw the start (hollow square) and the goal (region of ``goal_radius`` m and a star)."""
    from matplotlib.patches import Circle as CirclePatch

    if goal_radius > 0.0:
        place(
            ax,
            CirclePatch(
                goal,  # type: ignore[arg-type]
                goal_radius,
                facecolor=style.GOAL,
                edgecolor=style.GOAL,
                alpha=0.25,
                lw=1.2 * ui,
                zorder=3,
            ),
        )
        place(ax, CirclePatch(goal, goal_radius, fill=False, edgecolor=style.GOAL, lw=1.2 * ui, zorder=3))  # type: ignore[arg-type]
    ax.plot(
        [goal[0]], [goal[1]], marker="*", ms=13 * ui, mfc=style.GOAL, mec="#14532d", mew=0.8 * ui, zorder=6, ls="none"
    )
    ax.plot(
        [start[0]], [start[1]], marker="s", ms=7 * ui, mfc="none", mec=style.START, mew=1.6 * ui, zorder=6, ls="none"
    )


def draw_sector_bins(
    ax: Any,
    p: np.ndarray,
    axis: np.ndarray,
    ranges: np.ndarray,
    seen: np.ndarray,
    radar_range: float,
    fov_deg: float,
    ui: float = 1.0,
) -> None:
    """Draw the 2D radar sector at ``p`` split into bins, each filled out to its range (m).

    Bin ``i`` spans ``[-fov/2 + i*w, -fov/2 + (i+1)*w]`` degrees counter-clockwise
    from ``axis``. Bins that see something are filled in the hit colour with a
    bold arc at the measured range; clear bins get a faint fill to full range.
    """
    from matplotlib.collections import PatchCollection
    from matplotlib.patches import Arc, Wedge

    heading = math.degrees(math.atan2(axis[1], axis[0]))
    n = len(ranges)
    width = fov_deg / n
    full, filled, colors = [], [], []
    for i in range(n):
        t1 = heading - fov_deg / 2 + i * width
        t2 = t1 + width
        full.append(Wedge(p, radar_range, t1, t2))  # type: ignore[arg-type]
        if seen[i]:
            filled.append(Wedge(p, max(ranges[i], 1e-6), t1, t2))  # type: ignore[arg-type]
            colors.append(style.RADAR_HIT)
            place(
                ax,
                Arc(
                    p,  # type: ignore[arg-type]
                    2 * ranges[i],
                    2 * ranges[i],
                    theta1=t1,
                    theta2=t2,
                    color=style.RADAR_HIT,
                    lw=3.0 * ui,
                    zorder=5.5,
                ),
            )
        else:
            filled.append(Wedge(p, radar_range, t1, t2))  # type: ignore[arg-type]
            colors.append(style.RADAR_CLEAR)
    ax.add_collection(
        PatchCollection(
            full, facecolors="none", edgecolors=style.RADAR_OUTLINE, linewidths=0.7 * ui, linestyles="--", zorder=5
        ),
        autolim=False,
    )
    alphas = [0.5 if c == style.RADAR_HIT else 0.16 for c in colors]
    ax.add_collection(
        PatchCollection(
            filled, facecolors=[_rgba(c, a) for c, a in zip(colors, alphas)], edgecolors="none", zorder=4.5
        ),
        autolim=False,
    )


def draw_volume(ax: Any, full_hull: np.ndarray, seen_hull: np.ndarray | None, ui: float = 1.0) -> None:
    """Draw a projected 3D radar volume: its outline to full range and, if something is seen, the part up to the hit."""
    from matplotlib.patches import Polygon as PolygonPatch

    place(
        ax,
        PolygonPatch(
            full_hull,
            closed=True,
            facecolor=_rgba(style.RADAR_CLEAR, 0.16 if seen_hull is None else 0.06),
            edgecolor=style.RADAR_OUTLINE,
            lw=0.7 * ui,
            ls="--",
            zorder=4.5,
        ),
    )
    if seen_hull is not None:
        place(
            ax,
            PolygonPatch(
                seen_hull,
                closed=True,
                facecolor=_rgba(style.RADAR_HIT, 0.5),
                edgecolor=style.RADAR_HIT,
                lw=1.6 * ui,
                zorder=5,
            ),
        )


def draw_bin_strip(ax: Any, ranges: np.ndarray, seen: np.ndarray, radar_range: float, ui: float = 1.0) -> None:
    """A small strip in the upper-right corner of ``ax``: one cell per radar bin, darker when nearer.

    Cells are drawn in axes coordinates, so the strip does not move with the data.
    """
    from matplotlib.patches import FancyBboxPatch, Rectangle

    n = len(ranges)
    cell_w = min(0.05, 0.3 / n)
    x0 = 0.98 - n * cell_w
    y0, h = 0.91, 0.05
    place(
        ax,
        FancyBboxPatch(
            (x0 - 0.17, y0 - 0.012),
            n * cell_w + 0.17 + 0.008,
            h + 0.024,
            boxstyle="round,pad=0,rounding_size=0.01",
            transform=ax.transAxes,
            facecolor=(1, 1, 1, 0.78),
            edgecolor="none",
            zorder=19,
            clip_on=False,
        ),
    )
    for i in range(n):
        closeness = 1.0 - ranges[i] / radar_range
        color = _rgba(style.RADAR_HIT, 0.25 + 0.75 * closeness) if seen[i] else _rgba(style.RADAR_CLEAR, 0.25)
        place(
            ax,
            Rectangle(
                (x0 + i * cell_w, y0),
                cell_w,
                h,
                transform=ax.transAxes,
                facecolor=color,
                edgecolor=style.RADAR_OUTLINE,
                lw=0.6 * ui,
                zorder=20,
                clip_on=False,
            ),
        )
    ax.text(
        x0 - 0.01,
        y0 + h / 2,
        "radar bins",
        transform=ax.transAxes,
        ha="right",
        va="center",
        fontsize=7.5 * ui,
        color=style.MUTED_TEXT,
        zorder=20,
    )


def draw_info(ax: Any, lines: Sequence[str], ui: float = 1.0) -> None:
    """Write short status lines in the upper-left corner of ``ax`` on a translucent box."""
    ax.text(
        0.015,
        0.985,
        "\n".join(lines),
        transform=ax.transAxes,
        ha="left",
        va="top",
        fontsize=8.5 * ui,
        color=style.TEXT,
        zorder=20,
        family="monospace",
        bbox=dict(boxstyle="round,pad=0.3", facecolor=(1, 1, 1, 0.78), edgecolor="none"),
    )


#: the centre-line colour of thin shapes per face colour (:func:`add_outlines`)
_WIRE_OF = {
    style.OBSTACLE_FACE: style.WIRE,
    style.MOVING_FACE: style.MOVING_WIRE,
    style.MOVING_FACE_OFF: style.MOVING_WIRE_OFF,
}


def _rgba(color: str, alpha: float) -> tuple[float, float, float, float]:
    from matplotlib.colors import to_rgba

    return to_rgba(color, alpha)
