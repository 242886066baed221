"""The study of ``wall_follow`` (2D, NOT one of the paper's laws): fig. 7, a seeded family of
walls, and the forest of figs. 5/6, flown by ``wall_follow``, ``turn`` and ``turn_follow``.

The law itself is :class:`radar_avoid_gym.baselines.wall_follow.WallFollow2DLaw`; this module
holds what measures it: the wall family (:func:`wall_family`, :data:`FAMILY_RANGES`, the draws
:data:`TUNE_DRAW` and :data:`HELD_OUT_DRAW`), :func:`run_study` and its command line.

Run the study (tables in ``out/wall_follow/wall_follow.md``, picture ``wall_follow_fig7.png``;
``--laws wall_follow`` flies one law, ``--quick`` 3 seeds and 3 walls per set)::

    python -m radar_avoid_gym.wall_follow_study --out out/wall_follow

Frames and units: world frame (x east, y north), metres, seconds, m/s; angles in radians unless
a name ends in ``_deg``.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

__all__ = [
    "FAMILY_RANGES",
    "HELD_OUT_DRAW",
    "STUDY_LAWS",
    "TUNE_DRAW",
    "WallCase",
    "fig7_figure",
    "main",
    "run_study",
    "wall_family",
]

# ---------------------------------------------------------------------------- the wall family
#: The family's draws: the one the law's defaults were chosen on, and one never used for that.
TUNE_DRAW, HELD_OUT_DRAW = 0, 1
#: Ranges of the family (uniform draws): distance start -> wall along the path, wall -> goal (m);
#: wall angle off the path's normal (deg); wall length (m); share of the length on the turn
#: (right) side of the crossing; number of openings (integer, inclusive); opening width (m);
#: wall thickness (m); heading of the path (deg).
FAMILY_RANGES: Mapping[str, tuple[float, float]] = {
    "approach_m": (25.0, 50.0),
    "beyond_m": (15.0, 50.0),
    "angle_deg": (-45.0, 45.0),
    "length_m": (15.0, 60.0),
    "right_share": (0.15, 0.85),
    "openings": (0, 2),
    "opening_m": (1.0, 6.0),
    "thickness_m": (0.0, 0.5),
    "heading_deg": (0.0, 360.0),
}


@dataclass(frozen=True)
class WallCase:
    """One wall of the family: endpoints (m), the world, and the drawn parameters."""

    start: tuple[float, float]
    goal: tuple[float, float]
    world: Any
    params: Mapping[str, Any]


def _wall_case(rng: np.random.Generator) -> WallCase:
    from radar_avoid_gym.geometry.primitives import Segment
    from radar_avoid_gym.geometry.world import World

    R = FAMILY_RANGES
    heading = math.radians(rng.uniform(*R["heading_deg"]))
    a, b = rng.uniform(*R["approach_m"]), rng.uniform(*R["beyond_m"])
    alpha = math.radians(rng.uniform(*R["angle_deg"]))
    length, share = rng.uniform(*R["length_m"]), rng.uniform(*R["right_share"])
    n_open = int(rng.integers(int(R["openings"][0]), int(R["openings"][1]) + 1))
    thick = rng.uniform(*R["thickness_m"])
    u = np.array([math.cos(heading), math.sin(heading)])
    along = math.cos(alpha) * np.array([-u[1], u[0]]) + math.sin(alpha) * u  # along the wall, to the left
    cross = a * u
    goal = cross + b * u
    right_end = cross - share * length * along
    widths = rng.uniform(*R["opening_m"], n_open)
    centres = np.sort(rng.uniform(0.1 * length, 0.9 * length, n_open))
    solid, s0 = [], 0.0
    for c, w in zip(centres, widths):
        if c - w / 2.0 - s0 > 1.0:
            solid.append((s0, c - w / 2.0))
        s0 = max(s0, c + w / 2.0)
    solid.append((s0, length))
    r = thick / 2.0
    shapes = [
        Segment(tuple(right_end + along * (p + r)), tuple(right_end + along * (q - r)), r)
        for p, q in solid
        if q - p > 2.0 * r + 1e-6
    ]
    params = {
        "approach_m": a,
        "beyond_m": b,
        "angle_deg": math.degrees(alpha),
        "length_m": length,
        "right_share": share,
        "openings_m": [float(w) for w in widths],
        "thickness_m": thick,
        "heading_deg": math.degrees(heading),
    }
    return WallCase((0.0, 0.0), (float(goal[0]), float(goal[1])), World(2, shapes), params)


def wall_family(draw: int, n: int = 20) -> list[WallCase]:
    """``n`` walls drawn from :data:`FAMILY_RANGES` by the generator seeded with ``[draw, 0xA11]``.

    Each wall crosses the straight start-goal path (start at the origin) at ``approach_m``; the
    goal lies ``beyond_m`` behind it. :data:`TUNE_DRAW` is the draw the law's defaults were
    chosen on, :data:`HELD_OUT_DRAW` one never used for that.
    """
    if isinstance(draw, bool) or not isinstance(draw, (int, np.integer)) or draw < 0:
        raise ValueError(f"draw must be an integer >= 0, got {draw!r:.80}")
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or not 1 <= n <= 10_000:
        raise ValueError(f"n must be an integer in [1, 10000], got {n!r:.80}")
    rng = np.random.default_rng([int(draw), 0xA11])
    return [_wall_case(rng) for _ in range(int(n))]


# ---------------------------------------------------------------------------- the study
#: The laws compared in the study.
STUDY_LAWS = ("wall_follow", "turn", "turn_follow")
ENV_2D = "RadarAvoid2D-v0"


def _fig7_runs(law: str, seeds: Sequence[int], record: bool = False) -> tuple[list, list]:
    """``law`` on fig. 7 as the claims measure it: the preset's wall shifted along x per seed."""
    from radar_avoid_gym.evaluation import evaluate
    from radar_avoid_gym.figures.jobs import _fig7_walls
    from radar_avoid_gym.scenarios import get_scenario, paper_wall

    sc = get_scenario("paper-fig7")
    params = dict(sc.law_params) if law in ("turn", "turn_follow") else {}
    rows: list[Any] = []
    trajs: list[Any] = []
    for seed, (y, x0, x1) in zip(seeds, _fig7_walls(seeds)):
        r, t = evaluate(
            law, ENV_2D, {**sc.settings, "field": paper_wall(y, x0, x1)}, seeds=[seed], law_params=params, record=True
        )
        rows += r
        trajs += t if record else []
    return rows, trajs


