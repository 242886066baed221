"""Top-down (x-y) view: the whole 2D picture, and the top panel of the 3D picture.

The view window is the bounding box of the start, goal, vehicle, trail and
radar sector tip, padded by :data:`WINDOW_PAD_M`, so a large field stays
legible; only obstacles overlapping the window are drawn.

Static obstacles are grey; moving obstacles (the frame's ``moving``) amber, over the static
ones, each with an arrow of its velocity over :data:`~radar_avoid_gym.render.style.MOVING_ARROW_S`
(1 s) from its centre or midpoint; the other vehicles of a shared field (``vehicles``) purple
discs with their paths (``vehicle_trails``). See :mod:`~radar_avoid_gym.render.style`.
"""

from __future__ import annotations

import math
from functools import lru_cache
from typing import Any

import numpy as np

from radar_avoid_gym.render import artists, style
from radar_avoid_gym.render._backend import CachedFigure, cached_figure, figure_rgb, require_matplotlib
from radar_avoid_gym.render.frame import RenderFrame
from radar_avoid_gym.render.geometry import (
    Window,
    cone_points,
    fit_aspect,
    pad_window,
    points_window,
    projected_hull,
    shape_xy_extent,
    shape_z_extent,
    top_outlines,
    windows_overlap,
)

__all__ = [
    "WINDOW_PAD_M",
    "view_window",
    "draw_top_view",
    "render_top_down",
    "status_lines",
    "ui_scale",
    "visible_moving",
    "draw_moving_top",
    "draw_others_top",
]

#: Margin (m) added on every side of the points that must be in view.
WINDOW_PAD_M = 10.0


def ui_scale(width: int, height: int) -> float:
    """Size factor for fonts, markers and lines of a ``width`` x ``height`` pixel picture.

    Grows with the square root of the size, so small pictures keep readable text.
    """
    return float(np.clip(math.sqrt(min(width, height) / style.REFERENCE_PX), 0.7, 2.0))


def view_window(frame: RenderFrame, pad: float = WINDOW_PAD_M) -> Window:
    """Horizontal window ``(xmin, xmax, ymin, ymax)`` (m) that must be visible for ``frame``.

    Covers start, goal (with its radius), vehicle, trail, the other vehicles and their trails,
    and the radar tip (vehicle + axis * range), padded by ``pad`` metres.
    """
    pts = [frame.start[:2], frame.goal[:2], frame.position[:2]]
    if len(frame.trail):
        pts.extend(frame.trail[:, :2])
    if frame.vehicles is not None:
        pts.extend(np.asarray(frame.vehicles)[:, :2])
    for t in frame.vehicle_trails:
        if len(t):
            pts.extend(np.asarray(t)[:, :2])
    if frame.radar_pointed:
        pts.append(frame.position[:2] + frame.radar_axis[:2] * frame.radar_range)
    g = frame.goal_radius
    pts.extend([frame.goal[:2] - g, frame.goal[:2] + g])
    return pad_window(points_window(np.asarray(pts)), pad)


@lru_cache(maxsize=16384)
def _extent(shape: Any) -> Window:
    return shape_xy_extent(shape)


@lru_cache(maxsize=16384)
def _top(shape: Any) -> list:
    return top_outlines(shape)


def visible_shapes(frame: RenderFrame, window: Window) -> list:
    """The obstacles of ``frame`` whose horizontal bounding box overlaps ``window``."""
    return [s for s in frame.shapes if windows_overlap(_extent(s), window)]


def visible_moving(frame: RenderFrame, window: Window) -> list[int]:
    """Indices of the moving obstacles of ``frame`` whose horizontal bounding box overlaps ``window``
    (not cached: they change from frame to frame)."""
    return [j for j, s in enumerate(frame.moving) if windows_overlap(shape_xy_extent(s), window)]


def moving_face(frame: RenderFrame, shape: Any) -> str:
    """The face colour of a moving obstacle: light in 3D when entirely above or below the vehicle."""
    if frame.dim == 3:
        z0, z1 = shape_z_extent(shape)
        m, z = frame.vehicle_radius, frame.position[2]
        if not (z0 - m <= z <= z1 + m):
            return style.MOVING_FACE_OFF
    return style.MOVING_FACE


