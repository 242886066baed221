"""Reference oracle: the numpy core as it was before the fused kernel (on the numpy OracleWorld).

The one batched simulation core: dynamics, swept collision, radar, reward, for B vehicles.

The single environment runs it with B = 1; the vector environment with B = N.
Neither re-implements any of it. Each vehicle flies in its own field (its own
:class:`~radar_avoid_gym.geometry.world.World`); a :class:`WorldTable` stacks
them so that every query is one batched call.

Step, for every vehicle at once (world frame, metres, seconds):

1. the action is sanitised (non-finite rows become a zero command) and
   norm-saturated: v_cmd = v_max * a / max(1, |a|);
2. the paper's acceleration loop and the limited double integrator
   (:mod:`radar_avoid_gym.dynamics`) give the new position and velocity;
3. the swept collision test runs from the old to the new position (only where
   the previous clearance does not already rule a contact out); on contact the
   vehicle stops at the first contact point and the episode terminates;
4. the radar axis follows the velocity (:func:`radar_avoid_gym.radar.update_axis`);
   vehicles named in ``reset`` are put back at their start instead (the
   next-step autoreset of the vector env), so that
5. one radar scan and one clearance query serve every vehicle; noise is added
   if configured;
6. goal distance, reward terms, termination.

Randomness: vehicle ``i`` draws its radar noise only from ``rngs[i]``; the
environments draw fields from the same generator, in the order a single
environment does (field at reset, then noise at every sensing).
"""

from __future__ import annotations

import math
import sys
from pathlib import Path
from dataclasses import dataclass
from typing import Callable, Optional, Sequence

import numpy as np

from radar_avoid_gym.config import RadarConfig, RewardConfig, TaskConfig, VehicleConfig
from radar_avoid_gym.dynamics import saturate_norm, tracking_step

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "geometry"))
from numpy_oracle import OracleWorld as World  # noqa: E402
from radar_avoid_gym.observation import ObservationLayout
from radar_avoid_gym.radar import Radar, update_axis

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


# ---------------------------------------------------------------------- the worlds of B vehicles
def _stack_distinct(worlds: Sequence[World]) -> tuple[World, list[World], np.ndarray]:
    """(one World for all, the distinct worlds in it, the slot of each input); a lone world is used as is."""
    distinct: list[World] = []
    slot_of: dict[int, int] = {}
    slots = np.empty(len(worlds), dtype=np.int64)
    for k, w in enumerate(worlds):
        s = slot_of.get(id(w))
        if s is None:
            s = slot_of[id(w)] = len(distinct)
            distinct.append(w)
        slots[k] = s
    return (distinct[0] if len(distinct) == 1 else World.stack(distinct)), distinct, slots


