"""Multi-view picture of a 3D frame: top view, side view and a small perspective.

* **Top view** (x-y): obstacle footprints (box footprints, cylinder and sphere
  discs, capsule stadiums), dark when their vertical extent holds the
  vehicle's altitude and light otherwise; the radar cone's ground projection.
* **Side view** (along-track s vs altitude z): s runs horizontally from the
  start towards the goal (the x axis when they are vertically aligned); the
  picture is the projection along the horizontal normal of that direction,
  so boxes and cylinders become rectangles, spheres discs and capsules thick
  lines. Only obstacles within :data:`SIDE_CORRIDOR_M` (horizontally) of the
  trail, the vehicle-to-goal line or the radar axis are drawn, otherwise a
  forest would fill the panel. The ground z = 0 is a brown band.
* **Perspective** (optional, matplotlib 3D): obstacles of the top window as
  shaded solids, trail, vehicle, goal and the radar cone as wires.

Every panel draws the moving obstacles (the frame's ``moving``) in amber with an arrow of their
velocity over 1 s from their centre or midpoint (in the side view: its along-track and vertical
components; the side view keeps those within :data:`SIDE_CORRIDOR_M` of the path), and the
other vehicles of a shared field in purple with their paths.

Every panel uses one metre per pixel-unit on both of its axes except the
perspective, whose vertical scale is stretched to at least a quarter of its
horizontal size so that low obstacles stay readable.
"""

from __future__ import annotations

import math
from functools import lru_cache
from typing import Any, Callable

import numpy as np

from radar_avoid_gym.geometry.primitives import Box, Capsule, Cylinder, Sphere
from radar_avoid_gym.render import artists, style
from radar_avoid_gym.render._backend import CachedFigure, cached_figure, figure_rgb, require_matplotlib
from radar_avoid_gym.render.frame import RenderFrame
from radar_avoid_gym.render.geometry import (
    Window,
    along_track_basis,
    clip_segment,
    box_footprint,
    cone_points,
    distance_to_polyline,
    fit_aspect,
    points_window,
    shape_xy_extent,
    shape_z_extent,
    side_outlines,
)
from radar_avoid_gym.render.top_down import (
    WINDOW_PAD_M,
    _extent,
    draw_top_view,
    moving_face,
    pixel_rect,
    radar_hulls,
    status_lines,
    style_map_axes,
    ui_scale,
    view_window,
    visible_moving,
    visible_shapes,
)

__all__ = [
    "SIDE_CORRIDOR_M",
    "SideProjection",
    "side_window",
    "side_shapes",
    "draw_side_view",
    "draw_perspective",
    "render_views3d",
]

#: Horizontal distance (m) from the path within which obstacles appear in the side view.
SIDE_CORRIDOR_M = 10.0
#: Trail points kept (evenly subsampled) for the side-view corridor test.
_MAX_CORRIDOR_POINTS = 200


class SideProjection:
    """Maps world points to side-view coordinates (s along-track, z altitude), m.

    :param frame: a 3D frame; s = 0 at its start, increasing towards its goal.
    """

    def __init__(self, frame: RenderFrame) -> None:
        self.origin, self.u = along_track_basis(frame.start, frame.goal)

    def __call__(self, points: np.ndarray) -> np.ndarray:
        """Side coordinates ``(M, 2)`` of world points ``(M, 3)``."""
        p = np.asarray(points, dtype=float).reshape(-1, 3)
        return np.stack([(p[:, :2] - self.origin) @ self.u, p[:, 2]], axis=1)

    def vector(self, v: np.ndarray) -> np.ndarray:
        """Side components (along-track, vertical) of a world vector ``(3,)``."""
        return np.array([float(v[:2] @ self.u), float(v[2])])


