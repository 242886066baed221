"""Stable-Baselines3 adapter: an SB3 ``VecEnv`` over the native vector environment.

SB3 does not take a Gymnasium ``VectorEnv``; :class:`RadarAvoidSB3VecEnv` gives it one
batched core for all N environments, with no subprocesses and no per-environment Python
objects in the step::

    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize
    from radar_avoid_gym.sb3 import make_sb3_vec_env

    venv = make_sb3_vec_env("RadarAvoid2D-v0", n_envs=64, seed=0)   # VecMonitor inside
    model = PPO("MlpPolicy", VecNormalize(venv), verbose=1).learn(100_000)

SB3's conventions hold: ``reset()`` returns the observations only (``reset_infos`` keeps the
infos); a finished environment is reset within the same step, ``dones = terminated |
truncated``, its last observation is ``info["terminal_observation"]`` and
``info["TimeLimit.truncated"]`` is ``truncated and not terminated``. ``seed(s)`` seeds
environment ``i`` with ``s + i`` at the next reset, the convention of the native vector env
and of ``DummyVecEnv``, so the data equal a ``DummyVecEnv`` of single environments seeded
the same way.

Per-environment infos copy the native info keys named by ``info_keys`` (default
:data:`DEFAULT_INFO_KEYS`, ``"all"`` for every key of
:data:`~radar_avoid_gym.envs.core.INFO_KEYS`, nested ``reward_terms`` included) plus
``episode`` at episode ends (``r``, ``l``, ``success``, ``collision``, ``cost``; a
``VecMonitor`` replaces it with its own, which ``evaluate_policy`` then reads).

``get_attr``/``set_attr``/``env_method`` reach per-environment views
(:class:`~radar_avoid_gym.envs.vector.SubEnv`: ``world``, ``field``, ``start``, ``goal``,
``np_random``, ``render_frame()``, ...) and, for anything else, the attribute the
environments share on the vector env (``config``, ``layout``, ``render_mode``, ...).
``env_is_wrapped`` is False for every wrapper: no Gymnasium wrapper sits on the
environments (wrap the VecEnv in ``VecMonitor`` for episode statistics).
"""

from __future__ import annotations

from typing import Any, Iterable, Optional, Sequence, Union

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode
from stable_baselines3.common.vec_env import VecMonitor
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvIndices

from .envs.core import INFO_KEYS
from .envs.vector import MAX_NUM_ENVS, RadarAvoidVectorEnv, SubEnv

__all__ = ["DEFAULT_INFO_KEYS", "RadarAvoidSB3VecEnv", "make_sb3_vec_env"]

#: Native info keys copied into SB3's per-environment info dicts by default.
DEFAULT_INFO_KEYS = ("is_success", "collision", "cost", "clearance", "goal_distance")


def vec_indices(indices: VecEnvIndices, n: int) -> Iterable[int]:
    """SB3's ``indices`` argument (None: all ``n``, an int, or a sequence) as environment indices."""
    if indices is None:
        return range(n)
    if isinstance(indices, (int, np.integer)):
        return [int(indices)]
    return [int(i) for i in indices]


