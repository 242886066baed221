"""Sufficient conditions for collision-free flight of the reactive laws, as predicates.

Each :class:`Condition` takes the env's :class:`~radar_avoid_gym.envs.setup.EnvConfig`, a
:class:`~.fields.BallField` and the law's name, and returns a :class:`Verdict`: inside (every
clause holds) or outside, with the clauses that fail and their numbers. The statements and
their proof sketches are in ``docs/guarantees.md``; the symbols (world frame, SI units):

* ``v`` = v_max (m/s), ``a`` = a_max (m/s^2), ``tau`` = tau_v (s), ``dt`` (s), ``r_av`` =
  r_avoid (m), ``R`` = radar range (m), ``alpha`` = half the radar FOV (rad);
* route: the segment [start, goal], unit direction ``u``; the corridor of extension ``e``:
  the segment [start, goal + e u].

Conditions (:data:`CONDITIONS`; :data:`LAW_CONDITIONS` names the one of each law):

``clear-route`` (``nominal``)
    the route's clearance exceeds the vehicle radius (the law flies the route).
``kick-free`` (``random``, ``random_cycle``): the law never kicks, so it is ``basic`` on the route:
    ideal radar, one bin, dt < tau, the corridor of extension R clears the obstacles and the
    ground by ``sin(alpha) (v^2 / (2 a) + r_av + ln(w / (w - v_kick)))`` (``w`` =
    min(v_max, goal_radius / tau_x), ``v_kick`` the law's trigger speed, below ``w``), and the
    start cone (half-angle alpha, cut at R plus the distance flown until the speed reaches
    v_kick) is clear.
``never-critical`` (``basic``, ``safe``, ``climb``): the obstacle is never within the critical range,
    so the law stays in its cruise phase, eqs. 6-8 on the route with k_avoid bounded below 1:
    ideal radar, one bin, the route clear, the corridor of extension ``Rc = v^2 / (2 a) + r_av``
    clears everything by more than ``Rc sin(alpha)``.

:func:`braking_lemma` states the clauses under which eqs. 6-8 stop short of an obstacle on the
route (the gap :func:`guaranteed_gap`); it is not a guarantee of collision-free flight: the rest
that follows is unstable in the sampled loop (the creep).
``silent`` (``turn``, ``turn_follow``, ``perpendicular``, ``combined``): the radar never sees
    anything, so the law is ``nominal``: no noise, the corridor of extension R clears everything
    by at least ``R sin(alpha)``, and the route is clear.

Every predicate raises ``ValueError`` for an unknown law or condition, a law of the other
dimension, or a field of another dimension than the config's.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Callable, Optional

import numpy as np

from radar_avoid_gym.envs.setup import EnvConfig, build_config

from .fields import BallBatch, BallField

__all__ = [
    "Clause",
    "Verdict",
    "Condition",
    "Corridor",
    "FieldTest",
    "CONDITIONS",
    "LAW_CONDITIONS",
    "condition_for",
    "check",
    "critical_reach",
    "braking_distance",
    "braking_lemma",
    "guaranteed_gap",
    "kick_speed",
    "kick_corridor",
    "start_reach",
]

#: The radar reports "nothing" above this fraction of its range (the laws' detection threshold).
DETECTION_FRACTION = 1.0 - 1e-6
#: Slack (m) added to the corridor half-widths the family builds, so rounding keeps them inside.
CORRIDOR_SLACK = 1e-6
#: Most control periods the kick-free start bound simulates (the speed reaches v_kick far sooner).
MAX_START_STEPS = 100_000


@dataclass(frozen=True)
class Clause:
    """One clause of a condition: its name, whether it holds, and the numbers behind it."""

    name: str
    holds: bool
    detail: str


@dataclass(frozen=True)
class Verdict:
    """The outcome of a condition's predicate: ``inside`` iff every clause holds."""

    condition: str
    clauses: tuple[Clause, ...]

    @property
    def inside(self) -> bool:
        return all(c.holds for c in self.clauses)

    @property
    def failed(self) -> tuple[str, ...]:
        """``"name: detail"`` of each clause that fails."""
        return tuple(f"{c.name}: {c.detail}" for c in self.clauses if not c.holds)

    def __bool__(self) -> bool:
        return self.inside


@dataclass(frozen=True)
class Corridor:
    """A geometric requirement on the field: the segment [start, goal + extension u] clears every
    obstacle and the ground by at least ``half_width`` m (strictly more when ``strict``); with
    ``start_reach`` set, the start cone cut at that many metres is clear too."""

    half_width: float
    extension: float
    strict: bool = False
    start_reach: Optional[float] = None


