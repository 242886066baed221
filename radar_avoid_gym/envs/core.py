"""The one batched simulation core: dynamics, swept collision, radar, reward, for B vehicles.

The single environment runs it with B = 1; the vector environment with B = N.
Neither re-implements any of it. Each vehicle flies in its own field (its own
:class:`~radar_avoid_gym.geometry.world.World`); the core stacks them into one
world so that every query is one batched call.

Step, for every vehicle at once (world frame, metres, seconds):

1. the action is sanitised (non-finite rows become a zero command) and
   norm-saturated: v_cmd = v_max * a / max(1, |a|);
2. the paper's acceleration loop and the limited double integrator
   (:mod:`radar_avoid_gym.dynamics`) give the new position and velocity;
3. the swept collision test runs from the old to the new position (only where
   the previous clearance does not already rule a contact out); on contact the
   vehicle stops at the first contact point and the episode terminates;
4. the radar axis follows the velocity (:func:`radar_avoid_gym.radar.update_axis`),
   the radar scans, noise is added if configured;
5. clearance, goal distance, reward terms, termination.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import numpy as np

from ..config import RadarConfig, RewardConfig, TaskConfig, VehicleConfig
from ..dynamics import saturate_norm, tracking_step
from ..geometry.world import World
from ..observation import ObservationLayout
from ..radar import Radar, update_axis

#: Names of the reward terms, in ``info["reward_terms"]``.
REWARD_TERMS = ("progress", "time", "proximity", "goal", "collision")


@dataclass
class StepOutput:
    """Per-vehicle results of one core step (arrays of length B)."""

    reward: np.ndarray
    terms: dict[str, np.ndarray]
    terminated: np.ndarray
    success: np.ndarray
    collision: np.ndarray
    action_invalid: np.ndarray


class RadarAvoidCore:
    """Batched state and physics of ``num_envs`` vehicles.

    :param dim: 2 or 3.
    :param num_envs: batch size B.
    :param vehicle: dynamics limits, time constants, radius, control period.
    :param radar: the sensor.
    :param task: r_avoid and goal radius.
    :param reward: reward weights.
    """

    def __init__(
        self,
        dim: int,
        num_envs: int,
        vehicle: VehicleConfig,
        radar: RadarConfig,
        task: TaskConfig,
        reward: RewardConfig,
    ) -> None:
        self.dim, self.num_envs = dim, num_envs
        self.vehicle, self.radar_config, self.task, self.reward_config = vehicle, radar, task, reward
        self.radar = Radar(radar)
        self.layout = ObservationLayout(dim, radar.bins, radar.range, vehicle.v_max)
        b = num_envs
        self.position = np.zeros((b, dim))
        self.velocity = np.zeros((b, dim))
        self.acceleration = np.zeros((b, dim))
        self.axis = np.zeros((b, dim))
        self.axis[:, 0] = 1.0
        self.start = np.zeros((b, dim))
        self.goal = np.zeros((b, dim))
        self.ranges = np.full((b, radar.bins), radar.range)
        self.true_ranges = self.ranges.copy()
        self.center_clearance = np.full(b, radar.range)
        self.goal_distance = np.zeros(b)
        self.worlds: list[Optional[World]] = [None] * b
        self._stacked: Optional[World] = None
        self.rngs: list[np.random.Generator] = [np.random.default_rng(0) for _ in range(b)]
        self._index = np.arange(b)

    # ------------------------------------------------------------------ fields and resets
    @property
    def world(self) -> World:
        """The world answering queries for all B vehicles (query with ``world_index``)."""
        if self._stacked is None:
            if any(w is None for w in self.worlds):
                raise RuntimeError("every vehicle needs a field before the core can step: call reset")
            self._stacked = self.worlds[0] if self.num_envs == 1 else World.stack(self.worlds)
        return self._stacked

    def set_field(self, i: int, world: World, start: np.ndarray, goal: np.ndarray) -> None:
        """Put vehicle ``i`` into ``world`` with a start and goal (m); call :meth:`reset_vehicles` after."""
        if world.dim != self.dim:
            raise ValueError(f"a {world.dim}D world cannot serve a {self.dim}D environment")
        if self.worlds[i] is not world:
            self.worlds[i] = world
            self._stacked = None
        self.start[i] = start
        self.goal[i] = goal

    def reset_vehicles(self, idx: np.ndarray) -> None:
        """Place vehicles ``idx`` at rest at their start, radar pointing at the goal, and sense."""
        idx = np.asarray(idx, dtype=np.int64)
        self.position[idx] = self.start[idx]
        self.velocity[idx] = 0.0
        self.acceleration[idx] = 0.0
        to_goal = self.goal[idx] - self.start[idx]
        n = np.linalg.norm(to_goal, axis=1)
        default = np.zeros(self.dim)
        default[0] = 1.0
        self.axis[idx] = np.where(n[:, None] > 0, to_goal / np.where(n > 0, n, 1.0)[:, None], default)
        self.goal_distance[idx] = n
        self._sense(idx)

    def _sense(self, idx: np.ndarray) -> None:
        world = self.world
        pos = self.position[idx]
        self.true_ranges[idx] = self.radar.scan(world, idx, pos, self.axis[idx])
        self.ranges[idx] = self.radar.add_noise(self.true_ranges[idx], [self.rngs[i] for i in idx])
        self.center_clearance[idx] = world.clearance(pos, world_index=idx, max_distance=self.radar_config.range)

    # ------------------------------------------------------------------ step
    def step(self, actions: np.ndarray) -> StepOutput:
        """Advance all vehicles by one control period with normalised actions (B, dim)."""
        veh, task, rw = self.vehicle, self.task, self.reward_config
        a = np.asarray(actions, dtype=float).reshape(self.num_envs, self.dim)
        invalid = ~np.all(np.isfinite(a), axis=1)
        a = np.where(invalid[:, None], 0.0, a)
        v_cmd = veh.v_max * saturate_norm(a, 1.0)
        old = self.position
        new, vel, acc = tracking_step(old, self.velocity, v_cmd, veh.dt, veh.v_max, veh.a_max, veh.tau_v)

        # continuous collision, only where the last clearance leaves room for a contact
        step_len = np.linalg.norm(new - old, axis=1)
        check = self.center_clearance - veh.radius <= step_len + 1e-9
        collision = np.zeros(self.num_envs, dtype=bool)
        if check.any():
            idx = self._index[check]
            hit, frac = self.world.swept_collision(old[idx], new[idx], veh.radius, world_index=idx)
            if hit.any():
                hi = idx[hit]
                new[hi] = old[hi] + frac[hit][:, None] * (new[hi] - old[hi])
                vel[hi] = 0.0
                collision[hi] = True
        self.position, self.velocity, self.acceleration = new, vel, acc
        self.axis = update_axis(self.axis, vel, self.radar_config.min_speed)
        self._sense(self._index)

        prev = self.goal_distance
        dist = np.linalg.norm(self.goal - new, axis=1)
        self.goal_distance = dist
        success = (dist <= task.goal_radius) & ~collision
        clearance = self.center_clearance - veh.radius
        if task.r_avoid > 0:
            intrusion = np.clip((task.r_avoid - clearance) / task.r_avoid, 0.0, 1.0)
        else:
            intrusion = np.zeros(self.num_envs)
        terms = {
            "progress": rw.progress * (prev - dist),
            "time": np.full(self.num_envs, rw.time),
            "proximity": rw.proximity * intrusion,
            "goal": rw.goal * success,
            "collision": rw.collision * collision,
        }
        reward = sum(terms.values())
        return StepOutput(reward, terms, collision | success, success, collision, invalid)

    # ------------------------------------------------------------------ views
    def observation(self, idx: Optional[np.ndarray] = None) -> np.ndarray:
        """Observations (B, size) float32 in the layout of :class:`ObservationLayout`."""
        s = slice(None) if idx is None else idx
        return self.layout.build(self.ranges[s], self.axis[s], self.velocity[s], self.position[s], self.goal[s])

    def clearance(self) -> np.ndarray:
        """Hull clearance (m): distance from the vehicle surface to the nearest obstacle, capped at radar range."""
        return self.center_clearance - self.vehicle.radius

    def cost(self) -> np.ndarray:
        """1.0 while the hull clearance is below r_avoid, else 0.0."""
        return (self.clearance() < self.task.r_avoid).astype(float)

