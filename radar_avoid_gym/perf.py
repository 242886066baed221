"""``radar-avoid perf``: the performance benchmark, measured side by side in one run.

Sections (each rate is the best of a few interleaved rounds, ours and the reference
back to back, so that a busy machine slows both alike; compare the ratios):

0. JIT: a cold compile of the kernels (a subprocess with an empty numba cache) and a warm
   start (a second subprocess on that cache: import, make, reset, first step);
1. single env: ``gymnasium.make(id)`` steps/s of both envs against ``CartPole-v1``;
2. vector env: ``make_vec(id, N, vectorization_mode="vector_entry_point")`` env-steps/s at
   N = 1, 64, 1024, 4096 against Gymnasium's ``CartPoleVectorEnv`` at the same N, fresh
   (right after the first reset) and in steady state (after 300 steps, autoresets drawing
   new fields included), with the time of the first reset (drawing N fields), the reset cost
   per field, and where the time of a step at N = 1024 goes;
3. field size: step cost as the forest grows from 100 to 10,000 trees at its default density,
   as a ratio to the 100-tree cost;
4. reactive laws (when :mod:`radar_avoid_gym.baselines` is installed): decision time per env
   of each law, batched (N = 1024 in one ``predict``) and single (one observation);
5. peak memory of the 2D vector env at N = 4096 (creation, reset and stepping);
6. SB3 PPO training throughput (MlpPolicy, 16 envs in a DummyVecEnv, the same PPO settings)
   on ``RadarAvoid2D-v0`` next to the same on ``CartPole-v1`` (when stable-baselines3 is there);
7. moving obstacles: the single 2D env's step in the default forest with 32 random walkers
   (``moving=32``) against the static forest;
8. several vehicles: the cost per vehicle-step of 16 and 64 vehicles in one 2D forest (lanes
   4 m apart, every vehicle an obstacle to the others) against one vehicle in that field, and
   against as many vehicles each alone in its own copy of the field (the same batch size: what
   the bodies cost).

Our envs fly a goal-seeking policy with noise (computed from the observation, its cost
included), so episodes end by collisions and successes and autoresets are part of the cost;
CartPole takes random actions. ``--quick`` shortens every measurement and skips the 3D
vector env at N = 4096 and the 3,000-tree field.
"""

from __future__ import annotations

import argparse
import contextlib
import cProfile
import io
import os
import platform
import pstats
import re
import sys
import time
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from typing import Any, Callable, Optional, cast

import gymnasium as gym
import numpy as np

import radar_avoid_gym
from radar_avoid_gym import ENV_IDS
from radar_avoid_gym.atomic import atomic_write_text

VECTOR_SIZES = (1, 64, 1024, 4096)
FIELD_SIZES = (100, 1_000, 3_000, 10_000)
DENSITY = 0.01  # trees per m^2, the forest default

TARGET_SINGLE = {"RadarAvoid2D-v0": 0.75, "RadarAvoid3D-v0": 0.5}
TARGET_VECTOR = {"RadarAvoid2D-v0": 0.15, "RadarAvoid3D-v0": 0.04}  # N = 1024, steady state
TARGET_FIELD = 2.0
TARGET_DECISION_US = 1.0  # batched, per row
TARGET_SINGLE_DECISION_US = 20.0  # one predict on one observation
TARGET_PPO = 0.8
TARGET_COLD_S, TARGET_WARM_S = 30.0, 1.5
TARGET_RESET_MS = {"forest 2D": 0.3, "urban 2D": 1.0, "mixed 3D": 1.0, "village 3D": 2.0}
TARGET_MOVING = 1.5  # step with 32 walkers / static step
TARGET_VEHICLES = {16: 1.5, 64: 2.0}  # cost per vehicle-step / that of one vehicle in the field
STEADY_STEPS = 300


