"""Argument handling shared by the single and the vector environments.

Turns the flat keyword arguments of ``gymnasium.make`` into validated configs
and a :class:`FieldSource` that makes a (world, start, goal) for a generator.
"""

from __future__ import annotations

import inspect
from dataclasses import dataclass
from typing import Any, Mapping, Optional

import numpy as np

from ..config import RadarConfig, RadarNoise, RewardConfig, TaskConfig, VehicleConfig
from ..fields import FIELD_DIMS, GENERATORS, generate_field
from ..geometry.world import World


@dataclass(frozen=True)
class EnvConfig:
    """Everything an environment needs besides its field."""

    dim: int
    vehicle: VehicleConfig
    radar: RadarConfig
    task: TaskConfig
    reward: RewardConfig


def build_config(
    dim: int,
    *,
    dt: float = 0.05,
    radar_range: float = 15.0,
    radar_fov_deg: float = 40.0,
    radar_bins: int = 1,
    radar_min_speed: float = 0.05,
    radar_range_noise: float = 0.0,
    radar_miss_prob: float = 0.0,
    radar_false_alarm_prob: float = 0.0,
    vehicle_radius: float = 0.0,
    v_max: float = 3.0,
    a_max: float = 3.0,
    tau_v: float = 0.5,
    tau_x: float = 0.25,
    r_avoid: float = 1.0,
    goal_radius: float = 1.0,
    reward_progress: float = 1.0,
    reward_goal: float = 100.0,
    reward_collision: float = -100.0,
    reward_time: float = -0.01,
    reward_proximity: float = -0.1,
) -> EnvConfig:
    """Validated configuration from the env's keyword arguments (defaults: the paper's values)."""
    return EnvConfig(
        dim=dim,
        vehicle=VehicleConfig(v_max=v_max, a_max=a_max, tau_v=tau_v, tau_x=tau_x, radius=vehicle_radius, dt=dt),
        radar=RadarConfig(
            range=radar_range,
            fov_deg=radar_fov_deg,
            bins=radar_bins,
            min_speed=radar_min_speed,
            noise=RadarNoise(radar_range_noise, radar_miss_prob, radar_false_alarm_prob),
        ),
        task=TaskConfig(r_avoid=r_avoid, goal_radius=goal_radius),
        reward=RewardConfig(
            progress=reward_progress,
            goal=reward_goal,
            collision=reward_collision,
            time=reward_time,
            proximity=reward_proximity,
        ),
    )


#: Names of the configuration keyword arguments every environment accepts.
CONFIG_ARGUMENTS = tuple(p for p in inspect.signature(build_config).parameters if p != "dim")


def _point(value: Any, dim: int, name: str) -> Optional[np.ndarray]:
    if value is None:
        return None
    arr = np.asarray(value, dtype=float)
    if arr.shape != (dim,) or not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be {dim} finite coordinates (m), got {value!r}")
    return arr


class FieldSource:
    """Where an environment's fields come from: a named generator or a fixed world.

    :param dim: 2 or 3.
    :param field: a generator name (see :mod:`radar_avoid_gym.fields`), a :class:`World`,
        or (2D) a ``pymunk.Space`` of static shapes.
    :param start, goal: optional endpoints (m); required with a fixed world.
    :param options: generator options; an unknown option raises ``ValueError``.
    """

    def __init__(self, dim: int, field: Any, start: Any, goal: Any, options: Mapping[str, Any]) -> None:
        self.dim = dim
        self.start = _point(start, dim, "start")
        self.goal = _point(goal, dim, "goal")
        self.options = dict(options)
        self.name: Optional[str] = None
        self.fixed_world: Optional[World] = None
        if isinstance(field, str):
            if field not in GENERATORS or dim not in FIELD_DIMS[field]:
                allowed = sorted(n for n, dims in FIELD_DIMS.items() if dim in dims)
                raise ValueError(f"field {field!r} is not a {dim}D generator; allowed: {', '.join(allowed)}")
            self.name = field
            # a dry run validates every option (and the endpoints) now, not at the first reset;
            # it draws from its own generator, never from the environment's
            generate_field(field, dim, np.random.default_rng(0), start=self.start, goal=self.goal, **self.options)
        else:
            world = _as_world(field, dim)
            if self.options:
                raise ValueError(
                    f"generator options {sorted(self.options)} are unknown arguments: a fixed world takes none"
                )
            if self.start is None or self.goal is None:
                raise ValueError("start and goal are required when field is a World or pymunk.Space")
            clear = world.clearance(np.stack([self.start, self.goal]))
            if np.any(clear <= 0.0):
                raise ValueError(f"start and goal must lie outside obstacles; their clearances are {clear.tolist()} m")
            self.fixed_world = world

    @property
    def label(self) -> str:
        return self.name if self.name is not None else "custom"

    def make(self, rng: np.random.Generator) -> tuple[World, np.ndarray, np.ndarray, Any]:
        """(world, start, goal, field or None) for a new episode, drawing only from ``rng``."""
        if self.fixed_world is not None:
            return self.fixed_world, self.start, self.goal, None
        f = generate_field(self.name, self.dim, rng, start=self.start, goal=self.goal, **self.options)
        return f.world(), np.array(f.start), np.array(f.goal), f


def _as_world(field: Any, dim: int) -> World:
    if isinstance(field, World):
        if field.dim != dim or field.n_worlds != 1:
            raise ValueError(f"field must be a single {dim}D World, got a {field.dim}D one")
        return field
    try:
        import pymunk
    except ImportError:  # pragma: no cover - pymunk is a dependency
        pymunk = None
    if pymunk is not None and isinstance(field, pymunk.Space):
        if dim != 2:
            raise ValueError("a pymunk.Space can only serve as a 2D world")
        return World.from_pymunk(field)
    allowed = sorted(n for n, dims in FIELD_DIMS.items() if dim in dims)
    raise ValueError(f"field must be a generator name ({', '.join(allowed)}), a World or a pymunk.Space; got {field!r}")
