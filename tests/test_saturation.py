"""One norm saturation: the numpy function and the step kernel's compiled one agree, up to DBL_MAX."""

from __future__ import annotations

import sys

import numpy as np
import pytest

from radar_avoid_gym import dynamics
from radar_avoid_gym.baselines import avoidance
from radar_avoid_gym.envs.step_kernel import _saturate
from radar_avoid_gym.training.residual import saturate_rows

DBL_MAX = sys.float_info.max


def _rows(dim: int) -> np.ndarray:
    """Random rows over many scales, and extreme ones: DBL_MAX entries, mixed signs, tiny, zero."""
    rng = np.random.default_rng(100 + dim)
    scales = 10.0 ** rng.uniform(-300, 308, size=(4000, 1))
    rand = rng.normal(size=(4000, dim)) * scales
    rand = np.clip(rand, -DBL_MAX, DBL_MAX)
    extreme = [
        np.full(dim, DBL_MAX),
        np.full(dim, -DBL_MAX),
        np.zeros(dim),
        np.full(dim, 5e-324),
        np.r_[DBL_MAX, np.zeros(dim - 1)],
        np.r_[DBL_MAX, -DBL_MAX, np.ones(dim - 2)],
        np.r_[1e154, 1e154, np.zeros(dim - 2)],
        np.r_[2e154, 1.0, np.zeros(dim - 2)],
        np.r_[0.6, 0.8, np.zeros(dim - 2)],
        np.r_[DBL_MAX, 1e-300, np.zeros(dim - 2)],
    ]
    return np.vstack([rand, np.array(extreme)])


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("limit", [1.0, 3.0, 0.5])
def test_numpy_and_compiled_saturation_agree(dim, limit):
    u = _rows(dim)
    got = dynamics.saturate_norm(u, limit)
    want = u.copy()
    for r in range(len(want)):
        _saturate(want[r], dim, limit)
    assert np.all(np.isfinite(got))
    if dim == 2:
        np.testing.assert_array_equal(got, want)
    else:  # numpy's einsum adds three squares in another order than the kernel's loop: a few ulp apart
        err = np.max(np.abs(got - want), axis=1) / np.maximum(np.max(np.abs(want), axis=1), 5e-324)
        assert np.max(err) <= 4 * np.finfo(float).eps
        assert np.mean(np.all(got == want, axis=1)) > 0.5
    n = np.linalg.norm(got / limit, axis=1)
    assert np.all(n <= 1.0 + 1e-15)
    big = np.max(np.abs(u), axis=1)
    with np.errstate(over="ignore"):  # limit / (a subnormal) is inf: that row is short
        long = np.linalg.norm(u / np.where(big > 0, big, 1.0)[:, None], axis=1) > limit / np.where(big > 0, big, 1.0)
    assert long.sum() > 100
    np.testing.assert_allclose(n[long], 1.0, rtol=1e-14)  # long rows end at the limit ...
    same = np.sign(got) == np.sign(u)
    assert np.all(same | (got == 0.0))  # ... along their own direction (entries keep their signs)


def test_the_callers_use_the_one_numpy_saturation():
    assert not hasattr(avoidance, "saturate")  # the unsafe copy is gone
    assert avoidance.nominal_command is dynamics.nominal_command
    u = np.array([[DBL_MAX, DBL_MAX], [np.nan, 2.0], [3.0, 4.0]])
    out = saturate_rows(u, 1.0)  # NaN entries read as 0, then the same saturation
    np.testing.assert_array_equal(out, dynamics.saturate_norm(np.nan_to_num(u, nan=0.0), 1.0))
    np.testing.assert_allclose(out[0], [np.sqrt(0.5), np.sqrt(0.5)], rtol=1e-15)
