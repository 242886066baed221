"""Moving obstacles and other vehicles in the pictures; their recording in trajectories and episode files."""

from __future__ import annotations

import json
import zipfile

import numpy as np
import pytest

pytest.importorskip("matplotlib")

from radar_avoid_gym.geometry.primitives import Capsule, Circle, Polygon, Segment, Sphere
from radar_avoid_gym.render import plot_trajectory, render_rgb, style
from radar_avoid_gym.render._backend import cached_figure
from radar_avoid_gym.render.frame import reference_point
from render_fixtures import field_3d, forest_2d, make_frame_2d, make_frame_3d

W, H = 640, 480


def _rgb(color: str) -> np.ndarray:
    from matplotlib.colors import to_rgb

    return np.round(np.array(to_rgb(color)) * 255.0)


def _mask(img: np.ndarray, color: str, tol: float = 14.0) -> np.ndarray:
    """Pixels within ``tol`` (per channel) of ``color``."""
    return np.all(np.abs(img.astype(float) - _rgb(color)) <= tol, axis=2)


def _axes(key: tuple, name: str):
    """The axes ``name`` of the renderer's cached figure ``key`` (it keeps the last frame's artists)."""
    return cached_figure(key, W, H, build=None).axes[name]


def _pixel(ax, x: float, y: float) -> tuple[float, float]:
    """(row, column) of data point (x, y) of ``ax`` in the rendered image."""
    px, py = ax.transData.transform((x, y))
    return H - py, px


def _gid(ax, gid: str) -> list:
    return [a for a in (*ax.patches, *ax.collections, *ax.lines, *ax.artists) if a.get_gid() == gid]


# 2D: a moving disc below the route (away from the radar sector), a moving wall, two other vehicles
MOVING_2D = (Circle((60.0, 30.0), 3.0), Segment((20.0, 70.0), (30.0, 72.0), 0.4))
VEL_2D = np.array([[0.0, 4.0], [2.0, 0.0]])
OTHERS_2D = np.array([[25.0, 40.0], [80.0, 60.0]])
TRAILS_2D = (
    np.c_[np.linspace(5.0, 25.0, 20), np.full(20, 40.0)],
    np.c_[np.linspace(95.0, 80.0, 20), np.full(20, 60.0)],
)


def _frame_2d(**kw):
    args = dict(
        shapes=forest_2d(40), moving=MOVING_2D, moving_velocity=VEL_2D, vehicles=OTHERS_2D, vehicle_trails=TRAILS_2D
    )
    args.update(kw)
    return make_frame_2d(**args)


# ----------------------------------------------------------------------------- the frame's fields
def test_empty_fields_leave_the_pictures_unchanged():
    shapes = forest_2d(40)
    plain = render_rgb(make_frame_2d(shapes), W, H)
    empty = make_frame_2d(
        shapes, moving=(), moving_velocity=np.zeros((0, 2)), vehicles=np.zeros((0, 2)), vehicle_trails=()
    )
    assert np.array_equal(plain, render_rgb(empty, W, H))
    shapes3 = field_3d(30)
    plain3 = render_rgb(make_frame_3d(shapes3), 1000, 600)
    empty3 = make_frame_3d(shapes3, moving=(), moving_velocity=None, vehicles=None)
    assert np.array_equal(plain3, render_rgb(empty3, 1000, 600))


