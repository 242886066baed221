"""The ``radar-avoid`` command line: ``demo``, ``figures``, ``perf``, ``train``, ``bench``, ``sweep``, ``ablation``, ``multi``.

Each subcommand imports what it needs lazily, so ``radar-avoid --help`` is instant
and the core package keeps its small dependency set.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Optional, Sequence

from radar_avoid_gym.atomic import json_text
from radar_avoid_gym.argtypes import OneLineParser, int_in, one_line


#: The demo's default runs: (env id, scenario, law). Both fly to the goal on seed 0: the 2D
#: forest of points with the safe law (fig. 5's field, 20 of 20 seeds reach the goal; on seed 0 it
#: steps 5.9 m off the straight line around the trees, where the random law passes within 2 cm of
#: it) and the sparse 3D field with the perpendicular law (fig. 8).
DEMO_RUNS = (("RadarAvoid2D-v0", "paper-fig5", "safe"), ("RadarAvoid3D-v0", "paper-fig8", "perpendicular"))
#: The demo's moving-field run: (env id, env kwargs, law). The ``crossing`` field's 12 movers
#: cross the 80 m route; the random law reaches the goal on seed 0 (7 of seeds 0-9; turn 8 of 10).
DEMO_MOVING_RUN = ("RadarAvoid2D-v0", {"field": "crossing"}, "random")
#: bounds of the demo's seed (numpy's seeds are below 2**32), of the figures' seeds per claim and worker processes
MAX_SEED = 2**32 - 1
MAX_FIGURE_SEEDS = 10_000
MAX_WORKERS = 256
#: the subcommands whose own module parses their arguments
DELEGATED = ("perf", "train", "bench", "sweep", "ablation", "multi", "sensors", "guarantees")


def demo_episode(
    env_id: str, scenario: Optional[str], law: str, seed: int, record: bool = True, env_kwargs: Optional[dict] = None
):
    """One demo episode through the evaluation harness: ``(EpisodeResult, Trajectory, env config)``.

    :param env_kwargs: further env arguments (e.g. ``{"field": "crossing"}``).
    """
    from radar_avoid_gym.evaluation import make_env, rollout
    from radar_avoid_gym.baselines import env_config, make_policy

    kwargs = dict(env_kwargs or {})
    if scenario:
        kwargs["scenario"] = scenario
    env = make_env(env_id, kwargs)
    try:
        policy = make_policy(law, env, seed=seed)
        row, traj = rollout(policy, env, seed, env_id=env_id, label=scenario or "", env_kwargs=kwargs, record=record)
        return row, traj, env_config(env)
    finally:
        env.close()


def _demo_caption(env_id: str, scenario: Optional[str], law: str, row, field: Optional[str] = None) -> tuple[str, str]:
    """(one-line title drawn by the renderer, caption lines drawn above the picture); ``field``:
    the moving run's field (its caption explains the moving obstacles)."""
    what = "goal reached" if row.success else ("collision" if row.collision else "time-out")
    outcome = (
        f"{what} after {row.time_s:.1f} s, path {row.path_length:.0f} m, min clearance {row.min_clearance:.2f} m\n"
    )
    if field is not None:
        title = f"{env_id} | field {field} (moving obstacles) | law {law} | seed {row.seed}"
        caption = (
            outcome + "square: start, star: goal, blue line: path flown, sector: radar (15 m, 40 deg), "
            "black arrow: velocity (2 s)\namber: moving obstacles where they are at the end, "
            "brown arrows: where each goes in 1 s (they wrap at the band's edges)"
        )
        return title, caption
    title = f"{env_id} | scenario {scenario or '(default field)'} | law {law} | seed {row.seed}"
    caption = (
        outcome + "square: start, star: goal, blue line: path flown, grey: obstacles (dots: point trees), "
        "sector / cone: radar (15 m, 40 deg) at the end, arrow: velocity"
    )
    return title, caption


def _save_captioned(rgb, caption: str, path: Path) -> None:
    """Save ``rgb`` under a caption band whose lines are wrapped to the picture's width."""
    from radar_avoid_gym.render.captioned import save_captioned

    save_captioned(rgb, caption, path)


