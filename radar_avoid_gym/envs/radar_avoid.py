"""The single environments ``RadarAvoid2D-v0`` and ``RadarAvoid3D-v0`` (a batch of one on the core)."""

from __future__ import annotations

import sys
from types import FrameType
from typing import Any, Optional

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from .core import RadarAvoidCore
from .setup import check_action, prepare_env

_ONE = np.zeros(1, dtype=np.int64)


def make_time_limit() -> Optional[int]:
    """The step limit of the ``TimeLimit`` that a ``gymnasium.make`` call in progress wraps its
    env in, or None (no such call, or it adds no ``TimeLimit``).

    ``gymnasium.make`` keeps ``max_episode_steps`` to itself: the env is built without it and its
    ``spec`` says None, the ``TimeLimit`` comes after. So the env reads it from the innermost
    ``make`` call on the stack, as ``make`` resolves it: its ``max_episode_steps`` argument, else
    the ``EnvSpec``'s (``gymnasium.make(env.spec)``); ``-1`` (no ``TimeLimit``) reads as None.

    :raises ValueError: a limit that is not an integer >= 1 (``True``, ``0``, ``3000.0``, ...).
    """
    make_code = gym.envs.registration.make.__code__
    frame: Optional[FrameType] = sys._getframe(1)
    try:
        while frame is not None and frame.f_code is not make_code:
            frame = frame.f_back
        if frame is None:
            return None
        local = frame.f_locals
    finally:
        del frame
    limit = local.get("max_episode_steps")
    if limit is None:
        limit = getattr(local.get("env_spec"), "max_episode_steps", None)
    if limit is None or (type(limit) is int and limit == -1):
        return None
    if isinstance(limit, (bool, np.bool_)) or not isinstance(limit, (int, np.integer)) or limit < 1:
        raise ValueError(f"max_episode_steps must be None, -1 (no TimeLimit) or an integer >= 1, got {limit!r}")
    return int(limit)


def check_seed(seed: Any) -> Optional[int]:
    """``seed`` as an int for ``reset``: None or an integer >= 0 (a bool is refused, not read as 0/1).

    :raises ValueError: any other value.
    """
    if seed is None:
        return None
    if isinstance(seed, (bool, np.bool_)) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed must be None or an integer >= 0, got {seed!r}")
    return int(seed)