def _path_segments(frame: RenderFrame) -> list[tuple[np.ndarray, np.ndarray]]:
    """Horizontal segments of the path: trail, vehicle to goal and the radar axis."""
    pts = frame.trail[:, :2]
    if len(pts) > _MAX_CORRIDOR_POINTS:
        pts = pts[np.linspace(0, len(pts) - 1, _MAX_CORRIDOR_POINTS).astype(int)]
    pts = np.concatenate([frame.start[None, :2], pts, frame.position[None, :2]], axis=0)
    segs = [(pts[i], pts[i + 1]) for i in range(len(pts) - 1)]
    segs.append((frame.position[:2], frame.goal[:2]))
    if frame.radar_pointed:
        segs.append((frame.position[:2], frame.position[:2] + frame.radar_axis[:2] * frame.radar_range))
    return segs


def side_shapes(
    frame: RenderFrame, candidates: list, corridor: float = SIDE_CORRIDOR_M, extent: Callable[[Any], Window] = _extent
) -> list:
    """The ``candidates`` whose horizontal bounding circle comes within ``corridor`` m of the path.

    :param extent: a shape's horizontal bounding box (default: cached per shape).
    """
    if not candidates:
        return []
    ext = np.array([extent(s) for s in candidates])
    centers = np.stack([(ext[:, 0] + ext[:, 1]) / 2, (ext[:, 2] + ext[:, 3]) / 2], axis=1)
    radii = 0.5 * np.hypot(ext[:, 1] - ext[:, 0], ext[:, 3] - ext[:, 2])
    dist = distance_to_polyline(centers, _path_segments(frame)) - radii
    return [s for s, d in zip(candidates, dist) if d <= corridor]


def side_window(frame: RenderFrame, proj: SideProjection, pad: float = WINDOW_PAD_M) -> Window:
    """Side-view window ``(s_min, s_max, z_min, z_max)`` (m) holding start, goal, vehicle, trail and radar tip.

    The bottom sits a little below the ground (or below the lowest point).
    """
    pts = [frame.start, frame.goal, frame.position]
    if len(frame.trail):
        pts.extend(frame.trail)
    if frame.radar_pointed:
        pts.append(frame.position + frame.radar_axis * frame.radar_range)
    sz = proj(np.asarray(pts))
    s0, s1, z0, z1 = points_window(sz)
    z_floor = min(z0, 0.0) if frame.ground else z0
    return (s0 - pad, s1 + pad, z_floor - max(2.0, 0.1 * pad), z1 + pad)


def draw_side_view(
    ax: Any,
    frame: RenderFrame,
    window: Window | None = None,
    *,
    ui: float = 1.0,
    corridor: float = SIDE_CORRIDOR_M,
    obstacles: bool = True,
    trail: bool = True,
    endpoints: bool = True,
    vehicle: bool = True,
    radar: bool = True,
    trail_color: str = style.TRAIL,
    trail_label: str | None = None,
    moving: bool = True,
) -> Any:
    """Draw the side view (s, z) of a 3D ``frame`` into the 2D axes ``ax``; does not change its limits.

    :param window: side-view region (m) used to cull obstacles; defaults to :func:`side_window`.
    :param corridor: see :func:`side_shapes`, m.
    :param moving: draw the moving obstacles (with their velocity arrows) and the other vehicles.
    :returns: the trail's Line2D, or None.
    """
    from matplotlib.patches import Rectangle

    proj = SideProjection(frame)
    if window is None:
        window = side_window(frame, proj)
    if frame.ground:
        span = window[1] - window[0]
        artists.place(
            ax,
            Rectangle((window[0] - span, -1e4), 3 * span, 1e4, facecolor=style.GROUND_FACE, edgecolor="none", zorder=1),
        )
        ax.axhline(0.0, color=style.GROUND_EDGE, lw=1.4 * ui, zorder=1.5)
    if obstacles:
        shapes = side_shapes(frame, visible_shapes(frame, view_window(frame)), corridor)
        outlines = [o for s in shapes for o in side_outlines(s, proj.origin, proj.u)]
        artists.add_outlines(ax, outlines, style.OBSTACLE_FACE, ui=ui, alpha=0.8)
    if moving:
        _draw_moving_side(ax, frame, proj, corridor, ui)
    if radar and frame.radar_pointed:
        full, hit = radar_hulls(frame, plane=proj)
        artists.draw_volume(ax, full, hit, ui)
    line = None
    if trail and len(frame.trail):
        line = artists.draw_trail(ax, proj(frame.trail), ui, trail_color, trail_label)
    if endpoints:
        start, goal = proj(np.stack([frame.start, frame.goal]))
        artists.draw_endpoints(ax, start, goal, frame.goal_radius, ui)
    if vehicle:
        p = proj(frame.position)[0]
        artists.draw_vehicle(ax, p, frame.vehicle_radius, ui)
        artists.draw_velocity(ax, p, proj.vector(frame.velocity), ui)
    return line


