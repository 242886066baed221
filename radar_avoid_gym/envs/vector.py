"""Native vector environments: N sub-environments stepped by one batched core.

``gymnasium.make_vec("RadarAvoid2D-v0", num_envs=N, vectorization_mode="vector_entry_point")``
(or ``RadarAvoid3D-v0``) builds a :class:`RadarAvoid2DVectorEnv` / :class:`RadarAvoid3DVectorEnv`.
The physics is :class:`~radar_avoid_gym.envs.core.RadarAvoidCore`, the same code the single
environment runs with a batch of one: every step is one call of the fused compiled kernel for
all N vehicles, with no Python loop over them (except to draw a new field for a sub-environment
that resets, which writes that sub-environment's slot of the world table only).

Arguments are those of the single environment (``field``, generator options, ``dt``,
``radar_bins``, ...), plus:

=====================  ==============  ====================================================
argument               default         meaning
=====================  ==============  ====================================================
``num_envs``           1               N, the number of sub-environments
``max_episode_steps``  None            sub-env ``i`` is truncated after that many steps
                                       (it replaces the flight-time limit, as
                                       ``gymnasium.make(id, max_episode_steps=N)`` does for
                                       the single env); None: after ``max_flight_time`` s of
                                       flight, ``round(max_flight_time / dt)`` steps
                                       (``max_flight_time=math.inf``: never)
``scenario``           None            a named preset, as for the single env
``autoreset_mode``     ``NEXT_STEP``   ``AutoresetMode.NEXT_STEP``, ``SAME_STEP`` or
                                       ``DISABLED`` (or their names as strings)
``episode_statistics`` True            report ``info["episode"]`` at episode ends (turn it
                                       off to use Gymnasium's ``RecordEpisodeStatistics``)
=====================  ==============  ====================================================

Seeding
-------
``reset(seed=s)`` gives sub-environment ``i`` the generator
``gymnasium.utils.seeding.np_random(s + i)``: the generator a single environment gets from
``reset(seed=s + i)``, and the convention of Gymnasium's ``SyncVectorEnv`` and of SB3. A
list of N seeds seeds each sub-environment (``None`` keeps its generator; a sub-environment
never seeded gets a random one). Each sub-environment draws its fields (at every reset and
autoreset) and its radar noise only from its own generator, in the order a single environment
does. Hence sub-environment ``i`` of a vector env reset with seed ``s`` produces, for the same
actions, exactly the observations, rewards, terminations and truncations of
``gymnasium.make(id).reset(seed=s + i)`` that is ``reset()`` after each episode end; and the
same seed gives the same data again. (Seeds ``s + i`` overlap between vector seeds that are
close together: vector seed 0's sub-env 1 is vector seed 1's sub-env 0, as in ``SyncVectorEnv``.)

Autoreset
---------
``metadata["autoreset_mode"]`` says which mode the instance uses.

* ``NEXT_STEP`` (default, Gymnasium's): the step after a sub-environment's episode ended
  resets it, ignores its action and returns its first observation with reward 0 and
  ``terminated = truncated = False``.
* ``SAME_STEP``: an ending sub-environment resets within the same step; its last
  observation is in ``info["final_obs"]`` (an object array, ``None`` where none ended) and
  its last step's info in ``info["final_info"]``, each with its ``_key`` mask.
* ``DISABLED``: nothing resets by itself; ``reset(options={"reset_mask": mask})`` resets the
  masked sub-environments (this works in every mode).

Infos
-----
A dict of arrays in Gymnasium's convention, the same keys as the single environment's info
(``position``, ``velocity``, ``radar``, ``radar_axis``, ``clearance``, ``cost``,
``goal_distance``, ``collision``, ``is_success``, ``action_invalid``, ``reward_terms``), each
with a boolean mask ``_key`` of the sub-environments it is for (all of them at every step;
``reward_terms`` is a nested dict with its own masks). This is the layout
``gymnasium.make_vec(id, N, vectorization_mode="sync")`` produces. When episodes end
(and ``episode_statistics``) ``info["episode"]`` holds, for the masked sub-environments,
``r`` (return), ``l`` (length in steps), ``success``, ``collision`` and ``cost`` (the sum of the
per-step cost), with the mask ``info["_episode"]``. The arrays are new at every call.

Copies
------
``pickle`` and ``copy.deepcopy`` give an independent vector env (its own state buffer, world
table and generators) that steps exactly like the original.
"""

