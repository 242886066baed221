"""Renderer tests: exact image shape, something drawn, obstacles and radar bins visible, no figure leaks."""

from __future__ import annotations

import gc
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("matplotlib")

from render_fixtures import RADAR_RANGE, field_3d, forest_2d, make_frame_2d, make_frame_3d  # noqa: E402

from radar_avoid_gym.geometry.primitives import Box, Circle, Cylinder, Sphere  # noqa: E402
from radar_avoid_gym.render import (  # noqa: E402
    RenderFrame,
    cache_size,
    clear_cache,
    plot_trajectory,
    render_rgb,
    save_png,
)
from radar_avoid_gym.render._backend import MAX_CACHED_FIGURES  # noqa: E402


def reddish(img: np.ndarray) -> np.ndarray:
    """Mask of pixels in the radar-hit hue (clearly red-orange)."""
    r, g, b = (img[..., i].astype(int) for i in range(3))
    return (r - g > 50) & (r - b > 50)


def frames() -> list[RenderFrame]:
    return [make_frame_2d(forest_2d(), ranges=(15.0, 6.0, 15.0)), make_frame_3d(field_3d(), ranges=(8.0,))]


# ----------------------------------------------------------------------------- shape and content


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("size", [(640, 640), (641, 479), (320, 200), (1280, 720)])
def test_exact_shape_dtype_contiguous(dim: int, size: tuple[int, int]) -> None:
    frame = frames()[dim - 2]
    w, h = size
    img = render_rgb(frame, w, h)
    assert img.shape == (h, w, 3)
    assert img.dtype == np.uint8
    assert img.flags["C_CONTIGUOUS"]


@pytest.mark.parametrize("perspective", [True, False])
def test_3d_perspective_switch_has_exact_shape(perspective: bool) -> None:
    frame = frames()[1]
    with_p = render_rgb(frame, 500, 420, perspective=perspective)
    assert with_p.shape == (420, 500, 3) and with_p.dtype == np.uint8
    other = render_rgb(frame, 500, 420, perspective=not perspective)
    assert not np.array_equal(with_p, other)


@pytest.mark.parametrize("dim", [2, 3])
def test_image_is_not_uniform(dim: int) -> None:
    img = render_rgb(frames()[dim - 2], 400, 400)
    assert img.std() > 10.0
    assert len(np.unique(img.reshape(-1, 3), axis=0)) > 50


def test_returned_array_is_a_copy() -> None:
    frame = frames()[0]
    a = render_rgb(frame, 300, 300)
    b = render_rgb(make_frame_2d(), 300, 300)
    assert not np.shares_memory(a, b)
    assert not np.array_equal(a, b)


def test_same_frame_renders_identically() -> None:
    frame = frames()[0]
    assert np.array_equal(render_rgb(frame, 300, 300), render_rgb(frame, 300, 300))


# ----------------------------------------------------------------------------- obstacles


def test_2d_obstacle_changes_pixels() -> None:
    empty = render_rgb(make_frame_2d(), 400, 400)
    one = render_rgb(make_frame_2d((Circle((70.0, 60.0), 3.0),)), 400, 400)
    changed = np.any(empty != one, axis=2)
    assert changed.sum() > 50
    # The change is local: the disc covers a small part of the picture.
    assert changed.mean() < 0.05


def test_2d_obstacle_outside_window_is_culled() -> None:
    empty = render_rgb(make_frame_2d(), 400, 400)
    far = render_rgb(make_frame_2d((Circle((900.0, -900.0), 3.0),)), 400, 400)
    assert np.array_equal(empty, far)


@pytest.mark.parametrize(
    "shape",
    [
        Box((70.0, 55.0, 10.0), (3.0, 2.0, 10.0), 0.3),
        Cylinder((70.0, 55.0), 1.5, 0.0, 25.0),
        Sphere((70.0, 52.0, 20.0), 2.0),
    ],
    ids=["box", "cylinder", "sphere"],
)
def test_3d_obstacle_changes_pixels_in_top_and_side_views(shape: object) -> None:
    empty = render_rgb(make_frame_3d(), 640, 640, perspective=False)
    one = render_rgb(make_frame_3d((shape,)), 640, 640, perspective=False)
    changed = np.any(empty != one, axis=2)
    rows = np.nonzero(changed.any(axis=1))[0]
    # The square layout puts the top view above the side view: both must change.
    assert rows.min() < 640 * 0.5 < rows.max()


def test_3d_obstacle_off_the_vehicle_altitude_is_drawn_lighter() -> None:
    low = Box((70.0, 55.0, 2.0), (3.0, 3.0, 2.0))  # 0..4 m, vehicle at 20 m
    high = Box((70.0, 55.0, 20.0), (3.0, 3.0, 20.0))  # 0..40 m
    a = render_rgb(make_frame_3d((low,)), 640, 640, perspective=False)
    b = render_rgb(make_frame_3d((high,)), 640, 640, perspective=False)
    top = slice(0, 380)  # top view rows only
    assert a[top].astype(float).mean() > b[top].astype(float).mean()


