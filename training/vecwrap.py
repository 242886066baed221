"""A VecEnv wrapper that rewrites each batch of actions from the observations they answer."""

from __future__ import annotations

from typing import Any, Callable, Optional

import numpy as np


def observed_action_wrapper(
    venv: Any,
    transform: Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray],
    on_reset: Optional[Callable[[], None]] = None,
):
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


class FrameStacker:
    """Stacks the last ``n`` observations of each row, oldest first (SB3 ``VecFrameStack``'s layout: a
    row that starts an episode is zeros but for its newest observation).

    One instance serves the Gymnasium wrappers of :func:`frame_stack_vector_wrapper` /
    :func:`frame_stack_wrapper` and a deployed policy (:class:`.rllib_backend.RLlibPolicy`).
    """

    def __init__(self, n: int) -> None:
        if isinstance(n, bool) or not isinstance(n, int) or n < 2:
            raise ValueError(f"FrameStacker: n must be an integer >= 2, got {n!r}")
        self.n = n
        self._stack: Optional[np.ndarray] = None

    def reset(self) -> None:
        self._stack = None

    def __call__(self, obs: np.ndarray, starts: Optional[np.ndarray] = None) -> np.ndarray:
        obs = np.atleast_2d(np.asarray(obs, dtype=np.float32))
        b, k = obs.shape
        if self._stack is None or self._stack.shape != (b, k * self.n):
            self._stack = np.zeros((b, k * self.n), dtype=np.float32)
        if starts is not None:
            self._stack[np.asarray(starts, dtype=bool).reshape(b)] = 0.0
        self._stack = np.concatenate([self._stack[:, k:], obs], axis=1)
        return self._stack.copy()


def stacked_box(space: Any, n: int) -> Any:
    """The observation box of ``n`` stacked observations of ``space`` (a 1-D box)."""
    from gymnasium import spaces

    return spaces.Box(np.tile(space.low, n), np.tile(space.high, n), dtype=space.dtype)


def _vector_wrapper_base():
    import gymnasium as gym

    class _NextStepStarts(gym.vector.VectorWrapper):
        """Tracks which rows' observation starts an episode under NEXT_STEP autoreset (the step after a
        row's end resets it: its action is ignored and the observation is the new episode's first)."""

        def reset(self, **kwargs):
            obs, info = self.env.reset(**kwargs)
            self._done = np.zeros(self.num_envs, dtype=bool)
            self._starts = np.ones(self.num_envs, dtype=bool)
            return self._on_obs(obs), info

        def step(self, actions):
            obs, r, te, tr, info = self.env.step(self._on_actions(actions))
            self._starts, self._done = self._done, np.logical_or(te, tr)
            return self._on_obs(obs), r, te, tr, info

        def _on_obs(self, obs):
            return obs

        def _on_actions(self, actions):
            return actions

    return _NextStepStarts


def observed_action_vector_wrapper(venv: Any, transform: Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]):
    """:func:`observed_action_wrapper` for a Gymnasium ``VectorEnv`` (NEXT_STEP autoreset, as RLlib's env runners use):
    actions become ``transform(obs, actions, starts)``; spaces are unchanged."""
    base = _vector_wrapper_base()

    class ObservedActionsVector(base):
        _obs = None

        def _on_obs(self, obs):
            self._obs = np.asarray(obs)
            return obs

        def _on_actions(self, actions):
            return transform(self._obs, np.asarray(actions), self._starts)

    return ObservedActionsVector(venv)


def frame_stack_vector_wrapper(venv: Any, n: int):
    """A Gymnasium ``VectorEnv`` whose observations are the last ``n`` stacked (:class:`FrameStacker`)."""
    base = _vector_wrapper_base()
    stacker = FrameStacker(int(n))

    class FrameStackVector(base):
        def __init__(self, env):
            super().__init__(env)
            self.single_observation_space = stacked_box(env.single_observation_space, stacker.n)
            import gymnasium as gym

            self.observation_space = gym.vector.utils.batch_space(self.single_observation_space, env.num_envs)

        def _on_obs(self, obs):
            return stacker(obs, self._starts)

    return FrameStackVector(venv)


def frame_stack_wrapper(env: Any, n: int):
    """A Gymnasium env whose observations are the last ``n`` stacked (:class:`FrameStacker`, one row)."""
    import gymnasium as gym

    stacker = FrameStacker(int(n))

    class FrameStack(gym.Wrapper):
        def __init__(self, e):
            super().__init__(e)
            self.observation_space = stacked_box(e.observation_space, stacker.n)

        def reset(self, **kwargs):
            obs, info = self.env.reset(**kwargs)
            return stacker(obs, np.ones(1, bool))[0], info

        def step(self, action):
            obs, r, te, tr, info = self.env.step(action)
            return stacker(obs)[0], r, te, tr, info

    return FrameStack(env)
