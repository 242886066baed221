"""A VecEnv wrapper that rewrites each batch of actions from the observations they answer."""

from __future__ import annotations

from typing import Any, Callable, Optional

import numpy as np


def observed_action_wrapper(venv: Any, transform: Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray],
                            on_reset: Optional[Callable[[], None]] = None):
    """An SB3 ``VecEnvWrapper`` over ``venv`` whose actions become ``transform(obs, actions, starts)``.

    ``obs`` (N, n) is the observation the actions answer (the last one ``venv`` returned, raw),
    ``starts`` (N,) marks rows whose episode began with it (all at a reset, then SB3's ``dones``).
    ``on_reset`` runs at every ``reset``. Spaces are unchanged.
    """
    from stable_baselines3.common.vec_env import VecEnvWrapper

    class ObservedActions(VecEnvWrapper):
        def __init__(self, v):
            super().__init__(v)
            self._obs = None
            self._starts = None

        def reset(self):
            self._obs = self.venv.reset()
            self._starts = np.ones(self.num_envs, dtype=bool)
            if on_reset is not None:
                on_reset()
            return self._obs

        def step_async(self, actions):
            self.venv.step_async(transform(self._obs, actions, self._starts))

        def step_wait(self):
            obs, r, d, infos = self.venv.step_wait()
            self._obs = obs
            self._starts = np.asarray(d, dtype=bool).copy()
            return obs, r, d, infos

    return ObservedActions(venv)
