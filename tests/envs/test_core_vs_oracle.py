"""The fused compiled core against the former numpy core (``oracle_core``), step by step.

Same fields, same actions (random, huge, NaN, zero), several bin counts and vehicle radii, and
the vector env's next-step resets: positions, velocities, radar ranges, clearance, rewards,
terminations and observations agree (2D exactly up to rounding; 3D while the cone module is the
stand-in approximation, which the oracle also implements).
"""

from __future__ import annotations

import numpy as np
import pytest
from oracle_core import RadarAvoidCore as OracleCore
from oracle_core import World as OracleWorld

from radar_avoid_gym.envs.core import RadarAvoidCore
from radar_avoid_gym.envs.setup import build_config
from radar_avoid_gym.fields import generate_field
from radar_avoid_gym.geometry import scan3d

CASES = [
    (2, "forest", {"density": 0.05}, {}),
    (2, "forest", {"density": 0.05, "tree_radius": 0.0}, {"vehicle_radius": 0.3, "radar_bins": 3}),
    (2, "urban", {}, {"radar_bins": 4, "dt": 0.2}),
    (2, "wall", {}, {"vehicle_radius": 1.0, "v_max": 20.0}),
    (3, "mixed", {}, {}),
    (3, "forest", {"density": 0.05}, {"radar_bins": 2, "vehicle_radius": 0.5}),
]


def _actions(rng, n, b, dim):
    a = rng.uniform(-1.5, 1.5, (n, b, dim))
    a[n // 4] = 1e200
    a[n // 3, 0, 0] = np.nan
    a[n // 2] = 0.0
    return a


@pytest.mark.parametrize("dim, field, options, kwargs", CASES)
def test_fused_core_equals_the_numpy_core(dim, field, options, kwargs):
    # with the exact cone module, the numpy core's 3D radar (the approximation it replaced) is
    # no reference for the ranges: they must only never read below it (module docstring)
    exact_3d = dim == 3 and scan3d.EXACT
    cfg = build_config(dim, **kwargs)
    b = 4
    core = RadarAvoidCore(dim, b, cfg.vehicle, cfg.radar, cfg.task, cfg.reward)
    ref = OracleCore(dim, b, cfg.vehicle, cfg.radar, cfg.task, cfg.reward)
    rng = np.random.default_rng(0)

    def new_field(i):
        f = generate_field(field, dim, rng, **options)
        w = f.world()
        core.set_field(i, w, np.array(f.start), np.array(f.goal))
        ow = OracleWorld(dim, w.shapes, ground=w.ground, region=(w.region_lo[0], w.region_hi[0]))
        ref.set_field(i, ow, np.array(f.start), np.array(f.goal))

    for i in range(b):
        new_field(i)
    core.reset_vehicles(np.arange(b))
    ref.reset_vehicles(np.arange(b))
    acts = _actions(rng, 120, b, dim)
    ended = np.zeros(b, dtype=bool)
    events = 0
    for t, a in enumerate(acts):
        reset = ended.copy() if ended.any() else None
        if reset is not None:
            for i in np.flatnonzero(reset):
                new_field(i)
        out = core.step(a, reset)
        oref = ref.step(a, reset)
        for name in ("position", "velocity", "axis", "center_clearance", "goal_distance"):
            np.testing.assert_allclose(
                getattr(core, name), getattr(ref, name), rtol=0, atol=1e-9, err_msg=f"{name} at {t}"
            )
        if exact_3d:
            assert np.all(core.ranges >= ref.ranges - 1e-6)
        else:
            np.testing.assert_allclose(core.ranges, ref.ranges, rtol=0, atol=1e-9)
        np.testing.assert_allclose(out.reward, oref.reward, rtol=0, atol=1e-9)
        for k in out.terms:
            np.testing.assert_allclose(out.terms[k], oref.terms[k], rtol=0, atol=1e-9)
        for k in ("terminated", "success", "collision", "action_invalid"):
            np.testing.assert_array_equal(getattr(out, k), getattr(oref, k))
        nb = cfg.radar.bins
        np.testing.assert_allclose(core.observation()[:, nb:], ref.observation()[:, nb:], rtol=0, atol=1e-6)
        if not exact_3d:
            np.testing.assert_allclose(core.observation()[:, :nb], ref.observation()[:, :nb], rtol=0, atol=1e-6)
        ended = out.terminated
        events += int(out.terminated.sum())
    assert np.isfinite(core.state).all()
