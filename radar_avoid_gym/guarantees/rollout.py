"""Batched episodes of one law over many ball fields on the project's vector core.

:func:`fly` puts field ``i`` into slot ``i`` of one
:class:`~radar_avoid_gym.envs.core.RadarAvoidCore` and steps all of them together, one
``predict`` of the law per step for the whole batch (rows that ended are retired from the
core's steps). Per episode it returns the least hull clearance (m, capped at the radar range,
the start included), collision, success and the steps flown.

Randomness. The laws draw their uniforms from ``policy._rng.random((n, k))``; here that is a
:class:`RowStreams`, a counter-based generator with one stream per episode, keyed by the
episode seed. Row ``i`` gets the same draws whatever the batch holds, so an episode replays
alone (:func:`replay_env`, through ``gymnasium.make``) exactly as it flew in its batch.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping, Optional, Sequence

import numpy as np

from radar_avoid_gym.envs.core import RadarAvoidCore
from radar_avoid_gym.envs.setup import EnvConfig, build_config

from .fields import BallField

__all__ = ["RowStreams", "Outcome", "fly", "replay_env", "make_law", "stream_key"]

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)


def _mix(z: np.ndarray) -> np.ndarray:
    """SplitMix64's finaliser on uint64 arrays (wrapping arithmetic)."""
    with np.errstate(over="ignore"):
        z = (z ^ (z >> np.uint64(30))) * _M1
        z = (z ^ (z >> np.uint64(27))) * _M2
    return z ^ (z >> np.uint64(31))


def stream_key(seed: int) -> int:
    """The 64-bit stream key of an episode seed (an int >= 0), through numpy's SeedSequence."""
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"an episode seed must be an int >= 0, got {seed!r}")
    return int(np.random.SeedSequence([int(seed), 0x6A7D]).generate_state(1, np.uint64)[0])


class RowStreams:
    """A counter-based generator with one stream per row: ``random((n, k))`` gives row ``i`` the
    next ``k`` uniforms in [0, 1) of stream ``keys[i]`` (SplitMix64 of key and counter)."""

    def __init__(self, keys: Sequence[int]) -> None:
        self.keys = np.array([int(k) for k in keys], dtype=np.uint64)
        self.counter = 0

    def random(self, shape: Any) -> np.ndarray:
        n, k = (shape, 1) if np.isscalar(shape) else tuple(shape)
        if n != len(self.keys):
            raise ValueError(f"RowStreams holds {len(self.keys)} rows, asked for {n}")
        j = np.arange(self.counter, self.counter + k, dtype=np.uint64)
        self.counter += k
        with np.errstate(over="ignore"):
            z = self.keys[:, None] + (j[None, :] + np.uint64(1)) * _GOLDEN
        return (_mix(z) >> np.uint64(11)).astype(np.float64) * (1.0 / 9007199254740992.0)


@dataclass
class Outcome:
    """Per-episode results (arrays of length B): least clearance (m), collision, success, steps."""

    min_clearance: np.ndarray
    collision: np.ndarray
    success: np.ndarray
    steps: np.ndarray

    @property
    def score(self) -> np.ndarray:
        """The search's objective: the least clearance, -1 for a collision (lower is worse)."""
        return np.where(self.collision, -1.0, self.min_clearance)


def make_law(law: str, config: EnvConfig, keys: Sequence[int]) -> Any:
    """The law ``law`` (default parameters) for ``config``, drawing from :class:`RowStreams` of ``keys``."""
    from gymnasium import spaces

    from radar_avoid_gym.baselines import make_policy
    from radar_avoid_gym.observation import ObservationLayout

    layout = ObservationLayout(config.dim, config.radar.bins, config.radar.range, config.vehicle.v_max)
    lo, hi = layout.bounds()
    policy = make_policy(
        law,
        observation_space=spaces.Box(lo, hi, dtype=np.float32),
        action_space=spaces.Box(-1.0, 1.0, (config.dim,), dtype=np.float32),
        config=config,
        seed=0,
    )
    policy._rng = RowStreams(keys)
    return policy