def draw_moving_top(ax: Any, frame: RenderFrame, window: Window, ui: float = 1.0) -> None:
    """The moving obstacles of ``frame`` overlapping ``window``, top view, with their velocity arrows."""
    idx = visible_moving(frame, window)
    if not idx:
        return
    outlines, faces = [], []
    for j in idx:
        s = frame.moving[j]
        face = moving_face(frame, s)
        for o in top_outlines(s):
            outlines.append(o)
            faces.append(face)
    artists.add_outlines(ax, outlines, faces, edge=style.MOVING_EDGE, ui=ui, zorder=2.2, gid="moving_obstacles")
    if frame.moving_velocity is not None:
        refs = frame.moving_references[idx]
        artists.draw_moving_velocities(ax, refs[:, :2], frame.moving_velocity[idx, :2], ui)


def draw_others_top(ax: Any, frame: RenderFrame, ui: float = 1.0) -> None:
    """The other vehicles of ``frame`` and their paths, top view."""
    if frame.vehicle_trails:
        artists.draw_other_trails(ax, [t[:, :2] for t in frame.vehicle_trails], ui)
    if frame.vehicles is not None and len(frame.vehicles):
        artists.draw_other_vehicles(ax, frame.vehicles[:, :2], frame.vehicle_radius, ui)


def status_lines(frame: RenderFrame) -> list[str]:
    """Short text lines with the speed (m/s) and the radar reading (m)."""
    speed = float(np.linalg.norm(frame.velocity))
    seen = frame.seen
    if seen.any():
        radar = f"radar {frame.radar_ranges[seen].min():5.1f} m"
        if frame.bins > 1:
            radar += f" ({int(seen.sum())}/{frame.bins} bins)"
    else:
        radar = "radar clear"
    lines = [f"|v| {speed:4.2f} m/s", radar]
    if frame.dim == 3:
        lines.insert(1, f"z   {frame.position[2]:5.1f} m")
    return lines


def draw_top_view(
    ax: Any,
    frame: RenderFrame,
    window: Window | None = None,
    *,
    ui: float = 1.0,
    obstacles: bool = True,
    trail: bool = True,
    endpoints: bool = True,
    vehicle: bool = True,
    radar: bool = True,
    trail_color: str = style.TRAIL,
    trail_label: str | None = None,
    moving: bool = True,
) -> Any:
    """Draw the top (x-y) view of ``frame`` into the 2D axes ``ax``; does not change its limits.

    For a 3D frame, obstacles whose vertical extent holds the vehicle's
    altitude are drawn dark and the others light, and the radar cone is
    drawn as its projection onto the ground.

    :param window: region (m) used to cull obstacles; defaults to :func:`view_window`.
    :param moving: draw the moving obstacles (with their velocity arrows) and the other vehicles.
    :returns: the trail's Line2D, or None.
    """
    if window is None:
        window = view_window(frame)
    if obstacles:
        shapes = visible_shapes(frame, window)
        outlines, faces = [], []
        z = frame.position[2] if frame.dim == 3 else 0.0
        margin = frame.vehicle_radius
        for s in shapes:
            face = style.OBSTACLE_FACE
            if frame.dim == 3:
                z0, z1 = shape_z_extent(s)
                if not (z0 - margin <= z <= z1 + margin):
                    face = style.OBSTACLE_FACE_OFF
            for o in _top(s):
                outlines.append(o)
                faces.append(face)
        artists.add_outlines(ax, outlines, faces, ui=ui)
    if moving:
        draw_moving_top(ax, frame, window, ui)
        draw_others_top(ax, frame, ui)
    if radar and frame.radar_pointed:
        _draw_radar_top(ax, frame, ui)
    line = artists.draw_trail(ax, frame.trail[:, :2], ui, trail_color, trail_label) if trail else None
    if endpoints:
        artists.draw_endpoints(ax, frame.start[:2], frame.goal[:2], frame.goal_radius, ui)
    if vehicle:
        artists.draw_vehicle(ax, frame.position[:2], frame.vehicle_radius, ui)
        artists.draw_velocity(ax, frame.position[:2], frame.velocity[:2], ui)
    return line