# ----------------------------------------------------------------------------- radar


def test_2d_seen_bin_is_drawn_differently_from_a_clear_bin() -> None:
    clear = render_rgb(make_frame_2d(ranges=(15.0, 15.0, 15.0)), 500, 500)
    seen = render_rgb(make_frame_2d(ranges=(15.0, 6.0, 15.0)), 500, 500)
    assert not np.array_equal(clear, seen)
    assert reddish(seen).sum() > reddish(clear).sum() + 20


def test_2d_bins_are_drawn_in_their_own_directions() -> None:
    """Bin 0 is the clockwise-most bin: with the axis along +x it lies below (south of) the axis."""
    kw = dict(
        position=np.array([50.0, 50.0]),
        trail=np.zeros((0, 2)),
        start=np.array([50.0, 50.0]),
        goal=np.array([51.0, 50.0]),
        velocity=np.zeros(2),
    )
    right = reddish(render_rgb(make_frame_2d(ranges=(8.0, 15.0), radar_fov_deg=90.0, **kw), 500, 500))
    left = reddish(render_rgb(make_frame_2d(ranges=(15.0, 8.0), radar_fov_deg=90.0, **kw), 500, 500))
    assert right.sum() > 20 and left.sum() > 20
    row_right = np.nonzero(right)[0].mean()
    row_left = np.nonzero(left)[0].mean()
    assert row_right > row_left + 10  # image rows grow downwards, i.e. towards -y


def test_2d_nearer_hit_changes_the_picture() -> None:
    a = render_rgb(make_frame_2d(ranges=(5.0,)), 400, 400)
    b = render_rgb(make_frame_2d(ranges=(12.0,)), 400, 400)
    assert not np.array_equal(a, b)


@pytest.mark.parametrize("bins", [1, 4])
def test_3d_seen_radar_is_drawn_differently(bins: int) -> None:
    clear = render_rgb(make_frame_3d(ranges=[RADAR_RANGE] * bins), 640, 640)
    ranges = [RADAR_RANGE] * bins
    ranges[-1] = 7.0
    seen = render_rgb(make_frame_3d(ranges=ranges), 640, 640)
    assert not np.array_equal(clear, seen)
    assert reddish(seen).sum() > reddish(clear).sum() + 20


def test_nonfinite_or_over_range_readings_mean_nothing_seen() -> None:
    frame = make_frame_2d(ranges=(np.inf, np.nan, 99.0))
    assert not frame.seen.any()
    assert np.allclose(frame.radar_ranges, RADAR_RANGE)
    clear = render_rgb(make_frame_2d(ranges=(15.0, 15.0, 15.0)), 300, 300)
    assert np.array_equal(render_rgb(frame, 300, 300), clear)


@pytest.mark.parametrize("dim", [2, 3])
def test_unpointed_radar_renders(dim: int) -> None:
    make = make_frame_2d if dim == 2 else make_frame_3d
    frame = make(radar_axis=np.zeros(dim), velocity=np.zeros(dim))
    assert not frame.radar_pointed
    img = render_rgb(frame, 300, 300)
    assert img.shape == (300, 300, 3)


# ----------------------------------------------------------------------------- resources and speed


@pytest.mark.slow
def test_many_renders_do_not_leak_figures() -> None:
    import matplotlib.pyplot as plt
    from matplotlib.figure import Figure

    def live_figures() -> int:
        gc.collect()
        return sum(issubclass(type(o), Figure) for o in gc.get_objects())  # (no isinstance: dead weak proxies raise)

    two, three = frames()
    render_rgb(two, 200, 200)
    render_rgb(three, 200, 200)
    pyplot_before = len(plt.get_fignums())
    live_before = live_figures()
    for i in range(40):
        render_rgb(two if i % 2 else three, 200, 200)
    assert len(plt.get_fignums()) == pyplot_before
    assert live_figures() <= live_before
    # Many sizes: the cache stays bounded, so figures stay bounded.
    for i in range(2 * MAX_CACHED_FIGURES):
        render_rgb(two, 100 + i, 100)
    assert cache_size() <= MAX_CACHED_FIGURES
    assert live_figures() <= live_before + MAX_CACHED_FIGURES
    assert len(plt.get_fignums()) == pyplot_before
    clear_cache()
    assert cache_size() == 0


def test_repeated_renders_reuse_one_figure_per_layout() -> None:
    """What makes rendering video-friendly, checked without a wall clock (which fails under load;
    the speed itself is printed by ``radar-avoid perf``): frames of one layout and size redraw the
    same cached figure instead of building a new one."""
    clear_cache()
    for frame in frames():
        render_rgb(frame, 640, 640)
    n = cache_size()
    assert n >= 1
    for _ in range(5):
        for frame in frames():
            img = render_rgb(frame, 640, 640)
            assert img.shape == (640, 640, 3)
    assert cache_size() == n
    clear_cache()


