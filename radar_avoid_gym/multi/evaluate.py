"""Fly one policy in every vehicle of a multi-vehicle field and count what happens.

``radar-avoid multi --law random --vehicles 4 --layout swap --seeds 10`` (or
``python -m radar_avoid_gym.multi.evaluate ...``)
prints, per law, the share of vehicles that reached their goal, collided (with an obstacle or
another vehicle) or timed out, over every vehicle of every seed; ``--picture swap.png`` saves a
top view of seed 0 flown by the last law. A law flies each vehicle
unchanged: it sees only that vehicle's observation, so the others reach it only through its
radar. Stateful laws keep one state row per vehicle.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any, Mapping, Optional, Sequence

import numpy as np

from ..argtypes import OneLineParser, int_in
from ..evaluation import EpisodeResult
from .fields import MAX_VEHICLES
from .layouts import LAYOUTS
from .parallel import RadarAvoidParallelEnv


@dataclass(frozen=True)
class VehicleOutcome:
    """One vehicle's episode: seed, agent, success, collision (with a vehicle: ``vehicle_contact``), steps."""

    seed: int
    agent: str
    success: bool
    collision: bool
    vehicle_contact: bool
    steps: int


def picture(law: str, path: str, seed: int = 0, **env_kwargs: Any) -> list[VehicleOutcome]:
    """Fly ``law`` in every vehicle for one seeded episode and save a top view of the paths (PNG)."""
    import dataclasses

    from PIL import Image

    from ..baselines import make_policy
    from ..render import render_rgb

    env = RadarAvoidParallelEnv(**env_kwargs)
    a0 = env.possible_agents[0]
    policy = make_policy(
        law,
        observation_space=env.observation_space(a0),
        action_space=env.action_space(a0),
        config=env.config,
        seed=seed,
    )
    rows = fly(policy, env, seed)
    ends = ", ".join(
        f"{r.agent} " + ("goal" if r.success else "collision" if r.collision else "time-out") for r in rows
    )
    frame = dataclasses.replace(
        env.render_frame(a0, all_vehicles=True),
        title=f"{len(rows)} vehicles, {env.batch.layout}, law {law}, seed {seed}: {ends}",
    )
    Image.fromarray(render_rgb(frame, width=900, height=700)).save(path)
    return rows


def fly(policy: Any, env: RadarAvoidParallelEnv, seed: int) -> list[VehicleOutcome]:
    """One episode of ``env`` (seeded ``seed``) with ``policy`` (SB3 ``predict``) in every vehicle."""
    obs, _ = env.reset(seed=seed)
    agents = list(env.possible_agents)
    n = len(agents)
    if hasattr(policy, "reset"):
        policy.reset(seed)
    state = None
    starts = np.ones(n, bool)
    last = np.stack([obs[a] for a in agents])
    steps = dict.fromkeys(agents, 0)
    out: dict[str, VehicleOutcome] = {}
    core = env.core
    while env.agents:
        actions, state = policy.predict(last, state=state, episode_start=starts, deterministic=True)
        starts[:] = False
        flying = list(env.agents)
        before = core.live.copy()
        obs, _, terms, truncs, infos = env.step({a: actions[env.agent_name_mapping[a]] for a in flying})
        for a in flying:
            k = env.agent_name_mapping[a]
            last[k] = obs[a]
            steps[a] += 1
            if terms[a] or truncs[a]:
                info = infos[a]
                out[a] = VehicleOutcome(
                    seed,
                    a,
                    bool(info["is_success"]),
                    bool(info["collision"]),
                    bool(info["collision"]) and _touching_vehicle(core, k, before),
                    steps[a],
                )
    return [out[a] for a in agents]


def _touching_vehicle(core: Any, k: int, live_before: np.ndarray) -> bool:
    """Whether vehicle ``k`` ended within touching distance of another vehicle that was flying."""
    g = core.dynamic.group_of[k]
    others = [j for j in range(core.num_envs) if j != k and core.dynamic.group_of[j] == g and live_before[j]]
    if not others:
        return False
    d = np.linalg.norm(core.position[others] - core.position[k], axis=1)
    return bool(d.min() <= 2.0 * core.vehicle.radius + 1e-6)


