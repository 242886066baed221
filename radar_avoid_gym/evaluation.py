"""Evaluation harness: run a policy for K seeded episodes and return one row per episode.

A *policy* is anything with SB3's ``predict(observation, state=None,
episode_start=None, deterministic=...) -> (actions, state)``: a scripted law
(:func:`radar_avoid_gym.baselines.make_policy`), a trained SB3 model, or a law
*name* (built for the env with ``law_params``).

>>> from radar_avoid_gym.evaluation import evaluate, write_rows
>>> rows = evaluate("random", "RadarAvoid2D-v0", {"density": 0.01}, seeds=range(5))
>>> write_rows(rows, "random.csv")

Episode ``i`` resets the env with ``seeds[i]`` (the field is drawn from it) and,
for a scripted law, reseeds the law's generator from a seed derived from
``seeds[i]`` (never the same stream as the env's). Every metric is measured by
the harness from the env's ``info`` (the policy never sees it):

=====================  ==========================================================
column                 meaning
=====================  ==========================================================
``success``            reached the goal (``info["is_success"]``)
``collision``          terminated by a collision
``timeout``            truncated by the time limit without success or collision
``steps``, ``time_s``  env steps, and steps x dt (s)
``min_clearance``      least hull clearance over the episode, including the start (m,
                       capped at the radar range; 0 on collision)
``path_length``        flown distance, the sum of |x_{t+1} - x_t| (m)
``straight_line``      start-goal distance (m)
``path_ratio``         path_length / straight_line
``time_to_goal``       time_s on success, NaN otherwise (s)
``sum_cost``           sum of ``info["cost"]`` (steps with clearance < r_avoid)
``sum_reward``         undiscounted return
``decision_ms``        mean wall time of ``predict`` per env step (ms); in a batched run,
                       the call time divided by the batch size
``final_goal_distance`` goal distance at the end (m)
``vehicle``            the vehicle's index in its field (``uav_<k>``; 0 with one vehicle)
``vehicle_collision``  the collision was a contact with another vehicle (several vehicles
                       in one field, :mod:`radar_avoid_gym.multi`); ``collision`` counts it too
=====================  ==========================================================

Environment creation is one function, :func:`make_env`: a single env for
``num_envs=1``; for ``num_envs > 1`` the package's batched vector env
(``gymnasium.make_vec(..., vectorization_mode="vector_entry_point")``) when it
is registered, else gymnasium's ``SyncVectorEnv``. Batched runs play the
seeds in waves of ``num_envs`` episodes; rows are the same as in single runs
for deterministic policies (a law's generator is then reseeded once per wave,
so the ``random`` law's draws differ from a single-env run).
"""

from __future__ import annotations

import csv
import json
import time
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import Any, Callable, Iterable, Literal, Mapping, Optional, Sequence, Union, overload

import gymnasium as gym
import numpy as np

import radar_avoid_gym  # noqa: F401  (registers the envs)

__all__ = [
    "EpisodeResult",
    "Trajectory",
    "translate_shape",
    "make_env",
    "policy_seed",
    "play",
    "rollout",
    "evaluate",
    "summarize",
    "rows_to_dicts",
    "write_rows",
    "read_rows",
]

PolicyLike = Any  # anything with an SB3-style predict()


@dataclass
class EpisodeResult:
    """One evaluated episode (see the module docstring for the columns)."""

    policy: str
    env_id: str
    seed: Optional[int]
    episode: int
    success: bool
    collision: bool
    timeout: bool
    steps: int
    time_s: float
    min_clearance: float
    path_length: float
    straight_line: float
    path_ratio: float
    time_to_goal: float
    sum_cost: float
    sum_reward: float
    decision_ms: float
    final_goal_distance: float
    label: str = ""
    env_kwargs: str = ""
    vehicle: int = 0
    vehicle_collision: bool = False