@dataclass(frozen=True)
class Budget:
    seconds: float  # per measurement round
    rounds: int

    @staticmethod
    def of(quick: bool) -> "Budget":
        return Budget(0.25, 2) if quick else Budget(1.0, 3)


# ---------------------------------------------------------------------- timing helpers
#: The clock of every rate: the CPU time of this thread, so that the figures hold on a machine
#: that other work keeps busy (wall time there counts the waits for a core). Everything timed
#: runs in this thread: the kernels are numba without ``parallel``, torch has one thread.
_clock = time.thread_time


def _rate(step: Callable[[], Any], per_call: int, seconds: float, min_calls: int = 2) -> float:
    """Units per second of ``step`` (doing ``per_call`` units) over about ``seconds``."""
    calls, t0 = 0, _clock()
    while True:
        step()
        calls += 1
        elapsed = _clock() - t0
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
        self.single = list(self.noise[:, 0])  # (the policy's own cost kept small: a list lookup)
        self.k = 0

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        self.k = k = (self.k + 1) & 15
        return obs[..., self.goal] + self.noise[k, : len(obs)] if obs.ndim == 2 else obs[self.goal] + self.single[k]


# ---------------------------------------------------------------------- 1. single env
def _single_rate(env_id: str, seconds: float) -> float:
    env: Any = gym.make(env_id)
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
    print(f"   {'env':<18}{'ours':>12}{'CartPole-v1':>14}{'ratio':>8}   target (x CartPole)")
    for env_id in ENV_IDS:
        ours, ref = _best_pair(
            lambda: _single_rate(env_id, budget.seconds),
            lambda: _single_rate("CartPole-v1", budget.seconds),
            budget.rounds,
        )
        ratio = ours / ref
        out[f"single:{env_id}"] = ratio
        target = TARGET_SINGLE[env_id]
        print(
            f"   {env_id:<18}{_fmt_rate(ours):>12}{_fmt_rate(ref):>14}{ratio:8.3f}   >= {target}: {_verdict(ratio >= target)}"
            f" ({1e6 / ours:.0f} us per step, resets included)"
        )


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
        self.env = cast(Any, gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", **kwargs))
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
        "fused kernel (dynamics, swept, scan, clearance, reward, obs)": ("core.py", "_run"),
        "field generation at autoreset (FieldSource.make)": ("setup.py", "make"),
        "slot install at autoreset (SlotTable.set)": ("packed.py", "set"),
        "infos (RadarAvoidVectorEnv._info)": ("vector.py", "_info"),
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
    print(f"   {'env':<18}{'N':>6}{'state':>8}{'ours':>12}{'CartPole':>12}{'ratio':>8}{'reset':>9}{'ends/step':>10}")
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
            # fresh: the first steps after the reset (one short round, before autoresets set in)
            ours, ref = _best_pair(
                partial(vec.rate, min(seconds, 0.2)), lambda: _cartpole_vec_rate(n, budget.seconds), 1
            )
            print(
                f"   {env_id:<18}{n:>6}{'fresh':>8}{_fmt_rate(ours):>12}{_fmt_rate(ref):>12}{ours / ref:8.3f}{vec.reset_s:8.1f}s"
            )
            out[f"vector-fresh:{env_id}:{n}"] = ours / ref
            while vec.steps < STEADY_STEPS:
                vec.step()
            vec.ends, vec.steps = 0, 0
            ours, ref = _best_pair(
                partial(vec.rate, seconds), lambda: _cartpole_vec_rate(n, budget.seconds), budget.rounds
            )
            ratio = ours / ref
            out[f"vector:{env_id}:{n}"] = ratio
            print(
                f"   {env_id:<18}{n:>6}{'steady':>8}{_fmt_rate(ours):>12}{_fmt_rate(ref):>12}{ratio:8.3f}{'':>9}"
                f"{vec.ends / max(vec.steps, 1):10.2f}"
            )
            if memory:
                rss1, hwm = _rss_kib()
                out["memory"] = (rss0, rss1, hwm if peak_ok else None, n)
            if env_id == "RadarAvoid2D-v0" and n == 1024:
                breakdown = _breakdown(vec, 10 if quick else 30)
                table = vec.env.core.table
                out["stacks"] = (table.installs, table.compactions, vec.steps + 300)
            del vec
    for env_id in ENV_IDS:
        got = out.get(f"vector:{env_id}:1024")
        if got is not None:
            t = TARGET_VECTOR[env_id]
            print(
                f"   target: {env_id} (default field) at N = 1024, steady state >= {t} x CartPoleVectorEnv:"
                f" {got:.3f}, {_verdict(got >= t)}"
            )
    if breakdown:
        print("   where a steady-state step of RadarAvoid2D-v0 at N = 1024 goes (cProfile, ms per step; nested):")
        for label, ms in breakdown:
            print(f"     {label:<62}{ms:8.2f} ms")
        installs, compactions, steps = out["stacks"]
        print(
            f"     world table: {installs} slot installs, {compactions} compactions in about {steps} steps (never a restack)"
        )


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
    last = out[f"field:{sizes[-1]}"]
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
    print(
        f"\n4. Reactive laws: decision time per env (us), batched (N = {n} in one predict) and single;"
        f" targets <= {TARGET_DECISION_US} us batched, <= {TARGET_SINGLE_DECISION_US:g} us single"
    )
    print(f"   {'env':<18}{'law':<15}{'batched':>10}{'single':>10}")
    worst, worst_single = 0.0, 0.0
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
            worst_single = max(worst_single, single)
            print(f"   {env_id:<18}{name:<15}{batched:10.3f}{single:10.1f}")
        del vec
    out["laws"] = worst
    out["laws:single"] = worst_single
    print(
        f"   target: <= {TARGET_DECISION_US} us per env batched: slowest law {worst:.3f} us, {_verdict(worst <= TARGET_DECISION_US)}"
    )
    print(
        f"   target: <= {TARGET_SINGLE_DECISION_US:g} us on one observation: slowest law {worst_single:.1f} us, "
        f"{_verdict(worst_single <= TARGET_SINGLE_DECISION_US)}"
    )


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
        print(
            f"   peak {(hwm - rss0) / 1024:.0f} MiB above the process before it ({(hwm - rss0) / n:.0f} KiB per sub-env);"
            f" {(rss1 - rss0) / 1024:.0f} MiB still held after stepping"
        )
    else:
        print(f"   {(rss1 - rss0) / 1024:.0f} MiB held after stepping (the peak could not be reset here)")


# ---------------------------------------------------------------------- 0. JIT cost
_FIRST_STEP = (
    "import time; t0 = time.perf_counter(); import numpy as np, gymnasium as gym, radar_avoid_gym\n"
    "for d in (2, 3):\n"
    "    e = gym.make(f'RadarAvoid{d}D-v0'); e.reset(seed=0); e.step(np.zeros(d, np.float32))\n"
    "    v = gym.make_vec(f'RadarAvoid{d}D-v0', num_envs=2, vectorization_mode='vector_entry_point')\n"
    "    v.reset(seed=0); v.step(np.zeros((2, d), np.float32))\n"
    "print(time.perf_counter() - t0)\n"
)


def section_jit(out: dict) -> None:
    import subprocess
    import tempfile

    print(
        "\n0. JIT: cold compile (empty numba cache) and warm start (same cache), each a fresh process:"
        " import, make, reset and first step of both envs, single and vector"
    )
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)
        times, walls = [], []
        for _ in range(2):
            t0, c0 = time.perf_counter(), _children_cpu()
            r = subprocess.run([sys.executable, "-c", _FIRST_STEP], env=env, capture_output=True, text=True)
            wall, cpu = time.perf_counter() - t0, _children_cpu() - c0
            if r.returncode != 0:
                print(f"   failed: {r.stderr.strip().splitlines()[-1] if r.stderr else r.returncode}")
                return
            times.append(cpu if cpu == cpu else wall)  # CPU seconds where the platform tells them
            walls.append(wall)
    cold, warm = times
    out["jit"] = (cold, warm)
    print(
        f"   cold {cold:6.1f} s CPU, {walls[0]:.1f} s wall (target < {TARGET_COLD_S:g} s: {_verdict(cold < TARGET_COLD_S)});"
        f" warm {warm:5.2f} s CPU, {walls[1]:.2f} s wall (target < {TARGET_WARM_S:g} s: {_verdict(warm < TARGET_WARM_S)})"
    )


