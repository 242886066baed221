"""VecNormalize statistics as data: JSON round trip, validation, and pickles only when trusted."""

from __future__ import annotations

import json
import pickle

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from radar_avoid_gym.training import agents, normstats  # noqa: E402
from radar_avoid_gym.training.envs import make_vec  # noqa: E402
from radar_avoid_gym.training.normstats import NormStats, UntrustedPickleError, load_stats, save_stats  # noqa: E402


class Boom:
    """A pickle that runs code when loaded: it writes a marker file."""

    def __init__(self, marker: str) -> None:
        self.marker = marker

    def __reduce__(self):
        return (open, (self.marker, "w"))


def _vecnormalize():
    from stable_baselines3.common.vec_env import VecNormalize

    venv, _ = make_vec("RadarAvoid2D-v0", 2, 0, {"field": "empty", "start": [0.0, 0.0], "goal": [6.0, 0.0]})
    vn = VecNormalize(venv)
    vn.reset()
    for _ in range(20):
        vn.step(np.random.default_rng(0).uniform(-1, 1, size=(2, 2)))
    return vn


def test_json_round_trip_normalises_like_vecnormalize(tmp_path):
    vn = _vecnormalize()
    save_stats(vn, tmp_path / "s.json")
    st = load_stats(tmp_path / "s.json")
    obs = np.random.default_rng(1).uniform(-3, 3, size=(64, vn.observation_space.shape[0])).astype(np.float32)
    np.testing.assert_array_equal(st.normalize_obs(obs), vn.normalize_obs(obs))
    other = st.apply_to(_vecnormalize())
    np.testing.assert_array_equal(other.obs_rms.mean, vn.obs_rms.mean)
    assert other.ret_rms.count == vn.ret_rms.count


@pytest.mark.parametrize(
    "change, needle",
    [
        (lambda d: d.update(format="x"), "not a radar-avoid-gym/vecnormalize/1"),
        (lambda d: d["obs_rms"].update(var=[-1.0] * len(d["obs_rms"]["var"])), "obs_rms.var\\[0\\] must be >= 0"),
        (lambda d: d["obs_rms"].update(mean=d["obs_rms"]["mean"][:-1]), "entries"),
        (lambda d: d["obs_rms"].update(mean=["__import__('os')"] * 8), "must be a finite number"),
        (lambda d: d.update(clip_obs=0), "clip_obs must be > 0"),
        (lambda d: d.update(norm_obs="yes"), "norm_obs must be true or false"),
    ],
)
def test_bad_statistics_are_refused(tmp_path, change, needle):
    d = NormStats(np.zeros(8), np.ones(8), 10.0).to_dict()
    change(d)
    (tmp_path / "s.json").write_text(json.dumps(d))
    with pytest.raises(ValueError, match=needle):
        load_stats(tmp_path / "s.json")


def test_malicious_pickle_is_not_loaded_unless_trusted(tmp_path):
    marker = tmp_path / "pwned"
    pkl = tmp_path / "vecnormalize.pkl"
    pkl.write_bytes(pickle.dumps(Boom(str(marker))))
    with pytest.raises(UntrustedPickleError, match="trust_pickle=True"):
        normstats.read_pickle_stats(pkl)
    assert not marker.exists()
    # a run folder with only the old pickle: load_run refuses and runs nothing
    (tmp_path / "train_meta.json").write_text(
        json.dumps({"algo": "ppo", "env_id": "RadarAvoid2D-v0", "normalize": True})
    )
    (tmp_path / "model.zip").write_bytes(b"")
    with pytest.raises(UntrustedPickleError):
        agents.load_run(str(tmp_path))
    assert not marker.exists()
    # the convert tool refuses without --trust
    with pytest.raises(SystemExit) as e:
        normstats.main([str(pkl), str(tmp_path / "out.json")])
    assert e.value.code == 2 and not marker.exists() and not (tmp_path / "out.json").exists()
    # trusted: it is unpickled, with a warning (and this one runs its code, as pickles do)
    with pytest.warns(UserWarning, match="unpickling"), pytest.raises(Exception):
        normstats.read_pickle_stats(pkl, trust=True)
    assert marker.exists()


def test_trusted_old_pickle_converts_to_the_same_statistics(tmp_path):
    vn = _vecnormalize()
    vn.save(str(tmp_path / "old.pkl"))
    with pytest.warns(UserWarning):
        normstats.convert_pickle(tmp_path / "old.pkl", tmp_path / "new.json", trust=True)
    obs = np.random.default_rng(2).uniform(-3, 3, size=(16, 8)).astype(np.float32)
    np.testing.assert_array_equal(load_stats(tmp_path / "new.json").normalize_obs(obs), vn.normalize_obs(obs))


def test_shipped_agents_hold_no_pickles():
    d = agents.agents_dir()
    assert not list(d.glob("*.pkl"))
    for n in agents.list_agents():
        meta = agents.agent_info(n)
        if meta.get("normalize"):
            load_stats(d / f"{n}.vecnormalize.json")
