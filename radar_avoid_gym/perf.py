"""``radar-avoid perf``: the performance benchmark, measured side by side in one run.

Sections (each rate is the best of a few interleaved rounds, ours and the reference
back to back, so that a busy machine slows both alike; compare the ratios):

1. single env: ``gymnasium.make(id)`` steps/s of both envs against ``CartPole-v1``;
2. vector env: ``make_vec(id, N, vectorization_mode="vector_entry_point")`` env-steps/s at
   N = 1, 64, 1024, 4096 against Gymnasium's ``CartPoleVectorEnv`` at the same N, with the
   time of the first reset (drawing N fields), and where the time of a step at N = 1024 goes;
3. field size: step cost as the forest grows from 100 to 10,000 trees at its default density,
   as a ratio to the 100-tree cost;
4. reactive laws (when :mod:`radar_avoid_gym.baselines` is installed): decision time per env
   of each law, batched (N = 1024 in one ``predict``) and single (one observation);
5. peak memory of the 2D vector env at N = 4096 (creation, reset and stepping).

Our envs fly a goal-seeking policy with noise (computed from the observation, its cost
included), so episodes end by collisions and successes and autoresets are part of the cost;
CartPole takes random actions. ``--quick`` shortens every measurement and skips the 3D
vector env at N = 4096 and the 3,000-tree field.
"""

from __future__ import annotations

import argparse
import cProfile
import os
import platform
import pstats
import re
import sys
import time
from dataclasses import dataclass
from typing import Any, Callable, Optional

import gymnasium as gym
import numpy as np

import radar_avoid_gym
from radar_avoid_gym import ENV_IDS

VECTOR_SIZES = (1, 64, 1024, 4096)
FIELD_SIZES = (100, 1_000, 3_000, 10_000)
DENSITY = 0.01  # trees per m^2, the forest default

TARGET_SINGLE = 0.5
TARGET_VECTOR = 0.25
TARGET_FIELD = 2.0
TARGET_DECISION_US = 1.0


@dataclass(frozen=True)
class Budget:
    seconds: float  # per measurement round
    rounds: int

    @staticmethod
    def of(quick: bool) -> "Budget":
        return Budget(0.25, 2) if quick else Budget(1.0, 3)


# ---------------------------------------------------------------------- timing helpers
def _rate(step: Callable[[], Any], per_call: int, seconds: float, min_calls: int = 2) -> float:
    """Units per second of ``step`` (doing ``per_call`` units) over about ``seconds``."""
    calls, t0 = 0, time.perf_counter()
    while True:
        step()
        calls += 1
        elapsed = time.perf_counter() - t0
        if calls >= min_calls and elapsed >= seconds:
            return calls * per_call / elapsed


def _best_pair(ours: Callable[[], float], ref: Callable[[], float], rounds: int) -> tuple[float, float]:
    a, b = 0.0, 0.0
    for _ in range(rounds):
        b = max(b, ref())
        a = max(a, ours())
    return a, b


def _fmt_rate(x: float) -> str:
    if x >= 1e6:
        return f"{x / 1e6:8.2f} M/s"
    if x >= 1e3:
        return f"{x / 1e3:8.1f} k/s"
    return f"{x:8.0f}  /s"


def _verdict(ok: bool) -> str:
    return "met" if ok else "NOT met"


class _Pilot:
    """Goal-seeking actions with noise from batched observations (N, n) -> (N, d)."""

    def __init__(self, layout, n: int, seed: int = 0) -> None:
        self.goal = layout.slices["goal_direction"]
        rng = np.random.default_rng(seed)
        self.noise = rng.normal(0.0, 0.6, (16, n, layout.dim)).astype(np.float32)
        self.k = 0

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        self.k = (self.k + 1) % len(self.noise)
        return obs[..., self.goal] + self.noise[self.k, : len(obs)] if obs.ndim == 2 else obs[self.goal] + self.noise[self.k, 0]