def evaluate_vehicles(
    policy: Any,
    seeds: Sequence[int],
    env_kwargs: Mapping[str, Any],
    *,
    env_id: str = "",
    label: str = "",
    max_episode_steps: Optional[int] = None,
) -> list[EpisodeResult]:
    """One policy in every vehicle of a multi-vehicle field: one harness row per vehicle and seed.

    ``env_kwargs`` are :class:`RadarAvoidParallelEnv`'s (``dim``, ``num_vehicles``, ``layout``, the
    field and configuration); ``policy`` is a law name (built for the env, its generator reseeded
    per episode with :func:`radar_avoid_gym.evaluation.policy_seed`, as the harness does) or
    anything with SB3's ``predict``, called on all the field's vehicles at once (finished ones
    included, their actions dropped). Episode ``i`` resets the env with ``seeds[i]``; its rows are
    those of :class:`~radar_avoid_gym.evaluation.EpisodeResult`, measured from each vehicle's
    ``info`` as the single-vehicle harness measures them, with ``vehicle`` = k and
    ``vehicle_collision`` = the collision was a contact with another vehicle (``collision`` counts
    it too). ``decision_ms`` is the call time divided by the vehicles in flight.
    """
    from ..baselines import make_policy
    from ..evaluation import _kwargs_text, _policy_name, _reseed, policy_seed

    env = RadarAvoidParallelEnv(**dict(env_kwargs), max_episode_steps=max_episode_steps)
    agents = list(env.possible_agents)
    a0 = agents[0]
    if isinstance(policy, str):
        policy = make_policy(
            policy,
            observation_space=env.observation_space(a0),
            action_space=env.action_space(a0),
            config=env.config,
            seed=policy_seed(int(seeds[0])) if len(seeds) else 0,
        )
    name, dt, n = _policy_name(policy), float(env.config.vehicle.dt), len(agents)
    core, kw_text = env.core, _kwargs_text(env_kwargs)
    rows: list[EpisodeResult] = []
    for episode, seed in enumerate(seeds):
        _reseed(policy, policy_seed(int(seed)))
        obs, infos = env.reset(seed=int(seed))
        pos = np.array([infos[a]["position"] for a in agents], dtype=float)
        straight = np.array([infos[a]["goal_distance"] for a in agents], dtype=float)
        min_clear = np.array([infos[a]["clearance"] for a in agents], dtype=float)
        final = straight.copy()
        path, cost, reward, decide = np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(n)
        steps = np.zeros(n, dtype=int)
        success, collision, timeout, contact = (np.zeros(n, dtype=bool) for _ in range(4))
        last = np.stack([obs[a] for a in agents])
        starts, state = np.ones(n, dtype=bool), None
        while env.agents:
            flying = list(env.agents)
            t0 = time.perf_counter()
            actions, state = policy.predict(last, state=state, episode_start=starts, deterministic=True)
            spent = (time.perf_counter() - t0) / len(flying)
            starts[:] = False
            actions = np.asarray(actions, dtype=np.float32).reshape(n, -1)
            before = core.live.copy()
            obs, rew, terms, truncs, infos = env.step({a: actions[env.agent_name_mapping[a]] for a in flying})
            for a in flying:
                k, info = env.agent_name_mapping[a], infos[a]
                last[k] = obs[a]
                p = np.asarray(info["position"], dtype=float)
                path[k] += float(np.linalg.norm(p - pos[k]))
                pos[k] = p
                min_clear[k] = min(min_clear[k], float(info["clearance"]))
                cost[k] += float(info["cost"])
                reward[k] += float(rew[a])
                decide[k] += spent
                steps[k] += 1
                final[k] = float(info["goal_distance"])
                success[k] |= bool(info["is_success"])
                if terms[a] and bool(info["collision"]):
                    collision[k] = True
                    contact[k] = _touching_vehicle(core, k, before)
                timeout[k] |= bool(truncs[a]) and not terms[a]
        for k in range(n):
            rows.append(
                EpisodeResult(
                    policy=name,
                    env_id=env_id,
                    seed=int(seed),
                    episode=episode,
                    success=bool(success[k]),
                    collision=bool(collision[k]),
                    timeout=bool(timeout[k] and not success[k] and not collision[k]),
                    steps=int(steps[k]),
                    time_s=float(steps[k] * dt),
                    min_clearance=0.0 if collision[k] else float(min_clear[k]),
                    path_length=float(path[k]),
                    straight_line=float(straight[k]),
                    path_ratio=float(path[k] / straight[k]) if straight[k] > 0 else float("nan"),
                    time_to_goal=float(steps[k] * dt) if success[k] else float("nan"),
                    sum_cost=float(cost[k]),
                    sum_reward=float(reward[k]),
                    decision_ms=float(1e3 * decide[k] / max(steps[k], 1)),
                    final_goal_distance=float(final[k]),
                    label=label,
                    env_kwargs=kw_text,
                    vehicle=k,
                    vehicle_collision=bool(contact[k]),
                )
            )
    return rows