def _children_cpu() -> float:
    """CPU seconds (user + system) of the finished child processes so far (NaN where unknown)."""
    try:
        import resource
    except ImportError:  # not on this platform
        return float("nan")
    ru = resource.getrusage(resource.RUSAGE_CHILDREN)
    return ru.ru_utime + ru.ru_stime


# ---------------------------------------------------------------------- reset cost
def section_resets(budget: Budget, out: dict) -> None:
    from radar_avoid_gym.envs.core import RadarAvoidCore
    from radar_avoid_gym.envs.setup import FieldSource, build_config

    print("\n2b. Reset cost per field (draw the field, install it in a slot, place and sense): ms")
    cases = [
        ("forest", 2, {}),
        ("wall", 2, {}),
        ("urban", 2, {}),
        ("empty", 2, {}),
        ("forest", 3, {}),
        ("mixed", 3, {}),
        ("village", 3, {}),
        ("urban", 3, {}),
        ("wall", 3, {}),
        ("forest", 2, {"moving": 32}),
        ("crossing", 2, {}),
    ]
    for name, dim, options in cases:
        src = FieldSource(dim, name, None, None, options)
        cfg = build_config(dim)
        core = RadarAvoidCore(dim, 1, cfg.vehicle, cfg.radar, cfg.task, cfg.reward)
        rng = np.random.default_rng(0)
        zero = np.zeros(1, np.int64)

        def once() -> None:
            world, start, goal, _, moving = src.make(rng)
            core.set_field(0, world, start, goal)
            core.set_moving(0, moving, rng)
            core.reset_vehicles(zero)

        once()
        ms = 1e3 / max(_rate(once, 1, budget.seconds / 2, min_calls=5) for _ in range(budget.rounds))
        key = f"{name} {dim}D" + (f" + {options['moving']} walkers" if options else "")
        out[f"reset:{key}"] = ms
        target = TARGET_RESET_MS.get(key)
        verdict = f"   target <= {target} ms: {_verdict(ms <= target)}" if target else ""
        print(f"   {key:<24}{ms:8.3f} ms{verdict}")


