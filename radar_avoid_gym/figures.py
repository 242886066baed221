"""Reproduce the paper's simulation section in its own settings, and answer what it leaves open.

``main(out_dir, seeds=..., quick=False)`` (wired to ``radar-avoid figures --out DIR``) runs the
presets of :mod:`radar_avoid_gym.scenarios` (point trees, dt = 0.01 s, 100 s of flight) with the
scripted laws of :mod:`radar_avoid_gym.baselines` through :func:`radar_avoid_gym.evaluation.play`
(the vector env batches the seeds of a generated field) and draws through
:mod:`radar_avoid_gym.render`. It writes into ``out_dir``:

* ``fig5.png`` .. ``fig11.png`` -- the paper's figures: ``paper-fig5`` (random law) and
  ``paper-fig6`` (right turn, gamma 90 deg) on the same forest of points; ``paper-fig7`` (the
  right turn and the random law at the 40 m wall); ``paper-fig8`` (perpendicular law, gamma
  40 deg, sparse 3D field, with the radar cone) and its position, velocity and commanded
  acceleration histories (9-11). Each figure shows one seed, named in its title with its
  outcome; every metric uses every seed.
* ``claims.md`` / ``.csv`` / ``.json`` -- every claim of the paper with its metric over the seeds
  (>= 20 in the full run), a 95 % interval (Wilson for rates, bootstrap for medians), the
  criterion of :data:`CRITERIA` (fixed before any run), holds / does not hold, and for a claim
  that does not hold its reason with the number behind it.
* ``wall_map.png`` / ``wall_map.md`` -- turn-law success against the wall's extent past the
  crossing and the goal's bearing off the wall normal, paper's ``turn`` and the variant
  ``turn_follow``, with the rest-point boundary ``E* = d_g (tan(beta) - cot(phi*))``,
  ``sin(phi*) = v_mag / v_max``, drawn.
* ``control_rate.png`` / ``control_rate.md`` -- success, collisions and minimum clearance of the
  random and turn laws (and their variants) against dt in 0.005..0.1 s in the forest of 0.25 m
  trees, with the period-2 cycle speed :func:`cycle_speed` against v_min.
* ``density.png`` / ``density.md`` -- success against forest density for point trees and 0.25 m
  trees per 2D law (trees/m^2), and against the 3D ``mixed`` density scale (1 = the generator's
  reference counts per m^2; fig. 8's sparse field is 0.5).
The full run uses 20 seeds per claim and 10 per study cell (``seeds[:len(seeds) // 2]``).

* ``episodes.csv`` (every episode row) and ``decision_times.csv`` (mean decision time per step
  and vehicle of each law, a benchmark printout of this machine, not a test).

``quick=True`` is the CI size: 3 seeds and a reduced grid for every study (the figure scenarios
keep the presets). Colours: one per policy everywhere (:data:`radar_avoid_gym.render.style.POLICY_COLORS`);
the project's non-paper variants are dashed.
"""

from __future__ import annotations

import csv
import math
import multiprocessing
import os
import sys
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Mapping, Optional, Sequence, Union

import numpy as np

from radar_avoid_gym.baselines.avoidance import cycle_angle, cycle_speed
from radar_avoid_gym.atomic import json_text
from radar_avoid_gym.evaluation import EpisodeResult, Trajectory, evaluate, write_rows
from radar_avoid_gym.scenarios import PAPER_WALL, get_scenario, paper_wall
from radar_avoid_gym.stats import wilson

__all__ = [
    "main",
    "Claim",
    "FiguresReport",
    "CRITERIA",
    "cycle_speed",
    "cycle_angle",
    "rest_angle_deg",
    "rest_extent",
    "wilson",
    "bootstrap_median",
    "evaluate_claims",
]

ENV_2D, ENV_3D = "RadarAvoid2D-v0", "RadarAvoid3D-v0"
#: Seeds per claim: the full run, and the CI size.
DEFAULT_SEEDS = tuple(range(20))
QUICK_SEEDS = (0, 1, 2)
#: Fig. 7: the wall of the preset is shifted along x per seed by a uniform draw in +-WALL_SHIFT m.
WALL_SHIFT = 5.0
#: "Near the wall" for the oscillation claim: clearance below this (m).
NEAR_WALL = 3.0
#: The paper's trigger speed of the random law (m/s) and the turn magnitude fraction (v_mag / v_max).
V_MIN = 0.1
TURN_FRACTION = 0.95

#: The thresholds behind every holds / does not hold, fixed before running anything.
CRITERIA: Mapping[str, float] = {
    "straight_ratio": 1.05,  # median path length / straight line over successful seeds at most this
    "works_success": 0.9,  # a law "avoids the obstacles" when at least this share of seeds reach the goal
    "longer_ratio": 1.0,  # median paired path ratio turn / random above this: "longer"
    "dense_success": 0.5,  # success below this at the densest 3D field: "breaks down"
    "milliseconds": 1.0,  # mean decision time per step below this (ms): "computable in milliseconds"
}