@dataclass
class Trajectory:
    """Recorded histories of one episode (world frame, SI units).

    ``times`` (T+1,) s; ``positions``, ``velocities`` (T+1, d); ``accelerations`` (T, d), the
    env's commanded acceleration of each step (m/s^2); ``actions`` (T, d); ``clearance`` (T+1,);
    ``shapes``: the field's obstacle primitives; ``start``, ``goal`` (d,).

    With moving obstacles (recorded from the package's envs): ``moving_shapes``, their primitives
    at step 0; ``moving_ref`` (T+1, n, 3), each one's reference point (centre, or segment/capsule
    midpoint; z 0 in 2D) at every step (they translate only, so a shape at step t is its step-0
    shape moved by ``moving_ref[t] - moving_ref[0]``, see :meth:`moving_at`); ``moving_velocity``
    (T+1, n, d), m/s. Without moving obstacles these are ``()`` and None.
    """

    times: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray
    accelerations: np.ndarray
    actions: np.ndarray
    clearance: np.ndarray
    shapes: tuple
    start: np.ndarray
    goal: np.ndarray
    dim: int
    result: Optional[EpisodeResult] = None
    bounds: Optional[np.ndarray] = None
    #: (T+1, d) radar axis per step (unit, world frame; 0 where not pointed)
    radar_axis: Optional[np.ndarray] = None
    #: (T+1, bins) radar range per bin (m; the radar range where nothing is seen)
    radar_ranges: Optional[np.ndarray] = None
    #: the moving obstacles' primitives at step 0 (see the class docstring)
    moving_shapes: tuple = ()
    #: (T+1, n, 3) reference point of each moving obstacle per step (m)
    moving_ref: Optional[np.ndarray] = None
    #: (T+1, n, d) velocity of each moving obstacle per step (m/s)
    moving_velocity: Optional[np.ndarray] = None

    def moving_at(self, step: int = -1) -> tuple:
        """The moving obstacles' primitives at step ``step`` (default the last); () without any."""
        if not self.moving_shapes or self.moving_ref is None:
            return ()
        t = len(self.moving_ref) + step if step < 0 else step
        shift = np.asarray(self.moving_ref[t], float) - np.asarray(self.moving_ref[0], float)
        return tuple(translate_shape(s, d[: self.dim]) for s, d in zip(self.moving_shapes, shift))

    def frame(
        self,
        step: int = -1,
        *,
        title: str = "",
        radar_range: float = 15.0,
        radar_fov_deg: float = 40.0,
        goal_radius: float = 1.0,
        vehicle_radius: float = 0.0,
        ground: Optional[bool] = None,
    ) -> Any:
        """A :class:`~radar_avoid_gym.render.RenderFrame` of step ``step`` (default the last), trail up to it."""
        from radar_avoid_gym.render import RenderFrame

        t = len(self.positions) + step if step < 0 else step
        axis = self.radar_axis[t] if self.radar_axis is not None else np.zeros(self.dim)
        ranges = self.radar_ranges[t] if self.radar_ranges is not None else np.array([radar_range])
        moving = self.moving_at(t)
        moving_velocity = self.moving_velocity[t] if moving and self.moving_velocity is not None else None
        return RenderFrame(
            dim=self.dim,
            shapes=self.shapes,
            ground=(self.dim == 3) if ground is None else ground,
            position=self.positions[t],
            velocity=self.velocities[t],
            radar_axis=axis,
            radar_ranges=ranges,
            radar_range=radar_range,
            radar_fov_deg=radar_fov_deg,
            goal=self.goal,
            start=self.start,
            trail=self.positions[: t + 1],
            goal_radius=goal_radius,
            vehicle_radius=vehicle_radius,
            title=title,
            moving=moving,
            moving_velocity=moving_velocity,
        )


def translate_shape(shape: Any, d: np.ndarray) -> Any:
    """A moving obstacle's primitive (Circle, Segment, Sphere, Capsule) moved by ``d`` (m)."""
    import dataclasses

    d = np.asarray(d, dtype=float)
    moved = {}
    for name in ("center", "a", "b"):
        if hasattr(shape, name):
            moved[name] = tuple(
                float(v) for v in np.asarray(getattr(shape, name), float) + d[: len(getattr(shape, name))]
            )
    if not moved:
        raise TypeError(f"cannot translate a {type(shape).__name__}")
    return dataclasses.replace(shape, **moved)


