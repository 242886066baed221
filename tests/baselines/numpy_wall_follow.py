"""Reference oracle: the ``wall_follow`` law (2D) as it was written in vectorised numpy, before it
was compiled (:func:`radar_avoid_gym.baselines.kernels.wall_follow_2d`).

The functions take a :class:`~radar_avoid_gym.baselines.wall_follow.WallFollow2DLaw` for its
parameters (the attributes the class sets: ``clearance``, ``r_follow``, ``v_orbit``, ``_sigma``, ...):

* :func:`command`: the velocity command (B, 2) in m/s and the new state -- the former
  ``WallFollow2DLaw._command``, on a :class:`~radar_avoid_gym.baselines.policy.Perception`;
* :func:`predict`: the former ``predict`` on top of it, with the numpy perception of
  :mod:`numpy_laws`.

World frame (x east, y north), metres, seconds, m/s; angles in radians.
"""

from __future__ import annotations

import math
from typing import Any, Optional

import numpy as np
from numpy_laws import perceive

from radar_avoid_gym.baselines.avoidance import rotate_2d
from radar_avoid_gym.baselines.policy import ACTION_NORM_LIMIT, Perception
from radar_avoid_gym.dynamics import saturate_norm

GOAL, FOLLOW = 0.0, 1.0


def _unit(v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    n = np.sqrt(np.einsum("ij,ij->i", v, v))
    return v / np.where(n > 1e-12, n, 1.0)[:, None], n


def command(law: Any, p: Perception, state: np.ndarray, draws: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The law's velocity commands (B, 2) in m/s and its new state (B, 10); ``state`` is not modified."""
    veh = law.config.vehicle
    sg = law._sigma
    st = state.copy()
    mode = st[:, 0]
    q = st[:, 2:4]
    has = st[:, 6] > 0.5
    # the remembered return, carried by dead reckoning (the env's trapezoidal step)
    q -= (st[:, 4:6] + p.velocity) * (veh.dt / 2.0)
    st[:, 4:6] = p.velocity
    h, _ = _unit(p.axis)
    r = p.r0
    seen = p.detected
    m_range = 2.0 * law.r_follow
    near = seen & (r <= m_range)
    edge = rotate_2d(h, -sg * law.half_angle)  # the cone's edge on the wall side
    q[near] = r[near, None] * edge[near]
    has = (has | near) & (np.einsum("ij,ij->i", q, q) <= m_range * m_range)
    # range rate, low-passed; a jump (another obstacle, or none) restarts it
    r_prev, rate, prev_seen = st[:, 7], st[:, 8], st[:, 9] > 0.5
    smooth = seen & prev_seen & (np.abs(r - r_prev) < 2.0 * veh.v_max * veh.dt + 0.02)
    a = min(1.0, veh.dt / law.rate_tau)
    rate = np.where(smooth, rate + a * ((r - r_prev) / veh.dt - rate), 0.0)
    st[:, 7], st[:, 8], st[:, 9] = r, rate, seen
    # mode switches
    g, _ = _unit(p.goal_vector)
    goal_left = h[:, 0] * g[:, 1] - h[:, 1] * g[:, 0]  # sin of the goal's angle ccw from the axis
    enter = (mode == GOAL) & p.active & (r <= law.r_follow + p.r_cr)
    st[enter, 1] = 0.0
    mode[enter] = FOLLOW
    st[mode == FOLLOW, 1] += veh.dt
    free = sg * goal_left < -math.sin(math.radians(law.leave_margin_deg))
    clear = ~seen | (r > law.r_follow + p.r_cr + law.clearance)
    leave = (mode == FOLLOW) & (st[:, 1] > law.min_follow) & free & clear
    mode[leave] = GOAL
    st[:, 0] = mode
    st[:, 2:4] = q
    st[:, 6] = has
    # FOLLOW: steer the predicted range to r_follow (delta > 0: toward the wall side)
    r_pred = r + law.lookahead * np.minimum(rate, 0.0)
    delta = np.clip(law.gain * (r_pred - law.r_follow) / law.r_follow, -math.pi / 2.0, math.radians(law.max_steer_deg))
    c_lo = 0.5 * law.clearance
    speed = law.v_follow * np.clip((r - c_lo) / (law.r_follow - c_lo), law.speed_floor, 1.0)
    d = rotate_2d(h, -sg * delta)
    # nothing in sight: orbit the remembered return at the clearance
    qh, qn = _unit(q)
    tangent = rotate_2d(qh, sg * math.pi / 2.0)
    phi = np.clip(
        law.orbit_gain * (qn - law.clearance) / law.clearance,
        -math.radians(law.max_steer_deg),
        math.radians(law.max_steer_deg),
    )
    orbit = ~seen & has
    d[orbit] = rotate_2d(tangent, -sg * phi)[orbit]
    speed[orbit] = law.v_orbit
    v_cmd = p.v_mod.copy()
    f = mode == FOLLOW
    v_cmd[f] = speed[f, None] * d[f]
    return v_cmd, st


def predict(
    law: Any,
    observation: np.ndarray,
    state: Optional[np.ndarray] = None,
    episode_start: Optional[np.ndarray] = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(actions, state, v_cmd)``: the former ``predict`` (numpy perception and command) and the
    float64 commands (m/s) before cleaning and saturation."""
    obs = np.asarray(observation)
    single = obs.ndim == 1
    obs2 = obs.reshape(-1, law.layout.size)
    st = law._prepare_state(state, episode_start, len(obs2))
    v_cmd, new_state = command(law, perceive(law, obs2), st, np.zeros((len(obs2), 0)))
    clean = np.where(np.isfinite(v_cmd), v_cmd, 0.0)
    actions = saturate_norm(clean / law.config.vehicle.v_max, ACTION_NORM_LIMIT).astype(np.float32)
    return (actions[0] if single else actions), new_state, v_cmd
