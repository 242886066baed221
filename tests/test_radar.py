"""Radar pointing (update_axis) and the optional noise model of Radar."""

from __future__ import annotations

import math

import numpy as np
import pytest

from radar_avoid_gym.config import RadarConfig, RadarNoise
from radar_avoid_gym.geometry import Sphere, World
from radar_avoid_gym.radar import Radar, update_axis


# ------------------------------------------------------------------ pointing
@pytest.mark.parametrize("dim", [2, 3])
def test_update_axis_follows_velocity_above_min_speed_and_holds_below(dim):
    rng = np.random.default_rng(dim)
    b = 400
    axis = rng.normal(size=(b, dim))
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    v = rng.normal(size=(b, dim))
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    min_speed = 0.05
    speed = rng.choice([0.0, 1e-9, 0.01, 0.0499, 0.05 * (1 - 1e-9), 0.05 * (1 + 1e-9), 0.0501, 0.5, 3.0], size=b)
    v *= speed[:, None]
    new = update_axis(axis, v, min_speed)
    slow = speed < min_speed
    assert slow.any() and (~slow).any()
    np.testing.assert_array_equal(new[slow], axis[slow])
    np.testing.assert_allclose(new[~slow], v[~slow] / speed[~slow, None], rtol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(new, axis=1), 1.0, rtol=1e-12)
    # the input is not modified
    assert not np.shares_memory(new, axis)
    # exactly at min_speed the axis follows the velocity
    e = np.eye(dim)[:1]
    np.testing.assert_array_equal(update_axis(-e, 0.05 * e, 0.05), e)


def test_update_axis_over_a_stop_keeps_the_last_direction():
    axis = np.array([[1.0, 0.0, 0.0]])
    for v in ([0.0, 2.0, 0.0], [0.0, 0.5, 0.0], [0.0, 0.04, 0.0], [0.0, 0.0, 0.0], [0.01, -0.01, 0.0]):
        axis = update_axis(axis, np.array([v]), 0.05)
        np.testing.assert_allclose(axis, [[0.0, 1.0, 0.0]])
    axis = update_axis(axis, np.array([[0.0, 0.0, -0.2]]), 0.05)
    np.testing.assert_allclose(axis, [[0.0, 0.0, -1.0]])


# ------------------------------------------------------------------ the noise model
def _ranges(b=6, bins=5, r=15.0, seed=0):
    rng = np.random.default_rng(seed)
    out = rng.uniform(0.0, r, (b, bins))
    out[rng.random((b, bins)) < 0.4] = r  # empty bins
    return out


def test_noise_off_by_default_returns_identical_arrays():
    radar = Radar(RadarConfig())
    assert not radar.config.noise.enabled
    ranges = _ranges()
    before = ranges.copy()
    out = radar.add_noise(ranges, [np.random.default_rng(k) for k in range(len(ranges))])
    np.testing.assert_array_equal(out, before)
    np.testing.assert_array_equal(ranges, before)


def _noisy(noise: RadarNoise, r: float = 15.0, bins: int = 5) -> Radar:
    return Radar(RadarConfig(range=r, bins=bins, noise=noise))


def test_noise_is_deterministic_per_generator_and_rowwise():
    radar = _noisy(RadarNoise(range_std=0.3, miss_prob=0.2, false_alarm_prob=0.2))
    ranges = _ranges()
    a = radar.add_noise(ranges, [np.random.default_rng(100 + k) for k in range(len(ranges))])
    b = radar.add_noise(ranges, [np.random.default_rng(100 + k) for k in range(len(ranges))])
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, ranges)
    # changing one row's generator changes only that row
    rngs = [np.random.default_rng(100 + k) for k in range(len(ranges))]
    rngs[2] = np.random.default_rng(999)
    c = radar.add_noise(ranges, rngs)
    np.testing.assert_array_equal(np.delete(c, 2, axis=0), np.delete(a, 2, axis=0))
    assert not np.array_equal(c[2], a[2])
    # the input is untouched, the output stays in [0, R]
    np.testing.assert_array_equal(ranges, _ranges())
    assert np.all((a >= 0.0) & (a <= 15.0))


def _scan(radar: Radar, world: World, p: np.ndarray, e: np.ndarray) -> np.ndarray:
    """True ranges (B, bins) m of ``world`` with the radar's range, field of view and bins."""
    c = radar.config
    return world.radar_scan(p, e, c.range, c.half_angle, c.bins)


def test_miss_prob_one_reports_nothing():
    radar = _noisy(RadarNoise(range_std=0.5, miss_prob=1.0))
    out = radar.add_noise(_ranges(), [np.random.default_rng(k) for k in range(6)])
    np.testing.assert_array_equal(out, np.full((6, 5), 15.0))


