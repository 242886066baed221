"""The one batched simulation core: dynamics, swept collision, radar, reward, for B vehicles.

The single environment runs it with B = 1; the vector environment with B = N. Neither
re-implements any of it: a step is one call of the fused compiled kernel
(:func:`radar_avoid_gym.envs.step_kernel.core_kernel`) over the packed state buffer and the
fixed-slot world table (vehicle ``i`` flies in slot ``i``; giving it a new field writes that
slot only).

Step, for every vehicle at once (world frame, metres, seconds):

0. the moving obstacles of every field move by one ``dt`` (:mod:`radar_avoid_gym.moving`;
   the fields being reset keep their fresh start);
1. the action is sanitised (non-finite rows become a zero command) and
   norm-saturated: v_cmd = v_max * a / max(1, |a|) (an action whose squares overflow, up to
   entries of DBL_MAX, is divided by its largest entry before its norm is taken, so it
   saturates along its direction);
2. the paper's acceleration loop and the limited double integrator
   (:mod:`radar_avoid_gym.dynamics`) give the new position and velocity;
3. the swept collision test runs from the old to the new position (only where
   the previous clearance does not already rule a contact out), then against the moving
   rows of the vehicle's field in relative motion (moving obstacles, and the bodies of the
   other vehicles where several share a field, :meth:`RadarAvoidCore.set_groups`); on contact
   the vehicle stops at the first contact point and the episode terminates;
4. the radar axis follows the velocity (:func:`radar_avoid_gym.radar.update_axis`);
   vehicles named in ``reset`` are put back at their start instead (the
   next-step autoreset of the vector env);
5. the radar scan and the clearance (capped at the radar range); noise is added
   if configured (in Python, from each vehicle's own generator);
6. goal distance, reward terms, termination, and the observation.

Randomness: vehicle ``i`` draws its radar noise only from ``rngs[i]``; the
environments draw fields from the same generator, in the order a single
environment does (field at reset, then noise at every sensing).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Any, Callable, Optional

import numpy as np

from ..config import RadarConfig, RewardConfig, TaskConfig, VehicleConfig
from ..geometry.packed import SlotTable
from ..geometry.world import World
from ..observation import ObservationLayout
from ..radar import Radar
from ..moving import MovingSet
from .dynamic import DynamicTable
from .step_kernel import MODE_PLACE, MODE_STEP, Params, StateLayout, core_kernel, new_work

#: Names of the reward terms, in ``info["reward_terms"]``.
REWARD_TERMS = ("progress", "time", "proximity", "goal", "collision")
#: The state columns of the reward terms, in the order of :data:`REWARD_TERMS`.
_TERM_COLUMNS = ("progress", "time", "proximity", "goal_term", "collision_term")
#: Every step info key, in order, with how :func:`build_info` reads it and the state field it reads:
#: "copy" the field as it is (position m, velocity m/s, radar ranges m, unit radar axis, goal distance m);
#: "clearance" the hull clearance ``center_clearance - radius`` (m); "cost" 1.0 while that clearance
#: is below ``r_avoid``, else 0.0; "event" the step's flag (False where the step's events do not
#: count); "terms" the reward terms (:data:`REWARD_TERMS`, 0.0 where events do not count).
INFO_FIELDS: tuple[tuple[str, str, str], ...] = (
    ("position", "copy", "position"),
    ("velocity", "copy", "velocity"),
    ("radar", "copy", "ranges"),
    ("radar_axis", "copy", "axis"),
    ("clearance", "clearance", "center_clearance"),
    ("cost", "cost", "center_clearance"),
    ("goal_distance", "copy", "goal_distance"),
    ("collision", "event", "collision"),
    ("is_success", "event", "success"),
    ("action_invalid", "event", "action_invalid"),
    ("reward_terms", "terms", ""),
)
#: The state fields of several columns (d or bins), read as arrays even with one column.
_VECTOR_FIELDS = ("position", "velocity", "acceleration", "axis", "start", "goal", "ranges", "true_ranges")
#: The info keys of every step (single env: values; vector env: arrays with ``_key`` masks).
INFO_KEYS: tuple[str, ...] = tuple(key for key, _, _ in INFO_FIELDS)


#: Per ``how`` of :data:`INFO_FIELDS`: the expression of an info value for one state row
#: (``rows`` the row, ``cols`` its Python floats, ``events`` a bool) and for all rows (``rows``
#: (B, n_cols), ``cols`` its columns, ``events`` None or a (B,) bool mask); ``{a}``/``{b}``: the
#: field's first and past-the-end columns.
_INFO_EXPRESSIONS = {
    "copy": ("rows[{a}:{b}]", "rows[:, {a}:{b}]"),
    "value": ("cols[{a}]", "cols[{a}]"),
    "clearance": ("cols[{a}] - radius", "cols[{a}] - radius"),
    "cost": ("(1.0 if cols[{a}] - radius < r_avoid else 0.0)", "(cols[{a}] - radius < r_avoid).astype(_float64)"),
    "event": ("(events and cols[{a}] > 0.5)", "_gate(events, cols[{a}] > 0.5, False)"),
    "term": ("(cols[{a}] if events else 0.0)", "_gate(events, cols[{a}], 0.0)"),
}


def _gate(events: Optional[np.ndarray], value: np.ndarray, fill: Any) -> np.ndarray:
    """``value`` where a row's step events count (``events`` None: every row), else ``fill``."""
    return value if events is None else np.where(events, value, fill)


