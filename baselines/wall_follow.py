"""``wall_follow`` (2D): a wall-following reactive law with a short radar memory -- NOT one of the
paper's laws.

The paper's ``turn`` slides along a long wall ever slower (the creep: at fig. 7 it crawls at
about 0.11 m/s, 0.37 m from the wall, when the 100 s run out) because with one radar bin the
wall is reported along the velocity, so eq. 6 removes the very component of the command that
carries the vehicle along the wall. ``wall_follow`` does not apply eq. 6 once it follows a wall:
it steers the radar's range reading to the value a straight wall at the set clearance gives when
the vehicle flies parallel to it, and flies at a set speed.

This module holds the law only. The study that measures it (fig. 7, the seeded wall family, the
forest) is :mod:`radar_avoid_gym.wall_follow_study`::

    python -m radar_avoid_gym.wall_follow_study --out out/wall_follow

Frames and units: world frame (x east, y north), metres, seconds, m/s; angles in radians unless
a name ends in ``_deg``.
"""

from __future__ import annotations

import math
from numbers import Real
from typing import Any

import numpy as np

from . import kernels
from .kernels import FOLLOW, GOAL  # the modes of the law (column 0 of its state): 0.0, 1.0
from .policy import ReactivePolicy

__all__ = [
    "FOLLOW",
    "GOAL",
    "STATE_COLUMNS",
    "WallFollow2DLaw",
]

#: Columns of the state: mode, time in FOLLOW (s), remembered return (x, y) relative to the vehicle
#: (m), previous velocity (x, y) (m/s), memory valid (0/1), previous range (m), filtered range
#: rate (m/s), previous range was a detection (0/1).
STATE_COLUMNS = (
    "mode",
    "t_follow",
    "return_x",
    "return_y",
    "v_prev_x",
    "v_prev_y",
    "has_return",
    "r_prev",
    "r_rate",
    "prev_seen",
)


def _real(
    name: str, value: Any, lo: float, hi: float, *, lo_open: bool = False, hi_open: bool = False, unit: str = ""
) -> float:
    """``value`` as a float in the stated interval, else ``ValueError`` naming ``name`` and the interval."""
    interval = f"{'(' if lo_open else '['}{lo:g}, {hi:g}{')' if hi_open else ']'}"
    ok = isinstance(value, Real) and not isinstance(value, bool)
    v = float(value) if ok else math.nan
    if ok and math.isfinite(v):
        ok = (v > lo if lo_open else v >= lo) and (v < hi if hi_open else v <= hi)
    else:
        ok = False
    if not ok:
        raise ValueError(f"{name} must be a real number in {interval}{' ' + unit if unit else ''}, got {value!r:.80}")
    return v