class RadarAvoidEnv(gym.Env):
    """Shared implementation of the 2D and 3D environments; see their docstrings."""

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 20}

    def __init__(
        self,
        dim: int,
        field: Any = None,
        start: Any = None,
        goal: Any = None,
        render_mode: Optional[str] = None,
        scenario: Optional[str] = None,
        **kwargs: Any,
    ) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']} or None, got {render_mode!r}")
        self.config, self.field_source = prepare_env(dim, scenario, field, start, goal, kwargs, ("render_mode",))
        cfg = self.config
        #: steps before this env truncates itself: the ``max_episode_steps`` of the
        #: ``gymnasium.make`` call building it, else round(max_flight_time / dt) (None: no limit)
        limit = make_time_limit()
        self.max_episode_steps = limit if limit is not None else cfg.task.max_steps(cfg.vehicle.dt)
        self._elapsed = 0
        self._done = True  # no episode yet: step() needs a reset first
        self._action_shape = (dim,)
        self.render_mode = render_mode
        self.dim = dim
        self.core = RadarAvoidCore(dim, 1, cfg.vehicle, cfg.radar, cfg.task, cfg.reward)
        self.layout = self.core.layout
        low, high = self.layout.bounds()
        self.observation_space = spaces.Box(low, high, dtype=np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(dim,), dtype=np.float32)
        self.metadata = dict(self.metadata, render_fps=max(1, int(round(1.0 / cfg.vehicle.dt))))
        from ..render.human import display_problem, warn_no_window

        #: why a "human" window cannot open in this process (None: it can)
        self._no_window = display_problem()
        if self._no_window is not None and render_mode != "human":
            # declare only the modes that render here (gymnasium's check_env builds each declared one)
            self.metadata["render_modes"] = ["rgb_array"]
        if render_mode == "human" and self._no_window is not None:
            warn_no_window(self._no_window)
        self.field = None
        self._trail: list[np.ndarray] = []
        self._figure_window: Optional[tuple[Any, Any]] = None

    def __getstate__(self) -> dict:
        """The state for ``pickle`` / ``copy.deepcopy``, without the ``"human"`` render window."""
        state = self.__dict__.copy()
        state["_figure_window"] = None
        return state

    # ------------------------------------------------------------------ public helpers
    @property
    def world(self):
        """The current episode's :class:`~radar_avoid_gym.geometry.world.World` (``world.clearance`` is public)."""
        return self.core.world

    @property
    def start(self) -> np.ndarray:
        return self.core.start[0].copy()

    @property
    def goal(self) -> np.ndarray:
        return self.core.goal[0].copy()

    # ------------------------------------------------------------------ gym API
    def reset(self, *, seed: Optional[int] = None, options: Optional[dict] = None):
        super().reset(seed=check_seed(seed))
        if options is not None and not isinstance(options, dict):
            raise ValueError(f"reset options must be None or a dict, got {options!r}")
        if options:
            raise ValueError(f"reset options are not supported, got {sorted(options)}")
        self.core.rngs[0] = self.np_random
        world, start, goal, self.field, moving = self.field_source.make(self.np_random)
        self.core.set_field(0, world, start, goal)
        self.core.set_moving(0, moving, self.np_random)
        self.core.reset_vehicles(_ONE)
        self._trail = [self.core.position[0].copy()]
        self._elapsed = 0
        self._done = False
        return self.core.obs[0].copy(), self.core.row_info(0, events=False)[2]

    def step(self, action):
        if self._done:
            raise RuntimeError(
                "step() called without an episode in progress (before reset(), or after the episode "
                "terminated or was truncated): call reset()"
            )
        core = self.core
        core.advance(check_action(action, self._action_shape))
        reward, terminated, info = core.row_info(0)
        self._trail.append(info["position"])  # render_frame draws the trail (the info's own fresh array)
        self._elapsed += 1
        truncated = (not terminated) and self.max_episode_steps is not None and self._elapsed >= self.max_episode_steps
        self._done = terminated or truncated
        if self.render_mode == "human":
            self.render()
        return core.obs[0].copy(), reward, terminated, truncated, info

    def _info(self, out) -> dict:
        return self.core.row_info(0, events=out is not None)[2]

    # ------------------------------------------------------------------ rendering
    def render_frame(self):
        """The current state as a :class:`~radar_avoid_gym.render.RenderFrame`."""
        return self.core.render_frame(
            0, np.asarray(self._trail), title=f"{type(self).__name__} ({self.field_source.label})"
        )

    def render(self):
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode='rgb_array' or 'human'")
            return None
        if self.render_mode == "human" and self._no_window is not None:
            return None  # no window can open (warned at construction): draw nothing
        from ..render import render_rgb

        rgb = render_rgb(self.render_frame())
        if self.render_mode == "rgb_array":
            return rgb
        self._show(rgb)
        return None

    def _show(self, rgb: np.ndarray) -> None:
        import matplotlib.pyplot as plt

        if self._figure_window is None:
            plt.ion()
            fig, ax = plt.subplots()
            ax.axis("off")
            self._figure_window = (fig, ax.imshow(rgb))
        else:
            self._figure_window[1].set_data(rgb)
        self._figure_window[0].canvas.draw_idle()
        plt.pause(1.0 / self.metadata["render_fps"])

    def close(self) -> None:
        if self._figure_window is not None:
            import matplotlib.pyplot as plt

            plt.close(self._figure_window[0])
            self._figure_window = None