# ---------------------------------------------------------------------------- closed forms
def rest_angle_deg(v_mag_fraction: float = TURN_FRACTION) -> float:
    """phi* (deg): the turn law's rest angle between the goal direction and ``e0``, ``sin(phi*) = v_mag / v_max``."""
    return math.degrees(math.asin(v_mag_fraction))


def rest_extent(bearing_deg: float, goal_beyond: float, v_mag_fraction: float = TURN_FRACTION) -> float:
    """E* (m): the wall extent past the crossing beyond which the turn law comes to rest.

    Sliding along a wall (radar axis along it), the turn law stops where the goal is ``phi*`` off
    the wall's direction, i.e. ``goal_beyond / tan(phi*)`` short of the goal's foot on the wall;
    the foot lies ``goal_beyond * tan(beta)`` past the crossing (``beta``: the goal's bearing off
    the wall normal toward the turn side, ``goal_beyond``: the goal's distance behind the wall).
    """
    phi = math.radians(rest_angle_deg(v_mag_fraction))
    return goal_beyond * (math.tan(math.radians(bearing_deg)) - 1.0 / math.tan(phi))




def bootstrap_median(values: Sequence[float], n_boot: int = 2000, seed: int = 0) -> tuple[float, float]:
    """95 % percentile-bootstrap interval of the median (fixed generator, so reruns agree)."""
    v = np.asarray([x for x in values if np.isfinite(x)], dtype=float)
    if len(v) == 0:
        return float("nan"), float("nan")
    rng = np.random.default_rng(seed)
    med = np.median(v[rng.integers(0, len(v), (n_boot, len(v)))], axis=1)
    return float(np.quantile(med, 0.025)), float(np.quantile(med, 0.975))


# ---------------------------------------------------------------------------- jobs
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
    walls: Optional[tuple] = None


def _run(job: Job) -> tuple[str, list[EpisodeResult], list[Trajectory]]:
    if job.walls is None:
        out = evaluate(job.law, job.env_id, dict(job.env_kwargs), seeds=list(job.seeds), law_params=dict(job.law_params),
                       num_envs=len(job.seeds), label=job.key, record=job.record)
        rows, trajs = out if job.record else (out, [])
        return job.key, rows, trajs
    rows, trajs = [], []
    for seed, (y, x0, x1) in zip(job.seeds, job.walls):
        kw = {**job.env_kwargs, "field": paper_wall(y, x0, x1)}
        out = evaluate(job.law, job.env_id, kw, seeds=[seed], law_params=dict(job.law_params), label=job.key, record=job.record)
        r, t = out if job.record else (out, [])
        rows += r
        trajs += t
    return job.key, rows, trajs


def _job_file(cache_dir: Path, job: Job) -> Path:
    import hashlib

    digest = hashlib.sha1(repr((job.key, job.env_id, sorted(job.env_kwargs.items()), job.law, job.seeds,
                                sorted(job.law_params.items()), job.record, job.walls)).encode()).hexdigest()[:16]
    return cache_dir / f"{digest}.npz"


def _run_cached(args: tuple) -> tuple[str, list[EpisodeResult], list[Trajectory]]:
    """A job's output, from its cache file when that holds it (data only: :mod:`.episode_store`, no pickle).

    A cache file that is malformed or of another job is recomputed (with a warning line), never trusted.
    """
    job, cache_dir = args
    if cache_dir is None:
        return _run(job)
    from .episode_store import load_episodes, save_episodes
    from .jsonio import RecordError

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


def _run_all(jobs: Sequence[Job], workers: int, cache_dir: Optional[Path] = None
             ) -> dict[str, tuple[list[EpisodeResult], list[Trajectory]]]:
    """Run every job (in ``workers`` processes); with ``cache_dir`` each job's result is kept in a
    file there and reused by a later run with the same job, so an interrupted run resumes."""
    results: dict[str, tuple[list[EpisodeResult], list[Trajectory]]] = {}
    order = [(j, cache_dir) for j in jobs]  # in the given order: the claims first
    if workers <= 1:
        outputs = map(_run_cached, order)
        pool = None
    else:
        from .workers import exit_with_parent

        pool = ProcessPoolExecutor(max_workers=max(1, min(workers, len(order))), mp_context=multiprocessing.get_context("spawn"),
                                   initializer=exit_with_parent, initargs=(os.getpid(),))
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