# ---------------------------------------------------------------------- 1. single env
def _single_rate(env_id: str, seconds: float) -> float:
    env = gym.make(env_id)
    obs, _ = env.reset(seed=0)
    if env_id.startswith("CartPole"):
        acts = [env.action_space.sample() for _ in range(64)]
        state = {"k": 0}

        def policy(_obs):
            state["k"] = (state["k"] + 1) % 64
            return acts[state["k"]]
    else:
        pilot = _Pilot(env.unwrapped.layout, 1)

        def policy(o):
            return pilot(o)

    box = {"obs": obs}

    def run100():
        o = box["obs"]
        for _ in range(100):
            o, _, term, trunc, _ = env.step(policy(o))
            if term or trunc:
                o, _ = env.reset()
        box["obs"] = o

    run100()
    return _rate(run100, 100, seconds)


def section_single(budget: Budget, out: dict) -> None:
    print("\n1. Single env (gymnasium.make, wrappers included): steps/s")
    print(f"   {'env':<18}{'ours':>12}{'CartPole-v1':>14}{'ratio':>8}   target >= {TARGET_SINGLE} x CartPole")
    for env_id in ENV_IDS:
        ours, ref = _best_pair(lambda: _single_rate(env_id, budget.seconds), lambda: _single_rate("CartPole-v1", budget.seconds), budget.rounds)
        ratio = ours / ref
        out[f"single:{env_id}"] = ratio
        print(f"   {env_id:<18}{_fmt_rate(ours):>12}{_fmt_rate(ref):>14}{ratio:8.3f}   {_verdict(ratio >= TARGET_SINGLE)}"
              f" ({1e6 / ours:.0f} us per step)")


# ---------------------------------------------------------------------- 2. vector env
def _cartpole_vec_rate(n: int, seconds: float) -> float:
    env = gym.make_vec("CartPole-v1", num_envs=n, vectorization_mode="vector_entry_point")
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    acts = [rng.integers(0, 2, n) for _ in range(16)]
    k = {"i": 0}

    def step():
        k["i"] = (k["i"] + 1) % 16
        env.step(acts[k["i"]])

    step()
    return _rate(step, n, seconds)


class _OurVec:
    def __init__(self, env_id: str, n: int, **kwargs: Any) -> None:
        t0 = time.perf_counter()
        self.env = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", **kwargs)
        self.obs, _ = self.env.reset(seed=0)
        self.reset_s = time.perf_counter() - t0
        self.n = n
        self.pilot = _Pilot(self.env.layout, n)
        self.ends = 0
        self.steps = 0

    def step(self) -> None:
        self.obs, _, term, trunc, _ = self.env.step(self.pilot(self.obs))
        self.ends += int(np.count_nonzero(term | trunc))
        self.steps += 1

    def rate(self, seconds: float) -> float:
        return _rate(self.step, self.n, seconds)


def _rss_kib() -> tuple[Optional[int], Optional[int]]:
    try:
        s = open("/proc/self/status").read()
        return int(re.search(r"VmRSS:\s+(\d+)", s).group(1)), int(re.search(r"VmHWM:\s+(\d+)", s).group(1))  # type: ignore[union-attr]
    except (OSError, AttributeError):
        return None, None


def _reset_peak() -> bool:
    try:
        with open("/proc/self/clear_refs", "w") as f:
            f.write("5")
        return True
    except OSError:
        return False


def _breakdown(vec: _OurVec, steps: int) -> list[tuple[str, float]]:
    """Where the time of a vector step goes (cProfile cumulative times, per step, ms)."""
    prof = cProfile.Profile()
    prof.enable()
    for _ in range(steps):
        vec.step()
    prof.disable()
    stats = pstats.Stats(prof).stats  # type: ignore[attr-defined]
    groups = {
        "radar scan (World.radar_scan)": ("world.py", "radar_scan"),
        "clearance (World.clearance)": ("world.py", "clearance"),
        "swept collision (World.swept_collision)": ("world.py", "swept_collision"),
        "field generation (FieldSource.make)": ("setup.py", "make"),
        "world stacking (World.stack)": ("world.py", "stack"),
        "core step, all (RadarAvoidCore.step)": ("core.py", "step"),
        "vector step, all": ("vector.py", "step"),
    }
    out = []
    for label, (fname, func) in groups.items():
        total = sum(v[3] for k, v in stats.items() if k[0].endswith(fname) and k[2] == func)
        out.append((label, 1e3 * total / steps))
    return out


