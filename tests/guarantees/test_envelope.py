"""The guarantee conditions: their numbers, their inputs, and a fixed sample of fields inside each."""

import math

import numpy as np
import pytest

from radar_avoid_gym.envs.setup import build_config
from radar_avoid_gym.guarantees import BallField, check, condition_for
from radar_avoid_gym.guarantees.envelope import (
    CONDITIONS,
    LAW_CONDITIONS,
    braking_lemma,
    critical_reach,
    guaranteed_gap,
    kick_corridor,
    kick_speed,
    start_reach,
)
from radar_avoid_gym.guarantees.family import FieldFamily
from radar_avoid_gym.guarantees.rollout import fly
from radar_avoid_gym.guarantees.search import INSIDE, LAW_CELLS


def test_braking_numbers_at_the_paper_vehicle():
    cfg = build_config(2)
    assert critical_reach(cfg) == pytest.approx(3.0**2 / 6.0 + 1.0)
    assert guaranteed_gap(cfg) == pytest.approx(1.0 - 3.0 * 0.25 / 2 - 2 * 3.0 * 0.05)
    assert braking_lemma(cfg).inside
    assert not braking_lemma(build_config(2, radar_range=2.4)).inside
    slow = braking_lemma(build_config(2, tau_v=1.0))
    assert not slow.inside and any(f.startswith("lag and sampling") for f in slow.failed)
    assert not braking_lemma(build_config(2, radar_bins=3)).inside
    assert not condition_for("basic").check(build_config(2, radar_bins=3), None, "basic").inside


def test_kick_free_numbers():
    cfg = build_config(2)
    assert kick_speed("random", cfg) == pytest.approx(0.1)
    want = math.sin(math.radians(20)) * (2.5 + math.log(3.0 / 2.9))
    assert kick_corridor("random", cfg) == pytest.approx(want)
    assert start_reach("random", cfg) > cfg.radar.range
    assert kick_speed("random_cycle", cfg) > kick_speed("random", cfg)  # the cycle trigger at dt = 0.05 s


def test_bad_inputs_name_the_parameter():
    f = BallField(2, [[10.0, 0.0]], [1.0], [0.0, 0.0], [20.0, 0.0])
    with pytest.raises(ValueError, match="law must be one of"):
        check("fly", f)
    with pytest.raises(ValueError, match="radii"):
        BallField(2, [[10.0, 0.0]], [-1.0], [0.0, 0.0], [20.0, 0.0])
    with pytest.raises(ValueError, match="start"):
        BallField(2, [[10.0, 0.0]], [1.0], [0.0, np.nan], [20.0, 0.0])
    with pytest.raises(ValueError, match="dim"):
        BallField(4, [], [], [0.0] * 4, [1.0] * 4)
    with pytest.raises(ValueError, match="3D"):
        check("safe", BallField(3, [], [], [0.0, 0.0, 5.0], [20.0, 0.0, 5.0]))
    with pytest.raises(ValueError, match="theta"):
        FieldFamily(2).decode(np.zeros(3))
    with pytest.raises(ValueError, match="n_obstacles"):
        FieldFamily(2, n_obstacles=-1)


def test_verdicts_on_hand_made_fields():
    on_route = BallField(2, [[10.0, 0.0]], [1.0], [0.0, 0.0], [20.0, 0.0])
    beside = BallField(2, [[10.0, 6.0]], [0.5], [0.0, 0.0], [20.0, 0.0])
    assert not check("basic", on_route).inside and check("basic", beside).inside
    assert not check("nominal", on_route).inside and check("nominal", beside).inside
    near = BallField(2, [[10.0, 5.0]], [0.5], [0.0, 0.0], [20.0, 0.0])  # 4.5 m from the route
    assert check("turn", beside).inside and not check("turn", near).inside  # R sin(alpha) = 5.13 m
    assert check("turn", near, radar_range=10.0).inside  # 10 sin(20 deg) = 3.42 m
    assert check("safe", beside).inside and check("random", beside).inside


def test_every_law_has_a_condition():
    for law, _ in LAW_CELLS:
        assert law in LAW_CONDITIONS
    assert set(LAW_CONDITIONS.values()) == set(CONDITIONS)


@pytest.mark.parametrize("dim", [2, 3])
def test_inside_map_builds_fields_the_predicate_accepts(dim):
    fam = FieldFamily(dim)
    rng = np.random.default_rng(7)
    thetas = rng.normal(0.5, 1.0, (24, fam.n_params))
    for law in sorted({law for law, d in LAW_CELLS if d == dim}):
        cond = condition_for(law)
        cfg = build_config(dim, **INSIDE.get(cond.name, {}))
        batch = fam.decode_batch(thetas, cond.corridor(cfg, law), cfg.radar.half_angle)
        ok = cond.inside_batch(cfg, batch, law)
        assert ok.all(), law
        single = [cond.check(cfg, f, law).inside for f in batch.fields()[:4]]
        assert single == [True] * 4


@pytest.mark.slow
@pytest.mark.parametrize("dim", [2, 3])
def test_each_condition_holds_on_a_fixed_sample_inside(dim):
    """A fixed sample of fields inside each law's envelope, flown on the core: no collision."""
    fam = FieldFamily(dim)
    rng = np.random.default_rng(11)
    thetas = rng.uniform(0.0, 2.0, (16, fam.n_params))
    for law in sorted({law for law, d in LAW_CELLS if d == dim}):
        cond = condition_for(law)
        kwargs = INSIDE.get(cond.name, {})
        cfg = build_config(dim, **kwargs)
        fields = fam.decode_batch(thetas, cond.corridor(cfg, law), cfg.radar.half_angle).fields()
        out = fly(law, fields, list(range(len(fields))), kwargs, max_flight_time=12.0)
        assert not out.collision.any(), law
        assert (out.min_clearance > 0).all(), law


def test_braking_lemma_gap_on_an_axis_aligned_route():
    """Head on along x (the motion stays exactly one dimensional in floating point): eqs. 6-8 leave
    at least r_avoid - a tau^2/2 - 2 v dt before the obstacle."""
    for r_max in (2.6, 15.0):
        cfg = build_config(2, radar_range=r_max)
        f = BallField(2, [[20.0, 0.0]], [0.5], [0.0, 0.0], [40.0, 0.0])
        out = fly("basic", [f], [0], {"radar_range": r_max}, max_flight_time=30.0)
        assert not out.collision[0]
        assert out.min_clearance[0] >= guaranteed_gap(cfg)
