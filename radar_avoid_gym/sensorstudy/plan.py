"""What the sensor study measures: the sensors, the fields, the policies and the cells.

A *sensor* is one radar setting (range in m, full field-of-view angle in degrees, angular
bins, and how a law reads the bins); a *cell* is one (field, density, policy, sensor) with
``episodes`` seeded episodes. The study varies one radar parameter at a time around the
paper's sensor (:data:`PAPER_SENSOR`: 15 m, 40 deg, 1 bin), adds a small joint grid of
cone width and bins, and flies every reactive law over the 2D forest (density in
trees/m^2) and the 3D mixed field (density scale, 1 = the reference counts per m^2).

Every parameter is validated: a bad one raises ``ValueError`` naming it and its range.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Iterable, Optional, Sequence

from radar_avoid_gym.baselines import laws_for
from radar_avoid_gym.baselines.policy import BIN_READINGS
from radar_avoid_gym.config import MAX_RADAR_BINS

__all__ = [
    "Sensor",
    "StudyField",
    "Cell",
    "StudyPlan",
    "PAPER_SENSOR",
    "FOREST",
    "MIXED",
    "SEED_BASE",
    "full_plan",
    "quick_plan",
    "make_plan",
]

#: First episode seed of the study (the bench starts at 2,000,000, training evaluations at 1,000,000).
SEED_BASE = 3_000_000
#: Largest seed (numpy seeds are below 2**32; the study adds up to ``episodes`` to the base).
MAX_SEED = 2**32 - 1
#: Most episodes per cell.
MAX_EPISODES = 10_000
#: The study's bounds of the radar parameters (degrees, bins, metres).
FOV_BOUNDS = (1.0, 179.0)
RANGE_BOUNDS = (1.0, 200.0)


def _real(name: str, value: Any, lo: float, hi: float, unit: str) -> float:
    ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value) and lo <= value <= hi
    if not ok:
        raise ValueError(f"{name} must be a number in [{lo:g}, {hi:g}] {unit}, got {value!r:.80}")
    return float(value)


def _int(name: str, value: Any, lo: int, hi: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
        raise ValueError(f"{name} must be an integer in [{lo}, {hi:,}], got {value!r:.80}")
    return int(value)


@dataclass(frozen=True)
class Sensor:
    """One radar setting of the study.

    :param range_m: radar range, m, in [1, 200].
    :param fov_deg: full angle of the sector (2D) / cone (3D), degrees, in [1, 179].
    :param bins: angular bins across the field of view, in [1, 64].
    :param reading: how the laws read several bins (not the paper's: its radar has one bin):
        ``"bearing"`` (the nearest bin's range and centre direction) or ``"min_range"``
        (the nearest range along the radar axis, what a one-bin radar of the same cone
        reports); must be ``"bearing"`` with one bin, where both are the paper's reading.
    """

    range_m: float = 15.0
    fov_deg: float = 40.0
    bins: int = 1
    reading: str = "bearing"

    def __post_init__(self) -> None:
        object.__setattr__(self, "range_m", _real("radar range", self.range_m, *RANGE_BOUNDS, "m"))
        object.__setattr__(self, "fov_deg", _real("radar fov", self.fov_deg, *FOV_BOUNDS, "deg"))
        object.__setattr__(self, "bins", _int("radar bins", self.bins, 1, MAX_RADAR_BINS))
        if self.reading not in BIN_READINGS:
            raise ValueError(f"reading must be one of {BIN_READINGS}, got {self.reading!r:.80}")
        if self.bins == 1 and self.reading != "bearing":
            raise ValueError("reading must be 'bearing' with one bin (both readings are the paper's there)")

    @property
    def key(self) -> str:
        """A short, file-safe name, e.g. ``r15-f40-b1`` (``-min`` for the min-range reading)."""
        return f"r{self.range_m:g}-f{self.fov_deg:g}-b{self.bins}" + ("-min" if self.reading == "min_range" else "")

    @property
    def label(self) -> str:
        """A readable name, e.g. ``15 m, 40 deg, 1 bin``."""
        tail = " (min range)" if self.reading == "min_range" else ""
        return f"{self.range_m:g} m, {self.fov_deg:g} deg, {self.bins} bin{'s' if self.bins > 1 else ''}{tail}"

    def env_kwargs(self) -> dict[str, Any]:
        """The env arguments of this radar."""
        return {"radar_range": self.range_m, "radar_fov_deg": self.fov_deg, "radar_bins": self.bins}

    def law_params(self) -> dict[str, Any]:
        """The law arguments of this reading (empty with one bin: the paper's law unchanged)."""
        return {} if self.bins == 1 else {"bin_reading": self.reading}

    def changes(self, base: "Sensor") -> tuple[str, ...]:
        """Names of the parameters that differ from ``base`` (``fov``, ``bins``, ``range``, ``reading``)."""
        out = []
        if self.fov_deg != base.fov_deg:
            out.append("fov")
        if self.bins != base.bins:
            out.append("bins")
        if self.range_m != base.range_m:
            out.append("range")
        if self.reading != base.reading:
            out.append("reading")
        return tuple(out)


#: The paper's radar (Section V): 15 m, 40 deg, one bin.
PAPER_SENSOR = Sensor(15.0, 40.0, 1)


@dataclass(frozen=True)
class StudyField:
    """A field family of the study: a generator and the meaning of its density.

    :param name: the study's label (``forest-2D``, ``mixed-3D``).
    :param env_id: the registered env id.
    :param field: the generator name.
    :param density_unit: the unit of the density (for tables and plots).
    :param density_bounds: the generator's allowed densities.
    """

    name: str
    env_id: str
    field: str
    density_unit: str
    density_bounds: tuple[float, float]

    @property
    def dim(self) -> int:
        return 3 if "3D" in self.env_id else 2


FOREST = StudyField("forest-2D", "RadarAvoid2D-v0", "forest", "trees/m^2", (0.0, 0.2))
MIXED = StudyField("mixed-3D", "RadarAvoid3D-v0", "mixed", "density scale (1 = reference counts/m^2)", (0.0, 5.0))


@dataclass(frozen=True)
class Cell:
    """One (field, density, policy, sensor) of the study, flown for the plan's episodes.

    ``policy`` is ``law:<name>`` or ``agent:<name>`` (a shipped agent, flown only at the
    sensor it was trained with).
    """

    study_field: StudyField
    density: float
    policy: str
    sensor: Sensor

    @property
    def kind(self) -> str:
        return self.policy.partition(":")[0]

    @property
    def name(self) -> str:
        return self.policy.partition(":")[2]

    def env_kwargs(self) -> dict[str, Any]:
        return {"field": self.study_field.field, "density": self.density, **self.sensor.env_kwargs()}


@dataclass(frozen=True)
class StudyPlan:
    """The whole study: the sweeps around ``base``, the joint grid, fields, policies and size.

    :param fovs: cone widths of the FOV sweep, deg (range and bins of ``base``).
    :param bins: bin counts of the bins sweep (bearing reading).
    :param ranges: ranges of the range sweep, m.
    :param joint: extra sensors changing several parameters at once.
    :param min_range: sensors flown with the min-range reading (beside their bearing reading).
    :param forest_densities: 2D forest densities, trees/m^2, in [0, 0.2].
    :param mixed_densities: 3D mixed-field density scales, in [0, 5].
    :param laws_2d, laws_3d: the reactive laws per dimension (names of :data:`LAWS`).
    :param agents: names of the shipped agents flown, each at the sensor it was trained with
        (default the two current all-round agents; the others are listed, not flown).
    :param episodes: episodes per cell, in [1, 10,000] (the same seeds in every cell).
    :param seed: first episode seed, in [0, 2**32 - 1 - episodes].
    :param max_steps: step limit per episode (None: the env's 100 s of flight), in [1, 100,000].
    :param base: the sensor the sweeps vary (default the paper's).
    """

    fovs: tuple[float, ...] = (20.0, 40.0, 60.0, 90.0, 120.0)
    bins: tuple[int, ...] = (1, 2, 4, 8)
    ranges: tuple[float, ...] = (5.0, 10.0, 15.0, 20.0, 30.0)
    joint: tuple[Sensor, ...] = (
        Sensor(15.0, 90.0, 4),
        Sensor(15.0, 90.0, 8),
        Sensor(15.0, 120.0, 4),
        Sensor(15.0, 120.0, 8),
        Sensor(30.0, 120.0, 8),
    )
    min_range: tuple[Sensor, ...] = (Sensor(15.0, 120.0, 8),)
    forest_densities: tuple[float, ...] = (0.01, 0.02, 0.04, 0.06, 0.08)
    mixed_densities: tuple[float, ...] = (0.5, 1.0, 2.0, 3.0)
    laws_2d: tuple[str, ...] = field(default_factory=lambda: laws_for(2, include_reference=False))
    laws_3d: tuple[str, ...] = field(default_factory=lambda: laws_for(3, include_reference=False))
    agents: tuple[str, ...] = ("ppo-mix-2d", "ppo-mix-3d")
    episodes: int = 32
    seed: int = SEED_BASE
    max_steps: Optional[int] = None
    base: Sensor = PAPER_SENSOR

    def __post_init__(self) -> None:
        s = object.__setattr__
        s(self, "fovs", tuple(_real("fovs", v, *FOV_BOUNDS, "deg") for v in _seq("fovs", self.fovs)))
        s(self, "bins", tuple(_int("bins", v, 1, MAX_RADAR_BINS) for v in _seq("bins", self.bins)))
        s(self, "ranges", tuple(_real("ranges", v, *RANGE_BOUNDS, "m") for v in _seq("ranges", self.ranges)))
        for name in ("joint", "min_range"):
            items = tuple(getattr(self, name))
            if not all(isinstance(x, Sensor) for x in items):
                raise ValueError(f"{name} must hold Sensor objects, got {[type(x).__name__ for x in items]}")
            s(self, name, items)
        if any(x.bins == 1 for x in self.min_range):
            raise ValueError("min_range sensors must have bins in [2, 64] (with one bin both readings are one)")
        s(self, "min_range", tuple(Sensor(x.range_m, x.fov_deg, x.bins, "min_range") for x in self.min_range))
        for name, f in (("forest_densities", FOREST), ("mixed_densities", MIXED)):
            lo, hi = f.density_bounds
            s(
                self,
                name,
                tuple(_real(name, v, lo, hi, f.density_unit) for v in _seq(name, getattr(self, name), empty=True)),
            )
        for name, dim in (("laws_2d", 2), ("laws_3d", 3)):
            allowed = laws_for(dim, include_variants=True)
            laws = tuple(_seq(name, getattr(self, name), empty=True))
            bad = [x for x in laws if x not in allowed]
            if bad:
                raise ValueError(f"{name} must name {dim}D laws ({', '.join(allowed)}), got {bad!r:.80}")
            s(self, name, laws)
        agents = tuple(_seq("agents", self.agents, empty=True))
        if not all(isinstance(a, str) and a for a in agents):
            raise ValueError(f"agents must be names of shipped agents, got {agents!r:.80}")
        s(self, "agents", agents)
        _int("episodes", self.episodes, 1, MAX_EPISODES)
        _int("seed", self.seed, 0, MAX_SEED - self.episodes)
        if self.max_steps is not None:
            _int("max_steps", self.max_steps, 1, 100_000)
        if not isinstance(self.base, Sensor) or self.base.reading != "bearing":
            raise ValueError(f"base must be a Sensor with the bearing reading, got {self.base!r:.80}")
        if not (self.forest_densities or self.mixed_densities):
            raise ValueError("forest_densities and mixed_densities are both empty: nothing to study")

    # ------------------------------------------------------------------ the sensors
    def sweep(self, parameter: str) -> tuple[Sensor, ...]:
        """The sensors of one sweep (``fov``, ``bins`` or ``range``), ``base`` among them, in order."""
        b = self.base
        if parameter == "fov":
            values = sorted(set(self.fovs) | {b.fov_deg})
            return tuple(Sensor(b.range_m, v, b.bins) for v in values)
        if parameter == "bins":
            values = sorted(set(self.bins) | {b.bins})
            return tuple(Sensor(b.range_m, b.fov_deg, v) for v in values)
        if parameter == "range":
            values = sorted(set(self.ranges) | {b.range_m})
            return tuple(Sensor(v, b.fov_deg, b.bins) for v in values)
        raise ValueError(f"parameter must be one of ('fov', 'bins', 'range'), got {parameter!r:.80}")

    def sensors(self) -> tuple[Sensor, ...]:
        """Every sensor of the study, each once: ``base``, the sweeps, the joint grid, the min-range readings."""
        out: list[Sensor] = [self.base]
        for p in ("fov", "bins", "range"):
            out += self.sweep(p)
        out += list(self.joint) + list(self.min_range)
        return tuple(dict.fromkeys(out))

    def fields(self) -> tuple[tuple[StudyField, tuple[float, ...]], ...]:
        """The field families with their densities (families without densities left out)."""
        out = []
        if self.forest_densities:
            out.append((FOREST, self.forest_densities))
        if self.mixed_densities:
            out.append((MIXED, self.mixed_densities))
        return tuple(out)

    def laws(self, dim: int) -> tuple[str, ...]:
        return self.laws_2d if dim == 2 else self.laws_3d

    def seeds(self) -> list[int]:
        """The episode seeds of every cell (the same fields for every sensor and policy)."""
        return [self.seed + i for i in range(self.episodes)]

    def law_cells(self) -> list[Cell]:
        """The cells of the reactive laws: every field, density, law and sensor."""
        cells = []
        for f, densities in self.fields():
            for d in densities:
                for law in self.laws(f.dim):
                    for sensor in self.sensors():
                        cells.append(Cell(f, d, f"law:{law}", sensor))
        return cells


def _seq(name: str, value: Any, empty: bool = False) -> Iterable[Any]:
    if isinstance(value, (str, bytes)) or not isinstance(value, Sequence):
        raise ValueError(f"{name} must be a sequence, got {value!r:.80}")
    if not value and not empty:
        raise ValueError(f"{name} must not be empty")
    return value


def full_plan(**overrides: Any) -> StudyPlan:
    """The full-size study (630 law cells and 9 agent cells of 32 episodes; about 30 min on one core)."""
    return StudyPlan(**overrides)


def quick_plan(**overrides: Any) -> StudyPlan:
    """A small study for CI: two cone widths, bins and ranges, one law per dimension, 4 episodes."""
    kw: dict[str, Any] = dict(
        fovs=(40.0, 120.0),
        bins=(1, 4),
        ranges=(15.0, 30.0),
        joint=(Sensor(15.0, 120.0, 4),),
        min_range=(Sensor(15.0, 120.0, 4),),
        forest_densities=(0.02, 0.08),
        mixed_densities=(1.0,),
        laws_2d=("turn",),
        laws_3d=("perpendicular",),
        agents=(),
        episodes=4,
    )
    kw.update(overrides)
    return StudyPlan(**kw)


def make_plan(size: str = "full", **overrides: Any) -> StudyPlan:
    """:func:`full_plan` or :func:`quick_plan` by name (``size`` in ``("full", "quick")``)."""
    if size == "full":
        return full_plan(**overrides)
    if size == "quick":
        return quick_plan(**overrides)
    raise ValueError(f"size must be one of ('full', 'quick'), got {size!r:.80}")
