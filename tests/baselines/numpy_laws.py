"""Reference oracle: the reactive laws as they were written in vectorised numpy, before they were
compiled (:mod:`radar_avoid_gym.baselines.kernels`).

Each function takes a law object of the package for its parameters (attributes as the classes
set them: ``v_mag``, ``apply``, ``_g``, ...) and recomputes, batched over rows with the numpy
building blocks of :mod:`radar_avoid_gym.baselines.avoidance`:

* :func:`perceive`: eqs. 5-8 from observations (B, size) -- the former ``ReactivePolicy.perceive``;
* :func:`command`: the law's velocity command (B, d) in m/s and new state -- the former
  ``_command`` of every law class;
* :func:`predict`: the former ``ReactivePolicy.predict`` on top of both, drawing from ``rng``.
"""

from __future__ import annotations

import math
from typing import Any, Optional

import numpy as np

from radar_avoid_gym.baselines import laws as L
from radar_avoid_gym.baselines.avoidance import (
    basic_modification,
    bin_directions,
    brake_command,
    cone_direction_max_z,
    critical_range,
    k_avoid,
    nominal_command,
    perpendicular_direction,
    random_unit_vectors,
    rotate_2d,
)
from radar_avoid_gym.baselines.policy import ACTION_NORM_LIMIT, Perception
from radar_avoid_gym.dynamics import saturate_norm
from radar_avoid_gym.observation import ALTITUDE_SCALE

CRUISE, BRAKE, MANOEUVRE = 0.0, 1.0, 2.0


def perceive(law: Any, observations: np.ndarray) -> Perception:
    """Decode a batch of observations (B, size) and compute eqs. 5-8 for every row."""
    cfg = law.config
    veh, radar = cfg.vehicle, cfg.radar
    o = law.layout.decode(np.asarray(observations, dtype=np.float64).reshape(-1, law.layout.size))
    ranges, axis, vel = o["ranges"], o["radar_axis"], o["velocity"]
    b = len(ranges)
    speed = np.sqrt(np.einsum("ij,ij->i", vel, vel))
    seen = ranges < radar.range * (1.0 - 1e-6)
    detected = seen.any(axis=1)
    nearest = np.argmin(np.where(seen, ranges, np.inf), axis=1)
    r0 = np.where(detected, ranges[np.arange(b), nearest], radar.range)
    if radar.bins == 1 or law.bin_reading == "min_range":
        e0 = axis.copy()
    else:
        e0 = bin_directions(axis, radar.bins, radar.half_angle)[np.arange(b), nearest]
    n = np.sqrt(np.einsum("ij,ij->i", e0, e0))
    e0 = e0 / np.where(n > 0, n, 1.0)[:, None]
    v_nom = nominal_command(o["goal_vector"], veh.tau_x, veh.v_max)
    r_cr = critical_range(v_nom if law.conservative_r_cr else vel, e0, veh.a_max)
    k = np.where(detected, k_avoid(r0, r_cr, law.r_avoid), 0.0)
    v_mod, active = basic_modification(v_nom, e0, k, detected)
    return Perception(
        ranges=ranges,
        axis=axis,
        velocity=vel,
        speed=speed,
        goal_vector=o["goal_vector"],
        goal_distance=o["goal_distance"],
        altitude=o.get("altitude"),
        detected=detected,
        r0=r0,
        e0=e0,
        v_nom=v_nom,
        r_cr=r_cr,
        k=k,
        v_mod=v_mod,
        active=active,
        critical=active & (r0 <= r_cr + law.r_avoid),
    )


def _gain(law: Any, p: Perception) -> np.ndarray:
    if law.apply == "modification":
        return p.active.astype(float)
    if law.apply == "k_avoid":
        return np.where(p.active, p.k, 0.0)
    if law.apply == "critical":
        return p.critical.astype(float)
    return (p.detected & (p.speed < law.v_min)).astype(float)


def _direction(law: Any, p: Perception) -> np.ndarray:
    if isinstance(law, L.Turn2DLaw):
        return rotate_2d(p.e0, law._g)
    if isinstance(law, L.ConeTurn3DLaw):
        return cone_direction_max_z(p.e0, math.radians(law.gamma_deg), p.goal_vector)
    return perpendicular_direction(p.e0, math.radians(law.gamma_deg), law.turn_direction == "ccw", p.goal_vector)


