"""Headless renderers: RGB arrays of 2D and 3D episodes, and helpers for figure scripts.

Matplotlib is an optional dependency (``pip install radar-avoid-gym[render]``);
this package imports without it and raises an ImportError with that hint when
a drawing function is called. Rendering never touches :mod:`matplotlib.pyplot`
or the global backend: figures are drawn on an Agg canvas, so it works on a
machine without a display.

Typical use from an environment::

    from radar_avoid_gym.render import RenderFrame, render_rgb

    frame = RenderFrame(dim=2, shapes=world_shapes, ground=False, position=p, velocity=v,
                        radar_axis=axis, radar_ranges=ranges, radar_range=15.0, radar_fov_deg=40.0,
                        goal=goal, start=start, trail=trail, goal_radius=2.0, vehicle_radius=0.3)
    rgb = render_rgb(frame, 640, 640)   # uint8 (640, 640, 3)

Modules: :mod:`.frame` (what to draw), :mod:`.top_down` (2D map and the top
view), :mod:`.views3d` (side view, perspective and the 3D multi-view layout),
:mod:`.geometry` (pure-numpy outlines and windows), :mod:`.artists`
(matplotlib drawing blocks), :mod:`.style` (colours), :mod:`.api` (entry points).
"""

from radar_avoid_gym.render._backend import cache_size, clear_cache
from radar_avoid_gym.render.api import PERSPECTIVE_MIN_WIDTH_PX, plot_trajectory, render_rgb, save_png
from radar_avoid_gym.render.frame import RenderFrame

__all__ = [
    "RenderFrame",
    "render_rgb",
    "plot_trajectory",
    "save_png",
    "clear_cache",
    "cache_size",
    "PERSPECTIVE_MIN_WIDTH_PX",
]