def _draw_moving_side(ax: Any, frame: RenderFrame, proj: SideProjection, corridor: float, ui: float) -> None:
    """Moving obstacles near the path (with velocity arrows) and the other vehicles, side view."""
    if frame.moving:
        top = view_window(frame)
        cand = [frame.moving[j] for j in visible_moving(frame, top)]
        near = side_shapes(frame, cand, corridor, extent=shape_xy_extent)
        if near:
            outlines = [o for s in near for o in side_outlines(s, proj.origin, proj.u)]
            artists.add_outlines(
                ax,
                outlines,
                style.MOVING_FACE,
                edge=style.MOVING_EDGE,
                ui=ui,
                alpha=0.85,
                zorder=2.2,
                gid="moving_obstacles",
            )
            if frame.moving_velocity is not None:
                keep = {id(s) for s in near}
                idx = [j for j, s in enumerate(frame.moving) if id(s) in keep]
                refs = proj(frame.moving_references[idx])
                vel = np.array([proj.vector(v) for v in frame.moving_velocity[idx]]).reshape(-1, 2)
                artists.draw_moving_velocities(ax, refs, vel, ui)
    if frame.vehicle_trails:
        artists.draw_other_trails(ax, [proj(t) for t in frame.vehicle_trails], ui)
    if frame.vehicles is not None and len(frame.vehicles):
        artists.draw_other_vehicles(ax, proj(frame.vehicles), frame.vehicle_radius, ui)


# ----------------------------------------------------------------------------- perspective

_LIGHT = np.array([-0.35, -0.55, 0.76]) / np.linalg.norm([-0.35, -0.55, 0.76])


def _box_faces(b: Box) -> list[np.ndarray]:
    foot = box_footprint(b)
    z0, z1 = shape_z_extent(b)
    lo = np.c_[foot, np.full(4, z0)]
    hi = np.c_[foot, np.full(4, z1)]
    faces = [hi, lo[::-1]]
    for i in range(4):
        j = (i + 1) % 4
        faces.append(np.array([lo[i], lo[j], hi[j], hi[i]]))
    return faces


def _cylinder_faces(c: Cylinder, sides: int = 10) -> list[np.ndarray]:
    t = np.linspace(0, 2 * math.pi, sides, endpoint=False)
    ring = np.c_[c.center[0] + c.radius * np.cos(t), c.center[1] + c.radius * np.sin(t)]
    lo = np.c_[ring, np.full(sides, c.z_min)]
    hi = np.c_[ring, np.full(sides, c.z_max)]
    nxt = np.roll(np.arange(sides), -1)
    quads = np.stack([lo, lo[nxt], hi[nxt], hi], axis=1)  # (sides, 4, 3)
    return [hi, *quads]


def _sphere_faces(s: Sphere, lon: int = 8, lat: int = 5) -> list[np.ndarray]:
    th = np.linspace(0, 2 * math.pi, lon + 1)
    ph = np.linspace(-math.pi / 2, math.pi / 2, lat + 1)
    T, P = np.meshgrid(th, ph, indexing="ij")  # (lon+1, lat+1)
    grid = np.asarray(s.center) + s.radius * np.stack([np.cos(P) * np.cos(T), np.cos(P) * np.sin(T), np.sin(P)], -1)
    quads = np.stack([grid[:-1, :-1], grid[1:, :-1], grid[1:, 1:], grid[:-1, 1:]], axis=2)  # (lon, lat, 4, 3)
    return list(quads.reshape(-1, 4, 3))


