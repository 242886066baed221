"""The entry point :func:`main` of ``radar-avoid figures``: run the jobs, pick the seeds shown, write everything."""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from radar_avoid_gym.atomic import json_text
from radar_avoid_gym.evaluation import EpisodeResult, Trajectory, write_rows
from radar_avoid_gym.figures.claims import (
    NEAR_WALL,
    Claim,
    _claims_markdown,
    evaluate_claims,
)
from radar_avoid_gym.figures.jobs import ENV_2D, _run_all, build_jobs, grids
from radar_avoid_gym.figures.plots import (
    _outcome,
    _plot_2d,
    _plot_3d,
    _plot_density,
    _plot_history,
    _plot_rates,
    _plot_wall_map,
)
from radar_avoid_gym.figures.tables import (
    _group,
    _rates_markdown,
    _wall_markdown,
    _wall_table,
    _write_csv,
    density_markdown,
)

__all__ = ["FiguresReport", "main"]


@dataclass
class FiguresReport:
    """What :func:`main` produced."""

    out_dir: Path
    claims: list[Claim]
    files: dict[str, Path]
    density: list[dict[str, Any]]
    rates: list[dict[str, Any]]
    wall_map: list[dict[str, Any]]
    decision_ms: dict[str, float]
    rows: list[EpisodeResult]

    def claims_markdown(self) -> str:
        return _claims_markdown(self.claims)


# ---------------------------------------------------------------------------- picking
def _pick(*runs: Sequence[EpisodeResult]) -> int:
    """Index of the seed a figure shows: the first where every run succeeded and the first came within
    ``NEAR_WALL`` of an obstacle, else the first where every run succeeded, else the first where the
    first run did, else 0. The metrics always use every seed."""
    n = min(len(r) for r in runs)
    tests = (
        lambda i: all(r[i].success for r in runs) and runs[0][i].min_clearance < NEAR_WALL,
        lambda i: all(r[i].success for r in runs),
        lambda i: runs[0][i].success,
    )
    for test in tests:
        for i in range(n):
            if test(i):
                return i
    return 0


def _by_seed(result: tuple[list[EpisodeResult], list[Trajectory]]) -> tuple[list[EpisodeResult], list[Trajectory]]:
    rows, trajs = result
    order = np.argsort([r.seed for r in rows], kind="stable")
    return [rows[i] for i in order], ([trajs[i] for i in order] if trajs else [])


