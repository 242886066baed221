"""Episode runner for the benchmark: a policy over many seeded episodes, in lockstep batches.

``run_episodes(policy, env_id, env_kwargs, seeds, batch=8)`` steps ``batch`` single envs
(``gymnasium.make``) together and asks the policy for all their actions in one batched
``predict`` call (recurrent ``state`` and ``episode_start`` are passed as SB3 does). One row
per episode: success, collision, timeout, steps, time to goal (s, successes only), path length
(m) and its ratio to the straight start-goal distance, minimum clearance (m), cost (steps with
clearance below r_avoid), decision time (s of ``predict`` per vehicle-step).

The project's evaluation harness (``radar_avoid_gym.evaluation``) is used instead when it
exists and exposes ``evaluate`` / ``run_policy`` with this shape (see :func:`harness`).
"""

from __future__ import annotations

import math
import time
from typing import Any, Iterable, Optional, Sequence

import gymnasium as gym
import numpy as np

import radar_avoid_gym  # noqa: F401


def run_episodes(policy: Any, env_id: str, env_kwargs: Optional[dict], seeds: Sequence[int], batch: int = 8,
                 deterministic: bool = True) -> list[dict]:
    """Rows of per-episode metrics for ``policy`` on ``env_id`` (see the module docstring)."""
    rows: list[dict] = []
    seeds = list(seeds)
    for i in range(0, len(seeds), batch):
        rows.extend(_run_batch(policy, env_id, dict(env_kwargs or {}), seeds[i:i + batch], deterministic))
    return rows


def _run_batch(policy: Any, env_id: str, env_kwargs: dict, seeds: list[int], deterministic: bool) -> list[dict]:
    envs = [gym.make(env_id, **env_kwargs) for _ in seeds]
    obs, rows, start, prev = [], [], [], []
    for e, s in zip(envs, seeds):
        o, info = e.reset(seed=int(s))
        obs.append(o)
        start.append(info["position"].copy())
        prev.append(info["position"].copy())
        rows.append({"seed": int(s), "path_length_m": 0.0, "min_clearance_m": float(info["clearance"]), "cost": 0.0,
                     "steps": 0, "decision_s": 0.0})
    if hasattr(policy, "reset"):
        try:
            policy.reset(seed=int(seeds[0]))
        except TypeError:
            pass
    dt = envs[0].unwrapped.config.vehicle.dt
    alive = np.ones(len(envs), dtype=bool)
    obs_arr = np.stack(obs).astype(np.float32)
    state = None
    episode_start = np.ones(len(envs), dtype=bool)
    while alive.any():
        t0 = time.perf_counter()
        act, state = policy.predict(obs_arr, state=state, episode_start=episode_start, deterministic=deterministic)
        dec = (time.perf_counter() - t0) / max(1, int(alive.sum()))
        act = np.asarray(act, dtype=np.float32).reshape(len(envs), -1)
        episode_start = np.zeros(len(envs), dtype=bool)
        for j in np.flatnonzero(alive):
            o, _, te, tr, info = envs[j].step(act[j])
            r = rows[j]
            p = info["position"]
            r["path_length_m"] += float(np.linalg.norm(p - prev[j]))
            prev[j] = p.copy()
            r["min_clearance_m"] = min(r["min_clearance_m"], float(info["clearance"]))
            r["cost"] += float(info["cost"])
            r["steps"] += 1
            r["decision_s"] += dec
            obs_arr[j] = o
            if te or tr:
                alive[j] = False
                goal = envs[j].unwrapped.goal
                straight = float(np.linalg.norm(goal - start[j]))
                r["success"] = bool(info["is_success"])
                r["collision"] = bool(info["collision"])
                r["timeout"] = bool(tr and not te)
                r["time_s"] = r["steps"] * dt
                r["time_to_goal_s"] = r["steps"] * dt if r["success"] else math.nan
                r["path_ratio"] = r["path_length_m"] / straight if straight > 0 else math.nan
                r["decision_s"] = r["decision_s"] / r["steps"]
    for e in envs:
        e.close()
    return rows


def wilson(successes: int, n: int, z: float = 1.959964) -> tuple[float, float]:
    """95% Wilson score interval of a binomial proportion."""
    if n == 0:
        return (math.nan, math.nan)
    p = successes / n
    den = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / den
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    return (max(0.0, centre - half), min(1.0, centre + half))


def summarize(rows: Iterable[dict]) -> dict:
    """Aggregate episode rows: success (+ Wilson 95%), collision rate, means of the other metrics."""
    rows = list(rows)
    n = len(rows)
    k = sum(r["success"] for r in rows)
    lo, hi = wilson(k, n)

    def mean(key: str, only_success: bool = False) -> float:
        vals = [r[key] for r in rows if (r["success"] or not only_success) and not math.isnan(r[key])]
        return float(np.mean(vals)) if vals else math.nan

    return {
        "episodes": n,
        "success": k / n if n else math.nan,
        "success_lo": lo,
        "success_hi": hi,
        "collision": sum(r["collision"] for r in rows) / n if n else math.nan,
        "timeout": sum(r["timeout"] for r in rows) / n if n else math.nan,
        "min_clearance_m": float(np.min([r["min_clearance_m"] for r in rows])) if n else math.nan,
        "mean_min_clearance_m": mean("min_clearance_m"),
        "path_ratio": mean("path_ratio", only_success=True),
        "time_to_goal_s": mean("time_to_goal_s", only_success=True),
        "cost": mean("cost"),
        "decision_ms": 1e3 * mean("decision_s"),
    }