class _MovingRecorder:
    """Poses of one vehicle's moving obstacles per step, read from the core (see :class:`Trajectory`)."""

    def __init__(self, core: Any, i: int, dim: int) -> None:
        from radar_avoid_gym.geometry.world import unpack_shapes
        from radar_avoid_gym.render.frame import reference_point

        self.dyn, self.g, self.dim = core.dynamic, int(core.dynamic.group_of[i]), dim
        rows, vel = self.dyn.moving_poses(self.g)
        self.shapes = unpack_shapes(dim, rows, self.dyn.poly)
        self.first = rows[:, 1 : 1 + dim].copy()  # the first point of every shape: moves with its reference point
        ref0 = np.zeros((len(rows), 3))
        if len(rows):
            ref0[:, :dim] = np.stack([reference_point(s) for s in self.shapes])
        self.ref0 = ref0
        self.refs, self.vels = [ref0], [vel]

    def __len__(self) -> int:
        return len(self.shapes)

    def record(self, extrapolate: float = 0.0) -> None:
        """Append the poses now (``extrapolate`` > 0: the env has already reset, so the last pose
        moved on at its velocity for that many seconds instead)."""
        if extrapolate > 0.0:
            ref, vel = self.refs[-1].copy(), self.vels[-1]
            ref[:, : self.dim] += vel * extrapolate
        else:
            rows, vel = self.dyn.moving_poses(self.g)
            ref = self.ref0.copy()
            ref[:, : self.dim] += rows[:, 1 : 1 + self.dim] - self.first
        self.refs.append(ref)
        self.vels.append(vel)


# ---------------------------------------------------------------------------- envs
def _vector_entry_point_registered(env_id: str) -> bool:
    try:
        spec = gym.spec(env_id)
    except Exception:  # noqa: BLE001
        return False
    return getattr(spec, "vector_entry_point", None) is not None


def make_env(
    env_id: str,
    env_kwargs: Optional[Mapping[str, Any]] = None,
    num_envs: int = 1,
    max_episode_steps: Optional[int] = None,
) -> Any:
    """The one place where the harness creates environments.

    :param env_id: a registered id, e.g. ``"RadarAvoid2D-v0"``.
    :param env_kwargs: keyword arguments of the env (field, start, goal, density, ...).
    :param num_envs: 1: ``gymnasium.make``; more: a vector env (the package's batched one
        when registered, else ``SyncVectorEnv``).
    :param max_episode_steps: override of the registered time limit.
    """
    kwargs = dict(env_kwargs or {})
    if max_episode_steps is not None:
        kwargs["max_episode_steps"] = int(max_episode_steps)
    if num_envs == 1:
        return gym.make(env_id, **kwargs)
    if num_envs < 1:
        raise ValueError(f"num_envs must be >= 1, got {num_envs}")
    if _vector_entry_point_registered(env_id):
        return gym.make_vec(env_id, num_envs=num_envs, vectorization_mode="vector_entry_point", **kwargs)
    return gym.make_vec(env_id, num_envs=num_envs, vectorization_mode="sync", **kwargs)


def policy_seed(episode_seed: Optional[int]) -> Optional[int]:
    """The seed of a law's generator for an episode seed (a stream distinct from the env's)."""
    if episode_seed is None:
        return None
    return int(np.random.SeedSequence([int(episode_seed), 0x5EED]).generate_state(1)[0])


def _policy_name(policy: PolicyLike) -> str:
    name = getattr(policy, "name", None)
    if isinstance(name, str) and name:
        return name
    return type(policy).__name__


def _reseed(policy: PolicyLike, seed: Optional[int]) -> None:
    reset = getattr(policy, "reset", None)
    if seed is not None and callable(reset) and hasattr(policy, "layout"):  # a scripted law
        reset(seed=seed)


def _resolve_policy(policy: Union[str, PolicyLike], env: Any, law_params: Optional[Mapping[str, Any]]) -> PolicyLike:
    if isinstance(policy, str):
        from radar_avoid_gym.baselines import make_policy

        return make_policy(policy, env, **dict(law_params or {}))
    if law_params:
        raise ValueError("law_params only apply when the policy is given by name")
    if not callable(getattr(policy, "predict", None)):
        if callable(policy):  # a factory env -> policy
            return policy(env)
        raise TypeError(f"policy must have a predict() method, got {type(policy).__name__}")
    return policy


# ---------------------------------------------------------------------------- the one loop
class _One:
    """A single gymnasium env seen as a batch of one (the interface :func:`play` uses)."""

    num_envs = 1

    def __init__(self, env: gym.Env) -> None:
        self.env: Any = env
        self.metadata: dict[str, Any] = {}

    def reset(self, seed: Sequence[Optional[int]]):
        obs, info = self.env.reset(seed=seed[0])
        return np.asarray(obs)[None], _batch_info(info)

    def step(self, actions: np.ndarray):
        obs, r, term, trunc, info = self.env.step(np.asarray(actions, dtype=np.float32)[0])
        return np.asarray(obs)[None], np.array([r], float), np.array([term]), np.array([trunc]), _batch_info(info)

    # the pieces of the env a recording reads
    def core_of(self) -> Any:
        return getattr(self.env.unwrapped, "core", None)

    def shapes_of(self, i: int) -> tuple:
        return tuple(self.env.unwrapped.world.shapes)

    def endpoints_of(self, i: int) -> tuple[np.ndarray, np.ndarray]:
        base = self.env.unwrapped
        return np.asarray(base.start), np.asarray(base.goal)

    def bounds_of(self, i: int) -> Optional[np.ndarray]:
        f = getattr(self.env.unwrapped, "field", None)
        return None if f is None or getattr(f, "bounds", None) is None else np.asarray(f.bounds)


