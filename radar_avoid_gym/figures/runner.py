"""The entry point :func:`main` of ``radar-avoid figures``: run the jobs, pick the seeds shown, write everything."""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from radar_avoid_gym.atomic import atomic_write_text, json_text
from radar_avoid_gym.evaluation import EpisodeResult, Trajectory, write_rows
from radar_avoid_gym.figures.claims import (
    NEAR_WALL,
    Claim,
    _claims_markdown,
    evaluate_claims,
)
from radar_avoid_gym.figures.jobs import ENV_2D, Grids, _run_all, build_jobs, grids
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

__all__ = [
    "DOCS_BEGIN",
    "DOCS_END",
    "FiguresReport",
    "check_docs",
    "docs_markdown",
    "main",
    "replace_docs_section",
    "write_docs",
]

#: The marker lines of a documentation page between which ``main(..., docs=FILE)`` writes the run's tables
#: (a begin line is recognised by its start, ``<!-- figures:begin``; the end line must match exactly).
DOCS_BEGIN = "<!-- figures:begin (written by radar-avoid figures --docs; do not edit) -->"
DOCS_END = "<!-- figures:end -->"
_BEGIN_PREFIX = "<!-- figures:begin"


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
    #: the Markdown of the run's tables as written between the markers of ``docs`` (also without ``docs``)
    docs_markdown: str = ""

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


# ---------------------------------------------------------------------------- the docs section
def _claims_intro(g: Grids, quick: bool) -> str:
    return (
        f"Seeds per claim: {len(g.seeds)} ({g.seeds[0]}..{g.seeds[-1]}); quick = {quick}. Criteria fixed in "
        "`radar_avoid_gym.figures.CRITERIA`; intervals: Wilson 95 % for rates, 95 % bootstrap for medians."
    )


def docs_markdown(g: Grids, quick: bool, claims_md: str, wall_md: str, rates_md: str, density_md: str) -> str:
    """The section ``main(..., docs=FILE)`` writes between the markers: a first line naming the run's size
    (``quick run (3 seeds)`` for ``quick``), then the claims, wall-map, control-rate and density tables,
    the same Markdown as ``claims.md``, ``wall_map.md``, ``control_rate.md`` and ``density.md``."""
    n = len(g.seeds)
    size = f"quick run ({n} seeds)" if quick else f"full run ({n} seeds per claim, {len(g.sweep_seeds)} per study cell)"
    return (
        f"Tables of the last `radar-avoid figures --docs` run: {size}, seeds {g.seeds[0]}..{g.seeds[-1]}.\n\n"
        f"### Claims\n\n{_claims_intro(g, quick)}\n\n{claims_md.strip()}\n\n"
        f"### Wall map (turn laws, wall 50 m ahead, goal 50 m behind it, dt 0.01 s, {g.wall_flight_time:g} s, "
        f"one episode per cell)\n\n{wall_md.strip()}\n\n"
        f"### Control rate (forest of 0.25 m trees, {len(g.sweep_seeds)} seeds per cell)\n\n{rates_md.strip()}\n\n"
        f"{density_md.strip()}\n"
    )


def _marker_lines(text: str, name: str) -> tuple[int, int]:
    """Indices (in ``text.splitlines()``) of the begin and end marker lines."""
    lines = text.splitlines()
    begins = [i for i, line in enumerate(lines) if line.strip().startswith(_BEGIN_PREFIX)]
    ends = [i for i, line in enumerate(lines) if line.strip() == DOCS_END]
    if len(begins) != 1 or len(ends) != 1 or ends[0] < begins[0]:
        raise ValueError(
            f"{name}: needs one line {DOCS_BEGIN!r} and, after it, one line {DOCS_END!r} around the "
            f"section radar-avoid figures --docs writes (found {len(begins)} begin and {len(ends)} end "
            "marker lines)"
        )
    return begins[0], ends[0]


def replace_docs_section(text: str, section: str, name: str = "docs") -> str:
    """``text`` with the lines between its marker lines replaced by ``section`` (a blank line either side).

    :raises ValueError: naming ``name`` and the markers, if ``text`` lacks them (or has several, or the end first).
    """
    b, e = _marker_lines(text, name)
    lines = text.splitlines(keepends=True)
    before, after = "".join(lines[: b + 1]), "".join(lines[e:])
    if not before.endswith("\n"):
        before += "\n"
    return f"{before}\n{section.strip()}\n\n{after}"


def check_docs(path: str | os.PathLike) -> Path:
    """``path`` if it is a readable text file with the markers (checked before a long run).

    :raises ValueError: it lacks the markers (the message names the file and the markers).
    """
    path = Path(path)
    _marker_lines(path.read_text(encoding="utf-8"), str(path))
    return path


def write_docs(path: str | os.PathLike, section: str) -> Path:
    """Replace the section between the markers of ``path`` by ``section``, atomically (a reader sees the old
    page or the new one); the rest of the page is kept byte for byte.

    :raises ValueError: ``path`` lacks the markers (the message names the file and the markers).
    """
    path = Path(path)
    text = path.read_text(encoding="utf-8")
    return atomic_write_text(path, replace_docs_section(text, section, str(path)))


