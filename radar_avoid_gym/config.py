"""Validated, frozen configuration of the vehicle, radar, task and reward.

Defaults are the paper's simulation parameters (Section V): a_max = 3 m/s^2,
v_max = 3 m/s, tau_v = 0.5 s, tau_x = 0.25 s, r_avoid = 1 m, a 15 m radar with
a 40 deg field of view and one angular bin. Every value is checked at
construction; a bad one raises ``ValueError`` naming the parameter and its
allowed range. Units: metres, seconds, degrees only where the name says so.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np


def check_range(
    name: str,
    value: Any,
    lo: float,
    hi: float,
    *,
    lo_open: bool = False,
    hi_open: bool = False,
    unit: str = "",
    integer: bool = False,
) -> float:
    """Return ``value`` as float (or int) if it lies in the interval, else raise ``ValueError``."""

    def interval() -> str:
        lb = "(" if lo_open else "["
        rb = ")" if hi_open else "]"
        return f"{lb}{lo:g}, {hi:g}{rb}" + (f" {unit}" if unit else "")

    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ValueError(f"{name} must be a number in {interval()}, got {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise ValueError(f"{name} must be finite, in {interval()}, got {value!r}")
    if integer:
        if int(v) != v:
            raise ValueError(f"{name} must be an integer in {interval()}, got {value!r}")
        v = int(v)
    below = v <= lo if lo_open else v < lo
    above = v >= hi if hi_open else v > hi
    if below or above:
        raise ValueError(f"{name} must be in {interval()}, got {value!r}")
    return v


#: Smallest control period, s (below it the step counts of a flight overflow nothing but make no sense).
MIN_DT = 1e-4
#: Smallest loop time constant, s (keeps (v_cmd - v) / tau_v far from overflow).
MIN_TAU = 1e-3


@dataclass(frozen=True)
class VehicleConfig:
    """Point-mass double integrator with norm limits and the nominal tracking loop."""

    v_max: float = 3.0  #: speed limit |v| <= v_max, m/s
    a_max: float = 3.0  #: acceleration limit |a| <= a_max, m/s^2
    tau_v: float = 0.5  #: velocity loop time constant, s
    tau_x: float = 0.25  #: position loop time constant, s
    radius: float = 0.0  #: vehicle_radius: collision radius, m (0 = the paper's point mass)
    dt: float = 0.05  #: control period, s

    def __post_init__(self) -> None:
        check_range("v_max", self.v_max, 0.0, 50.0, lo_open=True, unit="m/s")
        check_range("a_max", self.a_max, 0.0, 100.0, lo_open=True, unit="m/s^2")
        check_range("tau_v", self.tau_v, MIN_TAU, 10.0, unit="s")
        check_range("tau_x", self.tau_x, MIN_TAU, 10.0, unit="s")
        check_range("vehicle_radius", self.radius, 0.0, 5.0, unit="m")
        check_range("dt", self.dt, MIN_DT, 0.2, unit="s")


@dataclass(frozen=True)
class RadarNoise:
    """Optional measurement noise; all off by default (the paper's ideal radar)."""

    range_std: float = 0.0  #: Gaussian range noise on detections, m
    miss_prob: float = 0.0  #: probability that a detection in a bin is dropped (reads "nothing")
    false_alarm_prob: float = 0.0  #: probability that an empty bin reports a uniform random range

    def __post_init__(self) -> None:
        check_range("radar_range_noise", self.range_std, 0.0, 10.0, unit="m")
        check_range("radar_miss_prob", self.miss_prob, 0.0, 1.0)
        check_range("radar_false_alarm_prob", self.false_alarm_prob, 0.0, 1.0)

    @property
    def enabled(self) -> bool:
        return self.range_std > 0 or self.miss_prob > 0 or self.false_alarm_prob > 0


#: the most angular bins of the radar (``radar_bins``)
MAX_RADAR_BINS = 64


@dataclass(frozen=True)
class RadarConfig:
    """The crude radar: one cone along the velocity, split into ``bins`` angular bins."""

    range: float = 15.0  #: radar_range, m
    fov_deg: float = 40.0  #: radar_fov_deg, full angle of the sector / cone, degrees
    bins: int = 1  #: radar_bins across the field of view
    min_speed: float = 0.05  #: radar_min_speed: below this speed (m/s) the axis keeps its last direction
    noise: RadarNoise = field(default_factory=RadarNoise)

    def __post_init__(self) -> None:
        check_range("radar_range", self.range, 0.0, 200.0, lo_open=True, unit="m")
        check_range("radar_fov_deg", self.fov_deg, 0.0, 180.0, lo_open=True, hi_open=True, unit="deg")
        object.__setattr__(self, "bins", int(check_range("radar_bins", self.bins, 1, MAX_RADAR_BINS, integer=True)))
        check_range("radar_min_speed", self.min_speed, 0.0, 1.0, lo_open=True, unit="m/s")
        if not isinstance(self.noise, RadarNoise):
            raise ValueError(f"noise must be a RadarNoise, got {type(self.noise).__name__}")

    @property
    def half_angle(self) -> float:
        """Half the field of view, radians."""
        return math.radians(self.fov_deg) / 2.0


@dataclass(frozen=True)
class TaskConfig:
    """Goal and safety margins."""

    r_avoid: float = 1.0  #: preferred minimum distance to obstacles (cost below it), m
    goal_radius: float = 1.0  #: the goal is reached within this distance, m
    #: time limit, seconds of flight: truncation after round(max_flight_time / dt) steps (inf: none)
    max_flight_time: float = 100.0

    def __post_init__(self) -> None:
        check_range("r_avoid", self.r_avoid, 0.0, 20.0, unit="m")
        check_range("goal_radius", self.goal_radius, 0.0, 50.0, lo_open=True, unit="m")
        t = self.max_flight_time
        if not (isinstance(t, float) and t == math.inf):
            check_range("max_flight_time", t, 0.0, 1e6, lo_open=True, unit="s (or inf for no limit)")

    def max_steps(self, dt: float) -> int | None:
        """Steps of ``dt`` seconds before truncation, at least 1; None without a time limit."""
        if self.max_flight_time == math.inf:
            return None
        return max(1, int(round(self.max_flight_time / dt)))


@dataclass(frozen=True)
class RewardConfig:
    """Weights of the reward terms (see the env docstring)."""

    progress: float = 1.0  #: reward_progress: per metre of distance-to-goal reduction
    goal: float = 100.0  #: reward_goal: once, on reaching the goal
    collision: float = -100.0  #: reward_collision: once, on collision
    time: float = -0.01  #: reward_time: every step
    proximity: float = -0.1  #: reward_proximity: per step, times (r_avoid - clearance) / r_avoid when inside r_avoid

    def __post_init__(self) -> None:
        for f in fields(self):
            check_range(f"reward_{f.name}", getattr(self, f.name), -1e4, 1e4)