class _Vec(_One):
    """The package's vector env (or any gymnasium vector env) in the interface of :class:`_One`."""

    def __init__(self, venv: Any) -> None:
        self.env = venv
        self.num_envs = venv.num_envs
        self.metadata = getattr(venv, "metadata", {})

    def reset(self, seed: Sequence[Optional[int]]):
        return self.env.reset(seed=[None if s is None else int(s) for s in seed])

    def step(self, actions: np.ndarray):
        return self.env.step(np.asarray(actions, dtype=np.float32))

    def core_of(self) -> Any:
        return getattr(self.env, "core", None)

    def shapes_of(self, i: int) -> tuple:
        return tuple(self.env.world_of(i).shapes)

    def endpoints_of(self, i: int) -> tuple[np.ndarray, np.ndarray]:
        c = self.env.core
        return c.start[i].copy(), c.goal[i].copy()

    def bounds_of(self, i: int) -> Optional[np.ndarray]:
        fields_ = getattr(self.env, "fields", None)
        f = fields_[i] if fields_ is not None else None
        return None if f is None or getattr(f, "bounds", None) is None else np.asarray(f.bounds)


def _batch_info(info: Mapping[str, Any]) -> dict[str, Any]:
    return {k: np.asarray(v)[None] for k, v in info.items() if not isinstance(v, Mapping)}


def _vec_get(infos: Mapping[str, Any], key: str, i: int, default: Any = None) -> Any:
    if key not in infos:
        return default
    mask = infos.get("_" + key)
    if mask is not None and not bool(np.asarray(mask)[i]):
        return default
    return np.asarray(infos[key])[i]


def _env_dt(env: Any) -> float:
    from radar_avoid_gym.baselines import env_config

    try:
        return float(env_config(env).vehicle.dt)
    except Exception:  # noqa: BLE001 - a foreign env: no dt
        return float("nan")


