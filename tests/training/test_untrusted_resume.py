"""Resumes that unpickle a library's state (RLlib, Tune) run only in folders this user's radar-avoid made."""

from __future__ import annotations

import pytest

pytestmark = pytest.mark.ray
pytest.importorskip("ray")

from radar_avoid_gym import provenance  # noqa: E402
from radar_avoid_gym.provenance import UntrustedFolderError  # noqa: E402
from radar_avoid_gym.training import rllib_backend, sweep  # noqa: E402


@pytest.fixture(autouse=True)
def key(tmp_path, monkeypatch):
    monkeypatch.setenv(provenance.KEY_ENV, str(tmp_path / "owner.key"))


def _planted_rllib_run(d):
    (d / "checkpoints" / "step_64").mkdir(parents=True)
    (d / "train_meta.json").write_text("{}")
    return d


def test_rllib_resume_of_a_foreign_folder_is_refused_before_anything_is_built(tmp_path, monkeypatch):
    d = _planted_rllib_run(tmp_path / "run")
    monkeypatch.setattr(rllib_backend, "build_config", lambda *a, **k: pytest.fail("built a config"))
    with pytest.raises(UntrustedFolderError, match="--trust-pickle"):
        rllib_backend.train_rllib("ppo", "RadarAvoid2D-v0", out=str(d), resume=True)


def test_a_fresh_rllib_run_marks_its_folder(tmp_path, monkeypatch):
    d = tmp_path / "run"

    class Stop(Exception):
        pass

    def stop(*a, **k):
        raise Stop

    monkeypatch.setattr(rllib_backend, "build_config", stop)
    with pytest.raises(Stop):
        rllib_backend.train_rllib("ppo", "RadarAvoid2D-v0", out=str(d))
    assert provenance.is_own(d)


def test_the_train_cli_says_it_in_one_line(tmp_path, capsys):
    from radar_avoid_gym.training import train

    d = _planted_rllib_run(tmp_path / "run")
    rc = train.main(["--backend", "rllib", "--algo", "ppo", "--env", "RadarAvoid2D-v0", "--out", str(d), "--resume"])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and "--trust-pickle" in err and "\n" not in err


def test_sweep_resume_of_a_foreign_folder_is_refused_before_ray_starts(tmp_path, monkeypatch):
    spec = sweep.SweepSpec.from_dict(
        {"name": "s", "train": {"algo": "ppo", "env_id": "RadarAvoid2D-v0"}, "search": {"seed": {"grid": [0, 1]}}}
    )
    exp = sweep.experiment_dir(spec, str(tmp_path))
    exp.mkdir(parents=True)
    (exp / "tuner.pkl").write_bytes(b"planted")
    monkeypatch.setattr(sweep, "experiment_dir", lambda *a: exp)
    from radar_avoid_gym.training import raysupport

    monkeypatch.setattr(raysupport, "init_ray", lambda *a, **k: pytest.fail("started Ray"))
    with pytest.raises(UntrustedFolderError, match="--trust-pickle"):
        sweep.sweep(spec, storage=str(tmp_path), resume=True)
