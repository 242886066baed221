"""Argument handling shared by the single and the vector environments.

Turns the flat keyword arguments of ``gymnasium.make`` into validated configs
and a :class:`FieldSource` that makes a (world, start, goal) for a generator.
"""

from __future__ import annotations

import inspect
import math
from dataclasses import dataclass
from dataclasses import fields as dataclass_fields
from typing import Any, Mapping, Optional

import numpy as np

from ..config import RadarConfig, RadarNoise, RewardConfig, TaskConfig, VehicleConfig
from ..fields import FIELD_DIMS, GENERATORS, generate_field
from ..geometry.packed import MAX_EXTENT
from ..geometry.world import World
from ..moving import MovingField, MovingSet, world_region


@dataclass(frozen=True)
class EnvConfig:
    """Everything an environment needs besides its field."""

    dim: int
    vehicle: VehicleConfig
    radar: RadarConfig
    task: TaskConfig
    reward: RewardConfig


#: env keyword argument -> (config section, field of that frozen dataclass). The defaults and the
#: validation live once, in the dataclasses; :func:`build_config` and the docs derive from this table.
ARGUMENT_FIELDS: dict[str, tuple[str, str]] = {
    "dt": ("vehicle", "dt"),
    "radar_range": ("radar", "range"),
    "radar_fov_deg": ("radar", "fov_deg"),
    "radar_bins": ("radar", "bins"),
    "radar_min_speed": ("radar", "min_speed"),
    "radar_range_noise": ("noise", "range_std"),
    "radar_miss_prob": ("noise", "miss_prob"),
    "radar_false_alarm_prob": ("noise", "false_alarm_prob"),
    "vehicle_radius": ("vehicle", "radius"),
    "v_max": ("vehicle", "v_max"),
    "a_max": ("vehicle", "a_max"),
    "tau_v": ("vehicle", "tau_v"),
    "tau_x": ("vehicle", "tau_x"),
    "r_avoid": ("task", "r_avoid"),
    "goal_radius": ("task", "goal_radius"),
    "max_flight_time": ("task", "max_flight_time"),
    "reward_progress": ("reward", "progress"),
    "reward_goal": ("reward", "goal"),
    "reward_collision": ("reward", "collision"),
    "reward_time": ("reward", "time"),
    "reward_proximity": ("reward", "proximity"),
}

_SECTIONS = {
    "vehicle": VehicleConfig,
    "radar": RadarConfig,
    "noise": RadarNoise,
    "task": TaskConfig,
    "reward": RewardConfig,
}


def argument_defaults() -> dict[str, Any]:
    """Default value of every configuration keyword argument, read from the config dataclasses."""
    out = {}
    for name, (section, fld) in ARGUMENT_FIELDS.items():
        f = {x.name: x for x in dataclass_fields(_SECTIONS[section])}[fld]
        out[name] = f.default
    return out


def build_config(dim: int, **kwargs: Any) -> EnvConfig:
    """Validated configuration from the env's keyword arguments (defaults: the paper's values).

    The accepted names are :data:`ARGUMENT_FIELDS`; an unknown one raises ``ValueError``.
    """
    unknown = sorted(set(kwargs) - set(ARGUMENT_FIELDS))
    if unknown:
        raise ValueError(f"unknown configuration argument(s) {unknown}; allowed: {', '.join(ARGUMENT_FIELDS)}")
    parts: dict[str, dict[str, Any]] = {k: {} for k in _SECTIONS}
    for name, value in kwargs.items():
        section, fld = ARGUMENT_FIELDS[name]
        parts[section][fld] = value
    noise = RadarNoise(**parts["noise"])
    return EnvConfig(
        dim=dim,
        vehicle=VehicleConfig(**parts["vehicle"]),
        radar=RadarConfig(noise=noise, **parts["radar"]),
        task=TaskConfig(**parts["task"]),
        reward=RewardConfig(**parts["reward"]),
    )


build_config.__signature__ = inspect.Signature(  # type: ignore[attr-defined]
    [inspect.Parameter("dim", inspect.Parameter.POSITIONAL_OR_KEYWORD, annotation=int)]
    + [inspect.Parameter(n, inspect.Parameter.KEYWORD_ONLY, default=v) for n, v in argument_defaults().items()]
)