def play(
    policy: PolicyLike,
    env: Any,
    seeds: Sequence[Optional[int]],
    *,
    first_episode: int = 0,
    deterministic: bool = True,
    env_id: str = "",
    label: str = "",
    env_kwargs: Optional[Mapping[str, Any]] = None,
    record: bool = False,
    reseed_policy: bool = True,
) -> tuple[list[EpisodeResult], list[Trajectory]]:
    """The harness's one episode loop: ``len(seeds) <= num_envs`` episodes in lockstep.

    ``env`` is a single gymnasium env (a batch of one) or a vector env; every sub-env ``i <
    len(seeds)`` is reset with ``seeds[i]`` and played until it terminates or truncates, after
    which its row is masked out (extra sub-envs are padded with the last seed and ignored).
    Every metric of :class:`EpisodeResult` is built here, from the env's ``info`` only; with
    ``record`` the :class:`Trajectory` of every episode is kept too (positions, velocities,
    commanded accelerations, actions, clearance, radar axis and ranges, obstacles, and the moving
    obstacles' poses and velocities per step when the field has any).

    :param reseed_policy: reseed a scripted law with :func:`policy_seed` (``seeds[0]``) first.
    :returns: ``(rows, trajectories)`` (trajectories empty without ``record``).
    """
    batch = _Vec(env) if hasattr(env, "num_envs") and not isinstance(env, gym.Env) else _One(env)
    n_env = batch.num_envs
    n = len(seeds)
    if not 1 <= n <= n_env:
        raise ValueError(f"play needs 1 to num_envs = {n_env} seeds, got {n}")
    padded = list(seeds) + [seeds[-1]] * (n_env - n)
    if reseed_policy:
        _reseed(policy, policy_seed(seeds[0]))
    obs, infos = batch.reset(seed=padded)
    mode = batch.metadata.get("autoreset_mode")
    same_step = getattr(mode, "name", str(mode)).upper().endswith("SAME_STEP")
    dt = _env_dt(env)
    dim = np.asarray(infos["position"]).shape[1]
    pos = np.asarray(infos["position"], dtype=float).copy()
    straight = np.asarray(infos["goal_distance"], dtype=float).copy()
    min_clear = np.asarray(infos["clearance"], dtype=float).copy()
    path = np.zeros(n_env)
    steps = np.zeros(n_env, dtype=int)
    cost = np.zeros(n_env)
    reward = np.zeros(n_env)
    decide = np.zeros(n_env)
    success = np.zeros(n_env, dtype=bool)
    collision = np.zeros(n_env, dtype=bool)
    timeout = np.zeros(n_env, dtype=bool)
    final_dist = straight.copy()
    done = np.arange(n_env) >= n
    core = batch.core_of() if record else None
    keys = ("position", "velocity", "clearance", "radar_axis", "radar")
    rec: list[dict[str, list]] = []
    meta: list[tuple] = []
    movers: list[Optional[_MovingRecorder]] = []
    if record:
        for i in range(n):
            first = {k: [np.asarray(infos[k][i], dtype=float)] for k in keys if k in infos}
            first.update(acceleration=[], action=[])
            rec.append(first)
            start, goal = batch.endpoints_of(i)
            meta.append((batch.shapes_of(i), start, goal, batch.bounds_of(i)))
            m = (
                _MovingRecorder(core, i, dim)
                if core is not None and getattr(core, "dynamic", None) is not None
                else None
            )
            movers.append(m if m is not None and len(m) else None)
    state = None
    starts = np.ones(n_env, dtype=bool)
    while not done.all():
        t0 = time.perf_counter()
        actions, state = policy.predict(obs, state=state, episode_start=starts, deterministic=deterministic)
        decide[~done] += (time.perf_counter() - t0) / n_env
        starts = np.zeros(n_env, dtype=bool)
        actions = np.asarray(actions, dtype=np.float32).reshape(n_env, -1)
        obs, r, term, trunc, infos = batch.step(actions)
        live = ~done
        ended = (np.asarray(term) | np.asarray(trunc)) & live
        for i in np.flatnonzero(live).tolist():
            info_i = infos["final_info"] if same_step and ended[i] and "final_info" in infos else infos
            p = np.asarray(_vec_get(info_i, "position", i), dtype=float)
            path[i] += float(np.linalg.norm(p - pos[i]))
            pos[i] = p
            min_clear[i] = min(min_clear[i], float(_vec_get(info_i, "clearance", i, np.inf)))
            cost[i] += float(_vec_get(info_i, "cost", i, 0.0))
            success[i] |= bool(_vec_get(info_i, "is_success", i, False))
            collision[i] |= bool(_vec_get(info_i, "collision", i, False))
            final_dist[i] = float(_vec_get(info_i, "goal_distance", i, final_dist[i]))
            if record and i < n:
                for k in keys:
                    if k in rec[i]:
                        rec[i][k].append(np.asarray(_vec_get(info_i, k, i), dtype=float))
                v = rec[i]["velocity"]
                acc = (
                    core.acceleration[i].copy()
                    if core is not None and not (same_step and ended[i])
                    else (v[-1] - v[-2]) / dt
                )
                rec[i]["acceleration"].append(acc)
                rec[i]["action"].append(actions[i].astype(float))
                mover = movers[i]
                if mover is not None:
                    mover.record(dt if same_step and ended[i] else 0.0)
        steps[live] += 1
        reward[live] += np.asarray(r, dtype=float)[live]
        timeout |= ended & np.asarray(trunc) & ~np.asarray(term)
        done |= ended
    rows, trajs = [], []
    for i in range(n):
        row = EpisodeResult(
            policy=_policy_name(policy),
            env_id=env_id or (getattr(getattr(env, "spec", None), "id", "") or ""),
            seed=None if (seed_i := seeds[i]) is None else int(seed_i),
            episode=first_episode + i,
            success=bool(success[i]),
            collision=bool(collision[i]),
            timeout=bool(timeout[i] and not success[i] and not collision[i]),
            steps=int(steps[i]),
            time_s=float(steps[i] * dt),
            min_clearance=0.0 if collision[i] else float(min_clear[i]),
            path_length=float(path[i]),
            straight_line=float(straight[i]),
            path_ratio=float(path[i] / straight[i]) if straight[i] > 0 else float("nan"),
            time_to_goal=float(steps[i] * dt) if success[i] else float("nan"),
            sum_cost=float(cost[i]),
            sum_reward=float(reward[i]),
            decision_ms=float(1e3 * decide[i] / max(steps[i], 1)),
            final_goal_distance=float(final_dist[i]),
            label=label,
            env_kwargs=_kwargs_text(env_kwargs),
        )
        rows.append(row)
        if record:
            rc = rec[i]
            positions = np.asarray(rc["position"])
            shapes, start, goal, bounds = meta[i]
            mv = movers[i]
            trajs.append(
                Trajectory(
                    times=np.arange(len(positions)) * dt,
                    positions=positions,
                    velocities=np.asarray(rc["velocity"]),
                    accelerations=np.asarray(rc["acceleration"]).reshape(-1, dim),
                    actions=np.asarray(rc["action"]).reshape(-1, dim),
                    clearance=np.asarray(rc["clearance"]),
                    shapes=shapes,
                    start=start,
                    goal=goal,
                    dim=dim,
                    result=row,
                    bounds=bounds,
                    radar_axis=np.asarray(rc["radar_axis"]) if "radar_axis" in rc else None,
                    radar_ranges=np.asarray(rc["radar"]) if "radar" in rc else None,
                    moving_shapes=mv.shapes if mv is not None else (),
                    moving_ref=np.asarray(mv.refs) if mv is not None else None,
                    moving_velocity=np.asarray(mv.vels).reshape(len(mv.vels), len(mv), dim) if mv is not None else None,
                )
            )
    return rows, trajs


