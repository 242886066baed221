"""Stable-Baselines3 on several vehicles: every vehicle of every field is one ``VecEnv`` slot.

:class:`MultiVehicleVecEnv` runs ``num_fields`` fields of ``num_vehicles`` vehicles each in one
batched core; one SB3 policy flies them all (parameter sharing), each slot seeing the single
env's observation and acting with the single env's action.

Episodes. A field lives for ``max_episode_steps`` steps (default the single env's limit); then
every vehicle in it is truncated (``TimeLimit.truncated``) and the field is drawn anew. Within
that, a vehicle that terminates (goal or contact) reports ``done`` with its
``terminal_observation`` and respawns at its start, at rest, with the same goal: its new episode
begins at once. While another live vehicle is within ``2 * vehicle_radius + 1 m`` of that start
it waits there (not stepped, not an obstacle, reward 0, its start observation) and joins as soon
as the start is clear.
"""

from __future__ import annotations

from typing import Any, Iterable, Optional, Sequence

import numpy as np
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvIndices

from ..envs.core import INFO_KEYS
from ..sb3 import vec_indices
from .fields import VehicleFields
from .layouts import SEPARATION


class MultiVehicleVecEnv(VecEnv):
    """SB3 ``VecEnv`` of ``num_fields * num_vehicles`` slots (see the module docstring).

    :param dim: 2 or 3.
    :param num_fields: fields stepped together.
    :param num_vehicles: vehicles per field.
    :param max_episode_steps: a field's lifetime in steps (None: the single env's limit).
    :param info_keys: info keys copied into each slot's info (default: success, collision).
    :param kwargs: the multi-vehicle env's arguments (``field``, ``layout``, ``spacing``,
        generator options, configuration).
    """

    def __init__(
        self,
        dim: int = 2,
        num_fields: int = 4,
        num_vehicles: int = 4,
        max_episode_steps: Optional[int] = None,
        info_keys: Sequence[str] = ("is_success", "collision"),
        field: Any = None,
        scenario: Optional[str] = None,
        start: Any = None,
        goal: Any = None,
        layout: str = "lanes",
        spacing: float = 4.0,
        **kwargs: Any,
    ) -> None:
        self.batch = VehicleFields(dim, num_fields, num_vehicles, field, scenario, start, goal, layout, spacing, kwargs)
        cfg = self.config = self.batch.config
        self.info_keys = tuple(info_keys)
        unknown = [k for k in self.info_keys if k not in INFO_KEYS]
        if unknown:
            raise ValueError(f"unknown info_keys {unknown}; the info keys are {list(INFO_KEYS)}")
        if max_episode_steps is None:
            max_episode_steps = cfg.task.max_steps(cfg.vehicle.dt) or 2000
        if (
            isinstance(max_episode_steps, (bool, np.bool_))
            or not isinstance(max_episode_steps, (int, np.integer))
            or max_episode_steps < 1
        ):
            raise ValueError(f"max_episode_steps must be None or an integer >= 1, got {max_episode_steps!r:.80}")
        self.max_episode_steps = int(max_episode_steps)
        core = self.batch.core
        from gymnasium import spaces

        low, high = core.layout.bounds()
        obs_space = spaces.Box(low, high, dtype=np.float32)
        act_space = spaces.Box(-1.0, 1.0, shape=(dim,), dtype=np.float32)
        self.dim = dim
        self._field_of = np.repeat(np.arange(num_fields), num_vehicles)
        self._elapsed = np.zeros(num_fields, np.int64)
        self._rngs: list[np.random.Generator] = [np.random.default_rng() for _ in range(num_fields)]
        self._actions: Optional[np.ndarray] = None
        #: the seed of each field's generator at the next reset (None: keep its stream)
        self._field_seeds: list[Optional[int]] = [None] * num_fields
        self._started = False  # a first reset seeds the unseeded fields from fresh entropy
        super().__init__(num_fields * num_vehicles, obs_space, act_space)

    # ------------------------------------------------------------------ VecEnv API
    def seed(self, seed: Optional[int] = None) -> Sequence[Optional[int]]:
        """Seed field ``f`` with ``seed + f`` at the next reset."""
        if seed is not None and (
            isinstance(seed, (bool, np.bool_)) or not isinstance(seed, (int, np.integer)) or seed < 0
        ):
            raise ValueError(f"seed must be None or an integer >= 0, got {seed!r}")
        self._field_seeds = [None if seed is None else int(seed) + f for f in range(self.batch.num_fields)]
        return self._field_seeds

    def reset(self) -> np.ndarray:
        for f, s in enumerate(self._field_seeds):
            if s is not None or not self._started:
                self._rngs[f] = np.random.default_rng(s)
            self.batch.new_field(f, self._rngs[f])
        self._started = True
        self._field_seeds = [None] * self.batch.num_fields
        self._elapsed[:] = 0
        self.reset_infos = [{} for _ in range(self.num_envs)]
        return self.batch.core.obs.copy()

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions)

    def _info(self, i: int, info: dict) -> dict:
        return {k: info[k] for k in self.info_keys}

    def step_wait(self):
        if self._actions is None:
            raise RuntimeError("step_wait() without step_async()")
        acts, self._actions = self._actions, None
        acts = np.ascontiguousarray(np.asarray(acts, np.float64).reshape(self.num_envs, self.dim))
        core = self.batch.core
        was_live = core.live.copy()
        core.advance(acts)
        self._elapsed += 1
        rewards = np.zeros(self.num_envs, np.float32)
        dones = np.zeros(self.num_envs, bool)
        infos: list[dict] = [{} for _ in range(self.num_envs)]
        term = core._cols["terminated"] > 0.5
        expired = self._elapsed >= self.max_episode_steps
        for i in range(self.num_envs):
            f = self._field_of[i]
            if was_live[i]:
                reward, _, info = core.row_info(i)
                rewards[i] = reward
                infos[i] = self._info(i, info)
            if (was_live[i] and term[i]) or expired[f]:
                dones[i] = True
                infos[i]["terminal_observation"] = core.obs[i].copy()
                infos[i]["TimeLimit.truncated"] = bool(expired[f] and not (was_live[i] and term[i]))
                core.live[i] = False
        for f in np.flatnonzero(expired).tolist():
            self.batch.new_field(f, self._rngs[f])
            self._elapsed[f] = 0
        ended = np.flatnonzero(dones & ~expired[self._field_of])
        if len(ended):
            core.reset_vehicles(ended)  # at rest at their starts, not live (not stepped, no body) until clear
        self._join(np.flatnonzero(~core.live))
        return core.obs.copy(), rewards, dones, infos

    def _join(self, waiting: np.ndarray) -> None:
        """Let waiting vehicles whose start is clear of every live vehicle of their field fly."""
        core = self.batch.core
        need = 2.0 * core.vehicle.radius + SEPARATION
        for i in waiting.tolist():
            f = self._field_of[i]
            rows = self.batch.vehicles(f)
            others = rows[core.live[rows]]
            if len(others) == 0 or np.min(np.linalg.norm(core.position[others] - core.start[i], axis=1)) >= need:
                core.live[i] = True
                core.reset_vehicles(np.array([i]))  # sensed again, now among the others

    def close(self) -> None:
        pass

    def _indices(self, indices: VecEnvIndices) -> Iterable[int]:
        return vec_indices(indices, self.num_envs)

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        """Attributes shared by every slot: ``config``, ``dim``, ``max_episode_steps``."""
        if attr_name not in ("config", "dim", "max_episode_steps", "render_mode"):
            raise AttributeError(f"slots have no attribute {attr_name!r}; they share config, dim, max_episode_steps")
        return [getattr(self, attr_name, None) for _ in self._indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        raise AttributeError("the slots of a MultiVehicleVecEnv have no settable attributes")

    def env_method(self, method_name: str, *method_args, indices: VecEnvIndices = None, **method_kwargs) -> list[Any]:
        raise AttributeError(f"the slots of a MultiVehicleVecEnv have no method {method_name!r}")

    def env_is_wrapped(self, wrapper_class: type, indices: VecEnvIndices = None) -> list[bool]:
        return [False for _ in self._indices(indices)]
