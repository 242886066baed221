"""prototype"""

from __future__ import annotations

import math
from typing import Any, Optional

import numpy as np

from .avoidance import rotate_2d
from .policy import Perception, ReactivePolicy

GOAL, FOLLOW = 0.0, 1.0


def _unit(v):
    n = np.sqrt(np.einsum("ij,ij->i", v, v))
    return v / np.where(n > 1e-12, n, 1.0)[:, None], n


class WallFollow2DLaw(ReactivePolicy):
    """``wall_follow`` prototype. eq. 6. Errata followed: none."""

    name = "wall_follow"
    dims = (2,)
    paper = False
    state_size = 10  # mode, t_follow, q(2), v_prev(2), has_point, r_prev, rdot, prev_seen

    def __init__(self, *args: Any, clearance: float = 1.0, direction: str = "right", v_follow: Optional[float] = None,
                 gain: float = 1.0, max_steer_deg: float = 60.0, leave_margin_deg: float = 5.0, orbit_gain: float = 1.0,
                 lookahead: float = 1.0, rate_tau: float = 0.1, min_follow: float = 1.0, speed_floor: float = 0.2,
                 **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        v_max = self.config.vehicle.v_max
        self.clearance = float(clearance)
        self.turn_direction = direction
        self._sigma = 1.0 if direction == "right" else -1.0
        self.v_follow = 0.8 * v_max if v_follow is None else float(v_follow)
        self.gain = float(gain)
        self.orbit_gain = float(orbit_gain)
        self.max_steer = math.radians(max_steer_deg)
        self.leave_margin = math.radians(leave_margin_deg)
        self.half = self.config.radar.half_angle
        self.lookahead = float(lookahead)
        self.rate_tau = float(rate_tau)
        self.min_follow = float(min_follow)
        self.speed_floor = float(speed_floor)
        self.r_follow = self.clearance / math.sin(self.half)
        self.v_orbit = min(self.v_follow, 0.8 * math.sqrt(self.config.vehicle.a_max * self.clearance))

    def _command(self, p: Perception, state: np.ndarray, draws: np.ndarray):
        veh = self.config.vehicle
        sg = self._sigma
        st = state.copy()
        mode = st[:, 0]
        q = st[:, 2:4]
        vp = st[:, 4:6]
        has = st[:, 6] > 0.5
        q -= (vp + p.velocity) * (veh.dt / 2.0)  # dead reckoning of the remembered return
        st[:, 4:6] = p.velocity
        h, _ = _unit(p.axis)
        r = p.r0
        # the return on the wall-side edge of the cone
        edge = rotate_2d(h, -sg * self.half)
        seen = p.detected
        near = seen & (r <= 2.0 * self.r_follow)
        q[near] = r[near, None] * edge[near]
        has |= near
        has &= np.einsum("ij,ij->i", q, q) <= (2.0 * self.r_follow) ** 2
        # range rate, low-passed; a jump (another object) restarts it
        r_prev, rdot, prev_seen = st[:, 7], st[:, 8], st[:, 9] > 0.5
        raw = (r - r_prev) / veh.dt
        smooth = seen & prev_seen & (np.abs(r - r_prev) < 2.0 * veh.v_max * veh.dt + 0.02)
        a = min(1.0, veh.dt / self.rate_tau)
        rdot = np.where(smooth, rdot + a * (raw - rdot), 0.0)
        st[:, 7], st[:, 8], st[:, 9] = r, rdot, seen
        g, _ = _unit(p.goal_vector)
        cross = h[:, 0] * g[:, 1] - h[:, 1] * g[:, 0]
        enter = (mode == GOAL) & p.active & (r <= self.r_follow + p.r_cr)
        st[enter, 1] = 0.0
        mode[enter] = FOLLOW
        st[mode == FOLLOW, 1] += veh.dt
        free = sg * cross < -math.sin(self.leave_margin)
        clear = ~seen | (r > self.r_follow + p.r_cr + self.clearance)
        leave = (mode == FOLLOW) & (st[:, 1] > self.min_follow) & free & clear
        mode[leave] = GOAL
        st[:, 0] = mode
        st[:, 6] = has
        # reading-based steering on the predicted range
        r_pred = r + self.lookahead * np.minimum(rdot, 0.0)
        e = (r_pred - self.r_follow) / self.r_follow
        delta = np.clip(self.gain * e, -math.pi / 2.0, self.max_steer)  # > 0: toward the wall side
        c_lo = 0.5 * self.clearance
        speed = self.v_follow * np.clip((r - c_lo) / (self.r_follow - c_lo), self.speed_floor, 1.0)
        d = rotate_2d(h, -sg * delta)
        # orbit of the remembered return when nothing is in sight
        qh, qn = _unit(q)
        t = rotate_2d(qh, sg * math.pi / 2.0)
        phi = np.clip(self.orbit_gain * (qn - self.clearance) / self.clearance, -self.max_steer, self.max_steer)
        d_orb = rotate_2d(t, -sg * phi)
        orbit = ~seen & has
        d[orbit] = d_orb[orbit]
        speed[orbit] = self.v_orbit
        v_cmd = p.v_mod.copy()
        f = mode == FOLLOW
        v_cmd[f] = speed[f, None] * d[f]
        return v_cmd, st