# ---------------------------------------------------------------------------- quantities
def braking_distance(config: EnvConfig) -> float:
    """Upper bound (m) on the distance eqs. 6-8 fly along the route once k_avoid = 1 at v_max:
    ``v^2 / (2 a) + a tau^2 / 2`` (full authority down to ``a tau``, then the loop's exponential tail)."""
    veh = config.vehicle
    return veh.v_max**2 / (2.0 * veh.a_max) + veh.a_max * veh.tau_v**2 / 2.0


def critical_reach(config: EnvConfig, r_avoid: Optional[float] = None) -> float:
    """The largest critical range ``r_cr + r_avoid`` (m) at any speed: ``v_max^2 / (2 a_max) + r_avoid``."""
    veh = config.vehicle
    r = config.task.r_avoid if r_avoid is None else float(r_avoid)
    return veh.v_max**2 / (2.0 * veh.a_max) + r


def guaranteed_gap(config: EnvConfig) -> float:
    """The least gap (m) the ``braking`` condition leaves ahead on the route: ``r_avoid - a tau^2/2 - 2 v dt``."""
    veh = config.vehicle
    return config.task.r_avoid - veh.a_max * veh.tau_v**2 / 2.0 - 2.0 * veh.v_max * veh.dt


@functools.lru_cache(maxsize=256)
def kick_speed(law: str, config: EnvConfig) -> float:
    """The speed (m/s) below which ``law`` (``random`` or ``random_cycle``, default parameters) kicks."""
    from gymnasium import spaces

    from radar_avoid_gym.baselines import make_policy
    from radar_avoid_gym.observation import ObservationLayout

    if law not in ("random", "random_cycle"):
        raise ValueError(f"law must be 'random' or 'random_cycle' for a kick speed, got {law!r}")
    layout = ObservationLayout(config.dim, config.radar.bins, config.radar.range, config.vehicle.v_max)
    lo, hi = layout.bounds()
    policy = make_policy(
        law,
        observation_space=spaces.Box(lo, hi, dtype=np.float32),
        action_space=spaces.Box(-1.0, 1.0, (config.dim,), dtype=np.float32),
        config=config,
        seed=0,
    )
    return float(getattr(policy, "v_trigger", policy.v_min))


def _nominal_floor(config: EnvConfig) -> float:
    """The least nominal speed (m/s) before the goal is reached: ``min(v_max, goal_radius / tau_x)``."""
    veh = config.vehicle
    return min(veh.v_max, config.task.goal_radius / veh.tau_x)


def kick_corridor(law: str, config: EnvConfig) -> float:
    """Half-width (m) of the kick-free corridor: ``sin(alpha) (v^2/(2a) + r_av + ln(w / (w - v_kick)))``;
    inf when the nominal floor ``w`` does not exceed the trigger speed (no corridor keeps the law from kicking)."""
    w, vk = _nominal_floor(config), kick_speed(law, config)
    if not w > vk:
        return math.inf
    return math.sin(config.radar.half_angle) * (critical_reach(config) + math.log(w / (w - vk)))


def start_reach(law: str, config: EnvConfig) -> float:
    """How far (m) from the start the radar must see nothing while the speed is below the kick speed:
    the radar range plus the distance flown from rest until the speed reaches it (the 1D loop from
    rest toward the nominal floor, simulated step by step as the env integrates it)."""
    veh = config.vehicle
    w, vk = _nominal_floor(config), kick_speed(law, config)
    if not w > vk:
        return math.inf
    v, s = 0.0, 0.0
    for _ in range(MAX_START_STEPS):
        if v >= vk:
            return config.radar.range + s
        acc = min((w - v) / veh.tau_v, veh.a_max)
        v_new = min(v + acc * veh.dt, veh.v_max)
        s += (v + v_new) * veh.dt / 2.0
        v = v_new
    return math.inf


# ---------------------------------------------------------------------------- clauses
def _no_noise(cfg: EnvConfig) -> Clause:
    n = cfg.radar.noise
    return Clause(
        "ideal radar",
        not n.enabled,
        f"noise std {n.range_std:g} m, miss {n.miss_prob:g}, false alarm {n.false_alarm_prob:g} (need all 0)",
    )


def _one_bin(cfg: EnvConfig) -> Clause:
    return Clause("one bin", cfg.radar.bins == 1, f"radar_bins = {cfg.radar.bins} (need 1: e0 along the velocity)")


def _point(cfg: EnvConfig) -> Clause:
    return Clause("point vehicle", cfg.vehicle.radius == 0.0, f"vehicle_radius = {cfg.vehicle.radius:g} m (need 0)")


def _loop(cfg: EnvConfig) -> Clause:
    v = cfg.vehicle
    return Clause("sampled loop", v.dt < v.tau_v, f"dt = {v.dt:g} s, tau_v = {v.tau_v:g} s (need dt < tau_v)")


def _sight(cfg: EnvConfig) -> Clause:
    need = critical_reach(cfg)
    have = cfg.radar.range * DETECTION_FRACTION
    return Clause(
        "range", have > need, f"radar range {cfg.radar.range:g} m vs v^2/(2a) + r_avoid = {need:.4g} m (need more)"
    )