def _family_runs(law: str, draw: int, n: int) -> list:
    from radar_avoid_gym.evaluation import evaluate
    from radar_avoid_gym.scenarios import PAPER_DT, PAPER_FLIGHT_TIME

    rows: list[Any] = []
    for i, case in enumerate(wall_family(draw, n)):
        kw = {
            "field": case.world,
            "start": case.start,
            "goal": case.goal,
            "dt": PAPER_DT,
            "max_flight_time": PAPER_FLIGHT_TIME,
        }
        rows += evaluate(law, ENV_2D, kw, seeds=[i])
    return rows


def _forest_runs(law: str, scenario: str, seeds: Sequence[int]) -> list:
    from radar_avoid_gym.evaluation import evaluate

    return evaluate(law, ENV_2D, {"scenario": scenario}, seeds=list(seeds), num_envs=len(seeds))


def _cell(rows: Sequence[Any]) -> str:
    n = len(rows)
    ok, col = sum(r.success for r in rows), sum(r.collision for r in rows)
    ok_t = [r.time_s for r in rows if r.success]
    return f"{ok}/{n} / {col}" + (f" / {np.median(ok_t):.0f}" if ok_t else " / -")


def fig7_figure(runs: Sequence[tuple[str, Any]]) -> Any:
    """The fig. 7 picture of the study: the paths of ``runs`` ((law, trajectory) of one seed) on one map.

    Drawn by :func:`radar_avoid_gym.figures.plots.trajectory_2d_figure` (each law in its
    :func:`~radar_avoid_gym.figures.style.policy_style` colour, the legend right of the axes,
    x and y in metres); the title names each law's outcome and its time (s).
    """
    from radar_avoid_gym.figures.plots import trajectory_2d_figure

    def outcome(t: Any) -> str:
        r = t.result
        what = "goal" if r.success else ("collision" if r.collision else "time-out")
        return f"{what} at {r.time_s:.0f} s"

    seed = runs[0][1].result.seed
    title = f"paper-fig7, seed {seed} (wall shifted as in the claims), dt 0.01 s, 100 s: " + "; ".join(
        f"{law}: {outcome(t)}" for law, t in runs
    )
    return trajectory_2d_figure(runs, title)