# ---------------------------------------------------------------------- 6. PPO training throughput
def section_ppo(budget: Budget, quick: bool, out: dict) -> None:
    try:
        from stable_baselines3 import PPO
        from stable_baselines3.common.env_util import make_vec_env
    except ImportError as err:
        print(f"\n6. PPO training throughput: skipped (stable-baselines3 not available: {err})")
        return
    import torch

    torch.set_num_threads(1)
    steps = 4096 if quick else 16384
    print(
        f"\n6. SB3 PPO training throughput (MlpPolicy, 16 envs, n_steps 128, batch 256, 4 epochs,"
        f" {steps} steps, torch threads 1): env-steps/s"
    )

    def rate(env_id: str) -> float:
        venv = make_vec_env(env_id, n_envs=16, seed=0)
        model = PPO("MlpPolicy", venv, n_steps=128, batch_size=256, n_epochs=4, seed=0, device="cpu", verbose=0)
        model.learn(256 * 16 // 16)  # warm-up
        t0 = _clock()
        model.learn(steps, reset_num_timesteps=False)
        venv.close()
        return steps / (_clock() - t0)

    ours, ref = _best_pair(lambda: rate("RadarAvoid2D-v0"), lambda: rate("CartPole-v1"), 1 if quick else 2)
    out["ppo"] = ours / ref
    print(
        f"   RadarAvoid2D-v0 {_fmt_rate(ours)}   CartPole-v1 {_fmt_rate(ref)}   ratio {ours / ref:.3f}"
        f"   target >= {TARGET_PPO}: {_verdict(ours / ref >= TARGET_PPO)}"
    )


# ---------------------------------------------------------------------- main
# ---------------------------------------------------------------------- 7. moving obstacles
def _core_step_rate(env_id: str, kwargs: dict, seconds: float) -> float:
    """Steps/s of a single env's core (the compiled step; Python info building and resets not timed)."""
    env: Any = gym.make(env_id, **kwargs).unwrapped
    env.reset(seed=0)
    core = env.core
    pilot = _Pilot(env.layout, 1)
    done = core._o["terminated"]
    steps, spent = 0, 0.0
    while spent < seconds or steps < 200:  # the steps of flying vehicles only: resets are not timed
        acts = np.ascontiguousarray(pilot(core.obs), np.float64)
        t0 = _clock()
        for _ in range(10):
            core.advance(acts)
        spent += _clock() - t0
        steps += 10
        if core.state[0, done] > 0.5:
            env.reset()
    return steps / spent


def section_moving(budget: Budget, out: dict) -> None:
    print("\n7. Moving obstacles: 2D forest step (core; resets in 2b), 32 random walkers vs none")
    env_id = "RadarAvoid2D-v0"
    moving, static = _best_pair(
        lambda: _core_step_rate(env_id, {"moving": 32}, budget.seconds),
        lambda: _core_step_rate(env_id, {}, budget.seconds),
        budget.rounds,
    )
    ratio = static / moving
    out["moving:32"] = ratio
    print(
        f"   static {1e6 / static:6.2f} us, with 32 walkers {1e6 / moving:6.2f} us: x{ratio:.2f} "
        f"(target <= {TARGET_MOVING}: {_verdict(ratio <= TARGET_MOVING)})"
    )


# ---------------------------------------------------------------------- 8. several vehicles
def _vehicle_step_rate(n: int, shared: bool, seconds: float) -> float:
    """Vehicle-steps/s of ``n`` vehicles in one 2D forest (``shared``) or each in its own copy."""
    from radar_avoid_gym.multi.fields import VehicleFields

    batch = VehicleFields(2, 1 if shared else n, n if shared else 1, field="forest", layout="lanes", spacing=4.0)
    batch.new_field(0, np.random.default_rng(0))
    core = batch.core
    if not shared:  # the same field and route for every vehicle, each alone in its own group
        for i in range(1, n):
            world = core.worlds[0]
            assert world is not None
            core.set_field(i, world, core.start[0], core.goal[0])
        core.reset_vehicles(np.arange(n))
    pilot = _Pilot(core.layout, n)

    def run50() -> None:
        core.live[:] = True
        acts = np.ascontiguousarray(pilot(core.obs), np.float64)
        for _ in range(50):
            core.advance(acts)
        done = core._cols["terminated"] > 0.5
        if done.any():
            core.reset_vehicles(np.flatnonzero(done))

    run50()
    return _rate(run50, 50 * n, seconds)


def section_vehicles(budget: Budget, out: dict) -> None:
    print("\n8. Several vehicles in one 2D forest: us per vehicle-step")
    one = max(_vehicle_step_rate(1, True, budget.seconds) for _ in range(budget.rounds))
    print(f"   1 vehicle: {1e6 / one:6.3f} us")
    for n, target in TARGET_VEHICLES.items():
        shared, alone = _best_pair(
            lambda: _vehicle_step_rate(n, True, budget.seconds),
            lambda: _vehicle_step_rate(n, False, budget.seconds),
            budget.rounds,
        )
        ratio = one / shared
        out[f"vehicles:{n}"] = ratio
        print(
            f"   {n:3d} in one field: {1e6 / shared:6.3f} us (x{ratio:.2f} of one vehicle, target <= {target}: "
            f"{_verdict(ratio <= target)}); {n} each alone: {1e6 / alone:6.3f} us (bodies cost x{alone / shared:.2f})"
        )


def main(argv: Optional[list[str]] = None) -> int:
    parser = argparse.ArgumentParser(prog="radar-avoid perf", description=__doc__.split("\n\n")[0].replace("``", ""))
    parser.add_argument("--quick", action="store_true", help="shorter measurements; skip the largest 3D vector env")
    all_sections = ("jit", "single", "vector", "resets", "fields", "laws", "memory", "ppo", "moving", "vehicles")
    parser.add_argument(
        "--sections", default=",".join(all_sections), help="comma-separated subset of: " + ", ".join(all_sections)
    )
    parser.add_argument(
        "--markdown",
        metavar="FILE",
        default=None,
        help="also write the printout to FILE as a Markdown page (e.g. docs/perf.md)",
    )
    args = parser.parse_args(argv)
    wanted = {s.strip() for s in args.sections.split(",") if s.strip()}
    unknown = wanted - set(all_sections)
    if unknown:
        parser.error(f"unknown sections: {', '.join(sorted(unknown))}")
    if args.markdown is None:
        return _run_sections(args, wanted)
    buffer = io.StringIO()
    with contextlib.redirect_stdout(_Tee(sys.stdout, buffer)):
        code = _run_sections(args, wanted)
    page = (
        "# Speed, as measured\n\nWritten by `radar-avoid perf"
        + (" --quick" if args.quick else "")
        + (f" --sections {args.sections}" if args.sections != ",".join(all_sections) else "")
        + f" --markdown {args.markdown}`; every ratio is measured against the Gymnasium reference in the same run, "
        "on the machine named in the first line.\n\n```text\n" + buffer.getvalue().rstrip() + "\n```\n"
    )
    atomic_write_text(Path(args.markdown), page)
    return code


class _Tee(io.TextIOBase):
    """A text stream writing to two others."""

    def __init__(self, a: Any, b: Any) -> None:
        self.a, self.b = a, b

    def write(self, text: str) -> int:
        self.a.write(text)
        self.b.write(text)
        return len(text)

    def flush(self) -> None:
        self.a.flush()


def _run_sections(args: argparse.Namespace, wanted: set[str]) -> int:
    budget = Budget.of(args.quick)
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(
        f"radar-avoid-gym {radar_avoid_gym.__version__} perf{' --quick' if args.quick else ''}: "
        f"Python {platform.python_version()}, numpy {np.__version__}, gymnasium {gym.__version__}, "
        f"{os.cpu_count()} CPUs, load average {load:.1f}"
    )
    print(
        f"best of {budget.rounds} interleaved rounds of {budget.seconds:g} s each, in CPU time of the measuring thread"
    )
    t0 = time.perf_counter()
    out: dict = {}
    if "jit" in wanted:
        section_jit(out)
    if "single" in wanted:
        section_single(budget, out)
    if "vector" in wanted or "memory" in wanted:
        section_vector(budget, args.quick, out)
    if "resets" in wanted:
        section_resets(budget, out)
    if "fields" in wanted:
        section_fields(budget, args.quick, out)
    if "laws" in wanted:
        section_laws(budget, out)
    if "memory" in wanted or "vector" in wanted:
        section_memory(out)
    if "ppo" in wanted:
        section_ppo(budget, args.quick, out)
    if "moving" in wanted:
        section_moving(budget, out)
    if "vehicles" in wanted:
        section_vehicles(budget, out)
    print(f"\ntotal {time.perf_counter() - t0:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