class WorldTable:
    """The World of each of B vehicles, stacked so that one call answers a query for all of them.

    ``World.stack`` costs time linear in the obstacles of all the worlds it stacks,
    so giving one vehicle a new world must not restack all B. Queries are answered
    from two stacks:

    * ``main``: the distinct worlds of all vehicles when it was last built;
    * ``recent``: the worlds given since then, for those vehicles only; it is
      rebuilt lazily, at the first query after a change, so a vector step that
      resets several sub-environments rebuilds it once.

    When more than ``restack_threshold`` vehicles have a world outside ``main``,
    ``main`` is rebuilt with all of them and ``recent`` empties. With r new worlds
    per step the cost per step is about ``threshold / 2 + r * B / threshold``
    single-world stacks; the default threshold sqrt(2 B) balances that for r = 1.
    A World object shared by several vehicles (a fixed field) is stacked once.

    :param n: number of vehicles B.
    :param restack_threshold: see above; default ``round(sqrt(2 n))`` (0 for one vehicle).
    """

    def __init__(self, n: int, restack_threshold: Optional[int] = None) -> None:
        if restack_threshold is None:
            restack_threshold = 0 if n == 1 else max(1, int(round(math.sqrt(2 * n))))
        self.n = n
        self.restack_threshold = int(restack_threshold)
        self.worlds: list[Optional[World]] = [None] * n
        self._main: Optional[World] = None
        self._main_worlds: list[World] = []  # keeps the ids in _main_ids alive and unique
        self._main_ids: dict[int, int] = {}
        self._main_slot = np.zeros(n, dtype=np.int64)
        self._fresh = np.ones(n, dtype=bool)  # world not in main
        self._recent: Optional[World] = None
        self._recent_slot = np.zeros(n, dtype=np.int64)
        self._recent_valid = False
        #: how often each stack was built (for the perf report)
        self.main_builds = 0
        self.recent_builds = 0

    def __getitem__(self, i: int) -> Optional[World]:
        return self.worlds[i]

    def set(self, i: int, world: World) -> None:
        """Give vehicle ``i`` the world ``world`` (no stacking happens here)."""
        if self.worlds[i] is world:
            return
        self.worlds[i] = world
        slot = self._main_ids.get(id(world))
        if slot is not None:
            self._main_slot[i] = slot
            was_fresh, self._fresh[i] = self._fresh[i], False
        else:
            was_fresh, self._fresh[i] = True, True
        if was_fresh:
            self._recent_valid = False

    def _refresh(self, full: bool = False) -> None:
        if self._main is not None and not self._fresh.any():
            return
        fresh = np.flatnonzero(self._fresh)
        if self._main is None or full or len(fresh) > self.restack_threshold:
            if any(w is None for w in self.worlds):
                raise RuntimeError("every vehicle needs a field before the core can step: call reset")
            self._main, self._main_worlds, self._main_slot = _stack_distinct(self.worlds)  # type: ignore[arg-type]
            self._main_ids = {id(w): k for k, w in enumerate(self._main_worlds)}
            self._fresh[:] = False
            self._recent, self._recent_valid = None, True
            self.main_builds += 1
        elif not self._recent_valid:
            self._recent, _, slots = _stack_distinct([self.worlds[i] for i in fresh])  # type: ignore[misc]
            self._recent_slot[fresh] = slots
            self._recent_valid = True
            self.recent_builds += 1

    def groups(self, idx: np.ndarray) -> list[tuple[World, np.ndarray, Optional[np.ndarray]]]:
        """``(world, world_index, rows)`` covering vehicles ``idx``; ``rows`` (a mask over ``idx``) is None for all."""
        self._refresh()
        fresh = self._fresh[idx]
        if not fresh.any():
            return [(self._main, self._main_slot[idx], None)]  # type: ignore[list-item]
        if fresh.all():
            return [(self._recent, self._recent_slot[idx], None)]  # type: ignore[list-item]
        old = ~fresh
        return [(self._main, self._main_slot[idx[old]], old), (self._recent, self._recent_slot[idx[fresh]], fresh)]  # type: ignore[list-item]

    def stacked(self) -> tuple[World, np.ndarray]:
        """One World holding every vehicle's world, and the world index of each vehicle."""
        self._refresh(full=bool(self._fresh.any()))
        return self._main, self._main_slot.copy()  # type: ignore[return-value]


def _merge(parts: list, n: int):
    """Reassemble per-group query results (arrays or tuples of arrays) into rows 0..n-1."""
    first = parts[0][1]
    if isinstance(first, tuple):
        return tuple(_merge([(rows, r[k]) for rows, r in parts], n) for k in range(len(first)))
    out = np.empty((n,) + first.shape[1:], dtype=first.dtype)
    for rows, r in parts:
        out[rows] = r
    return out


#: Batches at least this large query the clearance in two stages (below it the extra call costs more).
_STAGED_CLEARANCE_MIN = 128


def _norm(u: np.ndarray) -> np.ndarray:
    return np.sqrt(np.einsum("ij,ij->i", u, u))


