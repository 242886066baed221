"""Closed forms and fixed settings of the paper's laws that the claims, tables and plots share.

* :func:`rest_angle_deg` / :func:`rest_extent` -- the turn law's rest point at a wall;
* :func:`cycle_speed` / :func:`cycle_angle` -- the period-2 cycle of a sampled law
  (:mod:`radar_avoid_gym.baselines.avoidance`);
* the random law's trigger speed :data:`V_MIN` (m/s) and the turn fraction :data:`TURN_FRACTION`.
"""

from __future__ import annotations

import math

from radar_avoid_gym.baselines.avoidance import cycle_angle, cycle_speed

__all__ = ["TURN_FRACTION", "V_MIN", "cycle_angle", "cycle_speed", "rest_angle_deg", "rest_extent"]

#: The paper's trigger speed of the random law (m/s) and the turn magnitude fraction (v_mag / v_max).
V_MIN = 0.1
TURN_FRACTION = 0.95


# ---------------------------------------------------------------------------- closed forms
def rest_angle_deg(v_mag_fraction: float = TURN_FRACTION) -> float:
    """phi* (deg): the turn law's rest angle between the goal direction and ``e0``, ``sin(phi*) = v_mag / v_max``."""
    return math.degrees(math.asin(v_mag_fraction))


def rest_extent(bearing_deg: float, goal_beyond: float, v_mag_fraction: float = TURN_FRACTION) -> float:
    """E* (m): the wall extent past the crossing beyond which the turn law comes to rest.

    Sliding along a wall (radar axis along it), the turn law stops where the goal is ``phi*`` off
    the wall's direction, i.e. ``goal_beyond / tan(phi*)`` short of the goal's foot on the wall;
    the foot lies ``goal_beyond * tan(beta)`` past the crossing (``beta``: the goal's bearing off
    the wall normal toward the turn side, ``goal_beyond``: the goal's distance behind the wall).
    """
    phi = math.radians(rest_angle_deg(v_mag_fraction))
    return goal_beyond * (math.tan(math.radians(bearing_deg)) - 1.0 / math.tan(phi))