def _safe(law: Any, p: Perception, state: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    veh = law.config.vehicle
    st = state.copy()
    phase = st[:, 0]
    phase[(phase == CRUISE) & p.critical] = BRAKE
    go = (phase == BRAKE) & (p.speed < law.v_min)
    if go.any():
        st[go, 1:3] = rotate_2d(p.e0[go], law._g)
        st[go, 3] = 0.0
        phase[go] = MANOEUVRE
    side = phase == MANOEUVRE
    d = st[:, 1:3]
    st[side & ~go, 3] += p.speed[side & ~go] * veh.dt
    ahead = p.detected & (p.r0 <= p.r_cr + law.r_avoid) & (np.einsum("ij,ij->i", p.e0, d) > 0.5)
    blocked = side & ~go & ahead
    phase[blocked] = BRAKE
    done = (phase == MANOEUVRE) & (st[:, 3] >= law.evade_distance)
    phase[done] = CRUISE
    st[:, 0] = phase
    v_cmd = p.v_mod.copy()
    brake = phase == BRAKE
    v_cmd[brake] = brake_command(p.velocity[brake], veh.a_max, veh.tau_v, veh.dt)
    side = phase == MANOEUVRE
    v_cmd[side] = veh.v_max * d[side]
    return v_cmd, st


def _combined_cruise(law: Any, p: Perception) -> np.ndarray:
    g = math.radians(law.gamma_deg)
    if law.augmentation == "perpendicular":
        d = perpendicular_direction(p.e0, g, law.turn_direction == "ccw", p.goal_vector)
    else:
        d = cone_direction_max_z(p.e0, g, p.goal_vector)
    far = p.active & ~p.critical
    gain = np.where(far, p.k if law.apply == "k_avoid" else 1.0, 0.0)
    return p.v_mod + (law.v_mag * gain)[:, None] * d


def _climb(law: Any, p: Perception, state: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    veh = law.config.vehicle
    st = state.copy()
    phase = st[:, 0]
    alt = p.altitude
    phase[(phase == CRUISE) & p.critical] = BRAKE
    up = (phase == BRAKE) & (p.speed < law.v_min)
    st[up, 1] = alt[up]
    phase[up] = MANOEUVRE
    climbing = phase == MANOEUVRE
    target = np.minimum(st[:, 1] + law.climb_step, ALTITUDE_SCALE - 1e-3)
    overhead = p.detected & (p.e0[:, 2] > 0.5) & (p.r0 <= p.r_cr + law.r_avoid)
    done = climbing & ~up & ((alt >= target) | overhead)
    phase[done] = CRUISE
    st[:, 0] = phase
    cruise = _combined_cruise(law, p) if isinstance(law, L.Combined3DLaw) else p.v_mod
    v_cmd = cruise.copy()
    brake = phase == BRAKE
    v_cmd[brake] = brake_command(p.velocity[brake], veh.a_max, veh.tau_v, veh.dt)
    climbing = phase == MANOEUVRE
    v_cmd[climbing] = 0.0
    v_cmd[climbing, 2] = law.v_climb
    return v_cmd, st


def _random_cycle(law: Any, p: Perception, state: np.ndarray, draws: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    st = state.copy()
    left, kick_dir = st[:, 0], st[:, 1:]
    fire = (p.speed < law.v_trigger) & (left <= 0.0)
    if law.require_detection:
        fire &= p.detected
    n = random_unit_vectors(draws, law.dim)
    toward = np.einsum("ij,ij->i", n, p.e0)
    n = n - np.where(toward > 0.0, 2.0 * toward, 0.0)[:, None] * p.e0
    kick_dir[fire] = n[fire]
    left[fire] = law.hold
    on = left > 0.0
    v_cmd = p.v_mod + np.where(on, law.v_mag, 0.0)[:, None] * kick_dir
    left[on] -= law.config.vehicle.dt
    st[:, 0] = left
    st[:, 1:] = kick_dir
    return v_cmd, st


def command(law: Any, p: Perception, state: np.ndarray, draws: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The law's velocity commands (B, d) in m/s and its new state (B, state_size)."""
    if isinstance(law, L.NominalLaw):
        return p.v_nom, state
    if isinstance(law, L.BasicLaw):
        return p.v_mod, state
    if isinstance(law, L.RandomCycleLaw):
        return _random_cycle(law, p, state, draws)
    if isinstance(law, L.RandomLaw):
        kick = p.speed < law.v_min
        if law.require_detection:
            kick &= p.detected
        n = random_unit_vectors(draws, law.dim)
        return p.v_mod + np.where(kick, law.v_mag, 0.0)[:, None] * n, state
    if isinstance(law, L.TurnFollow2DLaw):
        d = _direction(law, p)
        opposing = np.maximum(0.0, -np.einsum("ij,ij->i", p.v_mod, d))
        return p.v_mod + ((law.v_mag + opposing) * _gain(law, p))[:, None] * d, state
    if isinstance(law, (L.Turn2DLaw, L.ConeTurn3DLaw, L.Perpendicular3DLaw)):
        return p.v_mod + (law.v_mag * _gain(law, p))[:, None] * _direction(law, p), state
    if isinstance(law, L.Safe2DLaw):
        return _safe(law, p, state)
    if isinstance(law, L.Climb3DLaw):
        return _climb(law, p, state)
    raise TypeError(f"no numpy reference for {type(law).__name__}")


def predict(
    law: Any,
    observation: np.ndarray,
    rng: np.random.Generator,
    state: Optional[np.ndarray] = None,
    episode_start: Optional[np.ndarray] = None,
) -> tuple[np.ndarray, Optional[np.ndarray], np.ndarray]:
    """``(actions, state, v_cmd)``: the former ``predict`` (draws from ``rng``) and the float64
    commands (m/s) before cleaning and saturation."""
    obs = np.asarray(observation)
    single = obs.ndim == 1
    obs2 = obs.reshape(-1, law.layout.size)
    n = len(obs2)
    st = law._prepare_state(state, episode_start, n)
    draws = rng.random((n, law.random_draws)) if law.random_draws else np.zeros((n, 0))
    v_cmd, new_state = command(law, perceive(law, obs2), st, draws)
    clean = np.where(np.isfinite(v_cmd), v_cmd, 0.0)
    actions = saturate_norm(clean / law.config.vehicle.v_max, ACTION_NORM_LIMIT).astype(np.float32)
    return (actions[0] if single else actions), (new_state if law.state_size else None), v_cmd