@lru_cache(maxsize=8192)
def _solid(shape: Any) -> tuple[list[np.ndarray], np.ndarray]:
    """Faces of a 3D primitive and their brightness factor under a fixed light (cached per shape)."""
    if isinstance(shape, Box):
        faces = _box_faces(shape)
    elif isinstance(shape, Cylinder):
        faces = _cylinder_faces(shape)
    elif isinstance(shape, Sphere):
        faces = _sphere_faces(shape)
    else:
        raise TypeError(f"cannot draw {type(shape).__name__} as a solid")
    # Newell-style normal from the first three vertices (all faces are planar and convex).
    f0 = np.stack([f[0] for f in faces])
    f1 = np.stack([f[1] for f in faces])
    f2 = np.stack([f[2] for f in faces])
    n = np.cross(f1 - f0, f2 - f0)
    norm = np.linalg.norm(n, axis=1)
    lit = np.where(norm > 1e-12, np.clip(n @ _LIGHT / np.maximum(norm, 1e-12), 0.0, 1.0), 0.45)
    return faces, 0.55 + 0.45 * lit


def _shaded(brightness: np.ndarray, base: str) -> np.ndarray:
    """RGBA colours ``(F, 4)`` of faces of colour ``base`` lit by ``brightness`` in [0, 1]."""
    rgb = np.asarray(_to_rgb(base))
    k = brightness[:, None]
    return np.c_[np.clip(rgb * k + (1 - k) * 0.12, 0, 1), np.ones(len(k))]