_DOC_ARGS = """
    ## Arguments

    | argument | default | meaning |
    |---|---|---|
    | `scenario` | None | a named preset (`radar_avoid_gym.scenarios`); its settings are overridden by the explicit arguments (an explicit `field` other than the preset's drops the preset's options for its field) |
    | `field` | see above | generator name (`empty`, `forest`, `wall`, `urban`, `crossing`, `patrol`{extra}), a `World`, {pymunk}or a `radar_avoid_gym.moving.MovingField` (one of those plus moving obstacles) |
    | generator options | | e.g. `density=0.02`, `tree_radius=0.3`; every generator also takes `moving=K` random walkers (`moving_speed`, `moving_radius`, `moving_turn_rate`); see `radar_avoid_gym.fields` |
    | `start`, `goal` | drawn by the generator | endpoints (m), real numbers (no bools) within +-`radar_avoid_gym.geometry.packed.MAX_EXTENT`; the field covers the region between them |
    | `dt` | 0.05 | control period, s, in [1e-4, 0.2] |
    | `radar_range` | 15 | m, in (0, 200] |
    | `radar_fov_deg` | 40 | full angle, deg, in (0, 180) |
    | `radar_bins` | 1 | angular bins across the FOV, in [1, 64] |
    | `radar_min_speed` | 0.05 | m/s; below it the radar axis keeps its last direction |
    | `radar_range_noise`, `radar_miss_prob`, `radar_false_alarm_prob` | 0 | noise model (off) |
    | `vehicle_radius` | 0 | m, in [0, 5] (0: the paper's point mass) |
    | `v_max`, `a_max` | 3, 3 | m/s, m/s^2 (norm limits) |
    | `tau_v`, `tau_x` | 0.5, 0.25 | s, velocity and position loop time constants |
    | `r_avoid` | 1 | m, preferred minimum clearance (cost below it) |
    | `goal_radius` | 1 | m; a start within it of the goal is refused |
    | `max_flight_time` | 100 | s of flight before truncation (inf: none) |
    | `reward_progress`, `reward_goal`, `reward_collision`, `reward_time`, `reward_proximity` | 1, 100, -100, -0.01, -0.1 | reward weights |
    | `render_mode` | None | `"rgb_array"` or `"human"` (where no window can open: one warning, nothing drawn) |

    An unknown or out-of-range argument raises `ValueError` naming it.
"""

_DOC_COMMON = """
    ## Action Space

    `Box(-1, 1, ({d},), float32)`: the velocity command divided by `v_max`, world frame.
    The command is norm-saturated: `v_cmd = v_max * a / max(1, |a|)` (a corner of the box
    commands `v_max` along the diagonal). It then passes through the paper's acceleration
    loop `a_cmd = sat((v_cmd - v) / tau_v, a_max)`. An action with a NaN or infinite
    component is replaced by the zero command (brake toward hover) and the step's info
    says `action_invalid=True`; out-of-range finite actions are saturated as above: a huge
    one, up to entries of DBL_MAX (`[1.797e308] * {d}`, whose squares overflow), is divided by
    its largest entry before its norm is taken, so it commands `v_max` along its direction.
    An action that is not a real array of shape `({d},)` (bool, complex, strings, `(1, {d})`,
    `({d}, 1)`, another size) raises `TypeError`/`ValueError` naming it, and so does `step()`
    after the episode ended without a `reset()`.

    ## Observation Space

    `Box(low, high, ({n},), float32)`, laid out by `radar_avoid_gym.observation.ObservationLayout`
    (read fields by name with `env.unwrapped.layout.slices` / `.decode(obs)`):

    | slice | field | meaning | range |
    |---|---|---|---|
    | 0 : bins | `ranges` | radar range per bin / `radar_range`; 1 means nothing in the bin | [0, 1] |
    | next {d} | `radar_axis` | unit vector of the radar axis (along the velocity) | [-1, 1] |
    | next {d} | `velocity` | velocity / `v_max` | [-1, 1] |
    | next {d} | `goal_direction` | unit vector toward the goal | [-1, 1] |
    | next 1 | `goal_distance` | min(distance to goal, 100 m) / 100 m | [0, 1] |{alt}

    With the default single bin the observation has {n} entries.

    ## Rewards

    Per step: `reward_progress * (d_prev - d)` (metres gained toward the goal) `+ reward_time`
    `+ reward_proximity * clip((r_avoid - clearance) / r_avoid, 0, 1)`, plus `reward_goal` once on
    reaching the goal and `reward_collision` once on collision. The terms are in
    `info["reward_terms"]`. `info["cost"]` is 1.0 while the clearance is below `r_avoid`
    (a safety signal for constrained RL) and is not part of the reward.

    ## Starting State

    At rest at the start, radar axis pointing at the goal. The field is drawn by its generator
    from the env's seeded `np_random` at every reset (a fixed `World` stays fixed). The env
    pickles and deep-copies at any point (`pickle`, `copy.deepcopy`): the copy steps exactly like
    its original, from its own state and generator.

    ## Episode End

    ### Termination
    1. Collision: the swept vehicle disc/sphere touches an obstacle{ground} (continuous test,
       no tunnelling); the vehicle stops at the first contact point.
    2. Success: distance to the goal <= `goal_radius`.

    ### Truncation
    After `max_flight_time` seconds of flight (default 100 s), i.e. `round(max_flight_time / dt)`
    steps (2000 at the default `dt`): the env truncates itself, so the limit follows `dt`
    (`max_flight_time=math.inf`: no limit). `gymnasium.make(id, max_episode_steps=N)` makes N
    steps the limit instead: the env adopts N (`env.unwrapped.max_episode_steps`) and the
    `TimeLimit` that `make` adds ends the episode at the same step; this is what
    `gymnasium.make_vec(id, N, max_episode_steps=...)` does too.

    ## Info

    Every step: `position`, `velocity` (m, m/s), `radar` (ranges per bin, m), `radar_axis`,
    `clearance` (m from the vehicle surface to the nearest obstacle, capped at `radar_range`),
    `collision`, `cost`, `goal_distance`, `is_success` (True on the step that reaches the goal),
    `action_invalid`, `reward_terms`. `env.unwrapped.world.clearance(points)` answers any point.
"""