class RadarAvoidSB3VecEnv(VecEnv):
    """SB3 ``VecEnv`` over a :class:`~radar_avoid_gym.envs.vector.RadarAvoidVectorEnv` (module docstring).

    :param env: an environment id (``"RadarAvoid2D-v0"``, ``"RadarAvoid3D-v0"``) or a native
        vector env made with ``autoreset_mode=AutoresetMode.SAME_STEP``.
    :param num_envs: number of environments when ``env`` is an id.
    :param info_keys: native info keys to copy into each info dict, or ``"all"``.
    :param env_kwargs: environment arguments when ``env`` is an id (``field``, ``dt``,
        ``max_episode_steps``, ...).
    """

    def __init__(
        self,
        env: Union[str, RadarAvoidVectorEnv],
        num_envs: int = 1,
        info_keys: Union[str, Sequence[str]] = DEFAULT_INFO_KEYS,
        **env_kwargs: Any,
    ) -> None:
        if isinstance(env, str):
            env = gym.make_vec(  # type: ignore[assignment]  # the isinstance check below
                env,
                num_envs=num_envs,
                vectorization_mode="vector_entry_point",
                autoreset_mode=AutoresetMode.SAME_STEP,
                **env_kwargs,
            )
        elif env_kwargs:
            raise ValueError(f"environment arguments {sorted(env_kwargs)} need an environment id, not an env")
        if not isinstance(env, RadarAvoidVectorEnv):
            raise TypeError(f"env must be an environment id or a RadarAvoidVectorEnv, got {type(env).__name__}")
        if env.autoreset_mode is not AutoresetMode.SAME_STEP:
            raise ValueError(
                "SB3 needs same-step resets: make the vector env with autoreset_mode=AutoresetMode.SAME_STEP"
            )
        self.vector_env = env
        if isinstance(info_keys, str):
            if info_keys != "all":
                raise ValueError(f"info_keys must be a sequence of info keys or 'all', got {info_keys!r}")
            self.info_keys: tuple[str, ...] = INFO_KEYS
        else:
            self.info_keys = tuple(info_keys)
            unknown = [k for k in self.info_keys if k not in INFO_KEYS]
            if unknown:
                raise ValueError(f"unknown info_keys {unknown}; the info keys are {list(INFO_KEYS)}")
        self._actions: Optional[np.ndarray] = None
        super().__init__(env.num_envs, env.single_observation_space, env.single_action_space)

    # ------------------------------------------------------------------ infos
    def _columns(self, info: dict) -> tuple[list[str], list[list]]:
        keys = list(self.info_keys)  # (in the vector env's info, built by envs.core.build_info)
        cols = []
        for k in keys:
            v = info[k]
            if isinstance(v, dict):  # nested (reward_terms): one dict per environment
                sub_keys, sub_cols = self._columns_of(v)
                cols.append([dict(zip(sub_keys, row)) for row in zip(*sub_cols)])
            else:
                cols.append(list(v) if v.ndim > 1 else v.tolist())
        return keys, cols

    @staticmethod
    def _columns_of(info: dict) -> tuple[list[str], list[list]]:
        keys = [k for k in info if not k.startswith("_")]
        return keys, [info[k].tolist() for k in keys]

    def _info_dicts(self, info: dict, time_limit: Optional[np.ndarray] = None) -> list[dict[str, Any]]:
        keys, cols = self._columns(info)
        if time_limit is not None:  # DummyVecEnv puts it into every step's info
            keys.append("TimeLimit.truncated")
            cols.append(time_limit.tolist())
        if not keys:
            return [{} for _ in range(self.num_envs)]
        return [dict(zip(keys, row)) for row in zip(*cols)]

    # ------------------------------------------------------------------ VecEnv API
    def reset(self) -> np.ndarray:
        if any(self._options):
            raise ValueError(f"reset options are not supported, got {self._options}")
        seeds = None if all(s is None for s in self._seeds) else list(self._seeds)
        obs, info = self.vector_env.reset(seed=seeds)
        self.reset_infos = self._info_dicts(info)
        self._reset_seeds()
        self._reset_options()
        return obs

    def seed(self, seed: Optional[int] = None) -> Sequence[Optional[int]]:
        """Seed environment ``i`` with ``seed + i`` at the next reset (SB3's convention).

        :raises ValueError: ``seed`` not None or an integer >= 0 (a bool is not read as 0/1).
        """
        if seed is not None and (
            isinstance(seed, (bool, np.bool_)) or not isinstance(seed, (int, np.integer)) or seed < 0
        ):
            raise ValueError(f"seed must be None or an integer >= 0, got {seed!r}")
        return super().seed(None if seed is None else int(seed))

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions)

    def step_wait(self):
        if self._actions is None:
            raise RuntimeError("step_wait() without step_async()")
        actions, self._actions = self._actions, None
        obs, rewards, terminated, truncated, info = self.vector_env.step(actions.reshape(self.num_envs, -1))
        dones = terminated | truncated
        time_limit = truncated & ~terminated
        if not dones.any():
            return obs, rewards.astype(np.float32), dones, self._info_dicts(info, time_limit)
        # a finished environment reports its last step's info; the reset's info goes to reset_infos
        infos = self._info_dicts(info["final_info"], time_limit)
        top = self._info_dicts(info, time_limit)
        episode = info.get("episode")
        for i in np.flatnonzero(dones).tolist():
            d = infos[i]
            d["terminal_observation"] = info["final_obs"][i]
            if episode is not None:
                d["episode"] = {k: v[i].item() for k, v in episode.items()}
            self.reset_infos[i] = top[i]
            del self.reset_infos[i]["TimeLimit.truncated"]
        for i in np.flatnonzero(~dones).tolist():
            infos[i] = top[i]  # the top-level info of a running environment is its step's info
        return obs, rewards.astype(np.float32), dones, infos

    def close(self) -> None:
        self.vector_env.close()

    def _views(self, indices: VecEnvIndices) -> list[SubEnv]:
        return [self.vector_env.sub_env(i) for i in self._get_indices(indices)]

    def _get_indices(self, indices: VecEnvIndices) -> Iterable[int]:
        return vec_indices(indices, self.num_envs)

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        return [getattr(view, attr_name) for view in self._views(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        views = self._views(indices)
        if isinstance(getattr(SubEnv, attr_name, None), property):
            raise AttributeError(f"{attr_name!r} is read-only: it is the state of the sub-environment")
        if attr_name not in vars(views[0]) and hasattr(self.vector_env, attr_name):
            if len(views) != self.num_envs:
                raise ValueError(f"{attr_name!r} is shared by all environments; set it for all (indices=None)")
            setattr(self.vector_env, attr_name, value)
            return
        for view in views:
            setattr(view, attr_name, value)

    def env_method(self, method_name: str, *method_args, indices: VecEnvIndices = None, **method_kwargs) -> list[Any]:
        views = self._views(indices)
        out = []
        for view in views:
            method = vars(view).get(method_name)
            if method is None and callable(getattr(SubEnv, method_name, None)) and not method_name.startswith("_"):
                method = getattr(view, method_name)
            if not callable(method):
                public = sorted(n for n, v in vars(SubEnv).items() if callable(v) and not n.startswith("_"))
                raise AttributeError(f"environments have no method {method_name!r}; they have {', '.join(public)}")
            out.append(method(*method_args, **method_kwargs))
        return out

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None) -> list[bool]:
        return [False for _ in self._get_indices(indices)]

    def get_images(self) -> Sequence[Optional[np.ndarray]]:
        if self.vector_env.render_mode != "rgb_array":
            return [None] * self.num_envs
        return list(self.vector_env.render())


def make_sb3_vec_env(
    env_id: str,
    n_envs: int = 1,
    seed: Optional[int] = None,
    monitor: bool = True,
    info_keys: Union[str, Sequence[str]] = DEFAULT_INFO_KEYS,
    **env_kwargs: Any,
) -> VecEnv:
    """An SB3 VecEnv of ``n_envs`` environments of ``env_id`` in one batched core.

    :param seed: environment ``i`` is seeded with ``seed + i`` at the first reset (None: random).
    :param monitor: wrap in SB3's ``VecMonitor`` (episode statistics for logging and ``evaluate_policy``).
    :param env_kwargs: environment arguments (``field``, ``max_episode_steps``, ...).
    :raises ValueError: ``n_envs`` not an integer in [1, :data:`~radar_avoid_gym.envs.vector.MAX_NUM_ENVS`],
        ``seed`` not None or an integer >= 0 (checked before anything is built), or a bad env argument.
    """
    if (
        isinstance(n_envs, (bool, np.bool_))
        or not isinstance(n_envs, (int, np.integer))
        or not 1 <= n_envs <= MAX_NUM_ENVS
    ):
        raise ValueError(f"n_envs must be an integer in [1, {MAX_NUM_ENVS}], got {n_envs!r}")
    if seed is not None and (isinstance(seed, (bool, np.bool_)) or not isinstance(seed, (int, np.integer)) or seed < 0):
        raise ValueError(f"seed must be None or an integer >= 0, got {seed!r}")  # before the envs are built
    venv: VecEnv = RadarAvoidSB3VecEnv(env_id, num_envs=int(n_envs), info_keys=info_keys, **env_kwargs)
    if seed is not None:
        venv.seed(int(seed))
    if monitor:
        venv = VecMonitor(venv)
    return venv