def draw_perspective(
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
    set_limits: bool = True,
    zoom: float = 1.0,
    moving: bool = True,
) -> Any:
    """Draw a 3D ``frame`` into a matplotlib 3D axes ``ax`` (``projection="3d"``).

    :param window: horizontal region (m) whose obstacles are drawn; defaults to :func:`view_window`.
    :param moving: draw the moving obstacles (with their velocity arrows) and the other vehicles.
    :param set_limits: set the axes limits and box aspect to the window (otherwise
        matplotlib autoscales to the lines and markers only).
    :param zoom: magnification of the 3D box inside its axes (with ``set_limits``).
    :returns: the trail's Line3D, or None.

    The axes' ``computed_zorder`` is switched off so that the trail, vehicle and
    goal are drawn over the obstacles (mplot3d sorts whole collections by depth,
    which would otherwise hide the trail behind the obstacle collection).
    """
    from mpl_toolkits.mplot3d.art3d import Line3DCollection, Poly3DCollection

    if window is None:
        window = view_window(frame)
    ax.computed_zorder = False
    path_top = max(
        float(frame.position[2]),
        float(frame.start[2]),
        float(frame.goal[2]),
        float(frame.trail[:, 2].max()) if len(frame.trail) else 0.0,
    )
    z_top = path_top + 5.0  # shown up to here, and up to obstacle tops capped at path_top + 30 m
    if frame.ground:
        x0, x1, y0, y1 = window
        ground = np.array([[x0, y0, 0.0], [x1, y0, 0.0], [x1, y1, 0.0], [x0, y1, 0.0]])
        ax.add_collection3d(
            Poly3DCollection([ground], facecolors=[(*_to_rgb(style.GROUND_FACE), 0.45)], edgecolors="none", zorder=0),
            autolim=False,
        )
    if obstacles:
        faces: list[np.ndarray] = []
        colors: list = []
        wires: list = []
        z = frame.position[2]
        for s in visible_shapes(frame, window):
            z0, z1 = shape_z_extent(s)
            base = (
                style.OBSTACLE_FACE
                if z0 - frame.vehicle_radius <= z <= z1 + frame.vehicle_radius
                else style.OBSTACLE_FACE_OFF
            )
            if isinstance(s, Capsule):
                part = clip_segment(s.a, s.b, window)  # the window's part only: the box holds every line
                if part is not None:
                    wires.append(part)
                continue
            f, brightness = _solid(s)
            faces.extend(f)
            colors.append(_shaded(brightness, base))
            z_top = max(z_top, min(z1, path_top + 30.0))
        if faces:
            # autolim=False: mplot3d pads ragged faces into an array whose padding it then
            # reads when autoscaling (garbage limits, sometimes NaN); limits are set below.
            ax.add_collection3d(
                Poly3DCollection(
                    faces,
                    facecolors=np.concatenate(colors),
                    edgecolors=(0.15, 0.17, 0.2, 0.35),
                    linewidths=0.25 * ui,
                    zorder=1,
                ),
                autolim=False,
            )
        if wires:
            ax.add_collection3d(
                Line3DCollection(wires, colors=style.WIRE, linewidths=1.6 * ui, zorder=1.5), autolim=False
            )
    if moving:
        _draw_moving_perspective(ax, frame, window, ui)
    if radar and frame.radar_pointed:
        _draw_cone_wire(ax, frame, ui)
    line = None
    if trail and len(frame.trail):
        (line,) = ax.plot(
            frame.trail[:, 0],
            frame.trail[:, 1],
            frame.trail[:, 2],
            color=trail_color,
            lw=1.6 * ui,
            label=trail_label,
            zorder=3,
        )
    if endpoints:
        ax.plot(*[[v] for v in frame.goal], marker="*", ms=11 * ui, color=style.GOAL, ls="none", zorder=4)
        ax.plot(*[[v] for v in frame.start], marker="s", ms=6 * ui, mfc="none", mec=style.START, ls="none", zorder=4)
    if vehicle:
        p = frame.position
        ax.plot(
            [p[0]],
            [p[1]],
            [p[2]],
            marker="o",
            ms=6 * ui,
            mfc=style.VEHICLE,
            mec=style.VEHICLE_EDGE,
            ls="none",
            zorder=5,
        )
        if frame.ground:  # drop line to the ground: reads the altitude at a glance
            ax.plot([p[0], p[0]], [p[1], p[1]], [0.0, p[2]], color=style.VEHICLE, lw=0.8 * ui, ls=":", zorder=3)
    if set_limits:
        x0, x1, y0, y1 = window
        z0 = 0.0 if frame.ground else float(min(frame.position[2], frame.start[2], frame.goal[2])) - 5.0
        ax.set_xlim(x0, x1)
        ax.set_ylim(y0, y1)
        ax.set_zlim(z0, max(z_top, z0 + 1.0))
        horiz = max(x1 - x0, y1 - y0)
        ax.set_box_aspect((x1 - x0, y1 - y0, max(z_top - z0, 0.25 * horiz)), zoom=zoom)
    return line