class WallFollow2DLaw(ReactivePolicy):
    """``wall_follow`` (2D) -- NOT one of the paper's laws: follow a wall it has seen at a set
    clearance, and leave it when the goal is clear. It removes the creep of the paper's ``turn``.

    Two modes (kept per environment in the recurrent state, reset at ``episode_start``):

    * GOAL: eqs. 6-8 (``v_cmd = v_mod``, the basic modification of every law). When eq. 6 acts
      and the range is within ``r_f + r_cr`` (``r_cr`` of eq. 8) -> FOLLOW.
    * FOLLOW, the obstacle on the left for ``direction="right"`` (the paper's right turn), on the
      right for ``"left"``. ``r_f = clearance / sin(theta / 2)`` is the range the radar reports
      of a straight wall at ``clearance`` flown parallel to it (the wall meets the cone's edge;
      theta: the FOV). The command is ``v_follow`` along the radar axis turned by
      ``delta = clip(gain (r_p - r_f) / r_f, -90 deg, max_steer_deg)`` toward the wall side,
      where ``r_p = r + lookahead min(dr/dt, 0)`` is the range predicted from the range rate
      (an obstacle met head on turns the vehicle away before it is close); the speed falls
      linearly from ``v_follow`` at ``r_f`` to ``speed_floor v_follow`` at ``clearance / 2``.
      With nothing in sight the vehicle orbits the remembered return at ``clearance`` (tangent
      plus ``orbit_gain`` radial correction, at ``min(v_follow, 0.8 sqrt(a_max clearance))``),
      which rounds a wall's end; without a remembered return it turns toward the wall side.
      Leave -> GOAL after ``min_follow`` s in FOLLOW when the goal lies more than
      ``leave_margin_deg`` on the free side of the radar axis and nothing is in sight within
      ``r_f + r_cr + clearance``.

    What it remembers (its state, :data:`STATE_COLUMNS`), from past observations only:

    * the last return within ``2 r_f``, as a point: range ``r`` at the bearing of the cone's
      edge on the wall side (where a wall beside the vehicle meets the cone), kept relative to
      the vehicle by dead reckoning on the observed velocity, ``dx = (v_prev + v) dt / 2`` (the
      env's trapezoidal step); forgotten beyond ``2 r_f``;
    * the previous range and a low-passed range rate (time constant ``rate_tau``), reset when
      the range jumps (another obstacle, or none);
    * the previous velocity, the mode and the time spent in FOLLOW.

    It reads the radar as one cone: the smallest range over all bins and the radar axis (the
    bins' bearings are not used). Only the observation and the env's constants (``dt``,
    ``v_max``, ``a_max``, the FOV and range) are used. Deterministic (no draws). The command is
    compiled (:func:`.kernels.wall_follow_2d`), one row at a time, for a batch or one observation.

    Errata followed: those of eqs. 6-8 in GOAL mode (eq. 6 with ``e0``; eq. 8 with ``v . e0``
    clipped at 0); FOLLOW uses none of the paper's equations.

    :param clearance: distance to keep from a followed wall (m), in (0, 0.9 range sin(theta / 2)).
    :param direction: ``"right"`` (default: turn right, the wall on the left) or ``"left"``.
    :param v_follow: following speed (m/s), in (0, v_max], default ``0.8 v_max``.
    :param gain: steering gain (rad per relative range error), in (0, 10], default 1.
    :param max_steer_deg: largest steering toward the wall side (deg), in (0, 90], default 60.
    :param leave_margin_deg: how far the goal must lie on the free side to leave (deg), in [0, 45), default 5.
    :param orbit_gain: radial gain of the orbit (rad per relative distance error), in (0, 10], default 1.
    :param lookahead: horizon of the range prediction (s), in [0, 10], default 1.
    :param rate_tau: time constant of the range-rate filter (s), in [dt, 10], default 0.1.
    :param min_follow: least time in FOLLOW before leaving (s), in [0, 100], default 1.
    :param speed_floor: least speed as a fraction of ``v_follow`` close to the wall, in (0, 1], default 0.2.
    """

    name = "wall_follow"
    dims = (2,)
    paper = False
    state_size = len(STATE_COLUMNS)
    law_kernel = kernels.WALL_FOLLOW_2D

    def __init__(
        self,
        *args: Any,
        clearance: float = 1.0,
        direction: str = "right",
        v_follow: float | None = None,
        gain: float = 1.0,
        max_steer_deg: float = 60.0,
        leave_margin_deg: float = 5.0,
        orbit_gain: float = 1.0,
        lookahead: float = 1.0,
        rate_tau: float = 0.1,
        min_follow: float = 1.0,
        speed_floor: float = 0.2,
        **kwargs: Any,
    ) -> None:
        super().__init__(*args, **kwargs)
        veh, radar = self.config.vehicle, self.config.radar
        self.half_angle = float(radar.half_angle)
        c_hi = 0.9 * radar.range * math.sin(self.half_angle)
        self.clearance = _real("clearance", clearance, 0.0, c_hi, lo_open=True, hi_open=True, unit="m")
        if direction not in ("right", "left"):
            raise ValueError(f"direction must be one of ('right', 'left'), got {direction!r:.80}")
        self.turn_direction = direction
        self._sigma = 1.0 if direction == "right" else -1.0
        self.v_follow = _real(
            "v_follow", 0.8 * veh.v_max if v_follow is None else v_follow, 0.0, veh.v_max, lo_open=True, unit="m/s"
        )
        self.gain = _real("gain", gain, 0.0, 10.0, lo_open=True)
        self.max_steer_deg = _real("max_steer_deg", max_steer_deg, 0.0, 90.0, lo_open=True, unit="deg")
        self.leave_margin_deg = _real("leave_margin_deg", leave_margin_deg, 0.0, 45.0, hi_open=True, unit="deg")
        self.orbit_gain = _real("orbit_gain", orbit_gain, 0.0, 10.0, lo_open=True)
        self.lookahead = _real("lookahead", lookahead, 0.0, 10.0, unit="s")
        self.rate_tau = _real("rate_tau", rate_tau, veh.dt, 10.0, unit="s")
        self.min_follow = _real("min_follow", min_follow, 0.0, 100.0, unit="s")
        self.speed_floor = _real("speed_floor", speed_floor, 0.0, 1.0, lo_open=True)
        #: range of a straight wall at ``clearance`` flown parallel to it (m)
        self.r_follow = self.clearance / math.sin(self.half_angle)
        #: speed of the orbit of a remembered return (m/s)
        self.v_orbit = min(self.v_follow, 0.8 * math.sqrt(veh.a_max * self.clearance))

    def _params(self) -> dict[str, Any]:
        return {
            "clearance": self.clearance,
            "direction": self.turn_direction,
            "v_follow": self.v_follow,
            "gain": self.gain,
            "max_steer_deg": self.max_steer_deg,
            "leave_margin_deg": self.leave_margin_deg,
            "orbit_gain": self.orbit_gain,
            "lookahead": self.lookahead,
            "rate_tau": self.rate_tau,
            "min_follow": self.min_follow,
            "speed_floor": self.speed_floor,
        }

    def _kernel_params(self) -> dict[str, float]:
        # the edge's turn as :func:`.avoidance.rotate_2d` computes it (numpy's cos and sin)
        edge = -self._sigma * self.half_angle
        return {
            "side": self._sigma,
            "clearance": self.clearance,
            "r_follow": self.r_follow,
            "v_follow": self.v_follow,
            "v_orbit": self.v_orbit,
            "steer_gain": self.gain,
            "max_steer": math.radians(self.max_steer_deg),
            "leave_sin": math.sin(math.radians(self.leave_margin_deg)),
            "orbit_gain": self.orbit_gain,
            "lookahead": self.lookahead,
            "rate_tau": self.rate_tau,
            "min_follow": self.min_follow,
            "speed_floor": self.speed_floor,
            "edge_cos": float(np.cos(edge)),
            "edge_sin": float(np.sin(edge)),
        }
