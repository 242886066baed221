"""One step info: the single env, the vector env and the SB3 adapter give the same keys and values."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

import radar_avoid_gym  # noqa: F401
from radar_avoid_gym.envs.core import INFO_FIELDS, INFO_KEYS, REWARD_TERMS

pytest.importorskip("stable_baselines3")
from radar_avoid_gym.sb3 import RadarAvoidSB3VecEnv  # noqa: E402

KW = dict(density=0.2, tree_radius=0.6, start=(0.0, 0.0), goal=(3.5, 0.0), padding=6.0, max_episode_steps=40)
SB3_EXTRA = {"TimeLimit.truncated", "terminal_observation", "episode"}


def _same(key, a, b):
    if key == "reward_terms":
        assert list(a) == list(REWARD_TERMS) and list(b) == list(REWARD_TERMS)
        for t in REWARD_TERMS:
            assert float(a[t]) == float(b[t]), (key, t)
    else:
        np.testing.assert_array_equal(np.asarray(a, dtype=float), np.asarray(b, dtype=float), err_msg=key)


def _vector_row(info, i=0):
    assert [k for k in info if not k.startswith("_")] == list(INFO_KEYS)
    out = {k: info[k][i] for k in INFO_KEYS if k != "reward_terms"}
    out["reward_terms"] = {t: info["reward_terms"][t][i] for t in REWARD_TERMS}
    return out


@pytest.mark.parametrize("env_id", ["RadarAvoid2D-v0", "RadarAvoid3D-v0"])
def test_single_vector_and_sb3_infos_agree(env_id):
    kw = dict(KW) if env_id.startswith("RadarAvoid2D") else dict(max_episode_steps=40)
    seed = 5
    single = gym.make(env_id, **kw)
    vector = gym.make_vec(
        env_id, num_envs=1, vectorization_mode="vector_entry_point", autoreset_mode=AutoresetMode.SAME_STEP, **kw
    )
    sb3 = RadarAvoidSB3VecEnv(env_id, num_envs=1, info_keys="all", **kw)
    sb3.seed(seed)
    _, info_s = single.reset(seed=seed)
    _, info_v = vector.reset(seed=[seed])
    sb3.reset()
    infos = [info_s, _vector_row(info_v), sb3.reset_infos[0]]
    assert list(info_s) == list(INFO_KEYS) == [k for k, _, _ in INFO_FIELDS]
    for key in INFO_KEYS:
        _same(key, infos[0][key], infos[1][key])
        _same(key, infos[0][key], infos[2][key])
    assert info_s["collision"] is False and info_s["reward_terms"]["time"] == 0.0  # a reset: no events
    rng = np.random.default_rng(1)
    dim = single.action_space.shape[0]
    for _ in range(40):
        a = (np.eye(dim)[0] + rng.uniform(-0.8, 0.8, dim)).astype(np.float32)
        _, _, term, trunc, info_s = single.step(a)
        _, _, term_v, trunc_v, info_v = vector.step(a[None])
        _, _, dones, sb3_infos = sb3.step(a[None])
        row_v = _vector_row(info_v["final_info"] if (term_v[0] or trunc_v[0]) else info_v)
        row_b = sb3_infos[0]
        assert set(row_b) - SB3_EXTRA == set(INFO_KEYS)
        assert list(info_s) == list(INFO_KEYS)
        for key in INFO_KEYS:
            _same(key, info_s[key], row_v[key])
            _same(key, info_s[key], row_b[key])
        assert type(info_s["clearance"]) is float and type(info_s["collision"]) is bool
        assert bool(dones[0]) == (term or trunc)
        if term or trunc:
            break
    single.close()
    vector.close()
    sb3.close()


def test_sb3_refuses_unknown_info_keys():
    with pytest.raises(ValueError, match="unknown info_keys"):
        RadarAvoidSB3VecEnv("RadarAvoid2D-v0", num_envs=1, info_keys=("clearance", "nope"), **KW)
