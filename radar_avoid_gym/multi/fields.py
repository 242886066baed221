"""F fields of N vehicles each on one batched core: vehicle ``f * N + k`` is vehicle ``k`` of field ``f``.

The vehicles of a field share its World and its moving obstacles (core group ``f``); each is a
circle (2D) or sphere (3D) of ``vehicle_radius`` to the others: it shows on their radars, counts
in their clearance, and a contact between two vehicles ends both (the swept test in relative
motion is symmetric, bit for bit). A vehicle that finishes (goal, collision or its time limit)
leaves its field: it no longer steps and its body is no longer an obstacle.
"""

from __future__ import annotations

from typing import Any, Mapping, Optional

import numpy as np

from ..envs.core import RadarAvoidCore
from ..envs.setup import EnvConfig, prepare_env
from ..geometry.packed import MAX_EXTENT
from . import layouts as L

#: Most vehicles in one field.
MAX_VEHICLES = 256
#: Most vehicles in all fields of one batch.
MAX_TOTAL_VEHICLES = 4096
#: The vehicle radius of the multi-vehicle envs unless given (m): a vehicle must have a body.
DEFAULT_VEHICLE_RADIUS = 0.25


def check_count(name: str, value: Any, hi: int) -> int:
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)) or not 1 <= value <= hi:
        raise ValueError(f"{name} must be an integer in [1, {hi}], got {value!r:.80}")
    return int(value)


def check_spacing(value: Any) -> float:
    if (
        isinstance(value, (bool, np.bool_))
        or not isinstance(value, (int, float, np.integer, np.floating))
        or not np.isfinite(value)
        or not 0.0 < float(value) <= 1000.0
    ):
        raise ValueError(f"spacing must be a number in (0, 1000] m, got {value!r:.80}")
    return float(value)


class VehicleFields:
    """The shared machinery of :class:`~.parallel.RadarAvoidParallelEnv` and the SB3 adapter.

    :param dim: 2 or 3.
    :param num_fields: F fields, each drawn from its own generator.
    :param num_vehicles: N vehicles per field (1 to :data:`MAX_VEHICLES`).
    :param field, scenario, start, goal, kwargs: as the single env takes them (generator
        options and configuration); ``start``/``goal`` are the field's route, around which the
        layout places the vehicles.
    :param layout: ``"lanes"``, ``"swap"`` or ``"random"`` (:mod:`.layouts`).
    :param spacing: lane spacing (m) of ``lanes``.
    """

    def __init__(
        self,
        dim: int,
        num_fields: int,
        num_vehicles: int,
        field: Any = None,
        scenario: Optional[str] = None,
        start: Any = None,
        goal: Any = None,
        layout: str = "lanes",
        spacing: float = 4.0,
        kwargs: Optional[Mapping[str, Any]] = None,
    ) -> None:
        if isinstance(dim, (bool, np.bool_)) or dim not in (2, 3):
            raise ValueError(f"dim must be 2 or 3, got {dim!r:.80}")
        self.num_fields = check_count("num_fields", num_fields, MAX_TOTAL_VEHICLES)
        self.num_vehicles = check_count("num_vehicles", num_vehicles, MAX_VEHICLES)
        if self.num_fields * self.num_vehicles > MAX_TOTAL_VEHICLES:
            raise ValueError(
                f"num_fields * num_vehicles must be at most {MAX_TOTAL_VEHICLES}, got "
                f"{self.num_fields} * {self.num_vehicles}"
            )
        if layout not in L.LAYOUTS:
            raise ValueError(f"layout must be one of {', '.join(L.LAYOUTS)}, got {layout!r:.80}")
        self.layout = layout
        self.spacing = check_spacing(spacing)
        kw = dict(kwargs or {})
        kw.setdefault("vehicle_radius", DEFAULT_VEHICLE_RADIUS)
        own = ("num_vehicles", "layout", "spacing")
        self.config, self.source = prepare_env(dim, scenario, field, start, goal, kw, own)
        cfg: EnvConfig = self.config
        if not cfg.vehicle.radius > 0.0:
            raise ValueError(
                f"vehicle_radius must be > 0 m with several vehicles (each is an obstacle to the others), "
                f"got {cfg.vehicle.radius!r}"
            )
        self.dim = dim
        n_total = self.num_fields * self.num_vehicles
        self.core = RadarAvoidCore(dim, n_total, cfg.vehicle, cfg.radar, cfg.task, cfg.reward)
        self.core.set_groups(np.repeat(np.arange(self.num_fields), self.num_vehicles))
        self.fields: list[Any] = [None] * self.num_fields
        # a dry run: the layout fits this field (it draws from its own generator, never the env's)
        self._draw(0, np.random.default_rng(0), install=False)

    @property
    def label(self) -> str:
        return self.source.label

    def vehicles(self, f: int) -> np.ndarray:
        """The core rows of field ``f``."""
        n = self.num_vehicles
        return np.arange(f * n, (f + 1) * n)

    def _draw(self, f: int, rng: np.random.Generator, install: bool = True) -> None:
        world, s, g, fld, moving = self.source.make(rng)
        cfg = self.config
        region = fld.bounds if fld is not None and fld.bounds is not None else None
        if region is None:
            pts = np.stack([s, g])
            region = np.stack([pts.min(0) - 20.0, pts.max(0) + 20.0])
            if self.dim == 3:
                region[0, 2] = 0.0
        starts, goals = L.endpoints(
            self.layout,
            self.num_vehicles,
            s,
            g,
            self.spacing,
            rng,
            world,
            region,
            cfg.vehicle.radius,
            cfg.task.goal_radius,
        )
        what = f"{self.layout} layout of {self.num_vehicles} vehicles"
        if not (np.all(np.isfinite(starts)) and np.all(np.abs(np.concatenate([starts, goals])) <= MAX_EXTENT)):
            raise ValueError(f"{what}: endpoints beyond the geometry's extent")
        if self.dim == 3 and np.any(np.concatenate([starts, goals])[:, 2] <= cfg.vehicle.radius):
            raise ValueError(f"{what}: an endpoint at or below the ground")
        L.check_separation(starts, goals, cfg.vehicle.radius, cfg.task.goal_radius, what)
        points = np.concatenate([starts, goals])
        if self.source.fixed_world is not None:
            clear = world.clearance(points)
            if np.any(clear <= cfg.vehicle.radius):
                k = int(np.argmin(clear))
                raise ValueError(
                    f"{what}: endpoint {points[k].tolist()} lies inside or touching an obstacle of the world"
                )
        else:
            world = L.clear_world(world, points, cfg.vehicle.radius)
        moving = L.clear_moving(moving, points, cfg.vehicle.radius)
        if not install:
            return
        core = self.core
        rows = self.vehicles(f)
        for k, i in enumerate(rows.tolist()):
            core.rngs[i] = rng
            core.set_field(i, world, starts[k], goals[k])
        core.set_moving(f, moving, rng)
        self.fields[f] = fld.with_moving(moving) if fld is not None else None
        core.live[rows] = True
        core.reset_vehicles(rows)

    def new_field(self, f: int, rng: np.random.Generator) -> None:
        """Draw field ``f`` anew from ``rng`` and put its vehicles at their starts, all live."""
        self._draw(f, rng)