def rollout(
    policy: PolicyLike,
    env: gym.Env,
    seed: Optional[int] = None,
    *,
    deterministic: bool = True,
    episode: int = 0,
    env_id: str = "",
    label: str = "",
    env_kwargs: Optional[Mapping[str, Any]] = None,
    record: bool = False,
    reseed_policy: bool = True,
) -> tuple[EpisodeResult, Optional[Trajectory]]:
    """Play one episode of ``policy`` on a single ``env`` reset with ``seed`` (:func:`play` on a batch of one).

    :param reseed_policy: reseed a scripted law's generator with :func:`policy_seed` (``seed``).
    :param record: also return the :class:`Trajectory`.
    """
    rows, trajs = play(
        policy,
        env,
        [seed],
        first_episode=episode,
        deterministic=deterministic,
        env_id=env_id,
        label=label,
        env_kwargs=env_kwargs,
        record=record,
        reseed_policy=reseed_policy,
    )
    return rows[0], (trajs[0] if record else None)


def _kwargs_text(env_kwargs: Optional[Mapping[str, Any]]) -> str:
    if not env_kwargs:
        return ""
    return json.dumps({k: _jsonable(v) for k, v in dict(env_kwargs).items()}, sort_keys=True)


def _jsonable(v: Any) -> Any:
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, (np.floating, np.integer)):
        return v.item()
    if isinstance(v, (list, tuple)):
        return [_jsonable(x) for x in v]
    if isinstance(v, (str, int, float, bool)) or v is None:
        return v
    return repr(v)


# ---------------------------------------------------------------------------- public entry
@overload
def evaluate(
    policy: Union[str, PolicyLike],
    env_id: str,
    env_kwargs: Optional[Mapping[str, Any]] = ...,
    n_episodes: Optional[int] = ...,
    seeds: Optional[Iterable[Optional[int]]] = ...,
    *,
    law_params: Optional[Mapping[str, Any]] = ...,
    deterministic: bool = ...,
    num_envs: int = ...,
    max_episode_steps: Optional[int] = ...,
    label: str = ...,
    record: Literal[False] = ...,
    env_factory: Optional[Callable[..., Any]] = ...,
) -> list[EpisodeResult]: ...


@overload
def evaluate(
    policy: Union[str, PolicyLike],
    env_id: str,
    env_kwargs: Optional[Mapping[str, Any]] = ...,
    n_episodes: Optional[int] = ...,
    seeds: Optional[Iterable[Optional[int]]] = ...,
    *,
    law_params: Optional[Mapping[str, Any]] = ...,
    deterministic: bool = ...,
    num_envs: int = ...,
    max_episode_steps: Optional[int] = ...,
    label: str = ...,
    record: Literal[True],
    env_factory: Optional[Callable[..., Any]] = ...,
) -> tuple[list[EpisodeResult], list[Trajectory]]: ...