def section_vector(budget: Budget, quick: bool, out: dict) -> None:
    print("\n2. Vector env (make_vec vector_entry_point) against CartPoleVectorEnv: env-steps/s")
    print(f"   {'env':<18}{'N':>6}{'ours':>12}{'CartPole':>12}{'ratio':>8}{'reset':>9}{'ends/step':>10}")
    breakdown = None
    for env_id in ENV_IDS:
        for n in VECTOR_SIZES:
            if quick and env_id.endswith("3D-v0") and n >= 4096:
                print(f"   {env_id:<18}{n:>6}   (skipped with --quick: {n} 3D fields take about a minute to draw)")
                continue
            memory = env_id == "RadarAvoid2D-v0" and n == 4096
            if memory:
                rss0, _ = _rss_kib()
                peak_ok = _reset_peak()
            vec = _OurVec(env_id, n)
            seconds = budget.seconds if n < 4096 else max(budget.seconds, 0.5)
            ours, ref = _best_pair(lambda: vec.rate(seconds), lambda: _cartpole_vec_rate(n, budget.seconds), budget.rounds)
            ratio = ours / ref
            out[f"vector:{env_id}:{n}"] = ratio
            print(f"   {env_id:<18}{n:>6}{_fmt_rate(ours):>12}{_fmt_rate(ref):>12}{ratio:8.3f}{vec.reset_s:8.1f}s"
                  f"{vec.ends / max(vec.steps, 1):10.2f}")
            if memory:
                rss1, hwm = _rss_kib()
                out["memory"] = (rss0, rss1, hwm if peak_ok else None, n)
            if env_id == "RadarAvoid2D-v0" and n == 1024:
                breakdown = _breakdown(vec, 10 if quick else 30)
                table = vec.env.core.worlds
                out["stacks"] = (table.main_builds, table.recent_builds, vec.steps, table.restack_threshold)
            del vec
    target = out.get("vector:RadarAvoid2D-v0:1024")
    if target is not None:
        print(f"   target: RadarAvoid2D-v0 (default forest) at N = 1024 >= {TARGET_VECTOR} x CartPoleVectorEnv:"
              f" {target:.3f}, {_verdict(target >= TARGET_VECTOR)}")
    if breakdown:
        print("   where a step of RadarAvoid2D-v0 at N = 1024 goes (cProfile, ms per step; nested):")
        for label, ms in breakdown:
            print(f"     {label:<42}{ms:8.2f} ms")
        mb, rb, steps, thr = out["stacks"]
        print(f"     stacked worlds built: {mb} full, {rb} recent-only, in {steps} steps (restack threshold {thr})")


# ---------------------------------------------------------------------- 3. field size
def _forest_for(count: int) -> dict:
    side = float(np.sqrt(count / DENSITY))
    pad = 20.0
    return dict(field="forest", density=DENSITY, padding=pad, start=(0.0, 0.0), goal=(side - 2 * pad, side - 2 * pad))


def section_fields(budget: Budget, quick: bool, out: dict) -> None:
    n = 8 if quick else 32
    print(f"\n3. Step cost as the forest grows at {DENSITY} trees/m^2 (vector env, N = {n}; us per env-step)")
    print(f"   {'trees':>8}{'us/env-step':>13}{'ratio':>8}{'field draw':>12}")
    base = None
    sizes = [c for c in FIELD_SIZES if not (quick and c == 3_000)]
    for count in sizes:
        vec = _OurVec("RadarAvoid2D-v0", n, **_forest_for(count))
        trees = vec.env.world_of(0).n_obstacles
        rate = max(vec.rate(budget.seconds) for _ in range(budget.rounds))
        cost = 1e6 / rate
        base = cost if base is None else base
        out[f"field:{count}"] = cost / base
        print(f"   {trees:>8}{cost:13.1f}{cost / base:8.2f}{1e3 * vec.reset_s / n:10.1f}ms")
    last = out.get(f"field:{sizes[-1]}")
    print(f"   target: cost at 10,000 <= {TARGET_FIELD} x cost at 100: {last:.2f}, {_verdict(last <= TARGET_FIELD)}")


# ---------------------------------------------------------------------- 4. reactive laws
def _decision_us(policy, obs: np.ndarray, seconds: float) -> float:
    state = None
    start = np.zeros(len(obs), dtype=bool) if obs.ndim == 2 else np.zeros(1, dtype=bool)
    _, state = policy.predict(obs, state=None, episode_start=start)
    box = {"state": state}

    def call():
        _, box["state"] = policy.predict(obs, state=box["state"], episode_start=start)

    rate = _rate(call, 1, seconds, min_calls=3)
    return 1e6 / rate / (len(obs) if obs.ndim == 2 else 1)


