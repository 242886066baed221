"""render_mode="human" where no window can open: one clear UserWarning, no drawing, checkers still pass."""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest

import radar_avoid_gym
from radar_avoid_gym.render import human


@pytest.fixture
def headless(monkeypatch):
    """No display, and no backend chosen: a Linux server."""
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.delenv("MPLBACKEND", raising=False)
    monkeypatch.setattr(human, "_selected_backend", lambda: None)
    monkeypatch.setattr(human, "_needs_display", lambda: True)


def test_display_problem_names_the_cause(monkeypatch, headless):
    pytest.importorskip("matplotlib")
    assert "no display" in human.display_problem()
    monkeypatch.setenv("DISPLAY", ":0")
    assert human.display_problem() is None
    monkeypatch.setattr(human, "_selected_backend", lambda: "agg")
    assert "'agg', which is non-interactive" in human.display_problem()
    monkeypatch.setattr(human, "_selected_backend", lambda: "tkagg")
    assert human.display_problem() is None


def test_selected_backend_reads_matplotlib_without_resolving_it(monkeypatch):
    mpl = pytest.importorskip("matplotlib")
    monkeypatch.setitem(mpl.rcParams, "backend", "svg")
    assert human._selected_backend() == "svg"


@pytest.mark.parametrize("env_id", radar_avoid_gym.ENV_IDS[:2])
def test_human_without_a_display_warns_once_and_draws_nothing(env_id, headless, monkeypatch):
    pytest.importorskip("matplotlib")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        env = gym.make(env_id, render_mode="human")
    ours = [w for w in caught if "render_mode='human'" in str(w.message)]
    assert len(ours) == 1 and ours[0].category is UserWarning
    msg = str(ours[0].message)
    assert "no display" in msg and "render_mode='rgb_array'" in msg
    assert ours[0].filename == __file__  # it points at the caller's line, not into gymnasium

    from radar_avoid_gym import render

    def no_drawing(*a, **k):
        raise AssertionError("a human env that cannot show a window drew a frame")

    monkeypatch.setattr(render, "render_rgb", no_drawing)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no further warning while stepping
        env.reset(seed=0)
        for _ in range(5):
            env.step(np.zeros(env.action_space.shape, np.float32))
        assert env.render() is None
    env.close()


def test_other_modes_declare_only_what_renders(headless):
    pytest.importorskip("matplotlib")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        env = gym.make("RadarAvoid2D-v0", render_mode="rgb_array")
        assert env.unwrapped.metadata["render_modes"] == ["rgb_array"]
        env.reset(seed=0)
        assert env.render().shape[2] == 3
        env.close()


def test_with_a_display_human_is_declared_and_nothing_warns(monkeypatch, headless):
    pytest.importorskip("matplotlib")
    monkeypatch.setenv("DISPLAY", ":0")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        env = gym.make("RadarAvoid2D-v0")
    assert env.unwrapped.metadata["render_modes"] == ["human", "rgb_array"]
    env.close()


@pytest.mark.slow
@pytest.mark.parametrize("env_id", radar_avoid_gym.ENV_IDS)
def test_checkers_pass_without_a_display(env_id, headless):
    """gymnasium's check_env builds every declared mode: none of them warns where no window can open."""
    from gymnasium.utils.env_checker import check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    for mode in (None, "rgb_array"):
        env = gym.make(env_id, render_mode=mode)
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            check_env(env.unwrapped)
            sb3_check_env(gym.make(env_id).unwrapped, warn=True)
        env.close()
