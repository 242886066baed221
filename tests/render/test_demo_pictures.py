"""The demo's pictures: the renderer's axes labelled with units, titles and captions inside the canvas,
the perspective panel labelled and uncropped, and a 2D run that visibly avoids."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("matplotlib")

from picture_checks import label_problems, renderer_of, text_problems  # noqa: E402

from radar_avoid_gym.cli import DEMO_RUNS, _demo_caption, demo_episode  # noqa: E402
from radar_avoid_gym.render import _backend, render_rgb  # noqa: E402
from radar_avoid_gym.render.captioned import captioned_figure, wrap_to_width  # noqa: E402

#: The demo's picture sizes (pixels): 2D, 3D (with the perspective panel).
SIZE_2D, SIZE_3D = (900, 700), (1000, 700)


def largest_deviation(traj) -> float:
    """Largest distance (m) of the path from the straight start-goal line, in the x-y plane."""
    p, s, g = traj.positions[:, :2], traj.start[:2], traj.goal[:2]
    u = (g - s) / np.linalg.norm(g - s)
    d = p - s
    return float(np.max(np.abs(d[:, 0] * u[1] - d[:, 1] * u[0])))


@pytest.fixture(scope="module")
def runs():
    out = {}
    for env_id, scenario, law in DEMO_RUNS:
        row, traj, cfg = demo_episode(env_id, scenario, law, 0)
        title, caption = _demo_caption(env_id, scenario, law, row)
        frame = traj.frame(
            title=title,
            radar_range=cfg.radar.range,
            radar_fov_deg=cfg.radar.fov_deg,
            goal_radius=cfg.task.goal_radius,
            vehicle_radius=cfg.vehicle.radius,
        )
        out[traj.dim] = (row, traj, frame, caption)
    return out


def cached_figure_of(key: tuple):
    entry = _backend._cache.get(key)
    assert entry is not None, key
    return entry


@pytest.mark.slow
def test_the_2d_demo_visibly_avoids(runs):
    row, traj, _, _ = runs[2]
    assert row.success and not row.collision
    assert largest_deviation(traj) > 3.0  # metres off the straight line: tens of pixels at the demo's scale


@pytest.mark.parametrize("dim", [2, 3])
def test_demo_renderings_label_every_axis_and_keep_texts_inside(runs, dim):
    _, _, frame, _ = runs[dim]
    w, h = SIZE_2D if dim == 2 else SIZE_3D
    img = render_rgb(frame, w, h)
    assert img.shape == (h, w, 3)
    entry = cached_figure_of(("top_down", w, h) if dim == 2 else ("views3d", True, w, h))
    fig = entry.fig
    assert label_problems(fig) == []
    assert text_problems(fig) == []
    if dim == 3:  # the perspective panel: labelled, and its box, ticks and labels inside the picture
        ax3 = entry.axes["persp"]
        assert [ax3.get_xlabel(), ax3.get_ylabel(), ax3.get_zlabel()] == ["x (m)", "y (m)", "z (m)"]
        r = renderer_of(fig)
        texts = [ax3.xaxis.label, ax3.yaxis.label, ax3.zaxis.label]
        texts += [
            t.label1
            for axis in (ax3.xaxis, ax3.yaxis, ax3.zaxis)
            for t in axis.get_major_ticks()
            if t.label1.get_visible()
            and t.label1.get_text()
            and min(axis.get_view_interval()) <= t.get_loc() <= max(axis.get_view_interval())
        ]
        for t in texts:
            box = t.get_window_extent(r)
            assert 0.0 <= box.x0 and box.x1 <= w and 0.0 <= box.y0 and box.y1 <= h, (t.get_text(), box.extents)
        # the 3D box itself: every drawn line of the axes lies inside the picture
        for line in ax3.get_lines():
            box = line.get_window_extent(r)
            if box.width > 0:
                assert box.x1 <= w + 1.0 and box.x0 >= -1.0, box.extents


@pytest.mark.parametrize("dim", [2, 3])
def test_demo_caption_stays_inside_the_canvas(runs, dim):
    _, _, frame, caption = runs[dim]
    w, h = SIZE_2D if dim == 2 else SIZE_3D
    fig = captioned_figure(render_rgb(frame, w, h), caption)
    assert text_problems(fig) == []
    shown = "".join(t.get_text() for t in fig.texts).split()
    assert shown == caption.split()  # every word, in order (wrapped, none dropped)


def test_long_captions_wrap_to_the_width():
    text = "square: start, star: goal, " * 12 + "\nsecond line"
    lines = wrap_to_width(text, 400.0, 9.0)
    assert len(lines) > 3 and lines[-1] == "second line"
    fig = captioned_figure(np.zeros((100, 420, 3), np.uint8), text)
    assert text_problems(fig) == []
    with pytest.raises(ValueError, match="width_px"):
        wrap_to_width("x", 0.0)
    with pytest.raises(ValueError, match="uint8"):
        captioned_figure(np.zeros((10, 10)), "x")