def grids(quick: bool, seeds: Optional[Sequence[int]] = None) -> Grids:
    """The study grids of the full run or of the CI-size run (``quick``)."""
    if quick:
        s = tuple(seeds) if seeds is not None else QUICK_SEEDS
        return Grids(
            s, s, s, (42.0,), (5.0, 40.0), (0.01, 0.05), ("random", "turn"),
            (0.005, 0.04), ("random", "turn"), (0.5, 5.0), ("perpendicular",),
            {"start": (0.0, 0.0), "goal": (40.0, 0.0)}, {"start": (0.0, 0.0, 20.0), "goal": (40.0, 0.0, 20.0)}, 60.0, 100.0,
        )
    s = tuple(seeds) if seeds is not None else DEFAULT_SEEDS
    sweep = s[: max(3, len(s) // 2)]
    return Grids(
        s, sweep, sweep,
        (0.0, 20.0, 35.0, 50.0, 65.0), (5.0, 15.0, 30.0, 50.0),
        (0.005, 0.01, 0.02, 0.03, 0.05, 0.1), ("random", "turn", "random_cycle", "turn_follow"),
        (0.005, 0.01, 0.02, 0.04), ("random", "turn", "random_cycle", "turn_follow"),
        (0.5, 2.0, 4.0), ("perpendicular",),
        {}, {"start": (0.0, 35.0, 20.0), "goal": (100.0, 100.0, 20.0)}, 100.0,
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


# ---------------------------------------------------------------------------- claims
@dataclass
class Claim:
    """One claim of the paper checked over several seeds."""

    key: str
    figure: str
    claim: str
    metric: str
    measured: str
    interval: str
    criterion: str
    holds: bool
    seeds: int
    reason: str = ""

    @property
    def verdict(self) -> str:
        return "holds" if self.holds else "does not hold"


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


def _rate(rows: Sequence[EpisodeResult], attr: str) -> float:
    return float(np.mean([getattr(r, attr) for r in rows])) if rows else float("nan")


def _rate_ci(rows: Sequence[EpisodeResult], attr: str) -> str:
    k = int(sum(bool(getattr(r, attr)) for r in rows))
    lo, hi = wilson(k, len(rows))
    return f"{attr} {k}/{len(rows)} [{lo:.2f}, {hi:.2f}]"


def _near_time(trajs: Sequence[Trajectory], limit: float) -> list[float]:
    out = []
    for t in trajs:
        dt = float(t.times[1] - t.times[0]) if len(t.times) > 1 else 0.0
        out.append(float(np.sum(t.clearance < limit) * dt))
    return out


def _obstacle_kind(t: Trajectory) -> str:
    """The kind of the obstacle nearest the final position (for the reasons of the claims table)."""
    from radar_avoid_gym.geometry.world import World

    if not t.shapes:
        return "obstacle"
    p = t.positions[-1][None]
    d = [float(World(t.dim, [sh]).clearance(p)[0]) for sh in t.shapes]
    name = type(t.shapes[int(np.argmin(d))]).__name__
    return {"Box": "building", "Segment": "wall", "Sphere": "sphere", "Cylinder": "tree or pole",
            "Capsule": "wire", "Circle": "tree", "Polygon": "block"}.get(name, name)


def failure_modes(rows: Sequence[EpisodeResult], trajs: Sequence[Trajectory], window_s: float = 10.0) -> str:
    """How the failed runs ended, in numbers: collisions; at rest (mean speed over the last
    ``window_s`` below 0.02 m/s) or creeping (below 0.5 m/s) next to an obstacle (clearance < 2 m),
    with that speed and clearance; or still in flight when the time ran out."""
    fails = [(r, t) for r, t in zip(rows, trajs) if not r.success]
    if not fails:
        return ""
    parts = []
    n_col = sum(r.collision for r, _ in fails)
    if n_col:
        parts.append(f"{n_col} collide")
    groups: dict[str, list[tuple[float, float, str]]] = {"rest": [], "creep": [], "flight": []}
    for r, t in fails:
        if r.collision:
            continue
        dt = float(t.times[1] - t.times[0]) if len(t.times) > 1 else 1.0
        k = max(1, int(round(window_s / dt)))
        speed = float(np.mean(np.linalg.norm(t.velocities[-k:], axis=1)))
        clear = float(t.clearance[-1])
        kind = "flight" if clear >= 2.0 else ("rest" if speed < 0.02 else ("creep" if speed < 0.5 else "flight"))
        groups[kind].append((speed, clear, _obstacle_kind(t) if kind != "flight" else ""))
    if groups["rest"]:
        g = groups["rest"]
        parts.append(f"{len(g)} end at rest {np.median([c for _, c, _ in g]):.2f} m from a "
                     f"{max(set(k for *_, k in g), key=[k for *_, k in g].count)} (command cancelled: the rest point)")
    if groups["creep"]:
        g = groups["creep"]
        parts.append(f"{len(g)} creep along a {max(set(k for *_, k in g), key=[k for *_, k in g].count)} at "
                     f"{np.median([s for s, _, _ in g]):.2f} m/s, {np.median([c for _, c, _ in g]):.2f} m from it, "
                     "when the time runs out")
    if groups["flight"]:
        parts.append(f"{len(groups['flight'])} are still in flight, past the obstacle, when the time runs out")
    return f"of {len(rows)} runs: " + "; ".join(parts)


def evaluate_claims(
    results: Mapping[str, tuple[list[EpisodeResult], list[Trajectory]]],
    density3: Sequence[Mapping[str, Any]],
    decision_ms: Mapping[str, float],
    r_avoid: float = 1.0,
) -> list[Claim]:
    """The claims table from the scenario results, the 3D density sweep and the decision times."""
    c = CRITERIA
    claims: list[Claim] = []
    r5 = results["paper-fig5"][0]
    r6 = results["paper-fig6"][0]
    r7, t7 = results["paper-fig7"]
    r7r, t7r = results["paper-fig7-random"]
    r8, t8 = results["paper-fig8"]
    n5 = len(r5)

    ok5 = [r.path_ratio for r in r5 if r.success]
    med5 = float(np.median(ok5)) if ok5 else float("nan")
    lo, hi = bootstrap_median(ok5)
    holds = bool(ok5) and med5 <= c["straight_ratio"]
    claims.append(Claim(
        "fig5_straight", "5", "random augmentation: the path looks straight at this scale",
        "path length / straight line, median over the successful seeds",
        f"{med5:.3f} over {len(ok5)} successes (max {max(ok5) if ok5 else float('nan'):.3f})", f"[{lo:.3f}, {hi:.3f}]",
        f"<= {c['straight_ratio']:.2f}", holds, n5,
        "" if holds else f"the median path ratio is {med5:.3f}"))
    miss = [r.min_clearance for r in r5 if r.success]
    med_miss = float(np.median(miss)) if miss else float("nan")
    lo, hi = bootstrap_median(miss)
    holds = bool(miss) and 0.0 < med_miss < r_avoid
    claims.append(Claim(
        "fig5_miss", "5", "minimum miss distance about 0.4 m, below r_avoid = 1 m",
        "closest approach (m) to any tree point over the episode, median over the successful seeds",
        f"{med_miss:.2f} (min {min(miss) if miss else float('nan'):.2f}, max {max(miss) if miss else float('nan'):.2f})",
        f"[{lo:.2f}, {hi:.2f}]", f"0 < median < r_avoid = {r_avoid:g}", holds, n5,
        "" if holds else f"median closest approach {med_miss:.2f} m"))
    s5 = _rate(r5, "success")
    holds = s5 >= c["works_success"]
    claims.append(Claim(
        "fig5_reaches", "5", "the random augmentation crosses the forest of points",
        "success rate (goal reached, no collision)", f"{s5:.2f}; collisions {_rate(r5, 'collision'):.2f}",
        _rate_ci(r5, "success"), f"success >= {c['works_success']:.1f}", holds, n5,
        "" if holds else f"{_rate(r5, 'collision'):.2f} of the seeds collide"))

    pairs = [a.path_length / b.path_length for a, b in zip(r6, r5) if a.success and b.success and a.seed == b.seed]
    med_pair = float(np.median(pairs)) if pairs else float("nan")
    lo, hi = bootstrap_median(pairs)
    longer = sum(p > 1.0 for p in pairs)
    holds = bool(pairs) and med_pair > c["longer_ratio"]
    claims.append(Claim(
        "fig6_longer", "6", "systematic right turn: the path is longer than with the random augmentation",
        "path length turn / random on the same field, median over the seeds where both succeed",
        f"{med_pair:.4f} over {len(pairs)} pairs ({longer} longer)", f"[{lo:.4f}, {hi:.4f}]",
        f"> {c['longer_ratio']:.2f}", holds, len(r6),
        "" if holds else f"the turn's path is not longer: median ratio {med_pair:.4f}"))
    s6 = _rate(r6, "success")
    holds = s6 >= c["works_success"]
    claims.append(Claim(
        "fig6_reaches", "6", "the systematic right turn crosses the forest of points",
        "success rate", f"{s6:.2f}; collisions {_rate(r6, 'collision'):.2f}", _rate_ci(r6, "success"),
        f"success >= {c['works_success']:.1f}", holds, len(r6),
        "" if holds else f"{_rate(r6, 'collision'):.2f} collide, {_rate(r6, 'timeout'):.2f} time out"))

    s7 = _rate(r7, "success")
    holds = s7 >= c["works_success"]
    claims.append(Claim(
        "fig7_wall", "7", "the systematic right turn avoids a long wall (40 m, shifted +-5 m per seed)",
        "success rate", f"{s7:.2f}; collisions {_rate(r7, 'collision'):.2f}; time-outs {_rate(r7, 'timeout'):.2f}",
        _rate_ci(r7, "success"), f"success >= {c['works_success']:.1f}", holds, len(r7),
        "" if holds else failure_modes(r7, t7) + " (see the wall map)"))
    near_t, near_r = _near_time(t7, NEAR_WALL), _near_time(t7r, NEAR_WALL)
    mt, mr = float(np.median(near_t)), float(np.median(near_r))
    sr = _rate(r7r, "success")
    holds = mr > mt or sr < s7
    claims.append(Claim(
        "fig7_random_oscillates", "7", "the random augmentation can keep the vehicle near the wall; the turn avoids that",
        f"median time (s) with clearance < {NEAR_WALL:g} m, random vs turn; success random vs turn",
        f"{mr:.1f} vs {mt:.1f} s; {sr:.2f} vs {s7:.2f} (random collides in {_rate(r7r, 'collision'):.2f})",
        _rate_ci(r7r, "success") + " (random)",
        "random near the wall longer, or less successful, than the turn", holds, len(r7r),
        "" if holds else f"the random law does no worse: success {sr:.2f} vs {s7:.2f}, {mr:.1f} vs {mt:.1f} s near the wall"))

    s8 = _rate(r8, "success")
    holds = s8 >= c["works_success"]
    claims.append(Claim(
        "fig8_avoided", "8-11", "perpendicular augmentation (eq. 13, gamma = 40 deg) avoids a sparse 3D field",
        "success rate", f"{s8:.2f}; collisions {_rate(r8, 'collision'):.2f}; time-outs {_rate(r8, 'timeout'):.2f}",
        _rate_ci(r8, "success"), f"success >= {c['works_success']:.1f}", holds, len(r8),
        "" if holds else failure_modes(r8, t8)))
    d3 = sorted((d for d in density3 if d["law"] == "perpendicular"), key=lambda d: d["x"])
    if d3:
        lo_d, hi_d = d3[0], d3[-1]
        k = int(round(hi_d["success_rate"] * hi_d["episodes"]))
        a, b = wilson(k, int(hi_d["episodes"]))
        holds = hi_d["success_rate"] < c["dense_success"] and hi_d["success_rate"] < lo_d["success_rate"]
        claims.append(Claim(
            "fig8_dense", "8", "the perpendicular law breaks down when the obstacles are dense",
            "success rate against the mixed-field density scale",
            ", ".join(f"{d['x']:g}: {d['success_rate']:.2f}" for d in d3), f"[{a:.2f}, {b:.2f}] at {hi_d['x']:g}",
            f"success at density {hi_d['x']:g} < {c['dense_success']:.1f} and below density {lo_d['x']:g}",
            holds, int(hi_d["episodes"]), "" if holds else f"success {hi_d['success_rate']:.2f} at the densest field"))
    if decision_ms:
        worst = max(decision_ms, key=decision_ms.get)
        holds = decision_ms[worst] < c["milliseconds"]
        claims.append(Claim(
            "conclusion_ms", "VI", "the laws are computable in milliseconds",
            "mean decision time per step and vehicle (ms), batched runs on this machine (a benchmark printout)",
            ", ".join(f"{k}: {v:.4f}" for k, v in decision_ms.items()), "-",
            f"every law < {c['milliseconds']:g} ms", holds, 0,
            "" if holds else f"{worst} takes {decision_ms[worst]:.3f} ms"))
    return claims


def _claims_markdown(claims: Sequence[Claim]) -> str:
    lines = [
        "| fig | claim | metric | measured | 95 % interval | criterion | seeds | verdict | reason |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for c in claims:
        lines.append(f"| {c.figure} | {c.claim} | {c.metric} | {c.measured} | {c.interval} | {c.criterion} | "
                     f"{c.seeds or '-'} | **{c.verdict}** | {c.reason} |")
    return "\n".join(lines) + "\n"


# ---------------------------------------------------------------------------- tables
def _group(results: Mapping[str, tuple[list[EpisodeResult], list[Trajectory]]], prefix: str) -> list[dict[str, Any]]:
    out = []
    for key, (rows, _) in results.items():
        parts = key.split("|")
        if parts[0] != prefix:
            continue
        ok = [r for r in rows if r.success]
        k = sum(r.success for r in rows)
        lo, hi = wilson(k, len(rows))
        clear = [r.min_clearance for r in rows if not r.collision]
        out.append({
            "study": prefix, "kind": parts[1] if prefix.startswith("density") else "",
            "law": parts[2] if prefix.startswith("density") else parts[1],
            "x": float(parts[-1]), "episodes": len(rows),
            "success_rate": k / len(rows), "success_lo": lo, "success_hi": hi,
            "collision_rate": _rate(rows, "collision"), "timeout_rate": _rate(rows, "timeout"),
            "min_clearance_median": float(np.median(clear)) if clear else float("nan"),
            "path_ratio_median": float(np.median([r.path_ratio for r in ok])) if ok else float("nan"),
        })
    return sorted(out, key=lambda d: (d["kind"], d["law"], d["x"]))


def _wall_table(results: Mapping[str, tuple[list[EpisodeResult], list[Trajectory]]]) -> list[dict[str, Any]]:
    out = []
    for key, (rows, _) in results.items():
        parts = key.split("|")
        if parts[0] != "wall":
            continue
        r = rows[0]
        beta, e = float(parts[2]), float(parts[3])
        out.append({"law": parts[1], "bearing_deg": beta, "extent_m": e, "success": r.success, "collision": r.collision,
                    "timeout": r.timeout, "time_s": r.time_s, "min_clearance": r.min_clearance,
                    "predicted_pass": e < rest_extent(beta, 50.0)})
    return sorted(out, key=lambda d: (d["law"], d["bearing_deg"], d["extent_m"]))


def _write_csv(path: Path, dicts: Sequence[Mapping[str, Any]]) -> None:
    if not dicts:
        path.write_text("")
        return
    with path.open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(dicts[0]))
        w.writeheader()
        for d in dicts:
            w.writerow(d)


def _grid_markdown(rows: Sequence[Mapping[str, Any]], xname: str, cell: Any, group: str = "law") -> str:
    xs = sorted({r["x"] for r in rows})
    groups = list(dict.fromkeys(r[group] if group == "law" else (r["kind"], r["law"]) for r in rows))
    lines = [f"| {'law' if group == 'law' else 'field, law'} | " + " | ".join(f"{xname} {x:g}" for x in xs) + " |",
             "|---|" + "---|" * len(xs)]
    for gname in groups:
        cells = []
        for x in xs:
            m = [r for r in rows if r["x"] == x and (r[group] if group == "law" else (r["kind"], r["law"])) == gname]
            cells.append(cell(m[0]) if m else "-")
        label = gname if isinstance(gname, str) else f"{gname[0]}, {gname[1]}"
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def _rates_markdown(rates: Sequence[Mapping[str, Any]], h_tau: float = 0.5) -> str:
    dts = sorted({r["x"] for r in rates})
    head = ["| dt (s) | h = dt/tau_v | cycle speed s (m/s) | s vs v_min |", "|---|---|---|---|"]
    for dt in dts:
        s = cycle_speed(dt, h_tau)
        head.append(f"| {dt:g} | {dt / h_tau:.3f} | {s:.3f} | {'above' if s > V_MIN else 'below'} |")
    fmt = lambda m: f"{m['success_rate']:.2f} / {m['collision_rate']:.2f} / {m['min_clearance_median']:.2f}"  # noqa: E731
    return ("\n".join(head) + "\n\nsuccess / collision rate / median min clearance (m), forest of 0.25 m trees:\n\n"
            + _grid_markdown(rates, "dt", fmt))


def _wall_markdown(wall: Sequence[Mapping[str, Any]]) -> str:
    out = []
    for law in dict.fromkeys(r["law"] for r in wall):
        rows = [r for r in wall if r["law"] == law]
        es = sorted({r["extent_m"] for r in rows})
        bs = sorted({r["bearing_deg"] for r in rows})
        out.append(f"**{law}**: outcome per goal bearing beta (deg, rows) and wall extent past the crossing E (m, columns); "
                   f"S = success, R = at rest / time-out, C = collision; (p) = the rest-point bound predicts a pass "
                   f"(E < E*(beta)):\n")
        out.append("| beta \\ E | " + " | ".join(f"{e:g}" for e in es) + " | E* (m) |")
        out.append("|---|" + "---|" * (len(es) + 1))
        for b in bs:
            cells = []
            for e in es:
                m = [r for r in rows if r["bearing_deg"] == b and r["extent_m"] == e]
                if not m:
                    cells.append("-")
                    continue
                r = m[0]
                mark = "S" if r["success"] else ("C" if r["collision"] else "R")
                cells.append(mark + (" (p)" if r["predicted_pass"] else ""))
            out.append(f"| {b:g} | " + " | ".join(cells) + f" | {rest_extent(b, 50.0):.1f} |")
        out.append("")
    return "\n".join(out) + "\n"


# ---------------------------------------------------------------------------- plots
def _figure(width: float, height: float, ncols: int = 1, projection: Optional[str] = None):
    from radar_avoid_gym.render._backend import require_matplotlib

    require_matplotlib()
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height))
    FigureCanvasAgg(fig)
    axes = [fig.add_subplot(1, ncols, i + 1, projection=projection) for i in range(ncols)]
    return fig, axes


def _style(law: str) -> dict[str, Any]:
    from radar_avoid_gym.baselines import LAWS
    from radar_avoid_gym.render.style import VARIANT_LINESTYLE, policy_color

    variant = law in LAWS and not LAWS[law].paper
    return {"color": policy_color(law), "ls": VARIANT_LINESTYLE if variant else "-"}


def _legend_below(fig: Any, axes: Sequence[Any]) -> None:
    """One legend under all panels (the union of their labels), so that it covers no data."""
    handles, labels = [], []
    for ax in axes:
        for h, lab in zip(*ax.get_legend_handles_labels()):
            if lab not in labels:
                handles.append(h)
                labels.append(lab)
    fig.legend(handles, labels, loc="upper center", bbox_to_anchor=(0.5, 0.0), ncol=min(6, len(labels)), fontsize=8)


def _legend_outside(fig: Any, ax: Any) -> None:
    """Legend to the right of the axes, so that it covers no data."""
    ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=8, borderaxespad=0.0)