# ---------------------------------------------------------------------- the core
class RadarAvoidCore:
    """Batched state and physics of ``num_envs`` vehicles.

    :param dim: 2 or 3.
    :param num_envs: batch size B.
    :param vehicle: dynamics limits, time constants, radius, control period.
    :param radar: the sensor.
    :param task: r_avoid and goal radius.
    :param reward: reward weights.
    :param restack_threshold: see :class:`WorldTable`.
    """

    def __init__(
        self,
        dim: int,
        num_envs: int,
        vehicle: VehicleConfig,
        radar: RadarConfig,
        task: TaskConfig,
        reward: RewardConfig,
        restack_threshold: Optional[int] = None,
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
        self.worlds = WorldTable(b, restack_threshold)
        self.rngs: list[np.random.Generator] = [np.random.default_rng(0) for _ in range(b)]
        self._index = np.arange(b)
        self._default_axis = np.zeros(dim)
        self._default_axis[0] = 1.0

    # ------------------------------------------------------------------ fields and resets
    @property
    def world(self) -> World:
        """One World answering queries for all B vehicles (index it with :attr:`world_index`).

        For B = 1 it is the vehicle's own world. Prefer ``worlds[i]`` for one vehicle's field.
        """
        return self.worlds.stacked()[0]

    @property
    def world_index(self) -> np.ndarray:
        """World index of each vehicle in :attr:`world`."""
        return self.worlds.stacked()[1]

    def set_field(self, i: int, world: World, start: np.ndarray, goal: np.ndarray) -> None:
        """Put vehicle ``i`` into ``world`` with a start and goal (m); then reset it (:meth:`reset_vehicles`
        or ``step(..., reset=...)``)."""
        if world.dim != self.dim:
            raise ValueError(f"a {world.dim}D world cannot serve a {self.dim}D environment")
        self.worlds.set(i, world)
        self.start[i] = start
        self.goal[i] = goal

    def _place(self, idx: np.ndarray) -> None:
        """Vehicles ``idx`` at rest at their start, radar axis toward the goal (no sensing)."""
        self.position[idx] = self.start[idx]
        self.velocity[idx] = 0.0
        self.acceleration[idx] = 0.0
        to_goal = self.goal[idx] - self.start[idx]
        n = np.linalg.norm(to_goal, axis=1)
        self.axis[idx] = np.where(n[:, None] > 0, to_goal / np.where(n > 0, n, 1.0)[:, None], self._default_axis)
        self.goal_distance[idx] = n

    def reset_vehicles(self, idx: np.ndarray) -> None:
        """Place vehicles ``idx`` at rest at their start, radar pointing at the goal, and sense."""
        idx = np.asarray(idx, dtype=np.int64).reshape(-1)
        self._place(idx)
        self._sense(idx)

    # ------------------------------------------------------------------ batched queries
    def _query(self, fn: Callable, idx: np.ndarray, *arrays: np.ndarray):
        """``fn(world, world_index, *arrays)`` for vehicles ``idx``, one call per stack that holds their worlds."""
        groups = self.worlds.groups(idx)
        if len(groups) == 1:
            world, w, _ = groups[0]
            return fn(world, w, *arrays)
        return _merge([(rows, fn(world, w, *(a[rows] for a in arrays))) for world, w, rows in groups], len(idx))

    def _scan(self, world: World, w: np.ndarray, p: np.ndarray, e: np.ndarray) -> np.ndarray:
        # what Radar.scan does, on the oracle's own World (Radar.scan accepts the package's World only)
        c = self.radar.config
        return world.radar_scan(p, e, c.range, c.half_angle, c.bins, world_index=w)

    def _clearance(self, world: World, w: np.ndarray, p: np.ndarray) -> np.ndarray:
        cap = self.radar_config.range
        if len(p) < _STAGED_CLEARANCE_MIN:
            return world.clearance(p, world_index=w, max_distance=cap)
        # Exact in two stages: an answer below the first cap is the true clearance, the rest
        # search the full radius. In a forest most points have an obstacle within half the
        # radar range, and the small box visits a quarter of the cells (2x faster at B = 1024).
        out = world.clearance(p, world_index=w, max_distance=cap / 2.0)
        far = np.flatnonzero(out >= cap / 2.0)
        if len(far):
            out[far] = world.clearance(p[far], world_index=w[far], max_distance=cap)
        return out

    def _swept(self, world: World, w: np.ndarray, p0: np.ndarray, p1: np.ndarray):
        return world.swept_collision(p0, p1, self.vehicle.radius, world_index=w)

    def _sense(self, idx: Optional[np.ndarray]) -> None:
        """Radar ranges and centre clearance of vehicles ``idx`` (None: all)."""
        if idx is None:
            idx, rows = self._index, slice(None)
            pos, axis = self.position, self.axis
        else:
            rows = idx
            pos, axis = self.position[idx], self.axis[idx]
        true = self._query(self._scan, idx, pos, axis)
        self.true_ranges[rows] = true
        if self.radar_config.noise.enabled:
            self.ranges[rows] = self.radar.add_noise(true, [self.rngs[i] for i in idx])
        else:
            self.ranges[rows] = true
        self.center_clearance[rows] = self._query(self._clearance, idx, pos)

    # ------------------------------------------------------------------ step
    def step(self, actions: np.ndarray, reset: Optional[np.ndarray] = None) -> StepOutput:
        """Advance all vehicles by one control period with normalised actions (B, dim).

        :param reset: optional bool mask (B,): these vehicles ignore their action and are put
            back at rest at their start (their field must be set before); their outputs are
            zero reward and no termination. All vehicles are sensed in one batch.
        """
        veh, task, rw = self.vehicle, self.task, self.reward_config
        b = self.num_envs
        a = np.asarray(actions, dtype=float).reshape(b, self.dim)
        invalid = ~np.isfinite(a).all(axis=1)
        if invalid.any():
            a = np.where(invalid[:, None], 0.0, a)
        v_cmd = veh.v_max * saturate_norm(a, 1.0)
        old = self.position
        new, vel, acc = tracking_step(old, self.velocity, v_cmd, veh.dt, veh.v_max, veh.a_max, veh.tau_v)
        resetting = reset is not None and bool(np.any(reset))

        # continuous collision, only where the last clearance leaves room for a contact
        check = self.center_clearance - veh.radius <= _norm(new - old) + 1e-9
        if resetting:
            reset = np.asarray(reset, dtype=bool)
            check &= ~reset
            invalid &= ~reset
        collision = np.zeros(b, dtype=bool)
        if check.any():
            idx = self._index[check]
            hit, frac = self._query(self._swept, idx, old[idx], new[idx])
            if hit.any():
                hi = idx[hit]
                new[hi] = old[hi] + frac[hit][:, None] * (new[hi] - old[hi])
                vel[hi] = 0.0
                collision[hi] = True
        self.position, self.velocity, self.acceleration = new, vel, acc
        self.axis = update_axis(self.axis, vel, self.radar_config.min_speed)
        prev = self.goal_distance
        dist = np.linalg.norm(self.goal - new, axis=1)
        self.goal_distance = dist
        if resetting:
            ridx = self._index[reset]
            self._place(ridx)  # writes position, velocity, axis and goal_distance rows in place
            prev = np.where(reset, dist, prev)
        self._sense(None)

        success = (dist <= task.goal_radius) & ~collision
        clearance = self.center_clearance - veh.radius
        if task.r_avoid > 0:
            intrusion = np.clip((task.r_avoid - clearance) / task.r_avoid, 0.0, 1.0)
        else:
            intrusion = np.zeros(b)
        time_term = np.full(b, rw.time)
        if resetting:
            success &= ~reset
            intrusion[reset] = 0.0
            time_term[reset] = 0.0
        terms = {
            "progress": rw.progress * (prev - dist),
            "time": time_term,
            "proximity": rw.proximity * intrusion,
            "goal": rw.goal * success,
            "collision": rw.collision * collision,
        }
        reward = sum(terms.values())
        return StepOutput(reward, terms, collision | success, success, collision, invalid)

    # ------------------------------------------------------------------ views
    def render_frame(self, i: int, trail: np.ndarray, title: str = ""):
        """Vehicle ``i``'s state as a :class:`~radar_avoid_gym.render.RenderFrame` (``trail``: past positions, m)."""
        from ..render import RenderFrame

        world = self.worlds[i]
        return RenderFrame(
            dim=self.dim,
            shapes=world.shapes,
            ground=world.ground,
            position=self.position[i].copy(),
            velocity=self.velocity[i].copy(),
            radar_axis=self.axis[i].copy(),
            radar_ranges=self.ranges[i].copy(),
            radar_range=self.radar_config.range,
            radar_fov_deg=self.radar_config.fov_deg,
            goal=self.goal[i].copy(),
            start=self.start[i].copy(),
            trail=trail,
            goal_radius=self.task.goal_radius,
            vehicle_radius=self.vehicle.radius,
            title=title,
        )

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
