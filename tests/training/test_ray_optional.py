"""Ray stays optional: without it the package and every non-Ray command work, and each Ray option
is a one-line error naming the extra. Also the sweep file's validation (no Ray needed)."""

from __future__ import annotations

import subprocess
import sys
import textwrap

import pytest

pytest.importorskip("stable_baselines3")
pytest.importorskip("yaml")

from radar_avoid_gym.training import sweep  # noqa: E402
from radar_avoid_gym.training.raysupport import INSTALL_HINT, resolve_address  # noqa: E402

#: run Python code in a fresh interpreter where `import ray` fails, as without the extra
NO_RAY = "import sys; sys.modules['ray'] = None\n"


def _run_without_ray(code: str, timeout: int = 240) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-c", NO_RAY + textwrap.dedent(code)], capture_output=True, text=True, timeout=timeout
    )


@pytest.mark.slow
def test_package_and_modules_import_without_ray():
    r = _run_without_ray("""
        import radar_avoid_gym
        from radar_avoid_gym import cli
        from radar_avoid_gym.training import bench, train, agents, sweep, distributed, rllib_backend, raysupport
        assert sys.modules['ray'] is None
        print('ok')
    """)
    assert r.returncode == 0 and r.stdout.strip() == "ok", r.stderr


@pytest.mark.slow
@pytest.mark.parametrize(
    "argv",
    [
        ["bench", "--tiny", "--ray", "local", "--out", "{tmp}/b"],
        ["sweep", "{tmp}/s.yml", "--ray", "local"],
        [
            "train",
            "--backend",
            "rllib",
            "--algo",
            "ppo",
            "--env",
            "RadarAvoid2D-v0",
            "--out",
            "{tmp}/t",
            "--timesteps",
            "8",
        ],
    ],
)
def test_ray_options_without_ray_are_one_line_errors(tmp_path, argv):
    (tmp_path / "s.yml").write_text("name: s\ntrain: {algo: ppo, env_id: RadarAvoid2D-v0}\n")
    argv = [a.format(tmp=tmp_path) for a in argv]
    r = _run_without_ray(f"from radar_avoid_gym.cli import main; sys.exit(main({argv!r}))")
    assert r.returncode == 2, (r.stdout, r.stderr)
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and INSTALL_HINT in lines[0], r.stderr


@pytest.mark.slow
def test_non_ray_bench_runs_without_ray(tmp_path):
    r = _run_without_ray(f"""
        from radar_avoid_gym.cli import main
        rc = main(['bench', '--tiny', '--seeds', '1', '--workers', '1', '--no-agents', '--only', 'law:safe',
                   '--fields', 'forest', '--out', {str(tmp_path / "b")!r}, '-q'])
        assert sys.modules['ray'] is None
        sys.exit(rc)
    """)
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "b" / "bench.md").exists()


def test_resolve_address():
    assert resolve_address("local") is None
    assert resolve_address(None) == "auto"
    assert resolve_address("10.0.0.1:6379") == "10.0.0.1:6379"
    with pytest.raises(ValueError, match="--ray"):
        resolve_address("  ")


# ----------------------------------------------------------------------------------- sweep files
BASE = {"name": "s", "train": {"algo": "ppo", "env_id": "RadarAvoid2D-v0", "timesteps": 100}}


def _spec(**over):
    d = {**BASE, **over}
    return sweep.SweepSpec.from_dict(d, "t.yml")


def test_sweep_spec_defaults_and_example_file():
    s = _spec(search={"seed": {"grid": [0, 1]}, "env_kwargs.density": {"uniform": [0.01, 0.03]}})
    assert s.train["backend"] == "sb3" and s.metric == "heldout_success" and s.heldout["suite"] == "default"
    from importlib import resources

    example = resources.files("radar_avoid_gym.training") / "sweeps" / "ppo-2d.yml"
    ex = sweep.SweepSpec.from_yaml(str(example))
    assert set(ex.search) == {"seed", "env_kwargs.density", "hyperparams.learning_rate"}


@pytest.mark.parametrize(
    "over,match",
    [
        ({"bogus": 1}, "unknown key"),
        ({"train": {"algo": "ppo", "env_id": "RadarAvoid2D-v0", "learning_rate": 1}}, "unknown argument"),
        ({"train": {"algo": "ppo", "env_id": "RadarAvoid2D-v0", "backend": "jax"}}, "backend"),
        ({"train": {"algo": "ppo"}}, "env_id"),
        ({"search": {"sed": {"grid": [0]}}}, "not a training argument"),
        ({"search": {"seed": {"grid": []}}}, "non-empty list"),
        ({"search": {"seed": [0, 1]}}, "expected one of"),
        ({"search": {"hyperparams.learning_rate": {"loguniform": [0, 1e-3]}}}, "low > 0"),
        ({"search": {"seed": {"randint": [0.5, 3]}}}, "integers"),
        ({"search": {"timesteps.x": {"grid": [1]}}}, "dotted key"),
        ({"num_samples": 0}, "num_samples"),
        ({"cpus_per_trial": 0}, "cpus_per_trial"),
        ({"metric": "reward"}, "metric"),
        ({"heldout": {"fields": ["nowhere"]}}, "no field"),
        ({"heldout": {"suite": "huge"}}, "heldout.suite"),
        ({"heldout": {"episodes": 0}}, "heldout.episodes"),
        ({"heldout": {"seeds": 3}}, "unknown key"),
        ({"name": "../x"}, "not allowed"),
    ],
)
def test_sweep_spec_rejects_bad_input(over, match):
    with pytest.raises(ValueError, match=match):
        _spec(**over)


def test_sweep_trial_kwargs_set_dotted_keys_without_touching_the_base():
    base = {"algo": "ppo", "env_kwargs": {"density": 0.02, "jitter": 5.0}, "hyperparams": None}
    kw = sweep.trial_kwargs(base, {"seed": 3, "env_kwargs.density": 0.04, "hyperparams.learning_rate": 1e-3})
    assert kw == {
        "algo": "ppo",
        "seed": 3,
        "env_kwargs": {"density": 0.04, "jitter": 5.0},
        "hyperparams": {"learning_rate": 1e-3},
    }
    assert base["env_kwargs"]["density"] == 0.02


def test_unreachable_or_malformed_addresses_fail_fast():
    from radar_avoid_gym.training.raysupport import _check_reachable

    with pytest.raises(ConnectionError, match="no Ray cluster answers"):
        _check_reachable("127.0.0.1:1", timeout_s=2.0)
    with pytest.raises(ValueError, match="HOST:PORT"):
        _check_reachable("nonsense")
    _check_reachable("auto")  # left to Ray (RAY_ADDRESS or this node's cluster)