@pytest.mark.parametrize(
    "kw, needle",
    [
        (dict(moving=(Polygon.rectangle((10, 10), 2, 2),)), "RenderFrame.moving[0] must be a Circle or Segment in 2D"),
        (dict(moving=(Sphere((1, 1, 1), 1.0),)), "RenderFrame.moving[0] must be a Circle or Segment"),
        (dict(moving=5), "RenderFrame.moving must be a sequence"),
        (
            dict(moving=MOVING_2D, moving_velocity=np.zeros((3, 2))),
            "RenderFrame.moving_velocity must have shape (2, 2)",
        ),
        (
            dict(moving=MOVING_2D, moving_velocity=np.zeros((2, 3))),
            "RenderFrame.moving_velocity must have shape (2, 2)",
        ),
        (dict(moving=MOVING_2D, moving_velocity=[[0, np.nan], [0, 0]]), "RenderFrame.moving_velocity must be finite"),
        (dict(moving=MOVING_2D, moving_velocity="fast"), "RenderFrame.moving_velocity must be a real array"),
        (dict(vehicles=np.zeros((2, 3))), "RenderFrame.vehicles must have shape (n, 2)"),
        (dict(vehicles=[[np.inf, 0.0]]), "RenderFrame.vehicles must be finite"),
        (
            dict(vehicles=OTHERS_2D, vehicle_trails=(TRAILS_2D[0],)),
            "RenderFrame.vehicle_trails must hold one trail per other vehicle (2), got 1",
        ),
        (dict(vehicle_trails=TRAILS_2D), "one trail per other vehicle (0)"),
        (
            dict(vehicles=OTHERS_2D, vehicle_trails=(TRAILS_2D[0], np.zeros((4, 3)))),
            "RenderFrame.vehicle_trails[1] must have shape (T, 2)",
        ),
    ],
)
def test_bad_moving_or_vehicle_fields_are_named(kw, needle):
    with pytest.raises(ValueError) as e:
        make_frame_2d(**kw)
    assert needle in str(e.value)


def test_3d_frame_takes_spheres_and_capsules_only():
    make_frame_3d(moving=(Sphere((50, 40, 20), 2.0), Capsule((0, 0, 5), (3, 0, 5), 0.5)))
    with pytest.raises(ValueError, match=r"RenderFrame\.moving\[0\] must be a Sphere or Capsule in 3D"):
        make_frame_3d(moving=(Circle((1, 1), 1.0),))


def test_fields_are_normalised():
    f = _frame_2d(vehicle_trails=(np.r_[TRAILS_2D[0], [[np.nan, 1.0]]], TRAILS_2D[1]))
    assert f.moving == MOVING_2D and f.moving_velocity.dtype == float
    assert len(f.vehicle_trails[0]) == 20  # the non-finite row is dropped, as in ``trail``
    np.testing.assert_allclose(f.moving_references, [[60.0, 30.0], [25.0, 71.0]])
    assert make_frame_2d().moving_references.shape == (0, 2)
    np.testing.assert_allclose(reference_point(Capsule((0, 0, 0), (2, 4, 6), 1.0)), [1.0, 2.0, 3.0])


# ----------------------------------------------------------------------------- 2D pictures
def test_2d_moving_obstacle_drawn_in_its_colour_where_it_is():
    img = render_rgb(_frame_2d(), W, H)
    base = render_rgb(make_frame_2d(), W, H)
    moving, still = _mask(img, style.MOVING_FACE), _mask(base, style.MOVING_FACE)
    assert not still.any()  # the colour is the movers' own
    assert moving.sum() > 100
    r, c = _pixel(_axes(("top_down",), "main"), 60.0, 30.0)  # the disc's centre (3 m radius: many pixels)
    rows, cols = np.nonzero(moving)
    near = (np.abs(rows - r) < 25) & (np.abs(cols - c) < 25)
    assert near.sum() > 0.5 * moving.sum()  # most of the amber is the disc's, around its centre
    assert moving[int(round(r)) - 3 : int(round(r)) + 4, int(round(c)) - 3 : int(round(c)) + 4].any()
    # never the static grey there
    assert not _mask(img, style.OBSTACLE_FACE, 6)[int(r) - 2 : int(r) + 3, int(c) - 2 : int(c) + 3].any()


def test_2d_velocity_arrows_are_one_second_long_from_the_reference_point():
    render_rgb(_frame_2d(), W, H)
    ax = _axes(("top_down",), "main")
    arrows = _gid(ax, "moving_velocity")
    assert len(arrows) == 2
    for arrow, shape, v in zip(arrows, MOVING_2D, VEL_2D):
        path = arrow.get_path()  # data coordinates; CLOSEPOLY vertices carry no position
        verts = path.vertices if path.codes is None else path.vertices[path.codes != path.CLOSEPOLY]
        ref = reference_point(shape)
        tip = verts[np.argmax(np.linalg.norm(verts - ref, axis=1))]
        want = ref + v * style.MOVING_ARROW_S
        # the stroked head ends at ``want``: its outline stops a line width short (a pixel or two)
        gap = np.linalg.norm(ax.transData.transform(tip) - ax.transData.transform(want))
        assert gap < 4.0, (tip, want)
        np.testing.assert_allclose((tip - ref) / np.linalg.norm(tip - ref), v / np.linalg.norm(v), atol=0.02)
        assert np.allclose(verts[0], ref)  # drawn from the reference point
    # a still obstacle gets no arrow; without velocities, none at all
    render_rgb(_frame_2d(moving_velocity=np.array([[0.0, 0.0], [1.0, 0.0]])), W, H)
    assert len(_gid(ax, "moving_velocity")) == 1
    render_rgb(_frame_2d(moving_velocity=None), W, H)
    assert _gid(ax, "moving_velocity") == [] and _gid(ax, "moving_obstacles")