def evaluate_law(law: str, seeds: Sequence[int], **env_kwargs: Any) -> dict[str, Any]:
    """Rates of ``law`` flown in every vehicle of :class:`RadarAvoidParallelEnv` (``env_kwargs``) over ``seeds``."""
    from ..baselines import make_policy

    env = RadarAvoidParallelEnv(**env_kwargs)
    a0 = env.possible_agents[0]
    policy = make_policy(
        law,
        observation_space=env.observation_space(a0),
        action_space=env.action_space(a0),
        config=env.config,
        seed=int(seeds[0]) if len(seeds) else 0,
    )
    rows = [r for s in seeds for r in fly(policy, env, int(s))]
    n = max(len(rows), 1)
    return {
        "law": law,
        "vehicles": len(env.possible_agents),
        "episodes": len(seeds),
        "flights": len(rows),
        "success": sum(r.success for r in rows) / n,
        "collision": sum(r.collision for r in rows) / n,
        "vehicle_contact": sum(r.vehicle_contact for r in rows) / n,
        "timeout": sum(not r.success and not r.collision for r in rows) / n,
        "mean_steps": float(np.mean([r.steps for r in rows])) if rows else 0.0,
    }


def main(argv: Optional[Sequence[str]] = None) -> int:
    from ..baselines import LAWS

    p = OneLineParser(prog="radar-avoid multi", description="fly one law in every vehicle of a multi-vehicle field")
    p.add_argument("--law", nargs="+", default=["random"], choices=list(LAWS), help="law(s) to fly (default random)")
    p.add_argument("--dim", type=int, choices=(2, 3), default=2)
    p.add_argument("--vehicles", type=int_in(1, MAX_VEHICLES), default=4)
    p.add_argument("--field", default=None, help="generator name (default: forest in 2D, mixed in 3D)")
    p.add_argument("--layout", choices=LAYOUTS, default="swap")
    p.add_argument("--seeds", type=int_in(1, 10_000), default=10)
    p.add_argument(
        "--picture",
        default=None,
        metavar="PNG",
        help="also save a top view of seed 0 flown by the last law (2D), e.g. swap.png",
    )
    a = p.parse_args(argv)
    kw: dict[str, Any] = {"dim": a.dim, "num_vehicles": a.vehicles, "layout": a.layout}
    if a.field:
        kw["field"] = a.field
    print("| law | vehicles | flights | success | collision | of which vehicle-vehicle | timeout | mean steps |")
    print("|---|---|---|---|---|---|---|---|")
    for law in a.law:
        r = evaluate_law(law, list(range(a.seeds)), **kw)
        print(
            f"| {law} | {r['vehicles']} | {r['flights']} | {r['success']:.2f} | {r['collision']:.2f} | "
            f"{r['vehicle_contact']:.2f} | {r['timeout']:.2f} | {r['mean_steps']:.0f} |"
        )
    if a.picture:
        picture(a.law[-1], a.picture, 0, **kw)
        print(f"picture: {a.picture}")
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