def _plot_fig7(path: Path, runs: Sequence[tuple[str, Any]]) -> None:
    from radar_avoid_gym.figures.plots import save_figure

    save_figure(fig7_figure(runs), path)


def run_study(
    out: Path, seeds: Sequence[int] = tuple(range(20)), family_n: int = 20, laws: Sequence[str] = STUDY_LAWS
) -> str:
    """Run every set for every law, write ``wall_follow.md`` and ``wall_follow_fig7.png`` under ``out``.

    Sets: fig. 7 (the preset's 40 m wall shifted per seed by the claims' +-5 m, 100 s), the wall
    family's tuning and held-out draws (``family_n`` walls each, dt 0.01 s, 100 s), and the
    forest of figs. 5/6 (one field per seed, the same for both presets). Returns the markdown.
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    seeds = [int(s) for s in seeds]
    table: dict[str, dict[str, str]] = {}
    picture: list[tuple[str, Any]] = []
    for law in laws:
        rows7, trajs7 = _fig7_runs(law, seeds, record=True)
        picture.append((law, trajs7[0]))
        table.setdefault(f"fig. 7 ({len(seeds)} seeds, wall shifted +-5 m)", {})[law] = _cell(rows7)
        for name, draw in (("tuning", TUNE_DRAW), ("held-out", HELD_OUT_DRAW)):
            key = f"wall family, {name} draw {draw} ({family_n} walls)"
            table.setdefault(key, {})[law] = _cell(_family_runs(law, draw, family_n))
        for sc in ("paper-fig5", "paper-fig6"):
            table.setdefault(f"{sc} forest ({len(seeds)} seeds)", {})[law] = _cell(_forest_runs(law, sc, seeds))
    lines = ["| set | " + " | ".join(f"`{law}`" for law in laws) + " |", "|---|" + "---|" * len(laws)]
    for key, cells in table.items():
        lines.append(f"| {key} | " + " | ".join(cells[law] for law in laws) + " |")
    md = "Cells: success / collisions / median time to goal (s) over the successful runs.\n\n" + "\n".join(lines) + "\n"
    (out / "wall_follow.md").write_text(md)
    _plot_fig7(out / "wall_follow_fig7.png", picture)
    return md


def main(argv: Sequence[str] | None = None) -> int:
    """Command line: ``python -m radar_avoid_gym.wall_follow_study [--out DIR] [--quick] [--laws ...]``."""
    ap = argparse.ArgumentParser(
        prog="python -m radar_avoid_gym.wall_follow_study",
        description="wall_follow (not the paper's) against turn and turn_follow: fig. 7, "
        "a seeded family of walls (tuning and held-out draws), the forest of figs. 5/6.",
    )
    ap.add_argument("--out", default="out/wall_follow", help="output folder (default out/wall_follow)")
    ap.add_argument("--quick", action="store_true", help="3 seeds and 3 walls per set (a smoke run)")
    ap.add_argument(
        "--laws",
        nargs="+",
        default=list(STUDY_LAWS),
        choices=list(STUDY_LAWS),
        help=f"laws to fly (default: {' '.join(STUDY_LAWS)})",
    )
    args = ap.parse_args(argv)
    n = 3 if args.quick else 20
    print(run_study(Path(args.out), seeds=range(n), family_n=n, laws=tuple(args.laws)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