def _margin(cfg: EnvConfig) -> Clause:
    g = guaranteed_gap(cfg)
    v = cfg.vehicle
    return Clause(
        "lag and sampling",
        g > 0.0,
        f"r_avoid - a tau^2/2 - 2 v dt = {cfg.task.r_avoid:g} - {v.a_max * v.tau_v**2 / 2:.4g} - "
        f"{2 * v.v_max * v.dt:.4g} = {g:.4g} m (need > 0)",
    )


@dataclass(frozen=True)
class FieldTest:
    """A clause on the fields of a batch: ``values`` (N,) m must exceed ``need`` (or reach it, when
    not ``strict``); ``what`` names the measured quantity for the clause's detail."""

    name: str
    values: np.ndarray
    need: float
    strict: bool
    what: str

    def holds(self) -> np.ndarray:
        return self.values > self.need if self.strict else self.values >= self.need

    def clause(self, i: int = 0) -> Clause:
        rel = ">" if self.strict else ">="
        return Clause(
            self.name,
            bool(self.holds()[i]),
            f"{self.what} {float(self.values[i]):.4g} m (need {rel} {self.need:.4g} m)",
        )


def _start_clear(cfg: EnvConfig, batch: BallBatch) -> FieldTest:
    return FieldTest("start clear", batch.endpoint_clearance("start"), cfg.vehicle.radius, True, "start clearance")


def _route_clear(cfg: EnvConfig, batch: BallBatch) -> FieldTest:
    return FieldTest("route clear", batch.corridor_clearance(0.0), cfg.vehicle.radius, True, "route clearance")


def _corridor(batch: BallBatch, corridor: Corridor, what: str) -> FieldTest:
    return FieldTest(
        what,
        batch.corridor_clearance(corridor.extension),
        corridor.half_width,
        corridor.strict,
        f"corridor (extension {corridor.extension:.4g} m) clearance",
    )


def _start_cone(cfg: EnvConfig, batch: BallBatch, reach: float) -> FieldTest:
    values = (
        batch.start_cone_clearance(cfg.radar.half_angle, reach)
        if math.isfinite(reach)
        else np.full(len(batch), -np.inf)
    )
    return FieldTest("start cone clear", values, 0.0, True, f"start cone (reach {reach:.4g} m) clearance")


# ---------------------------------------------------------------------------- conditions
@dataclass(frozen=True)
class Condition:
    """A sufficient condition for collision-free flight of the laws in ``laws``.

    ``config_clauses(config, law)``: the clauses on the sensor and the envelope;
    ``corridor(config, law)``: the field's geometric requirement (None: any field);
    ``field_tests(config, batch, law)``: the clauses on the fields of a :class:`~.fields.BallBatch`.
    """

    name: str
    laws: tuple[str, ...]
    summary: str
    config_clauses: Callable[[EnvConfig, str], list[Clause]]
    corridor: Callable[[EnvConfig, str], Optional[Corridor]]
    field_tests: Callable[[EnvConfig, BallBatch, str], list[FieldTest]]

    def check(self, config: EnvConfig, field: Optional[BallField], law: str) -> Verdict:
        """The verdict for ``law`` flown with ``config`` in ``field`` (None: the config clauses only)."""
        _check_law(law, config.dim, self)
        clauses = list(self.config_clauses(config, law))
        if field is not None:
            if field.dim != config.dim:
                raise ValueError(f"field is {field.dim}D but the config is {config.dim}D")
            clauses += [t.clause(0) for t in self.field_tests(config, field.batch(), law)]
        return Verdict(self.name, tuple(clauses))

    def config_holds(self, config: EnvConfig, law: str) -> bool:
        """Whether every clause on the sensor and the envelope holds."""
        _check_law(law, config.dim, self)
        return all(c.holds for c in self.config_clauses(config, law))

    def inside_batch(self, config: EnvConfig, batch: BallBatch, law: str) -> np.ndarray:
        """(N,) bool: the verdict's ``inside`` for every field of ``batch`` (the same clauses as :meth:`check`)."""
        ok = np.full(len(batch), self.config_holds(config, law))
        for t in self.field_tests(config, batch, law):
            ok &= t.holds()
        return ok


def _kick_corridor_of(cfg: EnvConfig, law: str) -> Corridor:
    return Corridor(kick_corridor(law, cfg), cfg.radar.range, start_reach=start_reach(law, cfg))


def _critical_corridor(cfg: EnvConfig, law: str) -> Corridor:
    rc = critical_reach(cfg)
    return Corridor(rc * math.sin(cfg.radar.half_angle), rc, strict=True)