def fly(
    law: str,
    fields: Sequence[BallField],
    seeds: Sequence[int],
    env_kwargs: Optional[Mapping[str, Any]] = None,
    max_flight_time: float = 25.0,
) -> Outcome:
    """Fly ``law`` once in each field (episode seed ``seeds[i]``) with the env configuration
    ``env_kwargs`` (the env's keyword arguments, e.g. ``{"radar_range": 2.6}``), all in one core,
    for at most ``max_flight_time`` s of flight each.

    :raises ValueError: no fields, fields of mixed dimensions, seeds of another length, a bad
        configuration argument or time limit.
    """
    fields = list(fields)
    if not fields:
        raise ValueError("fly needs at least one field")
    dim = fields[0].dim
    if any(f.dim != dim for f in fields):
        raise ValueError("fly needs fields of one dimension")
    if len(seeds) != len(fields):
        raise ValueError(f"fly needs one seed per field: {len(fields)} fields, {len(seeds)} seeds")
    t = float(max_flight_time)
    if not 0.0 < t <= 1e4:
        raise ValueError(f"max_flight_time must be in (0, 1e4] s, got {max_flight_time!r}")
    config = build_config(dim, **dict(env_kwargs or {}))
    b = len(fields)
    core = RadarAvoidCore(dim, b, config.vehicle, config.radar, config.task, config.reward)
    for i, f in enumerate(fields):
        core.set_field(i, f.world(), f.start, f.goal)
    core.reset_vehicles(np.arange(b))
    policy = make_law(law, config, [stream_key(s) for s in seeds])
    n_steps = max(1, int(round(t / config.vehicle.dt)))
    min_clear = core.clearance().copy()
    collision = np.zeros(b, dtype=bool)
    success = np.zeros(b, dtype=bool)
    done = np.zeros(b, dtype=bool)
    steps = np.zeros(b, dtype=np.int64)
    state, starts = None, np.ones(b, dtype=bool)
    obs = core.observation()
    for _ in range(n_steps):
        actions, state = policy.predict(obs, state=state, episode_start=starts)
        starts = np.zeros(b, dtype=bool)
        out = core.step(np.asarray(actions, dtype=np.float64))
        live = ~done
        steps[live] += 1
        min_clear = np.where(live, np.minimum(min_clear, core.clearance()), min_clear)
        collision |= out.collision & live
        success |= out.success & live
        done |= out.terminated
        core.live[:] = ~done
        if done.all():
            break
        obs = core.obs
    return Outcome(min_clear, collision, success, steps)


def replay_env(
    law: str,
    field: BallField,
    seed: int,
    env_kwargs: Optional[Mapping[str, Any]] = None,
    max_flight_time: float = 25.0,
    record: bool = False,
) -> tuple[Outcome, Optional[dict]]:
    """One episode through the public env (``gymnasium.make("RadarAvoid{d}D-v0", field=World, ...)``),
    the law drawing from the episode's stream as in :func:`fly`.

    :returns: the outcome (arrays of length 1) and, with ``record``, ``{"positions", "velocities",
        "axes", "ranges"}`` per step (m, m/s, unit, m) and the env (``"env"``, closed) for a picture.
    """
    import gymnasium as gym

    import radar_avoid_gym  # noqa: F401  (registers the envs)

    env = gym.make(
        f"RadarAvoid{field.dim}D-v0",
        field=field.world(),
        start=tuple(field.start),
        goal=tuple(field.goal),
        max_flight_time=float(max_flight_time),
        **dict(env_kwargs or {}),
    )
    try:
        config = env.unwrapped.config
        policy = make_law(law, config, [stream_key(seed)])
        obs, info = env.reset(seed=0)
        trace = {
            "positions": [info["position"]],
            "velocities": [info["velocity"]],
            "axes": [info["radar_axis"]],
            "ranges": [info["radar"]],
        }
        min_clear, collision, success, steps = float(info["clearance"]), False, False, 0
        state, start = None, np.ones(1, dtype=bool)
        while True:
            action, state = policy.predict(obs[None], state=state, episode_start=start)
            start = np.zeros(1, dtype=bool)
            obs, _, terminated, truncated, info = env.step(action[0])
            steps += 1
            min_clear = min(min_clear, float(info["clearance"]))
            collision |= bool(info["collision"])
            success |= bool(info["is_success"])
            if record:
                for k, key in (
                    ("positions", "position"),
                    ("velocities", "velocity"),
                    ("axes", "radar_axis"),
                    ("ranges", "radar"),
                ):
                    trace[k].append(info[key])
            if terminated or truncated:
                break
    finally:
        env.close()
    out = Outcome(np.array([min_clear]), np.array([collision]), np.array([success]), np.array([steps]))
    if not record:
        return out, None
    rec = {k: np.asarray(v, dtype=float) for k, v in trace.items()}
    rec["config"] = config
    return out, rec