#: Names of the configuration keyword arguments every environment accepts.
CONFIG_ARGUMENTS = tuple(ARGUMENT_FIELDS)


def resolve_scenario(dim: int, scenario: Any, given: Mapping[str, Any]) -> dict[str, Any]:
    """The env keyword arguments: the preset ``scenario`` (if any) overridden by the ``given`` ones.

    A given ``field`` other than the preset's drops the preset's generator options (they belong to
    the preset's field); its configuration and endpoints stay. Presets come from
    ``radar_avoid_gym.scenarios.scenario_kwargs(name, dim)`` (imported lazily); an unknown name
    raises ``ValueError`` there, listing the known ones.
    """
    if scenario is None:
        return dict(given)
    if not isinstance(scenario, str):
        raise ValueError(f"scenario must be a preset name (str) or None, got {scenario!r}")
    from radar_avoid_gym.scenarios import scenario_kwargs

    preset = dict(scenario_kwargs(scenario, dim))
    if "field" in given and not _same_field(given["field"], preset.get("field")):
        # the preset's generator options belong to the preset's field, not to the one chosen instead
        preset = {k: v for k, v in preset.items() if k in ARGUMENT_FIELDS or k in ("start", "goal")}
    preset.update(given)
    return preset


def _same_field(a: Any, b: Any) -> bool:
    """Whether two ``field`` arguments name the same field (equal generator names, or the same object)."""
    if isinstance(a, str) and isinstance(b, str):
        return a == b
    return a is b


def _point(value: Any, dim: int, name: str) -> Optional[np.ndarray]:
    """``value`` as ``dim`` float coordinates (m), or None when not given.

    :raises ValueError: not ``dim`` real numbers (a bool among them included: numpy would read
        ``[True, False, 10.0]`` as floats), a NaN or inf, or a coordinate beyond the geometry's
        extent cap :data:`~radar_avoid_gym.geometry.packed.MAX_EXTENT`.
    """
    if value is None:
        return None
    interval = f"[{-MAX_EXTENT:g}, {MAX_EXTENT:g}]"
    msg = f"{name} must be {dim} finite real coordinates (m), each in {interval}, got {value!r}"
    try:
        raw = np.asarray(value)
    except Exception:  # ragged sequences and the like
        raise ValueError(msg) from None
    if raw.dtype.kind not in "iuf" or raw.shape != (dim,):
        raise ValueError(msg)
    if not isinstance(value, np.ndarray) and any(isinstance(v, (bool, np.bool_)) for v in value):
        raise ValueError(msg)
    arr = raw.astype(float)
    if not np.all(np.isfinite(arr)):
        raise ValueError(msg)
    if not np.all(np.abs(arr) <= MAX_EXTENT):
        raise ValueError(f"{name} coordinates must lie in {interval} m (the geometry's extent cap), got {value!r}")
    return arr