def test_2d_other_vehicles_and_their_trails():
    img = render_rgb(_frame_2d(), W, H)
    ax = _axes(("top_down",), "main")
    assert _gid(ax, "other_vehicles") and _gid(ax, "other_trails")
    purple = _mask(img, style.OTHER_VEHICLE, 20)
    assert not _mask(render_rgb(make_frame_2d(), W, H), style.OTHER_VEHICLE, 20).any()
    for x, y in OTHERS_2D:
        r, c = (int(round(v)) for v in _pixel(ax, x, y))
        assert purple[r - 3 : r + 4, c - 3 : c + 4].any(), (x, y)


def test_plot_trajectory_draws_movers_with_the_obstacles_only():
    from matplotlib.figure import Figure

    fig = Figure(figsize=(4, 3))
    ax = fig.add_subplot()
    frame = _frame_2d()
    plot_trajectory(ax, frame)
    assert len(_gid(ax, "moving_velocity")) == 2 and _gid(ax, "other_vehicles")
    ax2 = fig.add_subplot(2, 1, 2)
    plot_trajectory(ax2, frame, obstacles=False)
    assert not _gid(ax2, "moving_velocity") and not _gid(ax2, "moving_obstacles")
    plot_trajectory(ax2, frame, obstacles=False, moving=True)
    assert _gid(ax2, "moving_obstacles")


# ----------------------------------------------------------------------------- 3D pictures
MOVING_3D = (
    Sphere((60.0, 40.0, 20.0), 3.0),
    Capsule((20.0, 55.0, 19.0), (30.0, 57.0, 21.0), 0.5),
    Sphere((45.0, 68.0, 45.0), 2.0),
)  # the last far above the vehicle (z 20) and off the side corridor
VEL_3D = np.array([[0.0, 4.0, 0.0], [2.0, 0.0, 1.0], [3.0, 0.0, 0.0]])


def _frame_3d(**kw):
    args = dict(
        moving=MOVING_3D,
        moving_velocity=VEL_3D,
        vehicles=np.array([[25.0, 45.0, 20.0]]),
        vehicle_trails=(np.c_[np.linspace(5, 25, 10), np.full(10, 45.0), np.full(10, 20.0)],),
    )
    args.update(kw)
    return make_frame_3d(field_3d(20), **args)


@pytest.mark.parametrize("perspective", [False, True])
def test_3d_moving_obstacles_in_every_view(perspective):
    width = 1000
    base = render_rgb(make_frame_3d(field_3d(20)), width, H, perspective=perspective)
    img = render_rgb(_frame_3d(), width, H, perspective=perspective)  # last: the cached axes keep its artists
    assert not _mask(base, style.MOVING_FACE).any()
    amber = _mask(img, style.MOVING_FACE, 30)
    assert amber.sum() > 100
    assert _mask(img, style.MOVING_FACE_OFF, 10).any()  # the sphere above the vehicle is drawn light
    entry = cached_figure(("views3d", perspective), width, H, build=None)
    top, side = entry.axes["top"], entry.axes["side"]
    px, py = top.transData.transform((60.0, 40.0))
    r, c = int(round(H - py)), int(round(px))
    assert amber[r - 3 : r + 4, c - 3 : c + 4].any()  # the sphere's footprint where it is
    assert len(_gid(top, "moving_velocity")) == 3
    assert _gid(side, "moving_obstacles")  # the sphere beside the route and the capsule are in the corridor
    # side arrows: along-track and vertical components only; the sphere crossing at right angles has none
    assert len(_gid(side, "moving_velocity")) == 1
    assert _gid(top, "other_vehicles") and _gid(side, "other_vehicles") and _gid(side, "other_trails")
    if perspective:
        ax3 = entry.axes["persp"]
        assert _gid(ax3, "moving_obstacles") and _gid(ax3, "moving_velocity") and _gid(ax3, "other_vehicles")