@overload
def evaluate(
    policy: Union[str, PolicyLike],
    env_id: str,
    env_kwargs: Optional[Mapping[str, Any]] = ...,
    n_episodes: Optional[int] = ...,
    seeds: Optional[Iterable[Optional[int]]] = ...,
    *,
    law_params: Optional[Mapping[str, Any]] = ...,
    deterministic: bool = ...,
    num_envs: int = ...,
    max_episode_steps: Optional[int] = ...,
    label: str = ...,
    record: bool = ...,
    env_factory: Optional[Callable[..., Any]] = ...,
) -> Union[list[EpisodeResult], tuple[list[EpisodeResult], list[Trajectory]]]: ...


def evaluate(
    policy: Union[str, PolicyLike],
    env_id: str,
    env_kwargs: Optional[Mapping[str, Any]] = None,
    n_episodes: Optional[int] = None,
    seeds: Optional[Iterable[Optional[int]]] = None,
    *,
    law_params: Optional[Mapping[str, Any]] = None,
    deterministic: bool = True,
    num_envs: int = 1,
    max_episode_steps: Optional[int] = None,
    label: str = "",
    record: bool = False,
    env_factory: Optional[Callable[..., Any]] = None,
) -> Union[list[EpisodeResult], tuple[list[EpisodeResult], list[Trajectory]]]:
    """Run ``policy`` for K episodes on ``env_id`` and return one :class:`EpisodeResult` per episode.

    :param policy: a law name (built with ``law_params``), a scripted law, an SB3 model, or a
        callable ``env -> policy``.
    :param env_kwargs: the env's keyword arguments (e.g. ``{"field": "wall"}``).
    :param n_episodes: K; default ``len(seeds)``, or 10 without seeds.
    :param seeds: one reset seed per episode; default ``0 .. K-1``. Shorter than K: the
        remaining episodes use ``seeds[-1] + 1, ...``.
    :param deterministic: passed to ``predict`` (SB3 models: the mean action; laws ignore it).
    :param num_envs: 1 (default) plays episodes one after the other; more plays them in
        batched waves on a vector env (see :func:`make_env`).
    :param max_episode_steps: override of the time limit (default: the registered 2000 steps).
    :param label: a free text stored in every row (e.g. the scenario).
    :param record: also return the :class:`Trajectory` of every episode (single or batched).
    :param env_factory: replaces :func:`make_env` (same signature).
    :returns: the rows, or ``(rows, trajectories)`` with ``record``.
    """
    seed_list = list(seeds) if seeds is not None else None
    k = n_episodes if n_episodes is not None else (len(seed_list) if seed_list else 10)
    if seed_list is None or not seed_list:
        seed_list = list(range(k))
    if len(seed_list) < k:
        last = seed_list[-1] if seed_list[-1] is not None else -1
        seed_list = seed_list + [last + 1 + i for i in range(k - len(seed_list))]
    seed_list = seed_list[:k]
    factory = env_factory or make_env
    env = factory(env_id, env_kwargs, num_envs=num_envs, max_episode_steps=max_episode_steps)
    rows: list[EpisodeResult] = []
    trajs: list[Trajectory] = []
    try:
        pol = _resolve_policy(policy, env, law_params)
        step = 1 if num_envs == 1 else num_envs
        for w in range(0, k, step):
            r, t = play(
                pol,
                env,
                seed_list[w : w + step],
                first_episode=w,
                deterministic=deterministic,
                env_id=env_id,
                label=label,
                env_kwargs=env_kwargs,
                record=record,
            )
            rows += r
            trajs += t
    finally:
        env.close()
    return (rows, trajs) if record else rows


# ---------------------------------------------------------------------------- tables
def rows_to_dicts(rows: Iterable[Union[EpisodeResult, Mapping[str, Any]]]) -> list[dict[str, Any]]:
    """Rows as plain dicts (NaN kept as float NaN)."""
    out = []
    for r in rows:
        out.append(asdict(r) if isinstance(r, EpisodeResult) else dict(r))
    return out