class RadarAvoid2DEnv(RadarAvoidEnv):
    __doc__ = (
        """
    ## Description

    A hover-capable UAV, modelled as a 2D point-mass double integrator with |v| <= v_max and
    |a| <= a_max, flies from a start to a goal through an unmapped obstacle field. It senses
    only through a crude radar: 15 m range, a 40 deg sector pointing along its velocity, one
    angular bin that reports the range to the nearest obstacle point in the sector. This is the
    2D setting of "Reactive Inflight Obstacle Avoidance via Radar Feedback" (Section III); the
    default field is the paper's forest of random trees, from (0, 35) to (100, 100).
"""
        + _DOC_COMMON.format(d=2, n=8, alt="", ground="")
        + _DOC_ARGS.format(extra="", pymunk="a `pymunk.Space` of static Circle/Segment/Poly shapes, ")
        + """
    ## Vectorized environment

    `gymnasium.make_vec("RadarAvoid2D-v0", num_envs=N, vectorization_mode="vector_entry_point")`
    runs N vehicles in one batched core (see `radar_avoid_gym.envs.vector`).

    ## Version History

    * v0: initial release.
"""
    )

    def __init__(
        self, field: Any = None, start: Any = None, goal: Any = None, render_mode: Optional[str] = None, **kwargs: Any
    ) -> None:
        super().__init__(2, field, start=start, goal=goal, render_mode=render_mode, **kwargs)


class RadarAvoid3DEnv(RadarAvoidEnv):
    __doc__ = (
        """
    ## Description

    The 3D setting of the paper (Section IV): a point-mass double integrator in x, y, z (z up,
    the ground z = 0 is solid) with a radar cone of 40 deg full angle and 15 m range along the
    velocity. The default field `mixed` holds trees, buildings, floating spheres and wires at
    several heights; the paper's 3D example starts at (0, 35, 20).
"""
        + _DOC_COMMON.format(
            d=3,
            n=12,
            alt="\n    | next 1 | `altitude` | min(z, 100 m) / 100 m | [0, 1] |",
            ground=" or the ground",
        )
        + _DOC_ARGS.format(extra=", `village`, `mixed`", pymunk="")
        + """
    ## Vectorized environment

    `gymnasium.make_vec("RadarAvoid3D-v0", num_envs=N, vectorization_mode="vector_entry_point")`.

    ## Version History

    * v0: initial release.
"""
    )

    def __init__(
        self, field: Any = None, start: Any = None, goal: Any = None, render_mode: Optional[str] = None, **kwargs: Any
    ) -> None:
        super().__init__(3, field, start=start, goal=goal, render_mode=render_mode, **kwargs)