@pytest.mark.slow
def test_package_imports_without_matplotlib_and_explains_how_to_install() -> None:
    code = (
        "import sys\n"
        "sys.modules['matplotlib'] = None\n"
        "import numpy as np\n"
        "from radar_avoid_gym.render import RenderFrame, render_rgb\n"
        "f = RenderFrame(dim=2, shapes=(), ground=False, position=[0, 0], velocity=[1, 0], radar_axis=[1, 0],\n"
        "                radar_ranges=[15.0], radar_range=15.0, radar_fov_deg=40.0, goal=[10, 0], start=[0, 0],\n"
        "                trail=np.zeros((0, 2)), goal_radius=1.0, vehicle_radius=0.3)\n"
        "try:\n"
        "    render_rgb(f)\n"
        "except ImportError as e:\n"
        "    assert 'pip install radar-avoid-gym[render]' in str(e), str(e)\n"
        "    print('hint ok')\n"
    )
    root = Path(__file__).resolve().parents[2]
    out = subprocess.run([sys.executable, "-c", code], cwd=root, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert "hint ok" in out.stdout


# ----------------------------------------------------------------------------- helpers for figure scripts


def test_save_png_round_trip(tmp_path: Path) -> None:
    from PIL import Image

    img = render_rgb(frames()[0], 240, 180)
    path = tmp_path / "frame.png"
    save_png(img, path)
    back = np.asarray(Image.open(path).convert("RGB"))
    assert np.array_equal(back, img)
    with pytest.raises(ValueError):
        save_png(img.astype(float), tmp_path / "bad.png")


def test_plot_trajectory_on_2d_and_3d_axes(tmp_path: Path) -> None:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    two, three = frames()
    fig = Figure(figsize=(9, 3))
    FigureCanvasAgg(fig)
    ax_top = fig.add_subplot(1, 3, 1)
    ax_side = fig.add_subplot(1, 3, 2)
    ax_3d = fig.add_subplot(1, 3, 3, projection="3d")
    line = plot_trajectory(ax_top, two, label="run A")
    plot_trajectory(ax_top, make_frame_2d(trail=two.trail + [0.0, 3.0]), obstacles=False, color="C3", label="run B")
    assert line is not None and line.get_label() == "run A"
    assert len(ax_top.collections) > 0  # obstacles drawn
    side = plot_trajectory(ax_side, three, view="side", vehicle=True, radar=True)
    assert side is not None
    assert plot_trajectory(ax_3d, three) is not None
    fig.canvas.draw()
    with pytest.raises(ValueError):
        plot_trajectory(ax_top, two, view="side")
    with pytest.raises(ValueError):
        plot_trajectory(ax_top, three, view="front")


# ----------------------------------------------------------------------------- frame validation


def test_frame_validation() -> None:
    with pytest.raises(ValueError):
        make_frame_2d(dim=4)
    with pytest.raises(ValueError):
        make_frame_2d(position=np.zeros(3))
    with pytest.raises(ValueError):
        make_frame_2d(trail=np.zeros((5, 3)))
    with pytest.raises(ValueError):
        make_frame_2d(ranges=())
    with pytest.raises(ValueError):
        make_frame_2d(radar_fov_deg=0.0)
    with pytest.raises(ValueError):
        make_frame_2d(goal_radius=-1.0)
    f = make_frame_2d(radar_axis=np.array([3.0, 4.0]), trail=[])
    assert np.allclose(f.radar_axis, [0.6, 0.8])
    assert f.trail.shape == (0, 2)
    with pytest.raises(TypeError):
        render_rgb("not a frame")  # type: ignore[arg-type]
    with pytest.raises(ValueError):
        render_rgb(f, 10, 10)


def test_point_obstacles_are_drawn_as_dots() -> None:
    """A radius-0 tree (the paper presets' point obstacles) is visible: a dot where it stands."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from radar_avoid_gym.render import artists, plot_trajectory, style
    from radar_avoid_gym.render.frame import RenderFrame

    frame = RenderFrame(
        dim=2,
        shapes=(Circle((5.0, 5.0), 0.0), Circle((8.0, 2.0), 1.0)),
        ground=False,
        position=np.zeros(2),
        velocity=np.zeros(2),
        radar_axis=np.zeros(2),
        radar_ranges=[15.0],
        radar_range=15.0,
        radar_fov_deg=40.0,
        goal=np.array([10.0, 10.0]),
        start=np.zeros(2),
        trail=np.zeros((0, 2)),
        goal_radius=1.0,
        vehicle_radius=0.0,
    )
    fig = Figure(figsize=(4, 4))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    plot_trajectory(ax, frame, trail=False)
    offsets = [c.get_offsets() for c in ax.collections if hasattr(c, "get_offsets") and len(c.get_offsets())]
    assert any(np.allclose(o, [[5.0, 5.0]]) for o in offsets)
    assert artists.POINT_OBSTACLE_M > 0.0 and style.policy_color("random") != style.policy_color("turn")