def _plot_2d(path: Path, runs: Sequence[tuple[str, Trajectory]], title: str) -> None:
    from radar_avoid_gym.render import plot_trajectory
    from radar_avoid_gym.render.geometry import points_window, pad_window

    fig, (ax,) = _figure(8.5, 6.5)
    pts = np.vstack([t.positions[:, :2] for _, t in runs] + [runs[0][1].start[None, :2], runs[0][1].goal[None, :2]])
    window = pad_window(points_window(pts), 8.0)
    for k, (law, t) in enumerate(runs):
        frame = t.frame(radar_range=15.0)
        plot_trajectory(ax, frame, window=window, obstacles=(k == 0), endpoints=(k == 0), color=_style(law)["color"],
                        label=f"{law}: {_outcome(t.result)}", set_limits=(k == 0))
    ax.plot([], [], "o", color="#525c69", ms=3, label="obstacle (point trees: dots; wall: line)")
    ax.plot([], [], "s", mfc="none", mec="#333333", label="start")
    ax.plot([], [], "*", color="#2a9d3f", ms=10, label="goal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(title, fontsize=10)
    _legend_outside(fig, ax)
    fig.savefig(path, dpi=110, bbox_inches="tight")


def _seen_step(t: Trajectory) -> int:
    """A step where the radar sees an obstacle (for drawing the cone), else the middle one."""
    if t.radar_ranges is not None:
        seen = np.flatnonzero(np.min(t.radar_ranges, axis=1) < 15.0 * (1 - 1e-6))
        if len(seen):
            return int(seen[len(seen) // 2])
    return len(t.positions) // 2


def _plot_3d(path: Path, t: Trajectory, title: str) -> None:
    from radar_avoid_gym.render import plot_trajectory

    fig, (ax,) = _figure(9.0, 7.0, projection="3d")
    k = _seen_step(t)
    frame = t.frame(k, radar_range=15.0)
    full = t.frame(-1)
    plot_trajectory(ax, full, obstacles=True, trail=True, endpoints=True, color=_style("perpendicular")["color"],
                    label=f"perpendicular: {_outcome(t.result)}")
    plot_trajectory(ax, frame, obstacles=False, trail=False, endpoints=False, vehicle=True, radar=True, set_limits=False)
    from radar_avoid_gym.render import style

    seen = bool(frame.seen.any())
    ax.plot([], [], [], color=style.RADAR_HIT if seen else style.RADAR_CLEAR, lw=4, alpha=0.6,
            label=f"radar cone at t = {t.times[k]:.1f} s (15 m, 40 deg){', obstacle seen' if seen else ''}")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")
    ax.set_title(title, fontsize=10)
    ax.legend(loc="upper left", bbox_to_anchor=(1.05, 1.0), fontsize=8)
    fig.savefig(path, dpi=110, bbox_inches="tight")


def _plot_history(path: Path, times: np.ndarray, values: np.ndarray, quantity: str, unit: str, title: str) -> None:
    fig, (ax,) = _figure(8.5, 4.5)
    for k, name in enumerate("xyz"[: values.shape[1]]):
        ax.plot(times[: len(values)], values[:, k], lw=1.3, label=f"{quantity} {name}")
    ax.set_xlabel("time (s)")
    ax.set_ylabel(f"{quantity} ({unit})")
    ax.grid(alpha=0.3)
    ax.set_title(title, fontsize=10)
    _legend_outside(fig, ax)
    fig.savefig(path, dpi=110, bbox_inches="tight")


def _plot_density(path: Path, density2: Sequence[Mapping[str, Any]], density3: Sequence[Mapping[str, Any]]) -> None:
    fig, axes = _figure(16.0, 4.5, ncols=3)
    panels = [("points", density2, "forest density (trees/m$^2$)", "2D, point trees, dt 0.01 s"),
              ("trees", density2, "forest density (trees/m$^2$)", "2D, 0.25 m trees, dt 0.01 s"),
              ("mixed", density3, "mixed-field density scale (1 = reference counts/m$^2$; fig. 8: 0.5)",
               "3D mixed field, dt 0.01 s")]
    for ax, (kind, rows, xlabel, title) in zip(axes, panels):
        rows = [r for r in rows if r["kind"] == kind]
        for law in dict.fromkeys(r["law"] for r in rows):
            rs = sorted((r for r in rows if r["law"] == law), key=lambda r: r["x"])
            st = _style(law)
            ax.plot([r["x"] for r in rs], [r["success_rate"] for r in rs], "o", label=law, **st)
            ax.fill_between([r["x"] for r in rs], [r["success_lo"] for r in rs], [r["success_hi"] for r in rs],
                            color=st["color"], alpha=0.08)
        ax.set_xscale("log")
        if rows:
            _dt_ticks(ax, sorted({r["x"] for r in rows}))
        ax.set_xlabel(xlabel)
        ax.set_ylabel("success rate (95 % Wilson band)")
        ax.set_ylim(-0.05, 1.05)
        ax.grid(alpha=0.3)
        ax.set_title(title, fontsize=10)
    fig.tight_layout()
    _legend_below(fig, axes)
    fig.savefig(path, dpi=110, bbox_inches="tight")


def _dt_ticks(ax: Any, dts: Sequence[float]) -> None:
    from matplotlib.ticker import NullFormatter

    ax.set_xticks(list(dts))
    ax.set_xticklabels([f"{d:g}" for d in dts])
    ax.xaxis.set_minor_formatter(NullFormatter())


def _plot_rates(path: Path, rates: Sequence[Mapping[str, Any]]) -> None:
    fig, axes = _figure(17.0, 4.3, ncols=4)
    laws = list(dict.fromkeys(r["law"] for r in rates))
    for ax, (col, ylabel) in zip(axes[:3], (("success_rate", "success rate"), ("collision_rate", "collision rate"),
                                            ("min_clearance_median", "median minimum clearance (m)"))):
        for law in laws:
            rs = sorted((r for r in rates if r["law"] == law), key=lambda r: r["x"])
            ax.plot([r["x"] for r in rs], [r[col] for r in rs], "o", label=law, **_style(law))
        ax.set_xscale("log")
        _dt_ticks(ax, sorted({r["x"] for r in rates}))
        ax.set_xlabel("control period dt (s)")
        ax.set_ylabel(ylabel)
        if col != "min_clearance_median":
            ax.set_ylim(-0.05, 1.05)
        ax.grid(alpha=0.3)
    ax = axes[3]
    dts = np.geomspace(0.005, 0.1, 60)
    ax.plot(dts, [cycle_speed(d, 0.5) for d in dts], color="k", lw=1.5, label="period-2 cycle speed s(dt)")
    ax.axhline(V_MIN, color="tab:red", ls=":", label="v_min = 0.1 m/s (random trigger)")
    cross = next(d for d in dts if cycle_speed(d, 0.5) > V_MIN)
    ax.axvline(cross, color="grey", ls="--", lw=0.8, label=f"s = v_min near dt = {cross:.3f} s")
    ax.set_xscale("log")
    _dt_ticks(ax, sorted({r["x"] for r in rates}))
    ax.set_xlabel("control period dt (s)")
    ax.set_ylabel("speed (m/s)")
    ax.grid(alpha=0.3)
    axes[0].set_title("forest of 0.25 m trees, 0.01 trees/m$^2$", fontsize=9)
    fig.tight_layout()
    _legend_below(fig, axes)
    fig.savefig(path, dpi=110, bbox_inches="tight")


def _plot_wall_map(path: Path, wall: Sequence[Mapping[str, Any]]) -> None:
    laws = list(dict.fromkeys(r["law"] for r in wall))
    fig, axes = _figure(6.0 * len(laws), 4.8, ncols=len(laws))
    for ax, law in zip(axes, laws):
        rows = [r for r in wall if r["law"] == law]
        for outcome, marker, face, name in (("success", "o", "#222222", "reached the goal"),
                                            ("timeout", "s", "none", "at rest / time-out"),
                                            ("collision", "x", "#222222", "collision")):
            rs = [r for r in rows if r[outcome]]
            kw = {"facecolors": face, "edgecolors": "#222222"} if marker != "x" else {"c": face}
            ax.scatter([r["bearing_deg"] for r in rs], [r["extent_m"] for r in rs], marker=marker, s=60, label=name, **kw)
        bs = np.linspace(0.0, max(r["bearing_deg"] for r in rows) + 2, 100)
        es = [rest_extent(b, 50.0) for b in bs]
        ax.plot(bs, es, "k--", lw=1.2, label=f"E*: rest point, sin(phi*) = v_mag/v_max (phi* = {rest_angle_deg():.1f} deg)")
        ax.set_ylim(0.0, max(r["extent_m"] for r in rows) * 1.15)
        ax.set_xlabel("goal bearing off the wall normal, toward the turn side (deg)")
        ax.set_ylabel("wall extent past the crossing (m)")
        ax.set_title(f"{law}{' (not the paper' + chr(39) + 's)' if _style(law)['ls'] != '-' else ''}: "
                     "wall 50 m ahead, goal 50 m behind it", fontsize=10, color=_style(law)["color"])
        ax.grid(alpha=0.3)
    fig.tight_layout()
    _legend_below(fig, axes)
    fig.savefig(path, dpi=110, bbox_inches="tight")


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


def _outcome(r: Optional[EpisodeResult]) -> str:
    if r is None:
        return ""
    what = "goal reached" if r.success else ("collision" if r.collision else "time-out")
    return f"seed {r.seed}, {what}, min clearance {r.min_clearance:.2f} m"


def _by_seed(result: tuple[list[EpisodeResult], list[Trajectory]]) -> tuple[list[EpisodeResult], list[Trajectory]]:
    rows, trajs = result
    order = np.argsort([r.seed for r in rows], kind="stable")
    return [rows[i] for i in order], ([trajs[i] for i in order] if trajs else [])


# ---------------------------------------------------------------------------- entry point
def main(
    out_dir: Union[str, os.PathLike],
    seeds: Optional[Sequence[int]] = None,
    quick: bool = False,
    workers: Optional[int] = None,
    cache_dir: Optional[Union[str, os.PathLike]] = None,
) -> FiguresReport:
    """Run the presets and the studies; write figures, tables and the claims table.

    :param out_dir: output folder (created).
    :param seeds: seeds of every claim and study cell; default 0..19 (``quick``: 0, 1, 2).
    :param quick: CI size (see the module docstring).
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
    fmt = lambda m: f"{m['success_rate']:.2f}"  # noqa: E731
    files["density_md"] = out / "density.md"
    files["density_md"].write_text("### 2D success rate against forest density (trees/m^2), dt 0.01 s\n\n"
                                   + _grid_markdown(density2, "", fmt, group="kind")
                                   + "\n### 3D success rate against the mixed density scale, dt 0.01 s\n\n"
                                   + _grid_markdown(density3, "", fmt))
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


if __name__ == "__main__":  # pragma: no cover
    import sys

    rep = main(sys.argv[1] if len(sys.argv) > 1 else "figures_out", quick="--quick" in sys.argv)
    print(rep.claims_markdown())