def cmd_demo(args: argparse.Namespace) -> int:
    from radar_avoid_gym.render import render_rgb

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    laws = {"RadarAvoid2D-v0": args.law_2d, "RadarAvoid3D-v0": args.law_3d}
    scenarios = {"RadarAvoid2D-v0": args.scenario_2d, "RadarAvoid3D-v0": args.scenario_3d}
    runs = [(env_id, scenarios[env_id] or None, laws[env_id], None) for env_id, _, _ in DEMO_RUNS]
    moving_env, moving_kwargs, _ = DEMO_MOVING_RUN
    runs.append((moving_env, None, args.law_moving, moving_kwargs))
    for env_id, scenario, law, env_kwargs in runs:
        row, traj, cfg = demo_episode(env_id, scenario, law, args.seed, env_kwargs=env_kwargs)
        field = env_kwargs.get("field") if env_kwargs else None
        title, caption = _demo_caption(env_id, scenario, law, row, field=field)
        frame = traj.frame(
            title=title,
            radar_range=cfg.radar.range,
            radar_fov_deg=cfg.radar.fov_deg,
            goal_radius=cfg.task.goal_radius,
            vehicle_radius=cfg.vehicle.radius,
        )
        stem = env_id.split("-")[0] + (f"_{field}" if field else "")
        picture = out / f"{stem}_{law}_seed{args.seed}.png"
        _save_captioned(render_rgb(frame, width=1000 if traj.dim == 3 else 900, height=700), caption, picture)
        m = {
            "env": env_id,
            "scenario": scenario,
            "field": field,
            "policy": law,
            "seed": args.seed,
            "success": row.success,
            "collision": row.collision,
            "timeout": row.timeout,
            "steps": row.steps,
            "time_s": row.time_s,
            "path_length_m": row.path_length,
            "path_ratio": row.path_ratio,
            "min_clearance_m": row.min_clearance,
            "cost": row.sum_cost,
            "picture": str(picture),
        }
        rows.append(m)
        where = f"scenario={scenario}" if scenario else f"field={field}" if field else "scenario=-"
        print(
            f"{env_id:16s} {where:20s} law={law:14s} success={row.success!s:5s} "
            f"collision={row.collision!s:5s} time={row.time_s:6.1f}s path={row.path_length:6.1f}m "
            f"ratio={row.path_ratio:.2f} min_clearance={row.min_clearance:.2f}m cost={row.sum_cost:.0f}  -> {picture}"
        )
    (out / "demo_metrics.json").write_text(json_text(rows, indent=2))
    print(f"metrics written to {out / 'demo_metrics.json'}")
    return 0


def cmd_figures(args: argparse.Namespace) -> int:
    from radar_avoid_gym import figures

    kwargs = {"quick": args.quick}
    if args.seeds is not None:
        kwargs["seeds"] = list(range(args.seeds))
    if args.workers is not None:
        kwargs["workers"] = args.workers
    if args.cache is not None:
        kwargs["cache_dir"] = args.cache
    if args.docs is not None:
        kwargs["docs"] = args.docs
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


def _scenario(dim: int):
    """argparse type: a preset of ``dim`` D, or '' for the env's default field (a one-line error otherwise)."""

    def check(name: str) -> str:
        from radar_avoid_gym.scenarios import scenario_names

        allowed = scenario_names(dim)
        if name and name not in allowed:
            raise argparse.ArgumentTypeError(
                f"unknown {dim}D scenario {name!r:.80}; allowed: {', '.join(allowed)} or '' (the env's default field)"
            )
        return name

    check.__name__ = f"{dim}D scenario"
    return check


def _folder(text: str) -> str:
    """argparse type: a non-empty folder name."""
    if not text.strip():
        raise argparse.ArgumentTypeError("expected a folder name, got ''")
    return text


def _version() -> str:
    from radar_avoid_gym import __version__

    return __version__