def _draw_radar_top(ax: Any, frame: RenderFrame, ui: float) -> None:
    if frame.dim == 2:
        artists.draw_sector_bins(
            ax,
            frame.position,
            frame.radar_axis,
            frame.radar_ranges,
            frame.seen,
            frame.radar_range,
            frame.radar_fov_deg,
            ui,
        )
        return
    full, hit = radar_hulls(frame, plane=lambda p: p[:, :2])
    artists.draw_volume(ax, full, hit, ui)


def radar_hulls(frame: RenderFrame, plane: Any) -> tuple[np.ndarray, np.ndarray | None]:
    """Projected outline of the 3D radar volume to full range, and up to the nearest hit (or None).

    :param plane: maps points ``(M, 3)`` to view coordinates ``(M, 2)``.
    """
    half = math.radians(frame.radar_fov_deg) / 2
    pts = cone_points(frame.position, frame.radar_axis, half, frame.radar_range)
    full = projected_hull(plane(pts))
    seen = frame.seen
    if not seen.any():
        return full, None
    r = float(frame.radar_ranges[seen].min())
    pts_hit = frame.position + (pts - frame.position) * (r / frame.radar_range)
    return full, projected_hull(plane(pts_hit))


def style_map_axes(ax: Any, ui: float, xlabel: str = "x (m)", ylabel: str = "y (m)") -> None:
    """Background, grid, labels and tick sizes of a map-like axes (done once per cached figure)."""
    ax.set_facecolor(style.BACKGROUND)
    ax.grid(True, color=style.GRID, lw=0.6 * ui, zorder=0)
    ax.set_axisbelow(True)
    ax.tick_params(labelsize=7.5 * ui, length=2.5 * ui, pad=1.5 * ui, colors=style.MUTED_TEXT)
    ax.set_xlabel(xlabel, fontsize=8 * ui, labelpad=1.5 * ui, color=style.MUTED_TEXT)
    ax.set_ylabel(ylabel, fontsize=8 * ui, labelpad=1.5 * ui, color=style.MUTED_TEXT)
    for spine in ax.spines.values():
        spine.set_color("#9aa1ab")


def pixel_rect(fig: Any, left: float, bottom: float, width: float, height: float) -> list[float]:
    """Axes rectangle in figure fractions from a rectangle in pixels (origin bottom-left)."""
    W, H = fig.bbox.width, fig.bbox.height
    return [left / W, bottom / H, max(width, 1.0) / W, max(height, 1.0) / H]


def _build_2d(width: int, height: int) -> Any:
    ui = ui_scale(width, height)

    def build(fig: Any) -> dict[str, Any]:
        fig.set_facecolor(style.FIGURE)
        left, bottom, right, top = 44 * ui, 32 * ui, 10 * ui, 26 * ui
        ax = fig.add_axes(pixel_rect(fig, left, bottom, width - left - right, height - bottom - top))
        style_map_axes(ax, ui)
        title = fig.text(
            0.5, 1.0 - 5 * ui / height, "", ha="center", va="top", fontsize=10 * ui, color=style.TEXT, weight="bold"
        )
        return {"main": ax, "title": title}

    return build


def render_top_down(frame: RenderFrame, width: int = 640, height: int = 640) -> np.ndarray:
    """Render a 2D frame (or the top view of a 3D one) to a uint8 ``(height, width, 3)`` array."""
    require_matplotlib()
    entry: CachedFigure = cached_figure(("top_down",), width, height, _build_2d(width, height))
    ui = ui_scale(width, height)
    with entry.lock:
        ax = entry.axes["main"]
        artists.clear_axes(ax)
        window = view_window(frame)
        wpx, hpx = entry.axes_pixels("main")
        limits = fit_aspect(window, wpx, hpx)
        ax.set_xlim(limits[0], limits[1])
        ax.set_ylim(limits[2], limits[3])
        draw_top_view(ax, frame, limits, ui=ui)
        artists.draw_info(ax, status_lines(frame), ui)
        entry.axes["title"].set_text(frame.title)
        return figure_rgb(entry, width, height)
