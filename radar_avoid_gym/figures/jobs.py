"""The runs behind the figures: batches of episodes (:class:`Job`), their on-disk cache, the study grids.

A :class:`Job` is one law on one env over several seeds, batched on the vector env (fixed walls:
one World per seed, built in the worker). :func:`build_jobs` lists every batch of a run of
:func:`radar_avoid_gym.figures.main` for the grids of :func:`grids` (the full run or the CI size);
:func:`_run_all` runs them in worker processes and, with a cache folder, keeps each batch's
episodes in a file named by the job's digest (:mod:`radar_avoid_gym.episode_store`, data only),
so an interrupted run resumes.
"""

from __future__ import annotations

import math
import multiprocessing
import os
import sys
from collections.abc import Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from radar_avoid_gym.evaluation import EpisodeResult, Trajectory, evaluate
from radar_avoid_gym.scenarios import PAPER_WALL, get_scenario, paper_wall

__all__ = ["DEFAULT_SEEDS", "ENV_2D", "ENV_3D", "QUICK_SEEDS", "WALL_SHIFT", "Grids", "Job", "build_jobs", "grids"]

ENV_2D, ENV_3D = "RadarAvoid2D-v0", "RadarAvoid3D-v0"
#: Seeds per claim: the full run, and the CI size.
DEFAULT_SEEDS = tuple(range(20))
QUICK_SEEDS = (0, 1, 2)
#: Fig. 7: the wall of the preset is shifted along x per seed by a uniform draw in +-WALL_SHIFT m.
WALL_SHIFT = 5.0


# ---------------------------------------------------------------------------- jobs and cache
@dataclass(frozen=True)
class Job:
    """One batch of episodes: a law on an env over seeds (batched on the vector env when it can)."""

    key: str
    env_id: str
    env_kwargs: Mapping[str, Any]
    law: str
    seeds: tuple
    law_params: Mapping[str, Any] = field(default_factory=dict)
    record: bool = False
    #: fixed walls (fig. 7 and the wall map): one World per seed, built in the worker
    walls: tuple | None = None


def _run(job: Job) -> tuple[str, list[EpisodeResult], list[Trajectory]]:
    if job.walls is None:
        out = evaluate(
            job.law,
            job.env_id,
            dict(job.env_kwargs),
            seeds=list(job.seeds),
            law_params=dict(job.law_params),
            num_envs=len(job.seeds),
            label=job.key,
            record=job.record,
        )
        rows, trajs = out if job.record else (out, [])
        return job.key, rows, trajs
    rows, trajs = [], []
    for seed, (y, x0, x1) in zip(job.seeds, job.walls):
        kw = {**job.env_kwargs, "field": paper_wall(y, x0, x1)}
        out = evaluate(
            job.law, job.env_id, kw, seeds=[seed], law_params=dict(job.law_params), label=job.key, record=job.record
        )
        r, t = out if job.record else (out, [])
        rows += r
        trajs += t
    return job.key, rows, trajs


def _job_file(cache_dir: Path, job: Job) -> Path:
    import hashlib

    digest = hashlib.sha1(
        repr(
            (
                job.key,
                job.env_id,
                sorted(job.env_kwargs.items()),
                job.law,
                job.seeds,
                sorted(job.law_params.items()),
                job.record,
                job.walls,
            )
        ).encode()
    ).hexdigest()[:16]
    return cache_dir / f"{digest}.npz"


def _run_cached(args: tuple) -> tuple[str, list[EpisodeResult], list[Trajectory]]:
    """A job's output, from its cache file when that holds it (data only: :mod:`.episode_store`, no pickle).

    A cache file that is malformed or of another job is recomputed (with a warning line), never trusted.
    """
    job, cache_dir = args
    if cache_dir is None:
        return _run(job)
    from radar_avoid_gym.episode_store import load_episodes, save_episodes
    from radar_avoid_gym.jsonio import RecordError

    path = _job_file(Path(cache_dir), job)
    if path.is_file() and not path.is_symlink():
        try:
            key, rows, trajs = load_episodes(path)
            if key == job.key:
                return key, rows, trajs
            why = f"it holds job {key!r:.60}, not {job.key!r:.60}"
        except RecordError as e:
            why = str(e)
        print(f"radar-avoid figures: warning: cache file {path.name}: {why}; running the job again", file=sys.stderr)
    out = _run(job)
    save_episodes(path, *out)
    return out


def _run_all(
    jobs: Sequence[Job], workers: int, cache_dir: Path | None = None
) -> dict[str, tuple[list[EpisodeResult], list[Trajectory]]]:
    """Run every job (in ``workers`` processes); with ``cache_dir`` each job's result is kept in a
    file there and reused by a later run with the same job, so an interrupted run resumes."""
    results: dict[str, tuple[list[EpisodeResult], list[Trajectory]]] = {}
    order = [(j, cache_dir) for j in jobs]  # in the given order: the claims first
    if workers <= 1:
        outputs = map(_run_cached, order)
        pool = None
    else:
        from radar_avoid_gym.workers import exit_with_parent

        pool = ProcessPoolExecutor(
            max_workers=max(1, min(workers, len(order))),
            mp_context=multiprocessing.get_context("spawn"),
            initializer=exit_with_parent,
            initargs=(os.getpid(),),
        )
        outputs = pool.map(_run_cached, order)
    try:
        for key, rows, trajs in outputs:
            r, t = results.setdefault(key, ([], []))
            r.extend(rows)
            t.extend(trajs)
    finally:
        if pool is not None:
            pool.shutdown()
    return results


