"""Several vehicles in one field: a PettingZoo ``ParallelEnv`` in 2D and 3D."""

from __future__ import annotations

import functools
import warnings
from typing import Any, Optional

import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from pettingzoo import ParallelEnv

from ..envs.radar_avoid import check_seed
from ..envs.setup import check_action
from .fields import VehicleFields


class RadarAvoidParallelEnv(ParallelEnv):
    """``num_vehicles`` UAVs, each with its own crude radar, in one obstacle field.

    ## Description

    Every vehicle is the single environment's vehicle (``RadarAvoid2D-v0`` / ``RadarAvoid3D-v0``:
    the same dynamics, radar, reward and configuration arguments) and an obstacle to the others:
    a circle (2D) or sphere (3D) of ``vehicle_radius`` (default 0.25 m here; it must be > 0)
    that shows on their radars and counts in their clearance. A contact between two vehicles
    ends both episodes, with the collision reward, symmetrically. The field's moving obstacles
    (``field="crossing"``, ``moving=K``, a ``MovingField``) move as in the single env.

    Agents are named ``uav_0`` .. ``uav_{N-1}``. Where they start and fly is the ``layout``
    (:mod:`radar_avoid_gym.multi.layouts`): ``"lanes"`` (parallel lanes ``spacing`` m apart,
    default), ``"swap"`` (starts on a circle, each vehicle flies to another's start: the paths
    cross) or ``"random"``.

    ## Action Space

    Per agent the single env's: `Box(-1, 1, (dim,), float32)`, the velocity command as a
    fraction of v_max (norm-saturated at 1; a non-finite action is the zero command and
    ``info["action_invalid"]`` is True). An agent in flight that ``step`` gets no action for
    is given the zero command (it brakes to a hover); an action for an agent not in flight is a
    ``ValueError``.

    ## Observation Space

    Per agent the single env's: radar ranges, radar axis, velocity, goal direction and distance
    (and altitude in 3D), laid out by :class:`radar_avoid_gym.observation.ObservationLayout`, so a
    single-env policy flies each vehicle unchanged.

    ## Rewards

    Per agent the single env's reward terms (``info["reward_terms"]``).

    ## Starting State

    Every vehicle at rest at its start, radar pointing at its goal; the field is drawn from the
    env's ``np_random`` at each reset.

    ## Episode End

    Per agent: terminated on reaching its goal or on a contact (an obstacle, the ground or
    another vehicle); truncated after ``max_episode_steps`` (default the single env's, 100 s of
    flight). A finished agent leaves ``agents`` and the field: its body is no longer an obstacle
    (it landed or was removed). The episode ends when ``agents`` is empty.

    ## Info

    Per agent the single env's info keys (:data:`radar_avoid_gym.envs.core.INFO_KEYS`).

    ## Arguments

    ``dim`` (2 or 3), ``num_vehicles`` (1 to 256), ``field``, ``scenario``, ``start``, ``goal``
    (the route the layout is built around), ``layout``, ``spacing`` (m), ``max_episode_steps``,
    ``render_mode`` (``"rgb_array"``) and every configuration argument of the single env.
    """

    metadata: dict[str, Any] = {
        "name": "radar_avoid_multi_v0",
        "render_modes": ["rgb_array"],
        "render_fps": 20,
        "is_parallelizable": True,
    }

    def __init__(
        self,
        dim: int = 2,
        num_vehicles: int = 4,
        field: Any = None,
        scenario: Optional[str] = None,
        start: Any = None,
        goal: Any = None,
        layout: str = "lanes",
        spacing: float = 4.0,
        max_episode_steps: Optional[int] = None,
        render_mode: Optional[str] = None,
        **kwargs: Any,
    ) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode must be one of {self.metadata['render_modes']} or None, got {render_mode!r:.80}"
            )
        self.batch = VehicleFields(dim, 1, num_vehicles, field, scenario, start, goal, layout, spacing, kwargs)
        cfg = self.config = self.batch.config
        if max_episode_steps is None:
            self.max_episode_steps = cfg.task.max_steps(cfg.vehicle.dt)
        else:
            if (
                isinstance(max_episode_steps, (bool, np.bool_))
                or not isinstance(max_episode_steps, (int, np.integer))
                or max_episode_steps < 1
            ):
                raise ValueError(f"max_episode_steps must be None or an integer >= 1, got {max_episode_steps!r:.80}")
            self.max_episode_steps = int(max_episode_steps)
        self.dim = dim
        self.render_mode = render_mode
        self.possible_agents = [f"uav_{k}" for k in range(self.batch.num_vehicles)]
        self.agent_name_mapping = {a: k for k, a in enumerate(self.possible_agents)}
        self.agents: list[str] = []
        core = self.batch.core
        low, high = core.layout.bounds()
        self._observation_space = spaces.Box(low, high, dtype=np.float32)
        self._action_space = spaces.Box(-1.0, 1.0, shape=(dim,), dtype=np.float32)
        self.metadata = dict(self.metadata, render_fps=max(1, int(round(1.0 / cfg.vehicle.dt))))
        self._np_random: Optional[np.random.Generator] = None
        self._np_random_seed: Optional[int] = None
        self._elapsed = 0
        self._actions = np.zeros((self.batch.num_vehicles, dim))
        self._trails: list[list[np.ndarray]] = []

    # ------------------------------------------------------------------ spaces
    @functools.lru_cache(maxsize=None)
    def observation_space(self, agent: str) -> spaces.Box:
        self._index(agent)
        return self._observation_space

    @functools.lru_cache(maxsize=None)
    def action_space(self, agent: str) -> spaces.Box:
        self._index(agent)
        return self._action_space

    def _index(self, agent: str) -> int:
        try:
            return self.agent_name_mapping[agent]
        except (KeyError, TypeError):
            raise ValueError(
                f"unknown agent {agent!r:.80}; the agents are uav_0 .. uav_{len(self.possible_agents) - 1}"
            ) from None

    @property
    def np_random(self) -> np.random.Generator:
        if self._np_random is None:
            self._np_random, self._np_random_seed = seeding.np_random()
        return self._np_random

    @property
    def core(self):
        """The batched core (vehicle ``k`` of agent ``uav_k`` in row ``k``)."""
        return self.batch.core

    @property
    def world(self):
        return self.core.worlds[0]

    # ------------------------------------------------------------------ API
    def reset(self, seed: Optional[int] = None, options: Optional[dict] = None):
        seed = check_seed(seed)
        if options is not None and not isinstance(options, dict):
            raise ValueError(f"reset options must be None or a dict, got {options!r:.80}")
        if options:
            # PettingZoo's parallel_api_test resets with options={"options": 1}: refusing them would
            # fail the ecosystem's own test, so they are ignored, with a warning naming them
            warnings.warn(f"reset options are not used by this env; ignored: {sorted(options)}", stacklevel=2)
        if seed is not None or self._np_random is None:
            self._np_random, self._np_random_seed = seeding.np_random(seed)
        self.batch.new_field(0, self.np_random)
        self.agents = list(self.possible_agents)
        self._elapsed = 0
        core = self.core
        self._trails = [[core.position[k].copy()] for k in range(len(self.possible_agents))]
        obs = {a: core.obs[k].copy() for k, a in enumerate(self.possible_agents)}
        infos = {a: core.row_info(k, events=False)[2] for k, a in enumerate(self.possible_agents)}
        return obs, infos

    def step(self, actions: dict):
        if not self.agents:
            raise RuntimeError(
                "step() called with no agent in flight (before reset(), or after every agent finished): call reset()"
            )
        if not isinstance(actions, dict):
            raise TypeError(f"actions must be a dict agent -> action, got {type(actions).__name__}")
        unknown = [a for a in actions if a not in self.agent_name_mapping or a not in self.agents]
        if unknown:
            raise ValueError(f"actions for agents not in flight: {unknown!r:.200}; in flight: {self.agents}")
        core = self.core
        acts = self._actions
        acts[:] = 0.0
        for a, act in actions.items():
            acts[self.agent_name_mapping[a]] = check_action(act, (self.dim,), f"action of {a}")
        core.advance(acts)
        self._elapsed += 1
        limit = self.max_episode_steps is not None and self._elapsed >= self.max_episode_steps
        obs, rewards, terms, truncs, infos = {}, {}, {}, {}, {}
        for a in self.agents:
            k = self.agent_name_mapping[a]
            reward, terminated, info = core.row_info(k)
            obs[a] = core.obs[k].copy()
            rewards[a] = reward
            terms[a] = terminated
            truncs[a] = bool(limit and not terminated)
            infos[a] = info
            self._trails[k].append(info["position"].copy())
        for a in list(self.agents):
            if terms[a] or truncs[a]:
                core.live[self.agent_name_mapping[a]] = False
        self.agents = [a for a in self.agents if not (terms[a] or truncs[a])]
        return obs, rewards, terms, truncs, infos

    def state(self) -> np.ndarray:
        """Every vehicle's observation, stacked (N, size) float32 (finished vehicles: their last one)."""
        return self.core.obs.copy()

    # ------------------------------------------------------------------ rendering
    def render_frame(self, agent: str = "uav_0", all_vehicles: bool = False):
        """A :class:`~radar_avoid_gym.render.RenderFrame` seen from ``agent``: the other vehicles
        in flight (``all_vehicles``: the finished ones too, where they ended) with their trails."""
        k = self._index(agent)
        trails = [np.asarray(t) for t in self._trails] if self._trails else None
        return self.core.render_frame(
            k,
            trails[k] if trails else np.zeros((0, self.dim)),
            title=f"{type(self).__name__} ({self.batch.label}, {len(self.possible_agents)} vehicles)",
            vehicle_trails=trails,
            all_vehicles=all_vehicles,
        )

    def render(self):
        if self.render_mode is None:
            import gymnasium

            gymnasium.logger.warn("render() called without a render_mode; pass render_mode='rgb_array'")
            return None
        from ..render import render_rgb

        return render_rgb(self.render_frame())

    def close(self) -> None:
        pass
