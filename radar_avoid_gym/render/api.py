"""Public entry points: :func:`render_rgb`, :func:`plot_trajectory`, :func:`save_png`."""

from __future__ import annotations

import os
from typing import Any

import numpy as np

from radar_avoid_gym.render._backend import require_matplotlib
from radar_avoid_gym.render.frame import RenderFrame
from radar_avoid_gym.render.geometry import Window, fit_aspect
from radar_avoid_gym.render.top_down import draw_top_view, render_top_down, view_window
from radar_avoid_gym.render.views3d import (
    SideProjection,
    draw_perspective,
    draw_side_view,
    render_views3d,
    side_window,
)

__all__ = ["render_rgb", "plot_trajectory", "save_png", "PERSPECTIVE_MIN_WIDTH_PX"]

#: With ``perspective=None``, 3D pictures at least this wide (pixels) get the perspective panel.
PERSPECTIVE_MIN_WIDTH_PX = 960


def render_rgb(
    frame: RenderFrame, width: int = 640, height: int = 640, *, perspective: bool | None = None
) -> np.ndarray:
    """Render ``frame`` headlessly (matplotlib Agg) to a uint8 RGB array of shape ``(height, width, 3)``.

    2D frames give a top-down map; 3D frames a top view and a side view, plus a
    small 3D perspective panel when ``perspective`` is true (``None``: only when
    ``width >= PERSPECTIVE_MIN_WIDTH_PX``, as the panel costs about 25 ms).
    One figure per layout and size is cached and reused, so no figure leaks.

    :param frame: what to draw.
    :param width: image width, pixels (>= 32).
    :param height: image height, pixels (>= 32).
    :param perspective: 3D only; see above. Ignored for 2D frames.
    :raises ImportError: when matplotlib is not installed (``pip install radar-avoid-gym[render]``).
    """
    width, height = int(width), int(height)
    if width < 32 or height < 32:
        raise ValueError(f"render_rgb needs at least 32 x 32 pixels, got {width} x {height}")
    if not isinstance(frame, RenderFrame):
        raise TypeError(f"render_rgb needs a RenderFrame, got {type(frame).__name__}")
    if frame.dim == 2:
        return render_top_down(frame, width, height)
    if perspective is None:
        perspective = width >= PERSPECTIVE_MIN_WIDTH_PX
    return render_views3d(frame, width, height, perspective=bool(perspective))


def plot_trajectory(
    ax: Any,
    frame: RenderFrame,
    *,
    view: str = "top",
    window: Window | None = None,
    obstacles: bool = True,
    trail: bool = True,
    endpoints: bool = True,
    vehicle: bool = False,
    radar: bool = False,
    color: str | None = None,
    label: str | None = None,
    set_limits: bool = True,
    moving: bool | None = None,
) -> Any:
    """Draw obstacles and the trail of ``frame`` on a caller's matplotlib axes (for figure scripts).

    On a 3D axes (``projection="3d"``) the frame is drawn in perspective; on a
    2D axes a 2D frame is drawn top-down and a 3D frame as its ``view``:
    ``"top"`` (x-y) or ``"side"`` (along-track s vs altitude z, see
    :mod:`~radar_avoid_gym.render.views3d`). Call it once per run with
    ``obstacles=False`` after the first to overlay several trails.

    :param window: region (m) to show, in the plane of the view; defaults to the
        frame's view window (start, goal, trail, padded 10 m).
    :param obstacles: draw the obstacles overlapping the window.
    :param trail: draw the trail.
    :param endpoints: draw start and goal.
    :param vehicle: draw the vehicle and its velocity arrow.
    :param radar: draw the radar sector/cone.
    :param color: trail colour (matplotlib colour); default the package's trail blue.
    :param label: legend label of the trail.
    :param set_limits: set the axes limits to the window, grown to the axes' shape
        (equal aspect; the box shrinks if a later layout change reshapes the axes).
    :param moving: draw the frame's moving obstacles (amber, with velocity arrows) and other
        vehicles (purple, with their paths); default: as ``obstacles``.
    :returns: the trail's line artist, or None.
    """
    require_matplotlib()
    from radar_avoid_gym.render import style

    kw: dict[str, Any] = dict(
        obstacles=obstacles,
        trail=trail,
        endpoints=endpoints,
        vehicle=vehicle,
        radar=radar,
        trail_color=color or style.TRAIL,
        trail_label=label,
        moving=obstacles if moving is None else bool(moving),
    )
    if getattr(ax, "name", "") == "3d":
        if frame.dim != 3:
            raise ValueError("a 3D axes needs a 3D frame")
        return draw_perspective(ax, frame, window, set_limits=set_limits, **kw)
    if view not in ("top", "side"):
        raise ValueError(f"view must be 'top' or 'side', got {view!r}")
    if view == "side" and frame.dim != 3:
        raise ValueError("the side view needs a 3D frame")
    if window is None:
        window = side_window(frame, SideProjection(frame)) if view == "side" else view_window(frame)
    if set_limits:
        # Grow the window to the axes' shape first, so that the obstacles culled
        # against it are exactly those in sight.
        window = fit_aspect(window, ax.bbox.width, ax.bbox.height, anchor_bottom=(view == "side"))
        ax.set_xlim(window[0], window[1])
        ax.set_ylim(window[2], window[3])
        ax.set_aspect("equal", adjustable="box")
    if view == "side":
        return draw_side_view(ax, frame, window, **kw)
    return draw_top_view(ax, frame, window, **kw)


def save_png(rgb: np.ndarray, path: str | os.PathLike) -> None:
    """Write a uint8 ``(H, W, 3)`` (or ``(H, W, 4)``) image to ``path`` as PNG (pillow, else matplotlib).

    :raises ValueError: for an array of another shape or dtype.
    """
    arr = np.asarray(rgb)
    if arr.dtype != np.uint8 or arr.ndim != 3 or arr.shape[2] not in (3, 4):
        raise ValueError(f"save_png needs a uint8 (H, W, 3|4) array, got {arr.dtype} {arr.shape}")
    arr = np.ascontiguousarray(arr)
    try:
        from PIL import Image
    except ImportError:
        require_matplotlib()
        import matplotlib.image

        matplotlib.image.imsave(os.fspath(path), arr, format="png")
        return
    Image.fromarray(arr).save(os.fspath(path), format="PNG")
