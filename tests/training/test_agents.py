"""Agent names: plain names only, so no load or ship leaves its folder."""

from __future__ import annotations

import pytest

pytest.importorskip("stable_baselines3")

from radar_avoid_gym.training import agents  # noqa: E402


@pytest.mark.parametrize(
    "name", ["../../x", "../x", "a/b", "a\\b", "..", ".hidden", "", "x" * 101, "/etc/passwd", "a..b", "name\n"]
)
def test_bad_names_are_refused(tmp_path, name):
    with pytest.raises(ValueError, match="not allowed"):
        agents.load_agent(name)
    with pytest.raises(ValueError, match="not allowed"):
        agents.agent_info(name)
    dest = tmp_path / "store" / "inner"
    with pytest.raises(ValueError, match="not allowed"):
        agents.ship(str(tmp_path / "run"), name, dest=str(dest))
    assert not (tmp_path / "store").exists()  # nothing written, inside or outside the store


def test_good_names_pass():
    for name in ("ppo-2d", "ppo_shielded.v2", "A1"):
        assert agents.check_name(name) == name
    with pytest.raises(KeyError, match="unknown agent"):
        agents.agent_info("no-such-agent")