def test_false_alarm_prob_one_on_an_empty_world():
    radar = _noisy(RadarNoise(false_alarm_prob=1.0), r=15.0, bins=7)
    world = World(3, [], ground=False)
    b = 50
    p = np.zeros((b, 3))
    e = np.tile([[1.0, 0.0, 0.0]], (b, 1))
    ranges = _scan(radar, world, p, e)
    np.testing.assert_array_equal(ranges, np.full((b, 7), 15.0))
    out = radar.add_noise(ranges, [np.random.default_rng(k) for k in range(b)])
    assert np.all((out >= 0.0) & (out < 15.0))
    assert np.unique(out).size == out.size  # independent uniform draws
    # roughly uniform over [0, R)
    assert abs(out.mean() - 7.5) < 0.5


def test_range_noise_statistics_and_clipping():
    std = 0.4
    radar = _noisy(RadarNoise(range_std=std), bins=8)
    n = 3000
    ranges = np.full((n, 8), 7.0)
    ranges[:100] = 0.05  # close detections are clipped at 0
    ranges[100:200] = 14.9  # far ones at R
    out = radar.add_noise(ranges, [np.random.default_rng(k) for k in range(n)])
    mid = out[200:].ravel() - 7.0
    assert abs(mid.mean()) < 4 * std / math.sqrt(len(mid))
    assert abs(mid.std() - std) < 0.03 * std
    assert np.all(out[:200] >= 0.0) and np.all(out[:200] <= 15.0)
    assert np.any(out[:100] == 0.0) and np.any(out[100:200] == 15.0)
    # nothing is invented in empty bins without false alarms
    empty = radar.add_noise(np.full((10, 8), 15.0), [np.random.default_rng(k) for k in range(10)])
    np.testing.assert_array_equal(empty, np.full((10, 8), 15.0))


def test_noise_on_a_real_scan_3d():
    world = World(3, [Sphere((8.0, 0.0, 5.0), 1.0)], ground=True)
    radar = _noisy(RadarNoise(range_std=0.1), bins=1)
    p = np.array([[0.0, 0.0, 5.0]])
    e = np.array([[1.0, 0.0, 0.0]])
    clean = _scan(radar, world, p, e)
    assert clean[0, 0] == pytest.approx(7.0)
    noisy = radar.add_noise(clean, [np.random.default_rng(0)])
    assert noisy[0, 0] != clean[0, 0] and abs(noisy[0, 0] - 7.0) < 1.0


# ------------------------------------------------------------------ bad arguments
@pytest.mark.parametrize(
    "axis, velocity, min_speed, match",
    [
        ([1.0, 0.0], [[1.0, 0.0]], 0.05, r"axis must be a finite real array of shape \(B, d\)"),
        ([[1.0, 0.0]], [1.0, 0.0], 0.05, r"velocity must be a finite real array of shape \(B, 2\)"),
        ([[1.0, 0.0]], [[math.nan, 0.0]], 0.05, r"velocity must be a finite real array .* NaN or inf"),
        ([[1.0, 0.0]], [[math.inf, 0.0]], 0.05, r"velocity .* NaN or inf"),
        ([[math.nan, 0.0]], [[1.0, 0.0]], 0.05, r"axis .* NaN or inf"),
        ([[1.0, 0.0]], [[1.0, 0.0, 0.0]], 0.05, r"velocity must be a finite real array of shape \(B, 2\)"),
        ([[1.0, 0.0], [0.0, 1.0]], [[1.0, 0.0]], 0.05, r"velocity must have the shape of axis"),
        ([[1.0, 0.0]], [[True, False]], 0.05, r"velocity must be a finite real array"),
        ([[1.0, 0.0]], [[True, 0.5]], 0.05, r"velocity must be a finite real array"),
        ([[1.0, 0.0]], [[1.0, 0.0]], 0.0, r"min_speed must be a finite number > 0 m/s"),
        ([[1.0, 0.0]], [[1.0, 0.0]], math.nan, r"min_speed must be a finite number > 0"),
        ([[1.0, 0.0]], [[1.0, 0.0]], True, r"min_speed must be a finite number > 0"),
    ],
)
def test_update_axis_refuses_bad_arguments_by_name(axis, velocity, min_speed, match):
    with pytest.raises(ValueError, match=match):
        update_axis(axis, velocity, min_speed)


def test_radar_refuses_bad_arguments_by_name():
    with pytest.raises(ValueError, match=r"config must be a RadarConfig, got dict"):
        Radar({"range": 15.0})
    radar = Radar(RadarConfig(bins=2))
    rngs = [np.random.default_rng(0)]
    for ranges, match in [
        (np.full(2, 7.0), r"ranges must be a finite real array of shape \(B, d\)"),
        (np.array([[math.nan, 7.0]]), r"ranges .* NaN or inf"),
        (np.array([[-1.0, 7.0]]), r"ranges must lie in \[0, 15\] m"),
        (np.array([[16.0, 7.0]]), r"ranges must lie in \[0, 15\] m"),
    ]:
        with pytest.raises(ValueError, match=match):
            radar.add_noise(ranges, rngs)
    with pytest.raises(ValueError, match=r"rngs must be 1 numpy.random.Generator"):
        radar.add_noise(np.full((1, 2), 7.0), [])
    with pytest.raises(ValueError, match=r"rngs must be 1 numpy.random.Generator .*'int'"):
        radar.add_noise(np.full((1, 2), 7.0), [0])