# ---------------------------------------------------------------------------- study grids
@dataclass(frozen=True)
class Grids:
    """The sizes of every study (full run or CI size)."""

    seeds: tuple
    sweep_seeds: tuple
    sweep_seeds_3d: tuple
    wall_bearings: tuple
    wall_extents: tuple
    rates: tuple
    rate_laws: tuple
    densities_2d: tuple
    density_laws_2d: tuple
    densities_3d: tuple
    density_laws_3d: tuple
    #: the sweeps' 2D / 3D endpoints (m)
    sweep_2d: Mapping[str, Any]
    sweep_3d: Mapping[str, Any]
    wall_flight_time: float
    #: fig. 7's time limit (s of flight; the preset's 100 s in the full run)
    fig7_flight_time: float = 100.0


def grids(quick: bool, seeds: Sequence[int] | None = None) -> Grids:
    """The study grids of the full run or of the CI-size run (``quick``)."""
    if quick:
        s = tuple(seeds) if seeds is not None else QUICK_SEEDS
        return Grids(
            s,
            s,
            s,
            (42.0,),
            (5.0, 40.0),
            (0.01, 0.05),
            ("random", "turn"),
            (0.005, 0.04),
            ("random", "turn"),
            (0.5, 5.0),
            ("perpendicular",),
            {"start": (0.0, 0.0), "goal": (40.0, 0.0)},
            {"start": (0.0, 0.0, 20.0), "goal": (40.0, 0.0, 20.0)},
            60.0,
            100.0,
        )
    s = tuple(seeds) if seeds is not None else DEFAULT_SEEDS
    sweep = s[: max(3, len(s) // 2)]
    return Grids(
        s,
        sweep,
        sweep,
        (0.0, 20.0, 35.0, 50.0, 65.0),
        (5.0, 15.0, 30.0, 50.0),
        (0.005, 0.01, 0.02, 0.03, 0.05, 0.1),
        ("random", "turn", "random_cycle", "turn_follow"),
        (0.005, 0.01, 0.02, 0.04),
        ("random", "turn", "random_cycle", "turn_follow"),
        (0.5, 2.0, 4.0),
        ("perpendicular",),
        {},
        {"start": (0.0, 35.0, 20.0), "goal": (100.0, 100.0, 20.0)},
        100.0,
    )


def _wall_cells(g: Grids) -> list[tuple[float, float, float, float, float]]:
    """(bearing deg, extent m, wall y, x_min, x_max) of every wall-map cell; start (0, 0), wall at y = 50,
    goal 50 m behind it at bearing beta off the normal (to the right: the turn side)."""
    cells = []
    for beta in g.wall_bearings:
        xc = 50.0 * math.tan(math.radians(beta))
        for e in g.wall_extents:
            cells.append((beta, e, 50.0, xc - 40.0, xc + e))
    return cells


def _fig7_walls(seeds: Sequence[int]) -> tuple:
    out = []
    for s in seeds:
        shift = float(np.random.default_rng([int(s), 7]).uniform(-WALL_SHIFT, WALL_SHIFT))
        out.append((PAPER_WALL.y, PAPER_WALL.x_min + shift, PAPER_WALL.x_max + shift))
    return tuple(out)


def build_jobs(g: Grids) -> list[Job]:
    """Every batch of the run."""
    jobs: list[Job] = []
    for name, env_id in (("paper-fig5", ENV_2D), ("paper-fig6", ENV_2D), ("paper-fig8", ENV_3D)):
        sc = get_scenario(name)
        jobs.append(Job(name, env_id, {"scenario": name}, sc.law, g.seeds, dict(sc.law_params), record=True))
    sc7 = get_scenario("paper-fig7")
    settings7 = {**sc7.settings, "max_flight_time": g.fig7_flight_time}
    walls = _fig7_walls(g.seeds)
    jobs.append(Job("paper-fig7", ENV_2D, settings7, "turn", g.seeds, dict(sc7.law_params), record=True, walls=walls))
    jobs.append(Job("paper-fig7-random", ENV_2D, settings7, "random", g.seeds, record=True, walls=walls))
    for d in g.densities_3d:
        for law in g.density_laws_3d:
            kw = {"field": "mixed", "density": d, "dt": 0.01, **g.sweep_3d}
            jobs.append(Job(f"density3|mixed|{law}|{d:g}", ENV_3D, kw, law, g.sweep_seeds_3d))
    for law in ("turn", "turn_follow"):
        for beta, e, y, x0, x1 in _wall_cells(g):
            goal = (100.0 * math.tan(math.radians(beta)), 100.0)
            kw = {"start": (0.0, 0.0), "goal": goal, "dt": 0.01, "max_flight_time": g.wall_flight_time}
            jobs.append(Job(f"wall|{law}|{beta:g}|{e:g}", ENV_2D, kw, law, (0,), walls=((y, x0, x1),)))
    for dt in g.rates:
        for law in g.rate_laws:
            kw = {"field": "forest", "tree_radius": 0.25, "dt": dt, **g.sweep_2d}
            jobs.append(Job(f"rate|{law}|{dt:g}", ENV_2D, kw, law, g.sweep_seeds))
    for kind, radius in (("points", 0.0), ("trees", 0.25)):
        for d in g.densities_2d:
            for law in g.density_laws_2d:
                kw = {"field": "forest", "tree_radius": radius, "density": d, "dt": 0.01, **g.sweep_2d}
                jobs.append(Job(f"density2|{kind}|{law}|{d:g}", ENV_2D, kw, law, g.sweep_seeds))
    return jobs