def write_rows(rows: Iterable[Union[EpisodeResult, Mapping[str, Any]]], path: Union[str, Path]) -> Path:
    """Write rows to ``path``: CSV for ``.csv``, JSON (a list of objects, NaN as null) for ``.json``.

    The file is written to a temporary name in the same folder and renamed into place
    (:mod:`radar_avoid_gym.atomic`): a kill or a full disk leaves the previous file, never a part.
    """
    from radar_avoid_gym.atomic import atomic_write_text, json_text

    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in (".csv", ".json"):
        raise ValueError(f"write_rows writes .csv or .json, got {path.name!r}")
    path.parent.mkdir(parents=True, exist_ok=True)
    dicts = rows_to_dicts(rows)
    if suffix == ".json":
        atomic_write_text(path, json_text(dicts, indent=1))  # NaN and +-inf as null
        return path
    import io

    names = [f.name for f in fields(EpisodeResult)]
    for d in dicts:
        names += [k for k in d if k not in names]
    buf = io.StringIO(newline="")
    w = csv.DictWriter(buf, fieldnames=names)
    w.writeheader()
    for d in dicts:
        w.writerow(d)
    atomic_write_text(path, buf.getvalue())
    return path


_BOOL = {f.name for f in fields(EpisodeResult) if f.type in ("bool", bool)}
_INT = {f.name for f in fields(EpisodeResult) if f.type in ("int", int)}
_FLOAT = {f.name for f in fields(EpisodeResult) if f.type in ("float", float)}


def _typed(k: str, v: str, where: str) -> Any:
    try:
        if k in _BOOL:
            if v not in ("True", "False"):
                raise ValueError(v)
            return v == "True"
        if k in _INT:
            return int(v)
        if k in _FLOAT:
            return float(v) if v not in ("", "nan") else float("nan")
        if k == "seed":
            return int(v) if v not in ("", "None") else None
    except ValueError:
        raise ValueError(f"{where}: column {k!r} has {v!r}, not a {'bool' if k in _BOOL else 'number'}") from None
    return v


def read_rows(path: Union[str, Path]) -> list[dict[str, Any]]:
    """Read rows written by :func:`write_rows` back as dicts with typed values.

    :raises ValueError: a file that is not complete (a row with fewer or more fields than the
        header, a last line without its newline, truncated JSON) or holds a value of the wrong
        type; the message names the file and the line.
    """
    path = Path(path)
    text = path.read_text()
    if path.suffix.lower() == ".json":
        try:
            data = json.loads(text)
        except json.JSONDecodeError as e:
            raise ValueError(f"{path}: not complete JSON ({e})") from None
        if not isinstance(data, list) or not all(isinstance(d, dict) for d in data):
            raise ValueError(f"{path}: expected a list of objects")
        return [{k: (float("nan") if v is None and k in _FLOAT else v) for k, v in d.items()} for d in data]
    if text and not text.endswith("\n"):
        raise ValueError(f"{path}: the last line has no newline: the file is truncated")
    import io

    out: list[dict[str, Any]] = []
    reader = csv.reader(io.StringIO(text, newline=""))
    header = next(reader, None)
    if header is None:
        return out
    for row in reader:
        where = f"{path}:{reader.line_num}"
        if len(row) != len(header):
            raise ValueError(
                f"{where}: {len(row)} fields, the header has {len(header)}: the file is truncated or damaged"
            )
        out.append({k: _typed(k, v, where) for k, v in zip(header, row)})
    return out


def summarize(rows: Iterable[Union[EpisodeResult, Mapping[str, Any]]]) -> dict[str, float]:
    """Aggregates over rows: episodes, success / collision / timeout rates, and the mean or
    median of the continuous metrics (``*_mean``, ``*_median``; successes only for
    ``path_ratio`` and ``time_to_goal``)."""
    d = rows_to_dicts(rows)
    n = len(d)
    if n == 0:
        return {"episodes": 0}
    col = lambda k: np.array([float(r[k]) for r in d])  # noqa: E731
    succ = col("success").astype(bool)
    out: dict[str, float] = {
        "episodes": n,
        "success_rate": float(succ.mean()),
        "collision_rate": float(col("collision").mean()),
        "timeout_rate": float(col("timeout").mean()),
        "vehicle_collision_rate": float(np.mean([bool(r.get("vehicle_collision", False)) for r in d])),
    }
    for k in ("min_clearance", "path_length", "sum_cost", "decision_ms", "steps"):
        v = col(k)
        out[f"{k}_mean"] = float(np.mean(v))
        out[f"{k}_median"] = float(np.median(v))
    out["min_clearance_min"] = float(np.min(col("min_clearance")))
    for k in ("path_ratio", "time_to_goal"):
        v = col(k)[succ]
        out[f"{k}_mean"] = float(np.mean(v)) if len(v) else float("nan")
        out[f"{k}_median"] = float(np.median(v)) if len(v) else float("nan")
    return out
