"""The env docstrings' argument table states the defaults of the frozen config dataclasses."""

from __future__ import annotations

import re

import gymnasium as gym
import pytest

import radar_avoid_gym  # noqa: F401  (registers the envs)
from radar_avoid_gym.envs.radar_avoid import _DOC_ARGS
from radar_avoid_gym.envs.setup import argument_defaults


def _table_defaults() -> dict[str, float]:
    """{argument: default} from the rows whose first column names backticked arguments and whose
    second column is a comma-separated list of numbers (one per argument, or one for all)."""
    out: dict[str, float] = {}
    for line in _DOC_ARGS.splitlines():
        cols = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cols) < 3:
            continue
        names = re.findall(r"`([a-z_]+)`", cols[0])
        try:
            values = [float(v) for v in cols[1].split(",")]
        except ValueError:
            continue
        if not names:
            continue
        if len(values) == 1:
            values = values * len(names)
        assert len(values) == len(names), line
        out.update(zip(names, values))
    return out


def test_table_lists_every_config_default_with_its_value():
    table = _table_defaults()
    defaults = argument_defaults()
    assert set(table) == set(defaults), set(table) ^ set(defaults)
    for name, value in defaults.items():
        assert table[name] == pytest.approx(float(value), rel=1e-12), name


@pytest.mark.parametrize("env_id", ["RadarAvoid2D-v0", "RadarAvoid3D-v0"])
def test_registered_docstring_carries_the_table(env_id):
    cls = type(gym.make(env_id).unwrapped)
    doc = cls.__doc__ or ""
    for name in argument_defaults():
        assert f"`{name}`" in doc, (env_id, name)