# ---------------------------------------------------------------------------- entry point
def main(
    out_dir: str | os.PathLike,
    seeds: Sequence[int] | None = None,
    quick: bool = False,
    workers: int | None = None,
    cache_dir: str | os.PathLike | None = None,
    docs: str | os.PathLike | None = None,
) -> FiguresReport:
    """Run the presets and the studies; write figures, tables and the claims table.

    :param out_dir: output folder (created).
    :param seeds: seeds of every claim and study cell; default 0..19 (``quick``: 0, 1, 2).
    :param quick: CI size (see :mod:`radar_avoid_gym.figures`).
    :param workers: worker processes (default: the CPU count, at most 8; 1 runs inline).
    :param cache_dir: keep each batch's episodes there and reuse them (an interrupted run resumes).
    :param docs: a Markdown page with the marker lines :data:`DOCS_BEGIN` and :data:`DOCS_END`: after the run,
        the text between them becomes the run's tables (:func:`docs_markdown`), written atomically. Checked
        before the run: a page without the markers is a ValueError naming it and the markers.
    :returns: the :class:`FiguresReport`.
    """
    if docs is not None:
        check_docs(docs)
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
    _plot_2d(
        files["fig5"], [("random", t5)], "Fig. 5 (paper-fig5): random augmentation, forest of random points, dt 0.01 s"
    )
    files["fig6"] = out / "fig6.png"
    _plot_2d(
        files["fig6"],
        [("turn", t6), ("random", t5)],
        "Fig. 6 (paper-fig6): systematic right turn, gamma = 90 deg, same forest as fig. 5",
    )
    i7 = _pick(results["paper-fig7"][0], results["paper-fig7-random"][0])
    t7, t7r = results["paper-fig7"][1][i7], results["paper-fig7-random"][1][i7]
    files["fig7"] = out / "fig7.png"
    _plot_2d(
        files["fig7"],
        [("turn", t7), ("random", t7r)],
        "Fig. 7 (paper-fig7): right turn at a 40 m wall, (10, 0) -> (100, 100)",
    )
    i8 = _pick(results["paper-fig8"][0])
    t8 = results["paper-fig8"][1][i8]
    files["fig8"] = out / "fig8.png"
    _plot_3d(
        files["fig8"], t8, "Fig. 8 (paper-fig8): perpendicular augmentation (eq. 13, gamma = 40 deg), sparse 3D field"
    )
    what = _outcome(t8.result)
    files["fig9"] = out / "fig9.png"
    _plot_history(files["fig9"], t8.times, t8.positions, "position", "m", f"Fig. 9: position history ({what})")
    files["fig10"] = out / "fig10.png"
    _plot_history(files["fig10"], t8.times, t8.velocities, "velocity", "m/s", f"Fig. 10: velocity history ({what})")
    files["fig11"] = out / "fig11.png"
    _plot_history(
        files["fig11"],
        t8.times,
        t8.accelerations,
        "commanded acceleration",
        "m/s$^2$",
        f"Fig. 11: commanded acceleration history ({what})",
    )
    files["density_png"] = out / "density.png"
    _plot_density(files["density_png"], density2, density3)
    files["control_rate_png"] = out / "control_rate.png"
    _plot_rates(files["control_rate_png"], rates)
    files["wall_map_png"] = out / "wall_map.png"
    _plot_wall_map(files["wall_map_png"], wall)

    header = f"# Claims of the paper, measured in its own settings\n\n{_claims_intro(g, quick)}\n\n"
    claims_md = _claims_markdown(claims)
    files["claims_md"] = out / "claims.md"
    files["claims_md"].write_text(header + claims_md)
    files["claims_csv"] = out / "claims.csv"
    _write_csv(files["claims_csv"], [{**asdict(c), "verdict": c.verdict} for c in claims])
    files["claims_json"] = out / "claims.json"
    files["claims_json"].write_text(json_text([{**asdict(c), "verdict": c.verdict} for c in claims], indent=1))
    files["episodes_csv"] = write_rows(all_rows, out / "episodes.csv")
    files["density_md"] = out / "density.md"
    density_md, rates_md, wall_md = density_markdown(density2, density3), _rates_markdown(rates), _wall_markdown(wall)
    files["density_md"].write_text(density_md)
    files["control_rate_md"] = out / "control_rate.md"
    files["control_rate_md"].write_text(rates_md)
    files["wall_map_md"] = out / "wall_map.md"
    files["wall_map_md"].write_text(wall_md)
    for name, rows in (("density", density2 + density3), ("control_rate", rates), ("wall_map", wall)):
        files[f"{name}_csv"] = out / f"{name}.csv"
        _write_csv(files[f"{name}_csv"], rows)
    files["decision_csv"] = out / "decision_times.csv"
    _write_csv(files["decision_csv"], [{"law": k, "decision_ms_per_step": v} for k, v in decision_ms.items()])
    section = docs_markdown(g, quick, claims_md, wall_md, rates_md, density_md)
    if docs is not None:
        files["docs"] = write_docs(docs, section)
    return FiguresReport(out, claims, files, density2 + density3, rates, wall, decision_ms, all_rows, section)