class FieldSource:
    """Where an environment's fields come from: a named generator or a fixed world.

    :param dim: 2 or 3.
    :param field: a generator name (see :mod:`radar_avoid_gym.fields`), a :class:`World`,
        (2D) a ``pymunk.Space`` of static shapes, or a :class:`~radar_avoid_gym.moving.MovingField`
        (one of those plus moving obstacles).
    :param start, goal: optional endpoints (m); required with a fixed world.
    :param options: generator options; an unknown option raises ``ValueError``.
    :param vehicle_radius: m; endpoints must be clear of the vehicle hull (a given start or goal
        inside or touching an obstacle raises ``ValueError``).
    :param goal_radius: m; a start within it of the goal raises ``ValueError``.
    """

    def __init__(
        self,
        dim: int,
        field: Any,
        start: Any,
        goal: Any,
        options: Mapping[str, Any],
        vehicle_radius: float = 0.0,
        goal_radius: float = 0.0,
    ) -> None:
        self.dim = dim
        self.start = _point(start, dim, "start")
        self.goal = _point(goal, dim, "goal")
        self.options = dict(options)
        self.vehicle_radius = float(vehicle_radius)
        self.goal_radius = float(goal_radius)
        if self.start is not None and self.goal is not None:
            self._check_apart(self.start, self.goal)
        self.name: Optional[str] = None
        self.fixed_world: Optional[World] = None
        self.fixed_moving: Optional[MovingSet] = None
        self.moving_field: Optional[MovingField] = None
        if isinstance(field, MovingField):
            self.moving_field = field
            field = field.base
            if isinstance(field, MovingField):
                raise ValueError(
                    "MovingField.base must be a generator name, a World or a pymunk.Space, not a MovingField"
                )
        if isinstance(field, str):
            if field not in GENERATORS or dim not in FIELD_DIMS[field]:
                allowed = sorted(n for n, dims in FIELD_DIMS.items() if dim in dims)
                raise ValueError(f"field {field!r} is not a {dim}D generator; allowed: {', '.join(allowed)}")
            self.name = field
            # a dry run validates every option (and the endpoints, the default ones included) now,
            # not at the first reset; it draws from its own generator, never from the environment's
            dry = generate_field(
                field,
                dim,
                np.random.default_rng(0),
                start=self.start,
                goal=self.goal,
                vehicle_radius=self.vehicle_radius,
                **self.options,
            )
            self._check_apart(np.array(dry.start), np.array(dry.goal))
            if self.moving_field is not None:
                self._user_moving(dry.world(), np.array(dry.start), np.array(dry.goal), dry.bounds)
        else:
            world = _as_world(field, dim)
            if self.options:
                raise ValueError(
                    f"generator options {sorted(self.options)} are unknown arguments: a fixed world takes none"
                )
            if self.start is None or self.goal is None:
                raise ValueError("start and goal are required when field is a World or pymunk.Space")
            clear = world.clearance(np.stack([self.start, self.goal]))
            for name, c in zip(("start", "goal"), clear):
                if not c > self.vehicle_radius:
                    raise ValueError(
                        f"{name} lies inside or touching an obstacle of the world: clearance {c:.3g} m <= "
                        f"vehicle_radius {self.vehicle_radius:g} m"
                    )
            self.fixed_world = world
            if self.moving_field is not None:
                self.fixed_moving = self._user_moving(world, self.start, self.goal, None)

    def with_options(self, **options: Any) -> "FieldSource":
        """This generator with ``options`` merged into its options (start, goal, radii and moving
        obstacles kept); the options are validated as at construction.

        :raises ValueError: a fixed world (it takes no generator options), or an unknown or
            out-of-range option.
        """
        if self.name is None:
            raise ValueError("a fixed world takes no generator options")
        field = self.moving_field if self.moving_field is not None else self.name  # (its moving obstacles stay)
        return FieldSource(
            self.dim,
            field,
            self.start,
            self.goal,
            dict(self.options, **options),
            vehicle_radius=self.vehicle_radius,
            goal_radius=self.goal_radius,
        )

    def _user_moving(self, world: World, start: np.ndarray, goal: np.ndarray, region: Any) -> MovingSet:
        """The MovingField's set for this field; a start or goal inside or touching one of its
        shapes at their start poses raises ValueError."""
        if region is None:
            region = world_region(world, [start, goal])
        moving = self.moving_field.moving_set(self.dim, region)  # type: ignore[union-attr]
        if len(moving):
            probe = World(self.dim, moving.shapes, ground=False)
            for name, c in zip(("start", "goal"), probe.clearance(np.stack([start, goal]))):
                if not c > self.vehicle_radius:
                    raise ValueError(
                        f"{name} lies inside or touching a moving obstacle at its start pose: clearance "
                        f"{c:.3g} m <= vehicle_radius {self.vehicle_radius:g} m"
                    )
        return moving

    def _check_apart(self, start: np.ndarray, goal: np.ndarray) -> None:
        v = goal - start
        d = math.sqrt(float(v @ v))
        if not d > self.goal_radius:
            raise ValueError(
                f"start {start.tolist()} and goal {goal.tolist()} are {d:g} m apart, within goal_radius "
                f"{self.goal_radius:g} m: the episode would end before it starts"
            )

    @property
    def label(self) -> str:
        return self.name if self.name is not None else "custom"

    def make(self, rng: np.random.Generator) -> tuple[World, np.ndarray, np.ndarray, Any, Optional[MovingSet]]:
        """(world, start, goal, field or None, moving set or None) for a new episode, drawing only
        from ``rng``."""
        if self.fixed_world is not None:
            assert self.start is not None and self.goal is not None  # (checked by __init__)
            return self.fixed_world, self.start, self.goal, None, self.fixed_moving
        assert self.name is not None
        f = generate_field(
            self.name,
            self.dim,
            rng,
            start=self.start,
            goal=self.goal,
            vehicle_radius=self.vehicle_radius,
            **self.options,
        )
        start, goal = np.array(f.start), np.array(f.goal)
        self._check_apart(start, goal)
        if self.moving_field is not None:
            own = self._user_moving(f.world(), start, goal, f.bounds)
            merged = (
                own
                if f.moving is None
                else MovingSet(
                    f.moving.obstacles + own.obstacles,
                    np.stack(
                        [np.minimum(f.moving.bounds[0], own.bounds[0]), np.maximum(f.moving.bounds[1], own.bounds[1])]
                    ),
                )
            )
            f = f.with_moving(merged)
        return f.world(), start, goal, f, f.moving