@functools.lru_cache(maxsize=None)
def info_builder(layout: StateLayout, batch: bool) -> Callable[[np.ndarray, Any, Any, float, float], dict[str, Any]]:
    """The step info builder of a state layout: ``build(rows, cols, events, radius, r_avoid)``.

    Its keys and their order are :data:`INFO_KEYS`, each value read from the state as
    :data:`INFO_FIELDS` says (radius and ``r_avoid`` in m). It is the one builder of the single
    env's info (``batch`` False: ``rows`` a fresh copy of one state row, ``cols`` its
    ``tolist()``, ``events`` a bool: Python floats and bools, 1D views of the copy) and of the
    vector env's (``batch`` True: ``rows`` a fresh copy of the whole state, ``cols`` its ``.T``,
    ``events`` None or a (B,) mask: (B,) and (B, k) arrays); the vector env adds its ``_key``
    masks and the SB3 adapter splits that per environment. ``events`` False (a mask's False
    rows) read the step's events as False and its reward terms as 0.0 (after a reset).

    The function is generated once per layout from :data:`INFO_FIELDS` as a single dict display
    (a loop over the fields at every step cost a third more than the hand-written dict it
    replaces); its source is only column numbers and the fixed expressions above.
    """
    sl = layout.slices
    k = 1 if batch else 0

    def expr(how: str, field: str) -> str:
        if how == "copy" and field not in _VECTOR_FIELDS:
            how = "value"
        return _INFO_EXPRESSIONS[how][k].format(a=sl[field].start, b=sl[field].stop)

    items = []
    for key, how, field in INFO_FIELDS:
        if how == "terms":
            terms = ", ".join(f"{t!r}: {expr('term', col)}" for t, col in zip(REWARD_TERMS, _TERM_COLUMNS))
            items.append(f"{key!r}: {{{terms}}}")
        else:
            items.append(f"{key!r}: {expr(how, field)}")
    source = "def build(rows, cols, events, radius, r_avoid):\n    return {" + ", ".join(items) + "}\n"
    namespace: dict[str, Any] = {"_gate": _gate, "_float64": np.float64}
    exec(compile(source, f"<info_builder dim={layout.dim} bins={layout.bins} batch={batch}>", "exec"), namespace)
    build = namespace["build"]
    build.source = source
    return build