# ----------------------------------------------------------------------------- environments
def test_core_frame_holds_the_fields_movers_and_other_vehicles():
    import gymnasium as gym

    env = gym.make("RadarAvoid2D-v0", field="crossing")
    env.reset(seed=0)
    for _ in range(20):
        env.step(np.array([1.0, 0.0], np.float32))
    f = env.unwrapped.render_frame()
    core = env.unwrapped.core
    rows, vel = core.dynamic.moving_poses(0)
    assert len(f.moving) == len(rows) == 12 and all(isinstance(s, Circle) for s in f.moving)
    np.testing.assert_allclose(f.moving_velocity, vel)
    np.testing.assert_allclose(f.moving_references, rows[:, 1:3])
    assert f.vehicles is None
    assert _mask(render_rgb(f, W, H), style.MOVING_FACE).any()
    env.close()
    f = gym.make("RadarAvoid2D-v0").unwrapped
    f.reset(seed=0)
    frame = f.render_frame()
    assert frame.moving == () and frame.moving_velocity is None and frame.vehicles is None


def test_multi_vehicle_frame_shows_the_other_live_vehicles():
    from radar_avoid_gym.multi import parallel_env

    env = parallel_env(num_vehicles=3)
    env.reset(seed=0)
    core = env.batch.core
    f = env.render_frame("uav_1")
    np.testing.assert_allclose(f.vehicles, core.position[[0, 2]])
    trails = [np.full((3, 2), float(k)) for k in range(3)]
    g = core.render_frame(1, trails[1], vehicle_trails=trails)
    assert [t[0, 0] for t in g.vehicle_trails] == [0.0, 2.0]
    core.live[2] = False  # a retired vehicle leaves the field
    np.testing.assert_allclose(core.render_frame(1, trails[1]).vehicles, core.position[[0]])


# ----------------------------------------------------------------------------- trajectories and episode files
def _crossing(dim: int, **kw):
    from radar_avoid_gym.evaluation import evaluate

    env_id = "RadarAvoid2D-v0" if dim == 2 else "RadarAvoid3D-v0"
    return evaluate("basic", env_id, {"field": "crossing"}, seeds=[0], max_episode_steps=60, record=True, **kw)


def test_trajectory_records_the_movers_at_every_step():
    import gymnasium as gym
    from radar_avoid_gym.baselines import make_policy
    from radar_avoid_gym.evaluation import policy_seed

    _, (traj,) = _crossing(2)
    steps = len(traj.positions)
    assert traj.moving_ref.shape == (steps, 12, 3) and traj.moving_velocity.shape == (steps, 12, 2)
    assert traj.frame(0).moving == traj.moving_shapes
    # replay the episode and compare with the env's own frame at step 30
    env = gym.make("RadarAvoid2D-v0", field="crossing", max_episode_steps=60)
    law = make_policy("basic", env)
    law.reset(seed=policy_seed(0))
    obs, _ = env.reset(seed=0)
    for _ in range(30):
        a, _ = law.predict(obs[None], deterministic=True)
        obs, *_ = env.step(a[0])
    live, rec = env.unwrapped.render_frame(), traj.frame(30)
    env.close()
    np.testing.assert_allclose(np.stack([s.center for s in rec.moving]), np.stack([s.center for s in live.moving]))
    np.testing.assert_allclose(rec.moving_velocity, live.moving_velocity)
    assert len(_gid(_draw(rec), "moving_velocity")) > 0


def _draw(frame):
    render_rgb(frame, W, H)
    return _axes(("top_down",), "main")


def test_trajectory_without_movers_records_nothing_more():
    from radar_avoid_gym.evaluation import evaluate

    _, (traj,) = evaluate("basic", "RadarAvoid2D-v0", {}, seeds=[0], max_episode_steps=20, record=True)
    assert traj.moving_shapes == () and traj.moving_ref is None and traj.moving_velocity is None
    assert traj.frame().moving == ()


