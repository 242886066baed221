"""Every configuration field rejects bad values with a ValueError naming the parameter."""

from __future__ import annotations

import math

import numpy as np
import pytest

from radar_avoid_gym.config import RadarConfig, RadarNoise, RewardConfig, TaskConfig, VehicleConfig

# (class, field, name in messages, lo, hi, lo_open, hi_open, integer) -- the documented ranges
FIELDS = [
    (VehicleConfig, "v_max", "v_max", 0.0, 50.0, True, False, False),
    (VehicleConfig, "a_max", "a_max", 0.0, 100.0, True, False, False),
    (VehicleConfig, "tau_v", "tau_v", 1e-3, 10.0, False, False, False),
    (VehicleConfig, "tau_x", "tau_x", 1e-3, 10.0, False, False, False),
    (VehicleConfig, "radius", "vehicle_radius", 0.0, 5.0, False, False, False),
    (VehicleConfig, "dt", "dt", 1e-4, 0.2, False, False, False),
    (RadarNoise, "range_std", "radar_range_noise", 0.0, 10.0, False, False, False),
    (RadarNoise, "miss_prob", "radar_miss_prob", 0.0, 1.0, False, False, False),
    (RadarNoise, "false_alarm_prob", "radar_false_alarm_prob", 0.0, 1.0, False, False, False),
    (RadarConfig, "range", "radar_range", 0.0, 200.0, True, False, False),
    (RadarConfig, "fov_deg", "radar_fov_deg", 0.0, 180.0, True, True, False),
    (RadarConfig, "bins", "radar_bins", 1, 64, False, False, True),
    (RadarConfig, "min_speed", "radar_min_speed", 0.0, 1.0, True, False, False),
    (TaskConfig, "r_avoid", "r_avoid", 0.0, 20.0, False, False, False),
    (TaskConfig, "goal_radius", "goal_radius", 0.0, 50.0, True, False, False),
] + [
    (RewardConfig, f, f"reward_{f}", -1e4, 1e4, False, False, False)
    for f in ("progress", "goal", "collision", "time", "proximity")
]
IDS = [f"{c.__name__}.{f}" for c, f, *_ in FIELDS]


def _raises_naming(cls, field, name, value):
    with pytest.raises(ValueError) as info:
        cls(**{field: value})
    assert name in str(info.value), (field, value, str(info.value))


def test_defaults_are_the_papers():
    v, r, t = VehicleConfig(), RadarConfig(), TaskConfig()
    assert (v.v_max, v.a_max, v.tau_v, v.tau_x) == (3.0, 3.0, 0.5, 0.25)
    assert (r.range, r.fov_deg, r.bins) == (15.0, 40.0, 1)
    assert math.isclose(r.half_angle, math.radians(20.0))
    assert t.r_avoid == 1.0
    assert not r.noise.enabled


@pytest.mark.parametrize("cls, field, name, lo, hi, lo_open, hi_open, integer", FIELDS, ids=IDS)
def test_out_of_range_rejected(cls, field, name, lo, hi, lo_open, hi_open, integer):
    step = 1 if integer else max(1e-9, 1e-9 * abs(hi))
    below = [lo - step, lo - 1000.0]
    above = [hi + step, hi * 10 + 1000.0]
    if lo_open:
        below.append(lo)
    if hi_open:
        above.append(hi)
    for bad in below + above:
        _raises_naming(cls, field, name, bad)


@pytest.mark.parametrize("cls, field, name, lo, hi, lo_open, hi_open, integer", FIELDS, ids=IDS)
def test_in_range_accepted(cls, field, name, lo, hi, lo_open, hi_open, integer):
    good = [(lo + hi) / 2 if not integer else (lo + hi) // 2]
    if not lo_open:
        good.append(lo)
    if not hi_open:
        good.append(hi)
    eps = 1 if integer else 1e-6 * (hi - lo)
    good += [lo + eps, hi - eps]
    for v in good:
        cfg = cls(**{field: v})
        assert getattr(cfg, field) == v
        if integer:
            assert type(getattr(cfg, field)) is int


NAN_CASES = [pytest.param(*f, id=i) for f, i in zip(FIELDS, IDS)]


@pytest.mark.parametrize("cls, field, name, lo, hi, lo_open, hi_open, integer", NAN_CASES)
def test_nan_inf_rejected(cls, field, name, lo, hi, lo_open, hi_open, integer):
    for bad in (math.nan, math.inf, -math.inf, np.float64("nan"), np.inf):
        _raises_naming(cls, field, name, bad)


@pytest.mark.parametrize("cls, field, name, lo, hi, lo_open, hi_open, integer", FIELDS, ids=IDS)
def test_bool_and_wrong_types_rejected(cls, field, name, lo, hi, lo_open, hi_open, integer):
    for bad in (True, False, "1", "0.5", None, [1.0], (0.5,), {"v": 1}, 1 + 0j, object()):
        _raises_naming(cls, field, name, bad)


def test_numpy_bool_rejected():
    _raises_naming(RadarNoise, "miss_prob", "radar_miss_prob", np.True_)  # 1.0 would be in range


def test_numpy_array_rejected_with_value_error():
    _raises_naming(VehicleConfig, "v_max", "v_max", np.array([1.0]))


def test_radar_noise_must_be_a_radar_noise():
    with pytest.raises(ValueError, match="noise"):
        RadarConfig(noise={"range_std": 0.1})


def test_numpy_numbers_are_accepted():
    assert VehicleConfig(v_max=np.float64(2.5)).v_max == 2.5
    assert RadarConfig(bins=np.int64(3)).bins == 3
    assert RadarConfig(bins=4.0).bins == 4


def test_integer_field_rejects_fractions():
    for bad in (2.5, 1.0000001):
        _raises_naming(RadarConfig, "bins", "radar_bins", bad)


def test_configs_are_frozen():
    cfg = VehicleConfig()
    with pytest.raises(Exception):
        cfg.v_max = 2.0  # type: ignore[misc]


def test_max_flight_time_range_and_steps():
    assert TaskConfig().max_flight_time == 100.0
    assert TaskConfig().max_steps(0.05) == 2000 and TaskConfig().max_steps(0.01) == 10000
    assert TaskConfig(max_flight_time=math.inf).max_steps(0.05) is None
    assert TaskConfig(max_flight_time=1e-6).max_steps(0.2) == 1  # at least one step
    for bad in (0.0, -1.0, math.nan, 2e6, "100", True):
        _raises_naming(TaskConfig, "max_flight_time", "max_flight_time", bad)


def test_smallest_dt_has_a_finite_step_count_and_frame_rate():
    v = VehicleConfig(dt=1e-4)
    assert TaskConfig(max_flight_time=1e6).max_steps(v.dt) == 10**10
    _raises_naming(VehicleConfig, "dt", "dt", 5e-324)