def build_parser() -> argparse.ArgumentParser:
    p = OneLineParser(
        prog="radar-avoid",
        description="The radar-avoid command line: demo, figures, perf, "
        "train, bench, sweep, ablation (radar-avoid COMMAND --help for each).",
    )
    p.add_argument("--version", action="version", version=f"%(prog)s {_version()}", help="print the version and exit")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")
    d = sub.add_parser(
        "demo",
        help="fly a 2D, a 3D and a 2D moving-obstacle episode with the reactive laws, print metrics, write pictures",
        description="Fly three seeded episodes with the paper's reactive laws -- a 2D forest, a 3D "
        "field and a 2D field of moving obstacles -- print one line of metrics for each and "
        "write a captioned picture of each flight and demo_metrics.json to --out.",
    )
    d.add_argument("--out", type=_folder, default="out/demo", help="folder for pictures and metrics (default out/demo)")
    d.add_argument("--seed", type=int_in(0, MAX_SEED), default=0, help="episode seed (default 0)")
    d.add_argument(
        "--law-2d",
        type=_law(2),
        default=DEMO_RUNS[0][2],
        help=f"reactive law for the 2D episode (default {DEMO_RUNS[0][2]})",
    )
    d.add_argument(
        "--law-3d",
        type=_law(3),
        default=DEMO_RUNS[1][2],
        help=f"reactive law for the 3D episode (default {DEMO_RUNS[1][2]})",
    )
    d.add_argument(
        "--scenario-2d",
        type=_scenario(2),
        default=DEMO_RUNS[0][1],
        help=f"preset of the 2D episode (default {DEMO_RUNS[0][1]}; '' for the env's default field)",
    )
    d.add_argument(
        "--scenario-3d",
        type=_scenario(3),
        default=DEMO_RUNS[1][1],
        help=f"preset of the 3D episode (default {DEMO_RUNS[1][1]}; '' for the env's default field)",
    )
    d.add_argument(
        "--law-moving",
        type=_law(2),
        default=DEMO_MOVING_RUN[2],
        help=f"reactive law for the 2D episode over the moving '{DEMO_MOVING_RUN[1]['field']}' field "
        f"(default {DEMO_MOVING_RUN[2]})",
    )
    d.set_defaults(func=cmd_demo)
    f = sub.add_parser("figures", help="reproduce the paper's figures 5-11 and check its claims")
    f.add_argument("--out", type=_folder, default="out/figures", help="folder for the PNGs and claim tables")
    f.add_argument(
        "--seeds",
        type=int_in(1, MAX_FIGURE_SEEDS),
        default=None,
        help="number of seeds per claim (default 20; --quick: 3)",
    )
    f.add_argument("--quick", action="store_true", help="a small, fast run (fewer seeds and densities)")
    f.add_argument(
        "--workers", type=int_in(1, MAX_WORKERS), default=None, help="worker processes (default: CPU count, at most 8)"
    )
    f.add_argument(
        "--cache",
        type=_folder,
        default=None,
        help="folder keeping each batch's episodes, so an interrupted run resumes",
    )
    f.add_argument(
        "--docs",
        type=_folder,
        default=None,
        metavar="FILE",
        help="after the run, replace the text between the figures:begin / figures:end marker lines of this "
        "Markdown page by the run's tables",
    )
    f.set_defaults(func=cmd_figures)
    for name, module, text in (
        ("perf", "radar_avoid_gym.perf", "print the performance benchmark"),
        ("train", "radar_avoid_gym.training.train", "train an agent (SB3 or RLlib; one or several vehicles)"),
        ("bench", "radar_avoid_gym.training.bench", "benchmark reactive laws against learned agents"),
        ("sweep", "radar_avoid_gym.training.sweep", "a grid/random search of training runs on Ray Tune (ray extra)"),
        (
            "ablation",
            "radar_avoid_gym.training.ablation",
            "train and evaluate algorithm / memory / shield variants at equal budgets (the README's ablation table)",
        ),
        ("multi", "radar_avoid_gym.multi.evaluate", "fly one reactive law in every vehicle of a multi-vehicle field"),
        (
            "sensors",
            "radar_avoid_gym.sensorstudy.cli",
            "the sensor study: the reactive laws against radar field of view, bins and range (docs/sensors.md)",
        ),
        (
            "guarantees",
            "radar_avoid_gym.guarantees.cli",
            "search for collisions inside and outside the reactive laws' guarantee conditions (docs/guarantees.md)",
        ),
    ):
        s = sub.add_parser(name, help=text, add_help=False)
        s.set_defaults(module=module)
    return p


def validate_args(argv: Sequence[str]) -> argparse.Namespace:
    """Parse a ``radar-avoid`` command line and run the checks that come before any work, doing none.

    ``train``, ``sweep`` and ``ablation``: their own ``validate_args`` (arguments, hyperparameters, the
    sweep file, the ablation's plan); ``perf`` and ``bench``: the subcommand name only (their own
    parsers check the rest when they run); ``demo`` and ``figures``: their arguments. Bad input
    exits with code 2 and one line ``...: error: ...``.
    """
    import importlib

    argv = list(argv)
    parser = build_parser()
    if argv and argv[0] in DELEGATED:
        args, _ = parser.parse_known_args(argv[:1])
        mod = importlib.import_module(args.module)
        if hasattr(mod, "validate_args") and argv[0] in ("train", "sweep", "ablation"):
            mod.validate_args(argv[1:])
        return args
    return parser.parse_args(argv)


def main(argv: Optional[Sequence[str]] = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser()
    if argv and argv[0] in DELEGATED:
        args, rest = parser.parse_known_args(argv[:1])
        return _delegate(args.module, argv[1:])
    args = validate_args(argv)
    try:
        return int(args.func(args) or 0)
    except (ValueError, TypeError, OSError) as e:  # bad input found past the parser: one line, no traceback
        parser.exit(2, f"{parser.prog} {args.command}: error: {one_line(e)}\n")


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