def section_laws(budget: Budget, out: dict) -> None:
    try:
        from radar_avoid_gym.baselines import LAWS, make_policy
    except ImportError as err:
        print(f"\n4. Reactive laws: skipped (radar_avoid_gym.baselines not available: {err})")
        return

    def laws_for(dim: int) -> list[str]:
        return [name for name, info in LAWS.items() if dim in getattr(info, "classes", {dim: None})]
    n = 1024
    print(f"\n4. Reactive laws: decision time per env (us), batched (N = {n} in one predict) and single;"
          f" target <= {TARGET_DECISION_US} us batched")
    print(f"   {'env':<18}{'law':<15}{'batched':>10}{'single':>10}")
    worst = 0.0
    for env_id in ENV_IDS:
        vec = _OurVec(env_id, n)
        for _ in range(30):
            vec.step()
        obs = vec.obs
        for name in laws_for(vec.env.dim):
            policy = make_policy(name, vec.env, seed=0)
            batched = min(_decision_us(policy, obs, budget.seconds / 2) for _ in range(budget.rounds))
            single = min(_decision_us(policy, obs[0], budget.seconds / 2) for _ in range(budget.rounds))
            worst = max(worst, batched)
            print(f"   {env_id:<18}{name:<15}{batched:10.3f}{single:10.1f}")
        del vec
    out["laws"] = worst
    print(f"   target: <= {TARGET_DECISION_US} us per env batched: slowest law {worst:.3f} us, {_verdict(worst <= TARGET_DECISION_US)}")


# ---------------------------------------------------------------------- 5. memory
def section_memory(out: dict) -> None:
    print("\n5. Peak memory of RadarAvoid2D-v0 at N = 4096 (creation, reset, stepping)")
    mem = out.get("memory")
    if mem is None:
        print("   not measured")
        return
    rss0, rss1, hwm, n = mem
    if rss0 is None:
        print("   not available on this platform (/proc/self/status)")
        return
    if hwm is not None:
        print(f"   peak {(hwm - rss0) / 1024:.0f} MiB above the process before it ({(hwm - rss0) / n:.0f} KiB per sub-env);"
              f" {(rss1 - rss0) / 1024:.0f} MiB still held after stepping")
    else:
        print(f"   {(rss1 - rss0) / 1024:.0f} MiB held after stepping (the peak could not be reset here)")


# ---------------------------------------------------------------------- main
def main(argv: Optional[list[str]] = None) -> int:
    parser = argparse.ArgumentParser(prog="radar-avoid perf", description=__doc__.split("\n\n")[0].replace("``", ""))
    parser.add_argument("--quick", action="store_true", help="shorter measurements; skip the largest 3D vector env")
    parser.add_argument("--sections", default="single,vector,fields,laws,memory",
                        help="comma-separated subset of: single, vector, fields, laws, memory")
    args = parser.parse_args(argv)
    wanted = {s.strip() for s in args.sections.split(",") if s.strip()}
    unknown = wanted - {"single", "vector", "fields", "laws", "memory"}
    if unknown:
        parser.error(f"unknown sections: {', '.join(sorted(unknown))}")
    budget = Budget.of(args.quick)
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"radar-avoid-gym {radar_avoid_gym.__version__} perf{' --quick' if args.quick else ''}: "
          f"Python {platform.python_version()}, numpy {np.__version__}, gymnasium {gym.__version__}, "
          f"{os.cpu_count()} CPUs, load average {load:.1f}")
    print(f"best of {budget.rounds} interleaved rounds of {budget.seconds:g} s each")
    t0 = time.perf_counter()
    out: dict = {}
    if "single" in wanted:
        section_single(budget, out)
    if "vector" in wanted or "memory" in wanted:
        section_vector(budget, args.quick, out)
    if "fields" in wanted:
        section_fields(budget, args.quick, out)
    if "laws" in wanted:
        section_laws(budget, out)
    if "memory" in wanted or "vector" in wanted:
        section_memory(out)
    print(f"\ntotal {time.perf_counter() - t0:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
