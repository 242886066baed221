"""The core's table of moving rows: regions per group, no restacking, compaction keeps state."""

from __future__ import annotations

import copy
import pickle

import numpy as np

from radar_avoid_gym.envs.dynamic import DynamicTable
from radar_avoid_gym.geometry import moving as MV
from radar_avoid_gym.geometry.primitives import Circle
from radar_avoid_gym.moving import Linear, MovingObstacle, MovingSet, RandomWalk

BOUNDS = np.array([[-50.0, -50.0], [50.0, 50.0]])


def _set(n: int, speed: float = 1.0, walk: bool = False) -> MovingSet:
    motion = (lambda k: RandomWalk((0.5, 2.0), 1.0, float(k))) if walk else (lambda k: Linear((speed, 0.1 * k)))
    return MovingSet(
        tuple(MovingObstacle(Circle((-40.0 + k % 80, -40.0 + 2.0 * (k // 80)), 0.5), motion(k)) for k in range(n)),
        BOUNDS,
    )


def _rows(t: DynamicTable, g: int) -> np.ndarray:
    return t.moving_poses(g)[0]


def test_groups_of_different_sizes_never_restack_each_other():
    t = DynamicTable(4, 2)
    rng = np.random.default_rng(0)
    for g, n in enumerate((3, 5, 2, 0)):
        t.install(g, _set(n) if n else None, rng)
    d = t.arrays()
    for _ in range(7):
        for g in range(3):
            MV.advance_group(d, g, 2, 0.1)
    before = {g: (_rows(t, g).copy(), t._region[g]) for g in (1, 2)}
    t.install(0, _set(12, 2.0), rng)  # outgrows its region: a new one at the end
    t.install(3, _set(1), rng)
    for g in (1, 2):
        np.testing.assert_array_equal(_rows(t, g), before[g][0])  # untouched, state kept
        assert t._region[g] == before[g][1]
    assert len(_rows(t, 0)) == 12 and len(_rows(t, 3)) == 1
    t.install(0, _set(4), rng)  # fits its region: written in place
    assert t._region[0][1] == 12 and len(_rows(t, 0)) == 4


def test_compaction_keeps_every_groups_state():
    t = DynamicTable(3, 2)
    rng = np.random.default_rng(1)
    for g in range(3):
        t.install(g, _set(4, walk=True), rng)
    d = t.arrays()
    for _ in range(5):
        for g in range(3):
            MV.advance_group(t.arrays(), g, 2, 0.1)
    kept = {g: (_rows(t, g).copy(), t.moving_poses(g)[1].copy()) for g in (1, 2)}
    for k in range(40):  # grow group 0 again and again: garbage piles up until a compaction
        t.install(0, _set(10 + 8 * k), rng)
    assert t.compactions >= 1
    for g in (1, 2):
        np.testing.assert_array_equal(_rows(t, g), kept[g][0])
        np.testing.assert_array_equal(t.moving_poses(g)[1], kept[g][1])
    del d


def test_pickle_and_deepcopy_of_the_table():
    t = DynamicTable(2, 2)
    rng = np.random.default_rng(2)
    t.install(0, _set(3, walk=True), rng)
    t.install(1, _set(2), rng)
    for _ in range(4):
        MV.advance_group(t.arrays(), 0, 2, 0.05)
    for clone in (lambda x: pickle.loads(pickle.dumps(x)), copy.deepcopy):
        c = clone(t)
        for _ in range(6):
            MV.advance_group(c.arrays(), 0, 2, 0.05)
        for _ in range(6):
            MV.advance_group(t.arrays(), 0, 2, 0.05)
        np.testing.assert_array_equal(_rows(c, 0), _rows(t, 0))
        np.testing.assert_array_equal(_rows(c, 1), _rows(t, 1))


def test_kernel_buffers_are_views_of_the_table():
    t = DynamicTable(2, 2)
    assert t.kernel_arrays() is None  # nothing moves: the kernel is compiled without moving stages
    t.install(1, _set(3), np.random.default_rng(0))
    fb, ib, sizes = t.kernel_arrays()
    assert list(sizes) == [3 + 2, 3, 0, 2, len(t.cells), len(t.items), 2]
    t.ref[0, 0] = 123.0  # the table's arrays are views of the kernel's buffers
    assert 123.0 in fb
    t.install(1, None, np.random.default_rng(0))
    assert t.kernel_arrays() is None
