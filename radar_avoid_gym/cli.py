"""The ``radar-avoid`` command line: ``demo``, ``figures``, ``perf``, ``train``, ``bench``, ``sweep``.

Each subcommand imports what it needs lazily, so ``radar-avoid --help`` is instant
and the core package keeps its small dependency set.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Optional, Sequence

import numpy as np


def fly_episode(env_id: str, policy_name: str, seed: int, **env_kwargs) -> dict:
    """Fly one episode of ``env_id`` with the named policy; returns metrics and the last frame's env."""
    import gymnasium as gym

    import radar_avoid_gym  # noqa: F401  (registers the ids)

    env = gym.make(env_id, **env_kwargs)
    obs, info = env.reset(seed=seed)
    policy = _policy(policy_name, env, seed)
    start = info["position"].copy()
    path, min_clear, cost, steps = 0.0, info["clearance"], 0.0, 0
    prev = start
    t0 = time.perf_counter()
    terminated = truncated = False
    while not (terminated or truncated):
        action, _ = policy.predict(obs, deterministic=True)
        obs, _, terminated, truncated, info = env.step(action)
        path += float(np.linalg.norm(info["position"] - prev))
        prev = info["position"].copy()
        min_clear = min(min_clear, info["clearance"])
        cost += info["cost"]
        steps += 1
    wall = time.perf_counter() - t0
    goal = env.unwrapped.goal
    straight = float(np.linalg.norm(goal - start))
    result = {
        "env": env_id,
        "policy": policy_name,
        "seed": seed,
        "success": bool(info["is_success"]),
        "collision": bool(info["collision"]),
        "timeout": bool(truncated),
        "steps": steps,
        "time_s": steps * env.unwrapped.config.vehicle.dt,
        "path_length_m": path,
        "path_ratio": path / straight if straight > 0 else float("nan"),
        "min_clearance_m": float(min_clear),
        "cost": cost,
        "wall_s": wall,
    }
    return {"metrics": result, "env": env}


def _policy(name: str, env, seed: int):
    from radar_avoid_gym.baselines import make_policy

    return make_policy(name, env.unwrapped, seed=seed)


def cmd_demo(args: argparse.Namespace) -> int:
    from radar_avoid_gym.render import render_rgb, save_png

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    for env_id, law in (("RadarAvoid2D-v0", args.law_2d), ("RadarAvoid3D-v0", args.law_3d)):
        run = fly_episode(env_id, law, args.seed)
        m = run["metrics"]
        rows.append(m)
        picture = out / f"{env_id.split('-')[0]}_{law}_seed{args.seed}.png"
        save_png(render_rgb(run["env"].unwrapped.render_frame(), width=900, height=700), picture)
        run["env"].close()
        m["picture"] = str(picture)
        print(
            f"{env_id:16s} law={law:14s} success={m['success']!s:5s} collision={m['collision']!s:5s} "
            f"time={m['time_s']:6.1f}s path={m['path_length_m']:6.1f}m ratio={m['path_ratio']:.2f} "
            f"min_clearance={m['min_clearance_m']:.2f}m cost={m['cost']:.0f}  -> {picture}"
        )
    (out / "demo_metrics.json").write_text(json.dumps(rows, indent=2))
    print(f"metrics written to {out / 'demo_metrics.json'}")
    return 0


def cmd_figures(args: argparse.Namespace) -> int:
    from radar_avoid_gym import figures

    kwargs = {"quick": args.quick}
    if args.seeds is not None:
        kwargs["seeds"] = list(range(args.seeds))
    report = figures.main(args.out, **kwargs)
    print(report.claims_markdown())
    for name, path in sorted(report.files.items()):
        print(f"{name:>22s}: {path}")
    return 0


def _delegate(module: str, argv: Sequence[str]) -> int:
    import importlib

    mod = importlib.import_module(module)
    rc = mod.main(list(argv))
    return int(rc or 0)


def _law(dim: int):
    """argparse type: a reactive law of ``dim`` D (a one-line error naming the allowed ones otherwise)."""

    def check(name: str) -> str:
        from radar_avoid_gym.baselines import laws_for

        allowed = laws_for(dim)
        if name not in allowed:
            raise argparse.ArgumentTypeError(f"unknown {dim}D law {name!r}; allowed: {', '.join(allowed)}")
        return name

    check.__name__ = f"{dim}D law"
    return check


def _count(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {v}")
    return v


def _seed(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a non-negative integer, got {text!r}") from None
    if v < 0:
        raise argparse.ArgumentTypeError(f"expected a non-negative integer, got {v}")
    return v


def _version() -> str:
    from radar_avoid_gym import __version__

    return __version__


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="radar-avoid", description="The radar-avoid command line: demo, figures, perf, "
                                "train, bench (radar-avoid COMMAND --help for each).")
    p.add_argument("--version", action="version", version=f"%(prog)s {_version()}", help="print the version and exit")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")
    d = sub.add_parser("demo", help="fly a 2D and a 3D episode with the reactive laws, print metrics, write pictures")
    d.add_argument("--out", default="out/demo", help="folder for pictures and metrics (default out/demo)")
    d.add_argument("--seed", type=_seed, default=0, help="episode seed (default 0)")
    d.add_argument("--law-2d", type=_law(2), default="turn", help="reactive law for the 2D episode (default turn)")
    d.add_argument("--law-3d", type=_law(3), default="perpendicular",
                   help="reactive law for the 3D episode (default perpendicular)")
    d.set_defaults(func=cmd_demo)
    f = sub.add_parser("figures", help="reproduce the paper's figures 5-11 and check its claims")
    f.add_argument("--out", default="out/figures", help="folder for the PNGs and claim tables")
    f.add_argument("--seeds", type=_count, default=None, help="number of seeds per claim (default: the module's)")
    f.add_argument("--quick", action="store_true", help="a small, fast run (fewer seeds and densities)")
    f.set_defaults(func=cmd_figures)
    for name, module, text in (
        ("perf", "radar_avoid_gym.perf", "print the performance benchmark"),
        ("train", "radar_avoid_gym.training.train", "train an SB3 agent"),
        ("bench", "radar_avoid_gym.training.bench", "benchmark reactive laws against learned agents"),
        ("sweep", "radar_avoid_gym.training.sweep", "a grid/random search of training runs on Ray Tune (ray extra)"),
    ):
        s = sub.add_parser(name, help=text, add_help=False)
        s.set_defaults(module=module)
    return p


def main(argv: Optional[Sequence[str]] = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser()
    if argv and argv[0] in ("perf", "train", "bench", "sweep"):
        args, rest = parser.parse_known_args(argv[:1])
        return _delegate(args.module, argv[1:])
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except (ValueError, TypeError, OSError) as e:  # bad input found past the parser: one line, no traceback
        parser.exit(2, f"{parser.prog} {args.command}: error: {e}\n")


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