def _draw_moving_perspective(ax: Any, frame: RenderFrame, window: Window, ui: float) -> None:
    """Moving obstacles of the window (spheres as solids, capsules as wires, velocity arrows) and
    the other vehicles with their paths, in perspective."""
    from mpl_toolkits.mplot3d.art3d import Line3DCollection, Poly3DCollection

    idx = visible_moving(frame, window) if frame.moving else []
    faces: list[np.ndarray] = []
    colors: list = []
    wires: list = []
    for j in idx:
        s = frame.moving[j]
        if isinstance(s, Capsule):
            wires.append((s.a, s.b))
            continue
        f, brightness = _solid.__wrapped__(s)  # not cached: moving shapes change every frame
        faces.extend(f)
        colors.append(_shaded(brightness, moving_face(frame, s)))
    if faces:
        solids = Poly3DCollection(
            faces,
            facecolors=np.concatenate(colors),
            edgecolors=(0.48, 0.32, 0.0, 0.35),
            linewidths=0.25 * ui,
            zorder=1.2,
        )
        solids.set_gid("moving_obstacles")
        ax.add_collection3d(solids, autolim=False)
    if wires:
        lines = Line3DCollection(wires, colors=style.MOVING_FACE, linewidths=2.2 * ui, zorder=1.6)
        lines.set_gid("moving_obstacles")
        ax.add_collection3d(lines, autolim=False)
    if idx and frame.moving_velocity is not None:
        refs = frame.moving_references[idx]
        vel = frame.moving_velocity[idx] * style.MOVING_ARROW_S
        go = np.linalg.norm(vel, axis=1) > 1e-9
        if go.any():
            q = ax.quiver(
                refs[go, 0],
                refs[go, 1],
                refs[go, 2],
                vel[go, 0],
                vel[go, 1],
                vel[go, 2],
                color=style.MOVING_VELOCITY,
                linewidths=1.2 * ui,
                arrow_length_ratio=0.3,
                zorder=2.5,
            )
            q.set_gid("moving_velocity")
    for t in frame.vehicle_trails:
        if len(t) > 1:
            (tl,) = ax.plot(t[:, 0], t[:, 1], t[:, 2], color=style.OTHER_TRAIL, lw=1.3 * ui, zorder=2.8)
            tl.set_gid("other_trails")
    if frame.vehicles is not None and len(frame.vehicles):
        v = frame.vehicles
        (mk,) = ax.plot(
            v[:, 0],
            v[:, 1],
            v[:, 2],
            marker="o",
            ms=5.5 * ui,
            mfc=style.OTHER_VEHICLE,
            mec=style.OTHER_VEHICLE_EDGE,
            ls="none",
            zorder=4.5,
        )
        mk.set_gid("other_vehicles")


def _draw_cone_wire(ax: Any, frame: RenderFrame, ui: float) -> None:
    from mpl_toolkits.mplot3d.art3d import Line3DCollection

    half = math.radians(frame.radar_fov_deg) / 2
    seen = frame.seen
    r = float(frame.radar_ranges[seen].min()) if seen.any() else frame.radar_range
    color = style.RADAR_HIT if seen.any() else style.RADAR_CLEAR
    pts = cone_points(frame.position, frame.radar_axis, half, r, rings=1, per_ring=16)
    apex, rim = pts[0], pts[2:]
    segs = [(apex, rim[i]) for i in range(0, len(rim), 4)]
    segs += [(rim[i], rim[(i + 1) % len(rim)]) for i in range(len(rim))]
    ax.add_collection3d(Line3DCollection(segs, colors=color, linewidths=1.0 * ui, zorder=2), autolim=False)


def _to_rgb(color: str) -> tuple[float, float, float]:
    from matplotlib.colors import to_rgb

    return to_rgb(color)


# ----------------------------------------------------------------------------- layout and rendering


#: Magnification of the perspective panel's 3D box in its axes: the box, its tick labels and axis
#: labels stay inside the panel (and the picture) at any view direction.
PERSPECTIVE_ZOOM = 0.92


def _layout(width: int, height: int, perspective: bool) -> dict[str, tuple[float, float, float, float]]:
    """Pixel rectangles (left, bottom, width, height) of the panels, bottom-left origin.

    Landscape pictures (width >= 1.5 height) put the top view on the left and
    the side view (and perspective) on the right; others put the top view (and
    perspective) above a full-width side view.
    """
    ui = ui_scale(width, height)
    title = 26 * ui
    ml, mb, gap = 44 * ui, 32 * ui, 10 * ui
    H = height - title
    rects: dict[str, tuple[float, float, float, float]] = {}
    if width >= 1.5 * height:
        left_w = min(width * 0.5, H + ml)
        rects["top"] = (ml, mb, left_w - ml - gap, H - mb)
        right_x = left_w + ml
        right_w = width - right_x - gap
        if perspective:
            half = H / 2
            rects["side"] = (right_x, half + mb, right_w, half - mb - gap)
            rects["persp"] = (left_w, 0, width - left_w, half)
        else:
            rects["side"] = (right_x, mb, right_w, H - mb)
    else:
        side_h = 0.36 * H
        top_h = H - side_h
        top_w = width * (0.62 if perspective else 1.0)
        rects["top"] = (ml, side_h + mb, top_w - ml - gap, top_h - mb - gap / 2)
        if perspective:
            rects["persp"] = (top_w - gap, side_h + mb * 0.5, width - top_w + gap, top_h - mb * 0.5)
        rects["side"] = (ml, mb, width - ml - gap, side_h - mb - gap / 2)
    return rects


