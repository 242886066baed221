"""The shield: the paper's basic velocity command modification (eqs. 6-8) applied to any command.

A learned (or any) policy outputs a normalised velocity command ``a`` (the env's action,
``v_cmd = v_max * a / max(1, |a|)``). Before it reaches the vehicle, the shield removes
part of its component toward the obstacle that the radar reports (eqs. 6-8 as read in ``docs/paper.md``):

    v_mod = v_cmd - k_avoid (v_cmd . e0) e0,     if an obstacle is in range and v_cmd . e0 > 0
    k_avoid = min(1, exp(-|r0| + r_cr + r_avoid)),   r_cr = (v . e0)^2 / (2 a_max)

where ``r0 = range * e0`` and ``e0`` is the radar axis (the crude radar reports every return
along its axis). Everything comes from the observation alone (ranges, radar axis, velocity),
so the same function serves the training wrapper and the deployed policy. With several
radar bins the nearest bin's range is used along the axis (conservative).
"""

from __future__ import annotations

from typing import Any, Optional

import gymnasium as gym
import numpy as np

from radar_avoid_gym.baselines import avoidance
from radar_avoid_gym.observation import ObservationLayout


class ShieldParams:
    """Physical constants the shield needs (defaults: the paper's)."""

    def __init__(self, radar_range: float = 15.0, v_max: float = 3.0, a_max: float = 3.0, r_avoid: float = 1.0) -> None:
        self.radar_range = float(radar_range)
        self.v_max = float(v_max)
        self.a_max = float(a_max)
        self.r_avoid = float(r_avoid)

    @classmethod
    def from_env(cls, env: Any) -> "ShieldParams":
        cfg = getattr(env, "unwrapped", env).config
        return cls(cfg.radar.range, cfg.vehicle.v_max, cfg.vehicle.a_max, cfg.task.r_avoid)

    def as_dict(self) -> dict:
        return dict(radar_range=self.radar_range, v_max=self.v_max, a_max=self.a_max, r_avoid=self.r_avoid)


def layout_for(dim: int, bins: int = 1, params: Optional[ShieldParams] = None) -> ObservationLayout:
    p = params or ShieldParams()
    return ObservationLayout(dim=dim, bins=bins, radar_range=p.radar_range, v_max=p.v_max)


def shield_actions(obs: np.ndarray, actions: np.ndarray, layout: ObservationLayout, params: ShieldParams) -> np.ndarray:
    """Shielded normalised actions (B, d) for observations (B, n) and actions (B, d) (eqs. 6-8).

    Returns the modified command divided by ``v_max`` (norm <= 1), float32.
    """
    obs = np.atleast_2d(np.asarray(obs, dtype=float))
    a = np.atleast_2d(np.asarray(actions, dtype=float))
    a = np.where(np.isfinite(a), a, 0.0)
    s = layout.slices
    n = np.linalg.norm(a, axis=1, keepdims=True)
    v_cmd = params.v_max * a / np.maximum(1.0, n)
    rng_norm = obs[:, s["ranges"]].min(axis=1)
    r = rng_norm * params.radar_range
    e0 = obs[:, s["radar_axis"]]
    e0 = e0 / np.maximum(np.linalg.norm(e0, axis=1, keepdims=True), 1e-9)
    v = obs[:, s["velocity"]] * params.v_max
    k = avoidance.k_avoid(r, avoidance.critical_range(v, e0, params.a_max), params.r_avoid)
    v_mod, _ = avoidance.basic_modification(v_cmd, e0, k, detected=rng_norm < 1.0)
    return (v_mod / params.v_max).astype(np.float32)


class ShieldWrapper(gym.Wrapper):
    """Gymnasium wrapper: every action passes through :func:`shield_actions` (works with rl-zoo3's ``env_wrapper``)."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        u = env.unwrapped
        self.params = ShieldParams.from_env(u)
        self.layout = u.layout
        self._obs: Optional[np.ndarray] = None

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        self._obs = np.array(obs)
        return obs, info

    def step(self, action):
        safe = shield_actions(self._obs[None], np.asarray(action)[None], self.layout, self.params)[0]
        obs, r, te, tr, info = self.env.step(safe)
        self._obs = np.array(obs)
        return obs, r, te, tr, info


def make_vec_shield(venv, dim: int, bins: int, params: ShieldParams):
    """An SB3 ``VecEnvWrapper`` that shields the batched actions of ``venv`` (raw, un-normalised obs)."""
    from stable_baselines3.common.vec_env import VecEnvWrapper

    layout = layout_for(dim, bins, params)

    class VecShield(VecEnvWrapper):
        def __init__(self, v):
            super().__init__(v)
            self._obs = None

        def reset(self):
            self._obs = self.venv.reset()
            return self._obs

        def step_async(self, actions):
            self.venv.step_async(shield_actions(self._obs, actions, layout, params))

        def step_wait(self):
            obs, r, d, infos = self.venv.step_wait()
            self._obs = obs
            return obs, r, d, infos

    return VecShield(venv)


class ShieldedPolicy:
    """Any policy with SB3's ``predict`` whose command passes through the shield.

    :param base: the policy (learned agent, reactive law, ...).
    :param dim: 2 or 3; :param bins: radar bins; :param params: physical constants.
    """

    def __init__(self, base: Any, dim: int, bins: int = 1, params: Optional[ShieldParams] = None, name: str = "") -> None:
        self.base = base
        self.params = params or ShieldParams()
        self.layout = layout_for(dim, bins, self.params)
        self.name = name or f"shielded({getattr(base, 'name', type(base).__name__)})"

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = False):
        act, state = self.base.predict(observation, state=state, episode_start=episode_start, deterministic=deterministic)
        obs = np.asarray(observation)
        out = shield_actions(obs, np.asarray(act).reshape(-1, self.layout.dim), self.layout, self.params)
        return (out[0] if obs.ndim == 1 else out), state
