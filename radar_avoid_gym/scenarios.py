"""Named presets of the paper's simulation settings (figs. 5-11), one argument away.

>>> import gymnasium as gym, radar_avoid_gym
>>> env = gym.make("RadarAvoid2D-v0", scenario="paper-fig5")   # explicit kwargs override the preset

The env calls :func:`scenario_kwargs` ``(name, dim)`` and merges the result *under*
the caller's explicit keyword arguments; an explicit ``field`` other than the preset's drops
the preset's generator options (``scenario="paper-fig5", field="wall"`` is a wall with the
preset's endpoints and ``dt``, not a wall given ``tree_radius`` and ``density``). Every preset is a row of
:data:`SCENARIOS` (a :class:`Scenario`): its env settings, the law the paper
flies in it, the figure and claim it serves. ``docs/paper.md`` prints the same
table; :func:`preset_table_markdown` writes it.

Faithful settings, and why they differ from the RL defaults
-----------------------------------------------------------
The paper's forest is "an obstacle field of random points" flown in
MATLAB/SIMULINK (close to continuous time). The presets therefore use

* point obstacles: ``tree_radius = 0`` (a point collides only when the swept
  vehicle disc passes exactly through it; its clearance is the distance to the
  point, so the "minimum miss distance" is the closest approach to a tree);
* a control period ``dt = 0.01 s`` (h = dt / tau_v = 0.02): the sampled loop of
  eqs. 6-8 then has a period-2 cycle speed of 0.031 m/s, below the paper's
  v_min = 0.1 m/s, so the random augmentation can fire (at the RL default
  dt = 0.05 s it is 0.154 m/s and the random law never fires; see
  :func:`radar_avoid_gym.figures.cycle_speed`);
* a time limit of ``max_flight_time = 100 s`` of flight (10 000 steps at 0.01 s).

The RL defaults (``dt = 0.05 s``, 0.25 m discs) stay the envs' defaults: a
coarser step is five times cheaper to learn on, and discs make a tree a thing
one can hit.

Fig. 7's wall is not a generator field but a fixed
:class:`~radar_avoid_gym.geometry.world.World` built by :func:`paper_wall`: a
straight wall of zero thickness along the x axis at ``y = 50 m``, 40 m long,
centred where the straight start-goal line (10, 0) -> (100, 100) crosses it
(x = 55 m), so it reaches 20 m past the crossing on the side of the right
turn. The paper changes only the start for fig. 7; its goal stays (100, 100).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any, Mapping, Optional

__all__ = [
    "Scenario",
    "SCENARIOS",
    "scenario_kwargs",
    "scenario_names",
    "get_scenario",
    "paper_wall",
    "wall_crossing_x",
    "preset_table_markdown",
    "PAPER_DT",
    "PAPER_WALL",
]

#: Control period of the faithful presets (s).
PAPER_DT = 0.01
#: Time limit of the faithful presets (s of flight).
PAPER_FLIGHT_TIME = 100.0
#: Density of the paper's forest (trees/m^2): not given in the paper; the generator's default.
PAPER_FOREST_DENSITY = 0.01
#: Density scale of the sparse 3D field of fig. 8 (``mixed`` generator, see its docstring).
PAPER_SPARSE_DENSITY = 0.5


@dataclass(frozen=True)
class WallSpec:
    """An axis-aligned straight wall along x at ``y`` (m), from ``x_min`` to ``x_max``, thickness 0."""

    y: float
    x_min: float
    x_max: float

    @property
    def length(self) -> float:
        return self.x_max - self.x_min


#: Fig. 7's wall: y = 50 m, x in [35, 75] m (40 m long, centred on the crossing x = 55 m).
PAPER_WALL = WallSpec(y=50.0, x_min=35.0, x_max=75.0)


def paper_wall(
    y: float = PAPER_WALL.y, x_min: float = PAPER_WALL.x_min, x_max: float = PAPER_WALL.x_max, thickness: float = 0.0
) -> Any:
    """A straight wall along the x axis as a 2D :class:`~radar_avoid_gym.geometry.world.World`.

    :param y: the wall's line, m.
    :param x_min, x_max: its ends, m (``x_max > x_min``).
    :param thickness: full thickness, m (0: a zero-thickness wall, solid for the swept test).
    :raises ValueError: for a value that is not a finite real number (bools included), a coordinate
        beyond :data:`~radar_avoid_gym.geometry.packed.MAX_EXTENT`, ``x_max <= x_min`` or a
        negative thickness.
    """
    import math
    from numbers import Real

    from radar_avoid_gym.geometry.packed import MAX_EXTENT
    from radar_avoid_gym.geometry.primitives import Segment
    from radar_avoid_gym.geometry.world import World

    for name, v in (("y", y), ("x_min", x_min), ("x_max", x_max), ("thickness", thickness)):
        if isinstance(v, bool) or not isinstance(v, Real) or not math.isfinite(float(v)):
            raise ValueError(f"paper_wall {name} must be a finite real number (m), got {v!r}")
        if name != "thickness" and not abs(float(v)) <= MAX_EXTENT:
            raise ValueError(f"paper_wall {name} must lie in [{-MAX_EXTENT:g}, {MAX_EXTENT:g}] m, got {v!r}")
    if not x_max > x_min:
        raise ValueError(f"paper_wall needs x_max > x_min (m), got x_min={x_min!r}, x_max={x_max!r}")
    if thickness < 0:
        raise ValueError(f"paper_wall thickness must be >= 0 m, got {thickness!r}")
    return World(2, [Segment((float(x_min), float(y)), (float(x_max), float(y)), float(thickness) / 2.0)])


def wall_crossing_x(start: tuple[float, float], goal: tuple[float, float], y: float) -> float:
    """x (m) where the straight line from ``start`` to ``goal`` crosses the line ``y``."""
    (x0, y0), (x1, y1) = start, goal
    if y1 == y0:
        raise ValueError("the start-goal line is parallel to the wall")
    return x0 + (x1 - x0) * (y - y0) / (y1 - y0)


@dataclass(frozen=True)
class Scenario:
    """One preset: env settings, the law the paper flies in it, and what it serves.

    :param name: the preset's name (``scenario=`` argument of the envs).
    :param dim: 2 or 3.
    :param figure: the paper's figure(s).
    :param claim: the claim of the text it checks.
    :param law: the law (a key of :data:`radar_avoid_gym.baselines.LAWS`).
    :param law_params: the law's parameters as the paper states them.
    :param settings: the env keyword arguments (a fixed ``World`` is built on demand).
    :param wall: fig. 7 only: the wall, built into ``field`` by :func:`scenario_kwargs`.
    """

    name: str
    dim: int
    figure: str
    claim: str
    law: str
    law_params: Mapping[str, Any]
    settings: Mapping[str, Any]
    wall: Optional[WallSpec] = None
    description: str = field(default="")

    def env_kwargs(self) -> dict[str, Any]:
        """The env keyword arguments of the preset (a fresh dict; fig. 7 gets its wall World)."""
        kw = dict(self.settings)
        if self.wall is not None:
            kw["field"] = paper_wall(self.wall.y, self.wall.x_min, self.wall.x_max)
        return kw


_COMMON = {"dt": PAPER_DT, "max_flight_time": PAPER_FLIGHT_TIME}
_FOREST = MappingProxyType(
    {
        "field": "forest",
        "tree_radius": 0.0,
        "density": PAPER_FOREST_DENSITY,
        "start": (0.0, 35.0),
        "goal": (100.0, 100.0),
        **_COMMON,
    }
)
_WALL = MappingProxyType({"start": (10.0, 0.0), "goal": (100.0, 100.0), **_COMMON})
_SPARSE = MappingProxyType(
    {
        "field": "mixed",
        "density": PAPER_SPARSE_DENSITY,
        "start": (0.0, 35.0, 20.0),
        "goal": (100.0, 100.0, 20.0),
        **_COMMON,
    }
)
_TURN_RIGHT = MappingProxyType({"gamma_deg": 90.0, "direction": "right"})
_PERP = MappingProxyType({"gamma_deg": 40.0, "direction": "ccw"})


def _fig8(name: str, figure: str, claim: str) -> Scenario:
    return Scenario(
        name,
        3,
        figure,
        claim,
        "perpendicular",
        _PERP,
        _SPARSE,
        description="sparse 3D mixed field (density 0.5), (0, 35, 20) -> (100, 100, 20), point mass at dt 0.01 s",
    )


#: Every preset by name (read-only).
SCENARIOS: Mapping[str, Scenario] = MappingProxyType(
    {
        "paper-fig5": Scenario(
            "paper-fig5",
            2,
            "5",
            "random augmentation: path looks straight; minimum miss distance about 0.4 m < r_avoid",
            "random",
            MappingProxyType({}),
            _FOREST,
            description="forest of random points (tree_radius 0, 0.01 trees/m^2), (0, 35) -> (100, 100), dt 0.01 s",
        ),
        "paper-fig6": Scenario(
            "paper-fig6",
            2,
            "6",
            "systematic right turn (gamma 90 deg): path longer than in fig. 5",
            "turn",
            _TURN_RIGHT,
            _FOREST,
            description="the field and endpoints of fig. 5",
        ),
        "paper-fig7": Scenario(
            "paper-fig7",
            2,
            "7",
            "systematic right turn avoids a long wall; the random law can oscillate near it",
            "turn",
            _TURN_RIGHT,
            _WALL,
            wall=PAPER_WALL,
            description="straight wall y = 50 m, x in [35, 75] m (40 m, thickness 0), (10, 0) -> (100, 100), dt 0.01 s",
        ),
        "paper-fig8": _fig8(
            "paper-fig8", "8", "perpendicular augmentation (eq. 13, gamma 40 deg) avoids a sparse 3D field"
        ),
        "paper-fig9": _fig8("paper-fig9", "9", "position history of the fig. 8 run"),
        "paper-fig10": _fig8("paper-fig10", "10", "velocity history of the fig. 8 run"),
        "paper-fig11": _fig8("paper-fig11", "11", "acceleration history of the fig. 8 run"),
    }
)


def scenario_names(dim: Optional[int] = None) -> tuple[str, ...]:
    """The preset names (of one dimension when ``dim`` is given)."""
    return tuple(n for n, s in SCENARIOS.items() if dim is None or s.dim == dim)


def get_scenario(name: str) -> Scenario:
    """The :class:`Scenario` ``name``; ``ValueError`` listing the known names otherwise."""
    if not isinstance(name, str) or name not in SCENARIOS:
        raise ValueError(f"unknown scenario {name!r}; known scenarios: {', '.join(SCENARIOS)}")
    return SCENARIOS[name]


def scenario_kwargs(name: str, dim: int) -> dict[str, Any]:
    """The env keyword arguments of preset ``name`` for a ``dim``-D env (called by the envs).

    :raises ValueError: unknown name (the message lists the known ones), or a preset of
        another dimension (the message lists this dimension's presets).
    """
    sc = get_scenario(name)
    if dim != sc.dim:
        raise ValueError(
            f"scenario {name!r} is a {sc.dim}D preset, not {dim}D; {dim}D scenarios: {', '.join(scenario_names(dim)) or 'none'}"
        )
    return sc.env_kwargs()


def _fmt(v: Any) -> str:
    if isinstance(v, tuple):
        return "(" + ", ".join(f"{x:g}" for x in v) + ")"
    if isinstance(v, float):
        return f"{v:g}"
    return str(v)


def preset_table_markdown() -> str:
    """The presets as a markdown table (name, dim, figure, law, settings, claim)."""
    lines = ["| scenario | dim | fig. | law (parameters) | settings | claim served |", "|---|---|---|---|---|---|"]
    for s in SCENARIOS.values():
        law = s.law + (
            " (" + ", ".join(f"{k}={_fmt(v)}" for k, v in s.law_params.items()) + ")" if s.law_params else ""
        )
        settings = ", ".join(f"{k}={_fmt(v)}" for k, v in s.settings.items())
        if s.wall is not None:
            settings = f"field=wall y={s.wall.y:g} m, x in [{s.wall.x_min:g}, {s.wall.x_max:g}] m, " + settings
        lines.append(f"| `{s.name}` | {s.dim} | {s.figure} | {law} | {settings} | {s.claim} |")
    return "\n".join(lines) + "\n"