from __future__ import annotations

from typing import Any, Optional

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from .core import RadarAvoidCore, StepOutput
from .setup import check_action, prepare_env

__all__ = ["RadarAvoidVectorEnv", "RadarAvoid2DVectorEnv", "RadarAvoid3DVectorEnv", "SubEnv"]


#: the most sub-environments one vector env holds (each costs ~70 kB and its share of a reset;
#: 4096 reset in ~2.4 s and ~280 MB on one core); more is a ``ValueError`` before anything is allocated
MAX_NUM_ENVS = 4096


def _autoreset_mode(value: Any) -> AutoresetMode:
    if isinstance(value, AutoresetMode):
        return value
    if isinstance(value, str):
        for mode in AutoresetMode:
            if value.lower().replace("_", "") in (mode.name.lower().replace("_", ""), mode.value.lower()):
                return mode
    allowed = ", ".join(f"AutoresetMode.{m.name}" for m in AutoresetMode)
    raise ValueError(f"autoreset_mode must be one of {allowed} (or their names), got {value!r}")


class RadarAvoidVectorEnv(VectorEnv):
    """N sub-environments of the ``dim``-D radar avoidance task in one batched core (see the module docstring)."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 20, "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(
        self,
        dim: int,
        num_envs: int = 1,
        field: Any = None,
        start: Any = None,
        goal: Any = None,
        *,
        scenario: Optional[str] = None,
        max_episode_steps: Optional[int] = None,
        autoreset_mode: Any = AutoresetMode.NEXT_STEP,
        episode_statistics: bool = True,
        render_mode: Optional[str] = None,
        **kwargs: Any,
    ) -> None:
        if (
            isinstance(num_envs, bool)
            or not isinstance(num_envs, (int, np.integer))
            or not 1 <= num_envs <= MAX_NUM_ENVS
        ):
            raise ValueError(f"num_envs must be an integer in [1, {MAX_NUM_ENVS}], got {num_envs!r}")
        if max_episode_steps is not None and (
            isinstance(max_episode_steps, bool)
            or not isinstance(max_episode_steps, (int, np.integer))
            or max_episode_steps < 1
        ):
            raise ValueError(f"max_episode_steps must be None or an integer >= 1, got {max_episode_steps!r}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']} or None, got {render_mode!r}")
        if not isinstance(episode_statistics, (bool, np.bool_)):
            raise ValueError(f"episode_statistics must be True or False, got {episode_statistics!r}")
        own = ("num_envs", "max_episode_steps", "autoreset_mode", "episode_statistics", "render_mode")
        self.config, self.field_source = prepare_env(dim, scenario, field, start, goal, kwargs, own)
        cfg = self.config
        if max_episode_steps is None:
            max_episode_steps = cfg.task.max_steps(cfg.vehicle.dt)
        self.dim = dim
        self.num_envs = int(num_envs)
        self.max_episode_steps = None if max_episode_steps is None else int(max_episode_steps)
        self.autoreset_mode = _autoreset_mode(autoreset_mode)
        self.episode_statistics = bool(episode_statistics)
        self.render_mode = render_mode
        self.core = RadarAvoidCore(dim, self.num_envs, cfg.vehicle, cfg.radar, cfg.task, cfg.reward)
        self.layout = self.core.layout
        low, high = self.layout.bounds()
        self.single_observation_space = spaces.Box(low, high, dtype=np.float32)
        self.single_action_space = spaces.Box(-1.0, 1.0, shape=(dim,), dtype=np.float32)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.metadata = dict(
            self.metadata,
            render_fps=max(1, int(round(1.0 / cfg.vehicle.dt))),
            autoreset_mode=self.autoreset_mode,
        )
        n = self.num_envs
        #: the generator of each sub-environment (None until its first reset)
        self.rngs: list[Optional[np.random.Generator]] = [None] * n
        #: the :class:`~radar_avoid_gym.fields.Field` of each sub-environment's episode (None for a fixed world)
        self.fields: list[Any] = [None] * n
        self.elapsed_steps = np.zeros(n, dtype=np.int64)
        self._returns = np.zeros(n)
        self._costs = np.zeros(n)
        self._ended = np.zeros(n, dtype=bool)  # episode ended at the last step (NEXT_STEP resets these)
        self._ready = np.zeros(n, dtype=bool)
        self._trails: Optional[list[list[np.ndarray]]] = [[] for _ in range(n)] if render_mode else None
        self._views = [SubEnv(self, i) for i in range(n)]

    # ------------------------------------------------------------------ helpers
    def _seeds(self, seed: Any) -> list[Optional[int]]:
        n = self.num_envs
        if seed is None:
            return [None] * n
        if isinstance(seed, (int, np.integer)) and not isinstance(seed, (bool, np.bool_)) and seed >= 0:
            return [int(seed) + i for i in range(n)]
        if isinstance(seed, (list, tuple, np.ndarray)) and len(seed) == n:
            out = []
            for s in seed:
                if s is not None and (isinstance(s, (bool, np.bool_)) or not isinstance(s, (int, np.integer)) or s < 0):
                    break
                out.append(None if s is None else int(s))
            else:
                return out
        raise ValueError(f"seed must be None, an int >= 0, or a list of {n} ints >= 0 or Nones, got {seed!r}")

    def _new_episodes(self, idx: np.ndarray) -> None:
        """Draw a new field for each sub-environment in ``idx`` from its own generator."""
        core, source = self.core, self.field_source
        for i in idx.tolist():
            rng = self.rngs[i]
            core.rngs[i] = rng  # type: ignore[assignment]
            world, start, goal, self.fields[i], moving = source.make(rng)  # type: ignore[arg-type]
            core.set_field(i, world, start, goal)
            core.set_moving(i, moving, rng)
        self.elapsed_steps[idx] = 0
        self._returns[idx] = 0.0
        self._costs[idx] = 0.0
        self._ended[idx] = False

    def _info(self, out: Optional[StepOutput], events: Optional[np.ndarray] = None) -> dict:
        """Infos of all sub-environments; ``events`` (a mask) says whose step events (collision, ...) count."""
        c, n = self.core, self.num_envs
        m = np.ones(n, dtype=bool)
        info = c.batch_info(np.zeros(n, dtype=bool) if out is None else events)
        terms_in = info.pop("reward_terms")
        out_info: dict[str, Any] = {}
        for k, v in info.items():
            out_info[k] = v
            out_info["_" + k] = m.copy()
        terms: dict[str, Any] = {}
        for k, v in terms_in.items():
            terms[k] = v
            terms["_" + k] = m.copy()
        out_info["reward_terms"] = terms
        out_info["_reward_terms"] = m.copy()
        return out_info

    # ------------------------------------------------------------------ gym API
    def reset(self, *, seed: Any = None, options: Optional[dict] = None):
        """Reset all sub-environments (or those in ``options["reset_mask"]``); see the module docstring for seeding."""
        seeds = self._seeds(seed)
        super().reset(seed=seeds[0] if isinstance(seed, (int, np.integer)) else None)  # a checked Python int
        mask = np.ones(self.num_envs, dtype=bool)
        if options:
            unknown = sorted(set(options) - {"reset_mask"})
            if unknown:
                raise ValueError(f"reset options {unknown} are not supported; the only option is reset_mask")
            mask = np.asarray(options["reset_mask"])
            if mask.dtype != np.bool_ or mask.shape != (self.num_envs,):
                raise ValueError(f"options['reset_mask'] must be a bool array of shape ({self.num_envs},)")
        idx = np.flatnonzero(mask)
        for i in idx.tolist():
            if seeds[i] is not None or self.rngs[i] is None:
                self.rngs[i], _ = seeding.np_random(seeds[i])
        self._new_episodes(idx)
        self._ready[idx] = True
        if not self._ready.all():
            raise RuntimeError("the first reset must reset every sub-environment (no reset_mask, or an all-True one)")
        self.core.reset_vehicles(idx)
        self._restart_trails(idx)
        info = self._info(None)
        if not mask.all():
            _remask(info, mask)
        return self.core.observation(), info

    def step(self, actions: Any):
        """Step every sub-environment with ``actions`` (N, dim); see the module docstring for autoreset."""
        if not self._ready.all():
            raise RuntimeError("call reset() before step()")
        n, core = self.num_envs, self.core
        a = check_action(actions, (n, self.dim), "actions")
        reset = None
        if self.autoreset_mode is AutoresetMode.NEXT_STEP and self._ended.any():
            reset = self._ended.copy()
            self._new_episodes(np.flatnonzero(reset))
        out = core.step(a, reset)
        cost = core.cost()
        self.elapsed_steps += 1
        self._returns += out.reward
        self._costs += cost
        if reset is not None:
            self.elapsed_steps[reset] = 0
            self._returns[reset] = 0.0
            self._costs[reset] = 0.0
        terminated = out.terminated.copy()
        if self.max_episode_steps is None:
            truncated = np.zeros(n, dtype=bool)
        else:
            truncated = self.elapsed_steps >= self.max_episode_steps
        done = terminated | truncated
        obs = core.observation()
        infos = self._info(out)
        if done.any():
            if self.episode_statistics:
                infos["episode"] = {
                    "r": np.where(done, self._returns, 0.0),
                    "l": np.where(done, self.elapsed_steps, 0),
                    "success": out.success & done,
                    "collision": out.collision & done,
                    "cost": np.where(done, self._costs, 0.0),
                }
                infos["_episode"] = done.copy()
            if self.autoreset_mode is AutoresetMode.SAME_STEP:
                didx = np.flatnonzero(done)
                final_obs = np.full(n, None, dtype=object)
                for i in didx.tolist():
                    final_obs[i] = obs[i].copy()
                # (shares its arrays with the step's infos, which are replaced below)
                final_info = {k: v for k, v in infos.items() if k not in ("episode", "_episode")}
                _remask(final_info, done)
                self._new_episodes(didx)
                core.reset_vehicles(didx)
                obs[didx] = core.observation(didx)
                fresh = self._info(out, events=~done)
                if self.episode_statistics:
                    fresh["episode"], fresh["_episode"] = infos["episode"], infos["_episode"]
                infos = fresh
                infos["final_obs"], infos["_final_obs"] = final_obs, done.copy()
                infos["final_info"], infos["_final_info"] = final_info, done.copy()
                reset = done
            else:
                self._ended = done
        else:
            self._ended = done
        self._record_trails(reset)
        return obs, out.reward, terminated, truncated, infos

    # ------------------------------------------------------------------ field options
    def set_field_options(self, **options: Any) -> None:
        """Change generator options (``density``, ...) for every sub-environment's *next* episode.

        The options are merged into the current ones; start, goal and the config stay. Episodes
        in progress keep their field. A fixed world takes no options (``ValueError``).
        """
        self.field_source = self.field_source.with_options(**options)

    # ------------------------------------------------------------------ sub-environments
    def sub_env(self, i: int) -> "SubEnv":
        """A read-only view of sub-environment ``i`` (its world, field, state and generator)."""
        return self._views[i]

    def world_of(self, i: int):
        """The :class:`~radar_avoid_gym.geometry.world.World` of sub-environment ``i``'s current episode."""
        return self.core.worlds[i]

    # ------------------------------------------------------------------ rendering
    def _restart_trails(self, idx: np.ndarray) -> None:
        if self._trails is not None:
            for i in idx.tolist():
                self._trails[i] = [self.core.position[i].copy()]

    def _record_trails(self, reset: Optional[np.ndarray]) -> None:
        """Append this step's positions; rows in ``reset`` start a new trail."""
        if self._trails is None:
            return
        if reset is not None:
            self._restart_trails(np.flatnonzero(reset))
        pos = self.core.position
        for i, trail in enumerate(self._trails):
            if reset is None or not reset[i]:
                trail.append(pos[i].copy())

    def render_frame(self, i: int):
        """Sub-environment ``i``'s state as a :class:`~radar_avoid_gym.render.RenderFrame`."""
        trail = np.asarray(self._trails[i]) if self._trails is not None else self.core.position[i][None].copy()
        return self.core.render_frame(i, trail, title=f"{type(self).__name__}[{i}] ({self.field_source.label})")

    def render(self):
        """A tuple with one RGB frame per sub-environment (``render_mode="rgb_array"``)."""
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode='rgb_array'")
            return None
        from ..render import render_rgb

        return tuple(render_rgb(self.render_frame(i)) for i in range(self.num_envs))


