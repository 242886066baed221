"""The figures' cache files: data only (no pickle), exact round trip, planted files recomputed."""

from __future__ import annotations

import dataclasses
import io
import json
import os
import pickle

import numpy as np
import pytest

from radar_avoid_gym import figures
from radar_avoid_gym.episode_store import load_episodes, save_episodes, shape_from_data, shape_to_data
from radar_avoid_gym.evaluation import evaluate
from radar_avoid_gym.geometry import Box, Capsule, Circle, Cylinder, Polygon, Segment, Sphere
from radar_avoid_gym.jsonio import RecordError


class _Marker:
    """Unpickling this creates the file ``path`` (what a planted pickle would do)."""

    def __init__(self, path: str) -> None:
        self.path = path

    def __reduce__(self):
        return (open, (self.path, "w"))


def _episodes(record: bool = True):
    out = evaluate(
        "basic",
        "RadarAvoid2D-v0",
        {"field": "forest", "density": 0.02},
        seeds=[0, 1],
        num_envs=2,
        max_episode_steps=40,
        record=record,
        label="k",
    )
    return out


def _same(a, b) -> bool:
    if isinstance(a, float) and isinstance(b, float):
        return (a != a and b != b) or a == b
    return a == b


def test_episodes_and_trajectories_round_trip_exactly(tmp_path):
    rows, trajs = _episodes()
    p = save_episodes(tmp_path / "x.npz", "k", rows, trajs)
    key, rows2, trajs2 = load_episodes(p)
    assert key == "k" and len(rows2) == len(rows) and len(trajs2) == len(trajs)
    for r, r2 in zip(rows, rows2):
        assert all(_same(getattr(r, f.name), getattr(r2, f.name)) for f in dataclasses.fields(r))
    for t, t2 in zip(trajs, trajs2):
        assert t2.shapes == t.shapes and t2.dim == t.dim
        for name in ("times", "positions", "velocities", "accelerations", "actions", "clearance", "start", "goal"):
            np.testing.assert_array_equal(getattr(t2, name), getattr(t, name))


@pytest.mark.parametrize(
    "shape",
    [
        Circle((1.0, 2.0), 0.5),
        Segment((0, 0), (3, 4), 0.1),
        Polygon(((0, 0), (2, 0), (1, 2))),
        Sphere((1, 2, 3), 0.4),
        Capsule((0, 0, 1), (5, 0, 1), 0.05),
        Cylinder((1, 1), 0.3, 0.0, 8.0),
        Box((1, 2, 3), (1, 1, 2), 0.3),
    ],
)
def test_every_primitive_round_trips(shape):
    assert shape_from_data(json.loads(json.dumps(shape_to_data(shape))), "s") == shape


@pytest.mark.parametrize(
    "data",
    [
        {"kind": "os.system"},
        {"kind": "Circle", "center": [0, 0], "radius": -1},
        {"kind": "Circle", "center": [0, 0], "radius": 1, "evil": 1},
        [1, 2],
        "Circle",
    ],
)
def test_a_bad_primitive_is_a_record_error(data):
    with pytest.raises(RecordError):
        shape_from_data(data, "s")


def test_a_file_with_a_pickled_object_array_is_refused_and_runs_nothing(tmp_path):
    marker = tmp_path / "marker"
    buf = io.BytesIO()
    evil = np.empty(1, dtype=object)
    evil[0] = _Marker(str(marker))
    np.savez(buf, doc=np.array("{}"), t0_times=evil)
    p = tmp_path / "evil.npz"
    p.write_bytes(buf.getvalue())
    with pytest.raises(RecordError):
        load_episodes(p)
    assert not marker.exists()


@pytest.mark.parametrize(
    "doc",
    [
        '{"format": "radar-avoid-gym/episodes/1", "key": "k", "rows": [{}], "trajectories": []}',
        "[" * 5000 + "]" * 5000,
        "not json",
        '{"format": "radar-avoid-gym/episodes/1", "key": "k", "rows": [], '
        '"trajectories": [{"arrays": ["times"], "dim": 2, "shapes": []}]}',
    ],
)
def test_malformed_documents_are_record_errors(tmp_path, doc):
    p = tmp_path / "bad.npz"
    np.savez(p, doc=np.array(doc))
    with pytest.raises(RecordError):
        load_episodes(p)


def test_garbage_is_a_record_error(tmp_path):
    p = tmp_path / "g.npz"
    p.write_bytes(os.urandom(300))
    with pytest.raises(RecordError):
        load_episodes(p)


def _job():
    return figures.Job(
        key="fig-k",
        env_id="RadarAvoid2D-v0",
        env_kwargs={"field": "forest", "density": 0.02},
        law="basic",
        seeds=(0,),
        record=False,
    )


def test_the_figures_cache_never_unpickles_a_planted_file(tmp_path, capsys):
    job = _job()
    marker = tmp_path / "marker"
    path = figures._job_file(tmp_path, job)
    buf = io.BytesIO()
    evil = np.empty(1, dtype=object)
    evil[0] = _Marker(str(marker))
    np.savez(buf, doc=evil)
    path.write_bytes(buf.getvalue())
    # an old-style pickle under the old name is not even looked at
    path.with_suffix(".pkl").write_bytes(pickle.dumps(_Marker(str(marker))))
    key, rows, _ = figures._run_cached((job, tmp_path))
    assert key == "fig-k" and len(rows) == 1 and not marker.exists()
    assert "running the job again" in capsys.readouterr().err
    # the recomputed file is now a valid cache entry, reused as is
    key2, rows2, _ = figures._run_cached((job, tmp_path))
    assert key2 == key and rows2[0].steps == rows[0].steps and rows2[0].success == rows[0].success
    assert "again" not in capsys.readouterr().err