def test_vector_recording_matches_single_runs():
    from radar_avoid_gym.evaluation import evaluate

    kw = dict(seeds=[0, 1], max_episode_steps=50, record=True)
    _, single = evaluate("basic", "RadarAvoid3D-v0", {"field": "crossing"}, **kw)
    _, batch = evaluate("basic", "RadarAvoid3D-v0", {"field": "crossing"}, num_envs=2, **kw)
    for a, b in zip(single, batch):
        assert a.moving_shapes == b.moving_shapes
        np.testing.assert_allclose(a.moving_ref, b.moving_ref)
        np.testing.assert_allclose(a.moving_velocity, b.moving_velocity)


@pytest.mark.parametrize("dim", [2, 3])
def test_moving_trajectory_round_trips_through_the_episode_store(tmp_path, dim):
    from radar_avoid_gym.episode_store import load_episodes, save_episodes

    rows, trajs = _crossing(dim)
    path = save_episodes(tmp_path / "ep.npz", "key", rows, trajs)
    _, _, (back,) = load_episodes(path)
    t = trajs[0]
    assert back.moving_shapes == t.moving_shapes
    assert np.array_equal(back.moving_ref, t.moving_ref) and np.array_equal(back.moving_velocity, t.moving_velocity)
    a, b = t.frame(25), back.frame(25)
    assert a.moving == b.moving and np.array_equal(a.moving_velocity, b.moving_velocity)
    render_rgb(b, 1000 if dim == 3 else W, H)


def test_files_without_movers_keep_the_old_layout(tmp_path):
    from radar_avoid_gym.episode_store import load_episodes, save_episodes
    from radar_avoid_gym.evaluation import evaluate

    rows, trajs = evaluate("basic", "RadarAvoid2D-v0", {"field": "wall"}, seeds=[0], max_episode_steps=20, record=True)
    path = save_episodes(tmp_path / "ep.npz", "key", rows, trajs)
    with zipfile.ZipFile(path) as z:
        assert not any("moving" in n for n in z.namelist())
    with np.load(path, allow_pickle=False) as z:
        entry = json.loads(str(z["doc"]))["trajectories"][0]
    assert "moving_shapes" not in entry and not any(n.startswith("moving") for n in entry["arrays"])
    _, _, (back,) = load_episodes(path)
    assert back.moving_shapes == () and back.moving_ref is None


def _rewrite(path, out, edit):
    """Copy an episode file with its JSON document changed by ``edit`` (and arrays dropped when it returns names)."""
    with np.load(path, allow_pickle=False) as z:
        arrays = {n: z[n] for n in z.files}
    doc = json.loads(str(arrays["doc"]))
    for n in edit(doc) or ():
        arrays.pop(n)
    arrays["doc"] = np.array(json.dumps(doc))
    np.savez(out, **arrays)
    return out


def _drop_moving_shapes(doc):
    del doc["trajectories"][0]["moving_shapes"]


def _drop_one_moving_shape(doc):
    doc["trajectories"][0]["moving_shapes"].pop()


def _a_polygon_moves(doc):
    doc["trajectories"][0]["moving_shapes"][0] = {"kind": "Polygon", "vertices": [[0, 0], [1, 0], [0, 1]]}


def _drop_moving_arrays(doc):
    doc["trajectories"][0]["arrays"].remove("moving_ref")
    return ["t0_moving_ref"]


@pytest.mark.parametrize(
    "edit, needle",
    [
        (_drop_moving_shapes, "come together"),
        (_drop_moving_arrays, "come together"),
        (_drop_one_moving_shape, "moving_ref must be (61, 11, 3)"),
        (_a_polygon_moves, "moving_shapes[0] is a Polygon, not a moving obstacle of 2D"),
    ],
)
def test_malformed_moving_records_are_refused(tmp_path, edit, needle):
    from radar_avoid_gym.episode_store import load_episodes, save_episodes
    from radar_avoid_gym.jsonio import RecordError

    rows, trajs = _crossing(2)
    if len(trajs[0].positions) != 61:
        pytest.skip("the episode ended early")
    path = save_episodes(tmp_path / "ep.npz", "key", rows, trajs)
    bad = _rewrite(path, tmp_path / "bad.npz", edit)
    with pytest.raises(RecordError) as e:
        load_episodes(bad)
    assert needle in str(e.value)