def _as_world(field: Any, dim: int) -> World:
    if isinstance(field, World):
        if field.dim != dim or field.n_worlds != 1:
            raise ValueError(f"field must be a single {dim}D World, got a {field.dim}D one")
        return field
    try:
        import pymunk
    except ImportError:  # pragma: no cover - pymunk is a dependency
        pymunk = None  # type: ignore[assignment]
    if pymunk is not None and isinstance(field, pymunk.Space):
        if dim != 2:
            raise ValueError("a pymunk.Space can only serve as a 2D world")
        return World.from_pymunk(field)
    allowed = sorted(n for n, dims in FIELD_DIMS.items() if dim in dims)
    raise ValueError(f"field must be a generator name ({', '.join(allowed)}), a World or a pymunk.Space; got {field!r}")


DEFAULT_FIELDS = {2: "forest", 3: "mixed"}


def prepare_env(
    dim: int,
    scenario: Any,
    field: Any,
    start: Any,
    goal: Any,
    kwargs: Mapping[str, Any],
    own: tuple[str, ...],
) -> tuple[EnvConfig, "FieldSource"]:
    """The shared init of the single and the vector env: preset, config, field source.

    ``field``/``start``/``goal`` None mean "not given" (the preset's or the default).
    ``own`` names the env's other arguments, for the error message.
    """
    given = dict(kwargs)
    for name, value in (("field", field), ("start", start), ("goal", goal)):
        if value is not None:
            given[name] = value
    merged = resolve_scenario(dim, scenario, given)
    field = merged.pop("field", None)
    if field is None:
        field = DEFAULT_FIELDS[dim]
    start, goal = merged.pop("start", None), merged.pop("goal", None)
    config_kwargs = {k: merged.pop(k) for k in list(merged) if k in ARGUMENT_FIELDS}
    config = build_config(dim, **config_kwargs)
    try:
        source = FieldSource(
            dim, field, start, goal, merged, vehicle_radius=config.vehicle.radius, goal_radius=config.task.goal_radius
        )
    except ValueError as err:
        names = ", ".join(("scenario", "field", "start", "goal") + own + CONFIG_ARGUMENTS)
        raise ValueError(f"{err} (environment arguments: {names})") from err
    return config, source


def check_action(action: Any, shape: tuple[int, ...], name: str = "action") -> np.ndarray:
    """``action`` as a float array of ``shape``, following Gymnasium's passive-checker expectations.

    Real numbers only (ints and floats; bool, complex, strings and objects are refused) and the
    exact shape (no silent reshape of (1, d) or (d, 1)). Non-finite values are passed on: the core
    replaces such rows by the zero command and flags ``action_invalid``.

    :raises TypeError: wrong type or dtype. :raises ValueError: wrong shape.
    """
    try:
        arr = np.asarray(action)
    except Exception:
        raise TypeError(f"{name} must be a real array of shape {shape}, got {action!r}") from None
    if arr.dtype.kind not in "iuf":
        raise TypeError(
            f"{name} must be a real (int or float) array of shape {shape}, got dtype {arr.dtype}: {action!r}"
        )
    if arr.shape != shape:
        raise ValueError(f"{name} must have shape {shape}, got {arr.shape}: {action!r}")
    return arr.astype(np.float64, copy=False)