def _build_3d(width: int, height: int, perspective: bool) -> Callable[[Any], dict[str, Any]]:
    ui = ui_scale(width, height)

    def build(fig: Any) -> dict[str, Any]:
        from matplotlib.ticker import MaxNLocator

        fig.set_facecolor(style.FIGURE)
        rects = _layout(width, height, perspective)
        axes: dict[str, Any] = {}
        axes["top"] = fig.add_axes(pixel_rect(fig, *rects["top"]))
        style_map_axes(axes["top"], ui)
        axes["side"] = fig.add_axes(pixel_rect(fig, *rects["side"]))
        style_map_axes(axes["side"], ui, xlabel="along-track s (m), start \u2192 goal", ylabel="z (m)")
        if perspective:
            ax3 = fig.add_axes(pixel_rect(fig, *rects["persp"]), projection="3d")
            ax3.set_facecolor(style.FIGURE)
            ax3.tick_params(labelsize=5.5 * ui, pad=-1.5 * ui, colors=style.MUTED_TEXT)
            for axis, name in ((ax3.xaxis, "x (m)"), (ax3.yaxis, "y (m)"), (ax3.zaxis, "z (m)")):
                axis.set_pane_color((0.96, 0.96, 0.94, 1.0))
                axis.set_major_locator(MaxNLocator(3))
                axis._axinfo["grid"]["linewidth"] = 0.4 * ui
                axis.set_label_text(name, fontsize=6.5 * ui, color=style.MUTED_TEXT)
                axis.labelpad = -3.0 * ui
            axes["persp"] = ax3
        axes["title"] = fig.text(
            0.5, 1.0 - 5 * ui / height, "", ha="center", va="top", fontsize=10 * ui, color=style.TEXT, weight="bold"
        )
        return axes

    return build


def render_views3d(frame: RenderFrame, width: int = 640, height: int = 640, *, perspective: bool = True) -> np.ndarray:
    """Render a 3D frame as top + side (+ perspective) views to a uint8 ``(height, width, 3)`` array.

    :param perspective: add the small matplotlib-3D perspective panel (slower).
    """
    if frame.dim != 3:
        raise ValueError("render_views3d needs a 3D frame")
    require_matplotlib()
    entry: CachedFigure = cached_figure(
        ("views3d", bool(perspective)), width, height, _build_3d(width, height, perspective)
    )
    ui = ui_scale(width, height)
    with entry.lock:
        top, side = entry.axes["top"], entry.axes["side"]
        artists.clear_axes(top)
        artists.clear_axes(side)
        window = view_window(frame)
        limits = fit_aspect(window, *entry.axes_pixels("top"))
        top.set_xlim(limits[0], limits[1])
        top.set_ylim(limits[2], limits[3])
        draw_top_view(top, frame, limits, ui=ui)
        artists.draw_info(top, status_lines(frame), ui)
        if frame.bins > 1:
            artists.draw_bin_strip(top, frame.radar_ranges, frame.seen, frame.radar_range, ui)

        proj = SideProjection(frame)
        swin = fit_aspect(side_window(frame, proj), *entry.axes_pixels("side"), anchor_bottom=True)
        side.set_xlim(swin[0], swin[1])
        side.set_ylim(swin[2], swin[3])
        draw_side_view(side, frame, swin, ui=ui)

        if perspective:
            ax3 = entry.axes["persp"]
            artists.clear_axes(ax3)
            heading = math.degrees(math.atan2(proj.u[1], proj.u[0]))
            ax3.view_init(elev=26, azim=heading - 125)
            draw_perspective(ax3, frame, window, ui=ui, zoom=PERSPECTIVE_ZOOM)
        entry.axes["title"].set_text(frame.title)
        return figure_rgb(entry, width, height)
