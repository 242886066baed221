"""VecEnvs for training and evaluation.

:func:`make_vec` builds ``n_envs`` copies of a registered env as an SB3 ``VecEnv``:

* the native batched env through the SB3 adapter (``radar_avoid_gym.sb3``) when that
  module exists and no per-env wrapper is needed (``native=True``, the default);
* otherwise ``DummyVecEnv`` over ``gymnasium.make`` (rl-zoo3's path too), with the
  :class:`CurriculumWrapper` so that field options can change during training.

Then, in order: ``VecMonitor``, the shield (:mod:`.shield`), ``VecFrameStack`` (memory),
``VecNormalize`` -- the same stack at training, evaluation and deployment.
"""

from __future__ import annotations

from typing import Any, Optional

import gymnasium as gym
import numpy as np

import radar_avoid_gym  # noqa: F401  (registers the ids)
from radar_avoid_gym.envs.setup import FieldSource


class CurriculumWrapper(gym.Wrapper):
    """Lets the field generator's options change between episodes: ``set_field_options(**opts)``.

    The new options take effect at the next reset. Only generator options (``density``, ...)
    change; start, goal and the env config stay as built.
    """

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        src = env.unwrapped.field_source
        self._base = dict(src.options)

    def set_field_options(self, **options: Any) -> None:
        u = self.env.unwrapped
        src = u.field_source
        if src.name is None:
            return
        opts = dict(self._base, **options)
        u.field_source = FieldSource(src.dim, src.name, src.start, src.goal, opts)

    def get_field_options(self) -> dict:
        return dict(self.env.unwrapped.field_source.options)


def native_adapter():
    """The SB3 adapter over the native batched env, or ``None`` when not available."""
    try:
        from radar_avoid_gym import sb3 as adapter  # type: ignore
    except Exception:  # noqa: BLE001 - module in flux or missing
        return None
    return adapter


def env_info(env_id: str, env_kwargs: Optional[dict] = None) -> dict:
    """dim, bins and the shield constants of an env id with kwargs."""
    from .shield import ShieldParams

    e = gym.make(env_id, **(env_kwargs or {}))
    u = e.unwrapped
    out = {"dim": u.dim, "bins": u.config.radar.bins, "params": ShieldParams.from_env(u), "obs_size": u.layout.size}
    e.close()
    return out


def _native_vec(env_id: str, n_envs: int, seed: int, env_kwargs: dict):
    adapter = native_adapter()
    if adapter is None:
        return None
    for name in ("make_sb3_vec_env", "make_vec_env", "make_sb3_env"):
        fn = getattr(adapter, name, None)
        if fn is not None:
            break
    else:
        return None
    try:
        venv = fn(env_id, num_envs=n_envs, seed=seed, **env_kwargs)
    except TypeError:
        try:
            venv = fn(env_id, n_envs, seed=seed, env_kwargs=env_kwargs)
        except Exception:  # noqa: BLE001
            return None
    except Exception:  # noqa: BLE001
        return None
    return venv


def make_vec(
    env_id: str,
    n_envs: int = 4,
    seed: int = 0,
    env_kwargs: Optional[dict] = None,
    *,
    shield: bool = False,
    frame_stack: int = 0,
    curriculum: bool = False,
    native: bool = True,
):
    """An SB3 VecEnv of ``n_envs`` copies of ``env_id`` seeded ``seed, seed+1, ...`` (see module doc).

    Returns ``(venv, backend)`` where ``backend`` is ``"native"`` or ``"dummy"``. VecNormalize is
    not applied here (see :func:`wrap_normalize`).
    """
    from stable_baselines3.common.vec_env import DummyVecEnv, VecFrameStack, VecMonitor

    env_kwargs = dict(env_kwargs or {})
    info = env_info(env_id, env_kwargs)
    venv, backend = None, "dummy"
    if native and not curriculum:
        venv = _native_vec(env_id, n_envs, seed, env_kwargs)
        if venv is not None:
            backend = "native"
    if venv is None:

        def factory(i: int):
            def _make():
                e = gym.make(env_id, **env_kwargs)
                if curriculum:
                    e = CurriculumWrapper(e)
                e.reset(seed=seed + i)
                e.action_space.seed(seed + i)
                return e

            return _make

        venv = DummyVecEnv([factory(i) for i in range(n_envs)])
        venv.seed(seed)
    venv = VecMonitor(venv, info_keywords=("is_success",))
    if shield:
        from .shield import make_vec_shield

        venv = make_vec_shield(venv, info["dim"], info["bins"], info["params"])
    if frame_stack and frame_stack > 1:
        venv = VecFrameStack(venv, n_stack=int(frame_stack))
    return venv, backend


def wrap_normalize(venv, normalize: Any, path: Optional[str] = None, training: bool = True):
    """Apply ``VecNormalize`` (``normalize`` is bool or rl-zoo3's dict of its kwargs); load stats from ``path``."""
    from stable_baselines3.common.vec_env import VecNormalize

    if not normalize and path is None:
        return venv
    if path is not None:
        venv = VecNormalize.load(path, venv)
        venv.training = training
        if not training:
            venv.norm_reward = False
        return venv
    kw = dict(normalize) if isinstance(normalize, dict) else {}
    kw.setdefault("gamma", 0.99)
    v = VecNormalize(venv, **kw)
    v.training = training
    if not training:
        v.norm_reward = False
    return v


def set_field_options(venv, **options: Any) -> bool:
    """Set generator options on every env under ``venv`` (needs :class:`CurriculumWrapper`); True on success."""
    try:
        venv.env_method("set_field_options", **options)
        return True
    except Exception:  # noqa: BLE001
        return False