def _remask(info: dict, mask: np.ndarray) -> None:
    """Restrict a (nested) info dict to the sub-envs in ``mask``: every ``_key`` mask becomes
    ``mask`` and the other rows are zeroed, as Gymnasium's ``SyncVectorEnv`` leaves them."""
    off = ~mask
    for k in list(info):
        v = info[k]
        if k.startswith("_"):
            info[k] = mask.copy()
        elif isinstance(v, dict):
            _remask(v, mask)
        elif off.any():
            v[off] = 0


class SubEnv:
    """A read-only view of one sub-environment of a :class:`RadarAvoidVectorEnv`.

    What SB3's ``get_attr`` and ``env_method`` reach through :mod:`radar_avoid_gym.sb3`.
    Attributes not defined here are looked up on the vector env (shared by all sub-envs).
    """

    def __init__(self, vec: RadarAvoidVectorEnv, index: int) -> None:
        self._vec = vec
        self.index = index

    @property
    def world(self):
        return self._vec.core.worlds[self.index]

    @property
    def field(self):
        return self._vec.fields[self.index]

    @property
    def np_random(self) -> Optional[np.random.Generator]:
        return self._vec.rngs[self.index]

    @property
    def start(self) -> np.ndarray:
        return self._vec.core.start[self.index].copy()

    @property
    def goal(self) -> np.ndarray:
        return self._vec.core.goal[self.index].copy()

    @property
    def position(self) -> np.ndarray:
        return self._vec.core.position[self.index].copy()

    @property
    def velocity(self) -> np.ndarray:
        return self._vec.core.velocity[self.index].copy()

    @property
    def elapsed_steps(self) -> int:
        return int(self._vec.elapsed_steps[self.index])

    @property
    def observation_space(self) -> spaces.Space:
        return self._vec.single_observation_space

    @property
    def action_space(self) -> spaces.Space:
        return self._vec.single_action_space

    @property
    def unwrapped(self) -> "SubEnv":
        return self

    def render_frame(self):
        return self._vec.render_frame(self.index)

    def render(self):
        if self._vec.render_mode is None:
            return None
        from ..render import render_rgb

        return render_rgb(self.render_frame())

    def get_wrapper_attr(self, name: str) -> Any:
        return getattr(self, name)

    def __getattr__(self, name: str) -> Any:
        if name.startswith("_"):
            raise AttributeError(name)
        return getattr(self._vec, name)

    def __repr__(self) -> str:
        return f"<SubEnv {self.index} of {self._vec!r}>"


class RadarAvoid2DVectorEnv(RadarAvoidVectorEnv):
    """``RadarAvoid2D-v0`` vectorised: N sub-environments, default field ``forest`` (module docstring)."""

    def __init__(
        self, num_envs: int = 1, field: Any = None, start: Any = None, goal: Any = None, **kwargs: Any
    ) -> None:
        super().__init__(2, num_envs, field, start, goal, **kwargs)


class RadarAvoid3DVectorEnv(RadarAvoidVectorEnv):
    """``RadarAvoid3D-v0`` vectorised: N sub-environments, default field ``mixed`` (module docstring)."""

    def __init__(
        self, num_envs: int = 1, field: Any = None, start: Any = None, goal: Any = None, **kwargs: Any
    ) -> None:
        super().__init__(3, num_envs, field, start, goal, **kwargs)
