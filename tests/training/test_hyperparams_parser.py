"""Hyperparameters by whitelist: what rl-zoo3 files hold parses, code never runs."""

from __future__ import annotations

import pytest

torch = pytest.importorskip("torch")

from radar_avoid_gym.training import train  # noqa: E402
from radar_avoid_gym.training.hyperparams_parser import LinearSchedule, parse_hyperparams, parse_value  # noqa: E402


def test_accepted_values():
    assert parse_value("dict(net_arch=[64, 64], log_std_init=-0.5)") == {"net_arch": [64, 64], "log_std_init": -0.5}
    assert parse_value("{'norm_obs': True, 'norm_reward': False}") == {"norm_obs": True, "norm_reward": False}
    assert parse_value("dict(activation_fn=nn.Tanh, net_arch=dict(pi=[32], vf=[32]))") == {
        "activation_fn": torch.nn.Tanh,
        "net_arch": {"pi": [32], "vf": [32]},
    }
    assert parse_value("th.nn.ReLU") is torch.nn.ReLU and parse_value("torch.optim.AdamW") is torch.optim.AdamW
    sched = parse_value("lin_3e-4")
    assert (
        isinstance(sched, LinearSchedule) and sched(1.0) == pytest.approx(3e-4) and sched(0.5) == pytest.approx(1.5e-4)
    )
    assert (
        parse_value("MlpPolicy") == "MlpPolicy"
        and parse_value(0.99) == 0.99
        and parse_value("(1, 'step')") == (1, "step")
    )
    assert parse_value([1, "dict(a=1)"]) == [1, {"a": 1}]
    assert (
        parse_hyperparams({"policy_kwargs": {"activation_fn": torch.nn.ELU}})["policy_kwargs"]["activation_fn"]
        is torch.nn.ELU
    )
    with pytest.raises(ValueError, match="a bytes value is not allowed"):
        parse_hyperparams({"x": b"raw"})


@pytest.mark.parametrize(
    "text",
    [
        "__import__('os').system('touch {m}')",
        "torch.os.system('touch {m}')",
        "nn.__class__",
        "nn.Module.__subclasses__()",
        "dict(a=open('{m}', 'w'))",
        "[x for x in (1,)]",
        "(lambda: open('{m}', 'w'))()",
        "dict(**{{'a': 1}})",
        "1 + 2",
        "nn.os",
        "eval('1')",
    ],
)
def test_malicious_strings_are_refused_and_never_run(tmp_path, text):
    marker = tmp_path / "pwned"
    value = text.format(m=marker)
    with pytest.raises(ValueError, match="hyperparameter 'policy_kwargs'.*is not allowed"):
        parse_hyperparams({"policy_kwargs": value})
    assert not marker.exists()


def test_train_rejects_a_malicious_override_before_any_work(tmp_path):
    marker = tmp_path / "pwned"
    with pytest.raises(SystemExit) as e:
        train.main(
            [
                "--algo",
                "ppo",
                "--env",
                "RadarAvoid2D-v0",
                "--out",
                str(tmp_path / "run"),
                "--hyperparams",
                f"policy_kwargs:dict(a=torch.os.system('touch {marker}'))",
            ]
        )
    assert e.value.code == 2 and not marker.exists()
    assert not (tmp_path / "run" / "run.json").exists()