# ---------------------------------------------------------------------------- entry point
def main(
    out_dir: str | os.PathLike,
    seeds: Sequence[int] | None = None,
    quick: bool = False,
    workers: int | None = None,
    cache_dir: str | os.PathLike | None = None,
) -> FiguresReport:
    """Run the presets and the studies; write figures, tables and the claims table.

    :param out_dir: output folder (created).
    :param seeds: seeds of every claim and study cell; default 0..19 (``quick``: 0, 1, 2).
    :param quick: CI size (see :mod:`radar_avoid_gym.figures`).
    :param workers: worker processes (default: the CPU count, at most 8; 1 runs inline).
    :param cache_dir: keep each batch's episodes there and reuse them (an interrupted run resumes).
    :returns: the :class:`FiguresReport`.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    if seeds is not None and not list(seeds):
        raise ValueError("seeds must not be empty")
    g = grids(quick, seeds)
    if workers is None:
        workers = max(1, min(8, os.cpu_count() or 1))
    cache = None
    if cache_dir is not None:
        cache = Path(cache_dir)
        cache.mkdir(parents=True, exist_ok=True)
    results = {k: _by_seed(v) for k, v in _run_all(build_jobs(g), workers, cache).items()}

    all_rows = [r for rows, _ in results.values() for r in rows]
    density2, density3 = _group(results, "density2"), _group(results, "density3")
    rates, wall = _group(results, "rate"), _wall_table(results)
    per_law: dict[str, list[float]] = {}
    for r in all_rows:
        per_law.setdefault(f"{r.policy} ({'2D' if r.env_id == ENV_2D else '3D'})", []).append(r.decision_ms)
    decision_ms = {k: float(np.mean(v)) for k, v in sorted(per_law.items())}
    claims = evaluate_claims(results, density3, decision_ms)

    files: dict[str, Path] = {}
    i5 = _pick(results["paper-fig5"][0], results["paper-fig6"][0])
    t5, t6 = results["paper-fig5"][1][i5], results["paper-fig6"][1][i5]
    files["fig5"] = out / "fig5.png"
    _plot_2d(files["fig5"], [("random", t5)], "Fig. 5 (paper-fig5): random augmentation, forest of random points, dt 0.01 s")
    files["fig6"] = out / "fig6.png"
    _plot_2d(files["fig6"], [("turn", t6), ("random", t5)],
             "Fig. 6 (paper-fig6): systematic right turn, gamma = 90 deg, same forest as fig. 5")
    i7 = _pick(results["paper-fig7"][0], results["paper-fig7-random"][0])
    t7, t7r = results["paper-fig7"][1][i7], results["paper-fig7-random"][1][i7]
    files["fig7"] = out / "fig7.png"
    _plot_2d(files["fig7"], [("turn", t7), ("random", t7r)],
             "Fig. 7 (paper-fig7): right turn at a 40 m wall, (10, 0) -> (100, 100)")
    i8 = _pick(results["paper-fig8"][0])
    t8 = results["paper-fig8"][1][i8]
    files["fig8"] = out / "fig8.png"
    _plot_3d(files["fig8"], t8, "Fig. 8 (paper-fig8): perpendicular augmentation (eq. 13, gamma = 40 deg), sparse 3D field")
    what = _outcome(t8.result)
    files["fig9"] = out / "fig9.png"
    _plot_history(files["fig9"], t8.times, t8.positions, "position", "m", f"Fig. 9: position history ({what})")
    files["fig10"] = out / "fig10.png"
    _plot_history(files["fig10"], t8.times, t8.velocities, "velocity", "m/s", f"Fig. 10: velocity history ({what})")
    files["fig11"] = out / "fig11.png"
    _plot_history(files["fig11"], t8.times, t8.accelerations, "commanded acceleration", "m/s$^2$",
                  f"Fig. 11: commanded acceleration history ({what})")
    files["density_png"] = out / "density.png"
    _plot_density(files["density_png"], density2, density3)
    files["control_rate_png"] = out / "control_rate.png"
    _plot_rates(files["control_rate_png"], rates)
    files["wall_map_png"] = out / "wall_map.png"
    _plot_wall_map(files["wall_map_png"], wall)

    header = (f"# Claims of the paper, measured in its own settings\n\nSeeds per claim: {len(g.seeds)} "
              f"({g.seeds[0]}..{g.seeds[-1]}); quick = {quick}. Criteria fixed in `radar_avoid_gym.figures.CRITERIA`; "
              "intervals: Wilson 95 % for rates, 95 % bootstrap for medians.\n\n")
    files["claims_md"] = out / "claims.md"
    files["claims_md"].write_text(header + _claims_markdown(claims))
    files["claims_csv"] = out / "claims.csv"
    _write_csv(files["claims_csv"], [{**asdict(c), "verdict": c.verdict} for c in claims])
    files["claims_json"] = out / "claims.json"
    files["claims_json"].write_text(json_text([{**asdict(c), "verdict": c.verdict} for c in claims], indent=1))
    files["episodes_csv"] = write_rows(all_rows, out / "episodes.csv")
    files["density_md"] = out / "density.md"
    files["density_md"].write_text(density_markdown(density2, density3))
    files["control_rate_md"] = out / "control_rate.md"
    files["control_rate_md"].write_text(_rates_markdown(rates))
    files["wall_map_md"] = out / "wall_map.md"
    files["wall_map_md"].write_text(_wall_markdown(wall))
    for name, rows in (("density", density2 + density3), ("control_rate", rates), ("wall_map", wall)):
        files[f"{name}_csv"] = out / f"{name}.csv"
        _write_csv(files[f"{name}_csv"], rows)
    files["decision_csv"] = out / "decision_times.csv"
    _write_csv(files["decision_csv"], [{"law": k, "decision_ms_per_step": v} for k, v in decision_ms.items()])
    return FiguresReport(out, claims, files, density2 + density3, rates, wall, decision_ms, all_rows)