def _silent_corridor(cfg: EnvConfig, law: str) -> Corridor:
    return Corridor(cfg.radar.range * math.sin(cfg.radar.half_angle), cfg.radar.range)


def _kick_fields(cfg: EnvConfig, batch: BallBatch, law: str) -> list[FieldTest]:
    c = _kick_corridor_of(cfg, law)
    return [_route_clear(cfg, batch), _corridor(batch, c, "kick-free corridor"), _start_cone(cfg, batch, c.start_reach)]


def _kick_config(cfg: EnvConfig, law: str) -> list[Clause]:
    w, vk = _nominal_floor(cfg), kick_speed(law, cfg)
    return [
        _no_noise(cfg),
        _one_bin(cfg),
        _loop(cfg),
        Clause(
            "nominal above the kick",
            w > vk,
            f"min(v_max, goal_radius / tau_x) = {w:.4g} m/s vs kick speed {vk:.4g} m/s (need more)",
        ),
    ]


CONDITIONS: dict[str, Condition] = {
    "clear-route": Condition(
        "clear-route",
        ("nominal",),
        "the route start-goal clears every obstacle",
        lambda cfg, law: [],
        lambda cfg, law: Corridor(cfg.vehicle.radius, 0.0, strict=True),
        lambda cfg, batch, law: [_route_clear(cfg, batch)],
    ),
    "kick-free": Condition(
        "kick-free",
        ("random", "random_cycle"),
        "never kicks: corridor of extension R clear by sin(alpha)(Rc + ln(w/(w - v_kick))), start cone clear",
        _kick_config,
        _kick_corridor_of,
        _kick_fields,
    ),
    "never-critical": Condition(
        "never-critical",
        ("basic", "safe", "climb"),
        "never critical: corridor of extension Rc clear by more than Rc sin(alpha)",
        lambda cfg, law: [_no_noise(cfg), _one_bin(cfg)],
        _critical_corridor,
        lambda cfg, batch, law: [
            _route_clear(cfg, batch),
            _corridor(batch, _critical_corridor(cfg, law), "critical corridor"),
        ],
    ),
    "silent": Condition(
        "silent",
        ("turn", "turn_follow", "perpendicular", "combined"),
        "radar never sees anything: corridor of extension R clear by R sin(alpha)",
        lambda cfg, law: [_no_noise(cfg)],
        _silent_corridor,
        lambda cfg, batch, law: [
            _route_clear(cfg, batch),
            _corridor(batch, _silent_corridor(cfg, law), "silent corridor"),
        ],
    ),
}


def braking_lemma(config: EnvConfig) -> Verdict:
    """The clauses of the braking lemma of eqs. 6-8 (``docs/guarantees.md``): ideal radar, one bin, a
    point vehicle, dt < tau_v, ``R > v^2/(2a) + r_avoid`` and ``r_avoid > a tau^2/2 + 2 v dt``. Under them
    eqs. 6-8 bring the vehicle to rest at least :func:`guaranteed_gap` short of the first obstacle on
    the route; it is not a condition for collision-free flight (the sampled loop's rest is unstable)."""
    return Verdict(
        "braking lemma",
        (_no_noise(config), _one_bin(config), _point(config), _loop(config), _sight(config), _margin(config)),
    )


#: The condition of each law (the same in 2D and 3D).
LAW_CONDITIONS: dict[str, str] = {law: name for name, c in CONDITIONS.items() for law in c.laws}


def _check_law(law: str, dim: int, condition: Optional[Condition] = None) -> None:
    from radar_avoid_gym.baselines import LAWS

    if law not in LAWS:
        raise ValueError(f"law must be one of {', '.join(LAWS)}, got {law!r}")
    if dim not in LAWS[law].dims:
        raise ValueError(f"law {law!r} exists in {LAWS[law].dims}D, not {dim}D")
    if condition is not None and law not in condition.laws:
        raise ValueError(f"condition {condition.name!r} is stated for {', '.join(condition.laws)}, not {law!r}")


def condition_for(law: str) -> Condition:
    """The :class:`Condition` stated for ``law`` (``ValueError`` for an unknown law)."""
    if law not in LAW_CONDITIONS:
        raise ValueError(f"law must be one of {', '.join(LAW_CONDITIONS)}, got {law!r}")
    return CONDITIONS[LAW_CONDITIONS[law]]


def check(law: str, field: Optional[BallField] = None, config: Optional[EnvConfig] = None, **env_kwargs) -> Verdict:
    """The verdict of ``law``'s condition for ``field`` and the env config (given, or built from
    ``env_kwargs`` such as ``radar_range=2.6`` for the field's dimension)."""
    if config is None:
        if field is None:
            raise ValueError("check needs a field or a config")
        config = build_config(field.dim, **env_kwargs)
    elif env_kwargs:
        raise ValueError("give either config or env keyword arguments, not both")
    return condition_for(law).check(config, field, law)
