"""The core calls its compiled step through the entry point found at its first call: the types
of the step's arguments must stay those of that call while fields of every size come and go."""

import numpy as np
import pytest

import radar_avoid_gym  # noqa: F401  (registers the ids)
from radar_avoid_gym.envs.core import RadarAvoidCore
from radar_avoid_gym.envs.setup import FieldSource, build_config
from radar_avoid_gym.envs.step_kernel import MODE_STEP

numba = pytest.importorskip("numba")


def _types(core: RadarAvoidCore) -> tuple:
    actions = np.zeros((core.num_envs, core.dim))
    return tuple(numba.typeof(a) for a in core._kernel_args(actions, core._no_reset, MODE_STEP))


@pytest.mark.parametrize("dim,fields", [(2, ("forest", "urban", "empty", "wall")), (3, ("mixed", "village", "empty"))])
def test_argument_types_survive_growth_compaction_and_moving_obstacles(dim, fields):
    cfg = build_config(dim)
    core = RadarAvoidCore(dim, 3, cfg.vehicle, cfg.radar, cfg.task, cfg.reward)
    rng = np.random.default_rng(0)
    seen: dict[bool, tuple] = {}
    for k in range(40):  # enough installs of varying size to grow the tables and compact them
        name = fields[k % len(fields)]
        options = {"density": float(rng.uniform(0.0, 0.03))} if name == "forest" else {}
        if k % 5 == 4:
            options["moving"] = int(rng.integers(1, 40))
        src = FieldSource(dim, name, None, None, options)
        i = k % 3
        world, start, goal, _, moving = src.make(rng)
        core.set_field(i, world, start, goal)
        core.set_moving(i, moving, rng)
        core.reset_vehicles(np.array([i]))
        core.advance(np.zeros((3, dim)))
        types = _types(core)
        key = core.dynamic.kernel_arrays() is None
        assert seen.setdefault(key, types) == types, k
    assert core.table.compactions >= 1 and core.dynamic.compactions + len(core.dynamic.local) > 0
    assert set(seen) == {True, False}