def _compiled_entry(args: tuple) -> Optional[Callable[..., None]]:
    """The compiled :func:`core_kernel` for the types of ``args``, or None when the kernel is
    not compiled (``NUMBA_DISABLE_JIT``).

    The types of the step's arguments are fixed for a core's life, whatever the values: the
    slot and moving tables hold C-contiguous float64 and int64 arrays (and keep those types
    when they grow or compact), the moving arrays are a tuple or None (one entry each), the
    state, parameter, column, mask, observation and work arrays are the core's own, the
    actions are always C-contiguous float64 (B, dim) and the mode an int. So the function
    found once serves every later call; ``tests/envs`` check that the types stay the same.
    """
    overloads = getattr(core_kernel, "overloads", None)
    if overloads is None:
        return None
    from numba import typeof

    try:
        return overloads[tuple(typeof(a) for a in args)].entry_point
    except (KeyError, ValueError, TypeError):
        return None


@dataclass
class StepOutput:
    """Per-vehicle results of one core step (arrays of length B, new at every step)."""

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

    # views of :attr:`state` (bound by :meth:`_bind_views`)
    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    axis: np.ndarray
    start: np.ndarray
    goal: np.ndarray
    ranges: np.ndarray
    true_ranges: np.ndarray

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
        self._action_rows = (num_envs, dim)
        self.vehicle, self.radar_config, self.task, self.reward_config = vehicle, radar, task, reward
        self._noisy = radar.noise.enabled  # (the configs are frozen)
        self._radius, self._r_avoid = vehicle.radius, task.r_avoid
        self.radar = Radar(radar)
        self.layout = ObservationLayout(dim, radar.bins, radar.range, vehicle.v_max)
        b = num_envs
        #: the packed state buffer and its named columns
        self.state_layout = StateLayout(dim, radar.bins)
        self.state = np.zeros((b, self.state_layout.size))
        sl = self.state_layout.slices
        self._columns = np.array(self.state_layout.columns(), np.int64)
        values = {
            "v_max": vehicle.v_max,
            "a_max": vehicle.a_max,
            "tau_v": vehicle.tau_v,
            "dt": vehicle.dt,
            "radius": vehicle.radius,
            "r_max": radar.range,
            "half_angle": radar.half_angle,
            "min_speed": radar.min_speed,
            "r_avoid": task.r_avoid,
            "goal_radius": task.goal_radius,
            "w_progress": reward.progress,
            "w_goal": reward.goal,
            "w_collision": reward.collision,
            "w_time": reward.time,
            "w_proximity": reward.proximity,
        }
        self._params = np.array(Params(**{n: float(v) for n, v in values.items()}), np.float64)
        self._o = {n: sl[n].start for n, _ in self.state_layout.fields}
        self._bind_views()
        self.axis[:, 0] = 1.0
        self.ranges[:] = radar.range
        self.true_ranges[:] = radar.range
        self.center_clearance[:] = radar.range
        self.obs = np.zeros((b, self.layout.size), np.float32)
        self.table = SlotTable(b, dim, dim == 3)
        #: moving obstacles and, where vehicles share a field, their bodies
        self.dynamic = DynamicTable(b, dim)
        #: vehicles that take part in steps (the multi-vehicle env retires finished ones)
        self.live = np.ones(b, dtype=np.bool_)
        self._work = new_work(b)
        #: the World of each vehicle's current episode
        self.worlds: list[Optional[World]] = [None] * b
        self.rngs: list[np.random.Generator] = [np.random.default_rng(0) for _ in range(b)]
        self._no_reset = np.zeros(b, dtype=np.bool_)
        self._no_actions = np.zeros((b, dim))
        self._stacked: Optional[tuple[World, np.ndarray]] = None

    #: attributes that are views of :attr:`state` or built from its layout (rebuilt, never copied, by pickle and deepcopy)
    _VIEWS = (
        "position",
        "velocity",
        "acceleration",
        "axis",
        "start",
        "goal",
        "ranges",
        "true_ranges",
        "center_clearance",
        "goal_distance",
        "_cols",
        "_row_info",
        "_batch_info",
        "_kernel_entry",
    )

    def _bind_views(self) -> None:
        """Make the named column attributes views of :attr:`state` (the kernel writes only ``state``)."""
        st, sl = self.state, self.state_layout.slices
        for name in _VECTOR_FIELDS:
            setattr(self, name, st[:, sl[name]])
        self.center_clearance = st[:, sl["center_clearance"].start]
        self.goal_distance = st[:, sl["goal_distance"].start]
        self._cols = {
            n: st[:, sl[n].start]
            for n in ("reward", "collision", "success", "action_invalid", "terminated") + _TERM_COLUMNS
        }
        self._kernel_entry: dict[bool, Callable[..., None]] = {}  # see _compiled_entry (found again after a copy)
        self._row_info = info_builder(self.state_layout, False)  # (generated code: rebuilt, not pickled)
        self._batch_info = info_builder(self.state_layout, True)

    def __getstate__(self) -> dict:
        """The state for ``pickle`` / ``copy.deepcopy``: without the column views of :attr:`state`
        (a copied view would be a detached array the kernel never writes), the slot table (rebuilt
        from :attr:`worlds`) and the stacked-world cache."""
        state = {k: v for k, v in self.__dict__.items() if k not in self._VIEWS and k != "table"}
        state["_stacked"] = None
        return state

    def __setstate__(self, state: dict) -> None:
        """Restore the state, rebind the column views to the restored :attr:`state` buffer and
        reinstall each vehicle's world in a new slot table (the table keys shared worlds by
        object identity, which a copy does not keep)."""
        self.__dict__.update(state)
        self._bind_views()
        self.table = SlotTable(self.num_envs, self.dim, self.dim == 3)
        for i, world in enumerate(self.worlds):
            if world is not None:
                self.table.set(i, world)

    # ------------------------------------------------------------------ fields and resets
    @property
    def world(self) -> World:
        """One World answering queries for all B vehicles (index it with :attr:`world_index`).

        For B = 1 it is the vehicle's own world. Prefer ``worlds[i]`` for one vehicle's field.
        """
        return self._stack()[0]

    @property
    def world_index(self) -> np.ndarray:
        """World index of each vehicle in :attr:`world`."""
        return self._stack()[1].copy()

    def _stack(self) -> tuple[World, np.ndarray]:
        if any(w is None for w in self.worlds):
            raise RuntimeError("every vehicle needs a field: call reset")
        if self._stacked is None:
            distinct: list[World] = []
            slot_of: dict[int, int] = {}
            index = np.empty(self.num_envs, np.int64)
            for k, w in enumerate(self.worlds):
                s = slot_of.get(id(w))
                if s is None:
                    s = slot_of[id(w)] = len(distinct)
                    distinct.append(w)  # type: ignore[arg-type]
                index[k] = s
            world = distinct[0] if len(distinct) == 1 else World.stack(distinct)
            self._stacked = (world, index)
        return self._stacked

    def set_field(self, i: int, world: World, start: np.ndarray, goal: np.ndarray) -> None:
        """Put vehicle ``i`` into ``world`` with a start and goal (m); then reset it (:meth:`reset_vehicles`
        or ``step(..., reset=...)``). Writes slot ``i`` of the world table only."""
        if world.dim != self.dim:
            raise ValueError(f"a {world.dim}D world cannot serve a {self.dim}D environment")
        if world.n_worlds != 1:
            raise ValueError("set_field takes a single-field World")
        if self.worlds[i] is not world:
            self.table.set(i, world)
            self.worlds[i] = world
            self._stacked = None
        self.start[i] = start
        self.goal[i] = goal

    def set_moving(self, group: int, moving: Optional[MovingSet], rng: Optional[np.random.Generator] = None) -> None:
        """Give the field of ``group`` (vehicle ``i`` flies in group ``i`` unless :meth:`set_groups`
        says otherwise) the moving obstacles ``moving`` (None: none) at their start poses;
        random walks draw their keys from ``rng``. Then reset the group's vehicles."""
        self.dynamic.install(group, moving, rng)

    def set_groups(self, group_of: np.ndarray) -> None:
        """Let vehicles share fields: vehicle ``i`` flies in group ``group_of[i]``; the vehicles
        of one group must be given the same World, and each is an obstacle to the others (a
        circle or sphere of ``vehicle_radius``)."""
        self.dynamic.set_groups(group_of)

    def _run(self, actions: np.ndarray, mask: np.ndarray, mode: int) -> None:
        t, dyn = self.table, self.dynamic
        dyn_t = dyn._tuple if dyn._arrays is not None else dyn.kernel_arrays()
        entry = self._kernel_entry.get(dyn_t is None)
        if entry is not None:  # the compiled function itself, without the dispatcher's type checks
            entry(
                t.obs,
                t.poly,
                t.slots,
                t.cells,
                t.items,
                t.ground,
                dyn_t,
                self.state,
                self._params,
                self._columns,
                actions,
                mask,
                self.live,
                mode,
                self.obs,
                self._work,
            )
            return
        args = self._kernel_args(actions, mask, mode)
        core_kernel(*args)
        found = _compiled_entry(args)
        if found is not None:
            self._kernel_entry[dyn_t is None] = found

    def _kernel_args(self, actions: np.ndarray, mask: np.ndarray, mode: int) -> tuple:
        """The arguments of :func:`core_kernel` for one call (in its order)."""
        t, dyn = self.table, self.dynamic
        dyn_t = dyn._tuple if dyn._arrays is not None else dyn.kernel_arrays()
        return (
            t.obs,
            t.poly,
            t.slots,
            t.cells,
            t.items,
            t.ground,
            dyn_t,
            self.state,
            self._params,
            self._columns,
            actions,
            mask,
            self.live,
            mode,
            self.obs,
            self._work,
        )

    def _noise(self, idx: np.ndarray) -> None:
        """Radar noise on rows ``idx`` (each from its own generator), observation rewritten."""
        if not self.radar_config.noise.enabled or len(idx) == 0:
            return
        noisy = self.radar.add_noise(self.true_ranges[idx], [self.rngs[i] for i in idx.tolist()])
        self.ranges[idx] = noisy
        self.obs[idx, : self.radar_config.bins] = np.clip(noisy / self.radar_config.range, 0.0, 1.0)

    def reset_vehicles(self, idx: np.ndarray) -> None:
        """Place vehicles ``idx`` at rest at their start, radar pointing at the goal, and sense."""
        idx = np.asarray(idx, dtype=np.int64).reshape(-1)
        mask = np.zeros(self.num_envs, dtype=np.bool_)
        mask[idx] = True
        self._run(self._no_actions, mask, MODE_PLACE)
        self._noise(idx)

    # ------------------------------------------------------------------ step
    def advance(self, actions: np.ndarray, reset: Optional[np.ndarray] = None) -> None:
        """:meth:`step` without building its output (read the state buffer, or :meth:`row_info`)."""
        if type(actions) is not np.ndarray or actions.dtype != np.float64 or not actions.flags.c_contiguous:
            actions = np.ascontiguousarray(actions, dtype=np.float64)
        mask = self._no_reset if reset is None else np.ascontiguousarray(reset, dtype=np.bool_)
        if actions.shape != self._action_rows:
            actions = actions.reshape(self._action_rows)  # (raises on a wrong size)
        self._run(actions, mask, MODE_STEP)
        if self._noisy:
            self._noise(np.arange(self.num_envs))

    def row_info(self, i: int, events: bool = True) -> tuple[float, bool, dict]:
        """(reward, terminated, info) of vehicle ``i`` after a step (``events`` False: after a
        reset, when the step's events and rewards are zero). The info keys are :data:`INFO_KEYS`."""
        row = self.state[i].copy()  # the arrays in the info are views of this fresh copy
        cols = row.tolist()
        info = self._row_info(row, cols, bool(events), self._radius, self._r_avoid)
        o = self._o
        return cols[o["reward"]], events and cols[o["terminated"]] > 0.5, info

    def batch_info(self, events: Optional[np.ndarray] = None) -> dict[str, Any]:
        """The info of every vehicle after a step, keys :data:`INFO_KEYS`: new arrays with a leading
        axis B (``events``: a (B,) bool mask of the rows whose step events and rewards count; None:
        all of them)."""
        rows = self.state.copy()
        return self._batch_info(rows, rows.T, events, self.vehicle.radius, self.task.r_avoid)

    def step(self, actions: np.ndarray, reset: Optional[np.ndarray] = None) -> StepOutput:
        """Advance all vehicles by one control period with normalised actions (B, dim).

        :param reset: optional bool mask (B,): these vehicles ignore their action and are put
            back at rest at their start (their field must be set before); their outputs are
            zero reward and no termination. All vehicles are sensed in the same call.
        """
        self.advance(np.asarray(actions), reset)
        c = self._cols
        return StepOutput(
            reward=c["reward"].copy(),
            terms={k: c[col].copy() for k, col in zip(REWARD_TERMS, _TERM_COLUMNS)},
            terminated=c["terminated"] > 0.5,
            success=c["success"] > 0.5,
            collision=c["collision"] > 0.5,
            action_invalid=c["action_invalid"] > 0.5,
        )

    # ------------------------------------------------------------------ views
    def render_frame(
        self,
        i: int,
        trail: np.ndarray,
        title: str = "",
        vehicle_trails: Optional[Any] = None,
        all_vehicles: bool = False,
    ):
        """Vehicle ``i``'s state as a :class:`~radar_avoid_gym.render.RenderFrame` (``trail``: past positions, m).

        The frame holds the moving obstacles of ``i``'s field (group) at their pose now, with
        their velocities, and the positions of the other live vehicles of that field.

        :param vehicle_trails: optional past positions of every vehicle (indexable by vehicle
            index, each ``(T, dim)``, m): the other vehicles' trails are taken from it.
        :param all_vehicles: draw the finished vehicles of the field too (where they ended).
        """
        from ..geometry.world import unpack_shapes
        from ..render import RenderFrame

        world = self.worlds[i]
        assert world is not None, "render_frame before the vehicle's first field"
        dyn = self.dynamic
        g = int(dyn.group_of[i])
        rows, moving_velocity = dyn.moving_poses(g)
        moving = unpack_shapes(self.dim, rows, dyn.poly) if len(rows) else ()
        vehicles = None
        trails: tuple[np.ndarray, ...] = ()
        if dyn.shared[g]:
            members = dyn.group_of == g
            others = [int(j) for j in np.flatnonzero(members if all_vehicles else members & self.live) if j != i]
            if others:
                vehicles = self.position[others].copy()
                if vehicle_trails is not None:
                    trails = tuple(np.asarray(vehicle_trails[j], dtype=float).reshape(-1, self.dim) for j in others)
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
            moving=moving,
            moving_velocity=moving_velocity if len(rows) else None,
            vehicles=vehicles,
            vehicle_trails=trails,
        )

    def observation(self, idx: Optional[np.ndarray] = None) -> np.ndarray:
        """Observations (B, size) float32 in the layout of :class:`ObservationLayout` (a new array)."""
        return self.obs.copy() if idx is None else self.obs[idx]

    def clearance(self) -> np.ndarray:
        """Hull clearance (m): distance from the vehicle surface to the nearest obstacle, capped at radar range."""
        return self.center_clearance - self.vehicle.radius

    def cost(self) -> np.ndarray:
        """1.0 while the hull clearance is below r_avoid, else 0.0."""
        return (self.clearance() < self.task.r_avoid).astype(float)
