"""Reproduce the paper's simulation section: figures 5-11, the claims table, and a density sweep.

``main(out_dir, seeds=..., quick=False)`` (wired to ``radar-avoid figures --out DIR``)
runs the scenarios of Section V with the scripted laws of
:mod:`radar_avoid_gym.baselines` through :mod:`radar_avoid_gym.evaluation`
and writes, into ``out_dir``:

* ``fig5.png`` .. ``fig11.png``: the forest of random points from (0, 35) to
  (100, 100) with the random law (5) and with the right turn at 90 deg (6); the
  wall from (10, 0) with the right turn (7); the sparse 3D field from
  (0, 35, 20) with the perpendicular law at 40 deg (8) and its position,
  velocity and acceleration histories (9-11). Each figure shows one run, named
  in its title with its outcome: the first seed that reached the goal after
  coming within 3 m of an obstacle (an avoidance to look at), else the first
  seed; figs. 5 and 6 show the same field, picked so that both laws succeed
  there when any seed allows it. The metrics use every seed.
* ``claims.md`` / ``claims.csv`` / ``claims.json``: every claim of the paper
  (``shared/paper/NOTES.md``) with the metric measured over the seeds, the
  criterion fixed in :data:`CRITERIA` before any run, and holds / does not hold.
* ``density.png``, ``density_2d.csv``, ``density_3d.csv``, ``density.md``:
  success rate against obstacle density for every law ("breaks down when the
  obstacles are dense" as a number): 2D forest density (trees/m^2) and 3D
  ``mixed`` density scale.
* ``episodes.csv``: every episode row; ``decision_times.csv``: mean decision
  time per step of each law.

``quick=True`` is the CI size: 3 seeds, a 40 m field and fewer densities for
the sweep (the figure scenarios keep the paper's endpoints).

Scenario choices (the paper does not give them): the forest is the ``forest``
generator at its default 0.01 trees/m^2 (100 per hectare, tree radius 0.25 m);
the wall is the ``wall`` generator (80 m long, goal (10, 60)) with its crossing
point shifted at random by up to ``WALL_SHIFT`` metres along the wall so that
seeds differ; the sparse 3D field is ``mixed`` at density 0.5 with the
endpoints fixed at (0, 35, 20) and (100, 100, 20).
"""

from __future__ import annotations

import csv
import json
import math
import multiprocessing
import os
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Mapping, Optional, Sequence, Union

import numpy as np

from radar_avoid_gym.evaluation import EpisodeResult, Trajectory, evaluate, write_rows

__all__ = ["main", "Claim", "FiguresReport", "CRITERIA", "scenario_specs", "density_specs", "evaluate_claims"]

ENV_2D, ENV_3D = "RadarAvoid2D-v0", "RadarAvoid3D-v0"
#: Maximum random shift (m) of the wall's crossing point along the wall, per seed.
WALL_SHIFT = 10.0
#: "Near the wall" for the oscillation claim: hull clearance below this (m).
NEAR_WALL = 3.0
DEFAULT_SEEDS = tuple(range(10))
QUICK_SEEDS = (0, 1, 2)

#: The thresholds behind every holds / does not hold, fixed before running anything.
CRITERIA: Mapping[str, float] = {
    "straight_ratio": 1.05,  # path length / straight line at most this: "looks straight"
    "works_success": 0.8,  # a law "avoids the obstacles" if at least this share of seeds reach the goal
    "longer_ratio": 1.0,  # median paired path ratio turn / random above this: "longer"
    "dense_success": 0.5,  # success below this at the densest field: "breaks down"
    "milliseconds": 1.0,  # mean decision time per step below this (ms): "computable in milliseconds"
}


# ---------------------------------------------------------------------------- scenarios
@dataclass(frozen=True)
class Spec:
    """One scenario: a law on an env with kwargs, over seeds."""

    key: str
    env_id: str
    env_kwargs: Mapping[str, Any]
    law: str
    law_params: Mapping[str, Any] = field(default_factory=dict)
    max_episode_steps: Optional[int] = None
    record: bool = False


def scenario_specs(quick: bool = False) -> dict[str, Spec]:
    """The figure scenarios (the paper's endpoints, quick or not)."""
    forest = {"field": "forest"}
    wall = {"field": "wall", "wall_shift": WALL_SHIFT}
    sparse3d = {"field": "mixed", "density": 0.5, "start": (0.0, 35.0, 20.0), "goal": (100.0, 100.0, 20.0)}
    return {
        "fig5": Spec("fig5", ENV_2D, forest, "random", record=True),
        "fig6": Spec("fig6", ENV_2D, forest, "turn", {"gamma_deg": 90.0, "direction": "right"}, record=True),
        "fig7": Spec("fig7", ENV_2D, wall, "turn", {"gamma_deg": 90.0, "direction": "right"}, record=True),
        "fig7_random": Spec("fig7_random", ENV_2D, wall, "random", record=True),
        "fig8": Spec("fig8", ENV_3D, sparse3d, "perpendicular", {"gamma_deg": 40.0}, record=True),
    }


def density_specs(quick: bool = False) -> dict[int, tuple[str, list[float], list[str], dict, Optional[int]]]:
    """Per dimension: (density option, densities, laws, base env kwargs, max steps) of the sweep."""
    if quick:
        base2 = {"field": "forest", "start": (0.0, 0.0), "goal": (40.0, 0.0)}
        base3 = {"field": "mixed", "start": (0.0, 0.0, 20.0), "goal": (40.0, 0.0, 20.0)}
        return {
            2: ("density", [0.005, 0.02, 0.06], ["nominal", "random", "turn", "safe"], base2, 600),
            3: ("density", [0.5, 2.0, 5.0], ["nominal", "random", "turn", "perpendicular", "climb", "combined"], base3, 600),
        }
    base2 = {"field": "forest"}
    base3 = {"field": "mixed", "start": (0.0, 35.0, 20.0), "goal": (100.0, 100.0, 20.0)}
    return {
        2: ("density", [0.0025, 0.005, 0.01, 0.02, 0.04, 0.06, 0.08], ["nominal", "random", "turn", "safe"], base2, None),
        3: ("density", [0.25, 0.5, 1.0, 2.0, 3.0, 4.0, 5.0], ["nominal", "random", "turn", "perpendicular", "climb", "combined"], base3, None),
    }


# ---------------------------------------------------------------------------- running
def _run(job: tuple) -> tuple[str, list[EpisodeResult], list[Trajectory]]:
    key, spec, seed = job
    out = evaluate(
        spec.law,
        spec.env_id,
        dict(spec.env_kwargs),
        seeds=[seed],
        law_params=dict(spec.law_params),
        max_episode_steps=spec.max_episode_steps,
        label=key,
        record=spec.record,
    )
    if spec.record:
        rows, trajs = out
        return key, rows, trajs
    return key, out, []


def _run_all(jobs: list[tuple], workers: int) -> dict[str, tuple[list[EpisodeResult], list[Trajectory]]]:
    results: dict[str, tuple[list[EpisodeResult], list[Trajectory]]] = {}
    if workers <= 1:
        outputs = map(_run, jobs)
        pool = None
    else:
        pool = ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("spawn"))
        outputs = pool.map(_run, jobs)
    try:
        for key, rows, trajs in outputs:
            r, t = results.setdefault(key, ([], []))
            r.extend(rows)
            t.extend(trajs)
    finally:
        if pool is not None:
            pool.shutdown()
    for r, t in results.values():
        order = np.argsort([row.seed for row in r], kind="stable")
        r[:] = [r[i] for i in order]
        if t:
            t[:] = [t[i] for i in order]
    return results


# ---------------------------------------------------------------------------- claims
@dataclass
class Claim:
    """One claim of the paper checked over several seeds."""

    key: str
    figure: str
    claim: str
    metric: str
    measured: str
    criterion: str
    holds: bool
    seeds: int

    @property
    def verdict(self) -> str:
        return "holds" if self.holds else "does not hold"


@dataclass
class FiguresReport:
    """What :func:`main` produced."""

    out_dir: Path
    claims: list[Claim]
    files: dict[str, Path]
    density: dict[int, list[dict[str, Any]]]
    decision_ms: dict[str, float]
    rows: list[EpisodeResult]

    def claims_markdown(self) -> str:
        return _claims_markdown(self.claims)


def _rate(rows: Sequence[EpisodeResult], attr: str) -> float:
    return float(np.mean([getattr(r, attr) for r in rows])) if rows else float("nan")


def _fmt_list(values: Sequence[float], digits: int = 2) -> str:
    return "[" + ", ".join(f"{v:.{digits}f}" for v in values) + "]"


def _near_time(trajs: Sequence[Trajectory], limit: float) -> list[float]:
    out = []
    for t in trajs:
        dt = float(t.times[1] - t.times[0]) if len(t.times) > 1 else 0.0
        out.append(float(np.sum(t.clearance < limit) * dt))
    return out


def evaluate_claims(
    results: Mapping[str, tuple[list[EpisodeResult], list[Trajectory]]],
    density: Mapping[int, list[dict[str, Any]]],
    decision_ms: Mapping[str, float],
    r_avoid: float = 1.0,
) -> list[Claim]:
    """The claims table from the scenario results, the density sweep and the decision times."""
    c = CRITERIA
    claims: list[Claim] = []
    r5 = results["fig5"][0]
    r6 = results["fig6"][0]
    r7, t7 = results["fig7"]
    r7r, t7r = results["fig7_random"]
    r8 = results["fig8"][0]

    ok5 = [r.path_ratio for r in r5 if r.success]
    med5 = float(np.median(ok5)) if ok5 else float("nan")
    claims.append(Claim(
        "fig5_straight", "5", "random augmentation: the path looks straight at this scale",
        "path length / straight line, median over successful seeds",
        f"{med5:.3f} (per seed {_fmt_list([r.path_ratio for r in r5], 3)})",
        f"<= {c['straight_ratio']:.2f}", bool(ok5) and med5 <= c["straight_ratio"], len(r5)))
    clear5 = [r.min_clearance for r in r5]
    med_clear = float(np.median(clear5))
    claims.append(Claim(
        "fig5_miss", "5", "minimum miss distance about 0.4 m, below r_avoid = 1 m",
        "minimum clearance (m) per episode, median over seeds (0 = collision)",
        f"{med_clear:.2f} (per seed {_fmt_list(clear5)})",
        f"0 < median < r_avoid = {r_avoid:g}", 0.0 < med_clear < r_avoid, len(r5)))
    s5 = _rate(r5, "success")
    claims.append(Claim(
        "fig5_reaches", "5", "random augmentation crosses the forest (reaches the goal, no collision)",
        "success rate; collision rate", f"{s5:.2f}; {_rate(r5, 'collision'):.2f}",
        f"success >= {c['works_success']:.1f}", s5 >= c["works_success"], len(r5)))

    pairs = [(a.path_length / b.path_length) for a, b in zip(r6, r5) if a.success and b.success and a.seed == b.seed]
    med_pair = float(np.median(pairs)) if pairs else float("nan")
    claims.append(Claim(
        "fig6_longer", "6", "systematic right turn: the path is longer than with the random augmentation",
        "path length turn / random on the same field, median over seeds where both succeed",
        f"{med_pair:.3f} over {len(pairs)} pairs (per pair {_fmt_list(pairs, 3)})",
        f"> {c['longer_ratio']:.2f}", bool(pairs) and med_pair > c["longer_ratio"], len(r6)))
    s6 = _rate(r6, "success")
    claims.append(Claim(
        "fig6_reaches", "6", "systematic right turn crosses the forest",
        "success rate; collision rate", f"{s6:.2f}; {_rate(r6, 'collision'):.2f}",
        f"success >= {c['works_success']:.1f}", s6 >= c["works_success"], len(r6)))

    s7 = _rate(r7, "success")
    claims.append(Claim(
        "fig7_wall", "7", "systematic right turn avoids a long wall",
        "success rate; collision rate; timeout rate",
        f"{s7:.2f}; {_rate(r7, 'collision'):.2f}; {_rate(r7, 'timeout'):.2f}",
        f"success >= {c['works_success']:.1f}", s7 >= c["works_success"], len(r7)))
    near_t, near_r = _near_time(t7, NEAR_WALL), _near_time(t7r, NEAR_WALL)
    mt, mr = float(np.median(near_t)), float(np.median(near_r))
    claims.append(Claim(
        "fig7_random_oscillates", "7", "the random augmentation can keep the vehicle near the wall (the turn avoids it)",
        f"time (s) with clearance < {NEAR_WALL:g} m, median: random vs turn; success random vs turn",
        f"{mr:.1f} vs {mt:.1f}; {_rate(r7r, 'success'):.2f} vs {s7:.2f}",
        "random near the wall longer than turn", mr > mt, len(r7r)))

    s8 = _rate(r8, "success")
    claims.append(Claim(
        "fig8_avoided", "8-11", "perpendicular augmentation (eq. 13, gamma = 40 deg) avoids the obstacles of a sparse 3D field",
        "success rate; collision rate; min clearance per seed (m)",
        f"{s8:.2f}; {_rate(r8, 'collision'):.2f}; {_fmt_list([r.min_clearance for r in r8])}",
        f"success >= {c['works_success']:.1f}", s8 >= c["works_success"], len(r8)))
    d3 = [d for d in density.get(3, []) if d["law"] == "perpendicular"]
    if d3:
        d3 = sorted(d3, key=lambda d: d["density"])
        lo, hi = d3[0], d3[-1]
        claims.append(Claim(
            "fig8_dense", "8", "the perpendicular law breaks down when the obstacles are dense",
            "success rate against mixed-field density (sweep)",
            ", ".join(f"{d['density']:g}: {d['success_rate']:.2f}" for d in d3),
            f"success at density {hi['density']:g} < {c['dense_success']:.1f} (and below density {lo['density']:g})",
            hi["success_rate"] < c["dense_success"] and hi["success_rate"] < lo["success_rate"], int(hi["episodes"])))
    if decision_ms:
        worst = max(decision_ms, key=decision_ms.get)
        claims.append(Claim(
            "conclusion_ms", "VI", "the laws are computable in milliseconds",
            "mean decision time per step (ms) of each law, single env, this machine",
            ", ".join(f"{k}: {v:.3f}" for k, v in decision_ms.items()),
            f"every law < {c['milliseconds']:g} ms", decision_ms[worst] < c["milliseconds"], 0))
    return claims


def _claims_markdown(claims: Sequence[Claim]) -> str:
    lines = [
        "| fig | claim | metric | measured | criterion | seeds | verdict |",
        "|---|---|---|---|---|---|---|",
    ]
    for c in claims:
        lines.append(f"| {c.figure} | {c.claim} | {c.metric} | {c.measured} | {c.criterion} | {c.seeds or '-'} | **{c.verdict}** |")
    return "\n".join(lines) + "\n"


# ---------------------------------------------------------------------------- plots
def _figure(width: float = 7.0, height: float = 6.0, projection: Optional[str] = None):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1, projection=projection) if projection else fig.add_subplot(1, 1, 1)
    return fig, ax


def _draw_2d_shapes(ax: Any, shapes: Sequence[Any]) -> None:
    from matplotlib.patches import Circle as CirclePatch
    from matplotlib.patches import Polygon as PolygonPatch

    from radar_avoid_gym.geometry.primitives import Circle, Polygon, Segment

    for s in shapes:
        if isinstance(s, Circle):
            ax.add_patch(CirclePatch(s.center, max(s.radius, 0.3), color="forestgreen", lw=0))
        elif isinstance(s, Segment):
            ax.plot([s.a[0], s.b[0]], [s.a[1], s.b[1]], color="k", lw=max(2.0, 4 * s.radius), solid_capstyle="round")
        elif isinstance(s, Polygon):
            ax.add_patch(PolygonPatch(np.asarray(s.vertices), color="grey"))


def _plot_2d(path: Path, trajs: Sequence[Trajectory], labels: Sequence[str], title: str, window: Optional[tuple] = None) -> None:
    fig, ax = _figure(7, 6.5)
    base = trajs[0]
    _draw_2d_shapes(ax, base.shapes)
    styles = ["-", "--", ":"]
    colors = ["tab:blue", "tab:red", "tab:purple"]
    for t, lab, ls, col in zip(trajs, labels, styles, colors):
        ax.plot(t.positions[:, 0], t.positions[:, 1], ls, color=col, lw=1.6, label=lab)
    ax.plot(*base.start[:2], "o", color="k", label="start")
    ax.plot(*base.goal[:2], "*", color="gold", ms=14, mec="k", label="goal")
    if window is None:
        from radar_avoid_gym.geometry.primitives import Segment

        walls = [np.array([s.a, s.b]) for s in base.shapes if isinstance(s, Segment)]
        pts = np.vstack([t.positions for t in trajs] + [base.start[None], base.goal[None]] + walls)
        lo, hi = pts.min(axis=0) - 10, pts.max(axis=0) + 10
        window = (lo[0], hi[0], lo[1], hi[1])
    ax.set_xlim(window[0], window[1])
    ax.set_ylim(window[2], window[3])
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(title, fontsize=10)
    ax.legend(loc="best", fontsize=8)
    fig.savefig(path, dpi=110, bbox_inches="tight")


def _plot_3d(path: Path, traj: Trajectory, title: str) -> None:
    from radar_avoid_gym.geometry.primitives import Box, Capsule, Cylinder, Sphere

    fig, ax = _figure(8, 6.5, projection="3d")
    p = traj.positions
    lo, hi = p.min(axis=0) - 12.0, p.max(axis=0) + 12.0

    def near(xy: Sequence[float]) -> bool:
        return lo[0] <= xy[0] <= hi[0] and lo[1] <= xy[1] <= hi[1]

    for s in traj.shapes:
        if isinstance(s, Cylinder) and near(s.center):
            ax.plot([s.center[0]] * 2, [s.center[1]] * 2, [s.z_min, s.z_max], color="forestgreen", lw=1.2)
        elif isinstance(s, Sphere) and near(s.center[:2]):
            ax.scatter(*s.center, s=30 * s.radius ** 2, color="tab:orange", alpha=0.6)
        elif isinstance(s, Capsule) and (near(s.a[:2]) or near(s.b[:2])):
            ax.plot([s.a[0], s.b[0]], [s.a[1], s.b[1]], [s.a[2], s.b[2]], color="k", lw=0.8)
        elif isinstance(s, Box) and near(s.center[:2]):
            (x, y, z), (hx, hy, hz) = s.center, s.half_extents
            c, sn = math.cos(s.yaw), math.sin(s.yaw)
            corners = np.array([[-hx, -hy], [hx, -hy], [hx, hy], [-hx, hy], [-hx, -hy]])
            xy = corners @ np.array([[c, sn], [-sn, c]]) + np.array([x, y])
            for zz in (z - hz, z + hz):
                ax.plot(xy[:, 0], xy[:, 1], [zz] * 5, color="grey", lw=0.8)
            for k in range(4):
                ax.plot([xy[k, 0]] * 2, [xy[k, 1]] * 2, [z - hz, z + hz], color="grey", lw=0.8)
    ax.plot(p[:, 0], p[:, 1], p[:, 2], color="tab:blue", lw=2.0, label="path")
    ax.scatter(*traj.start, color="k", s=30, label="start")
    ax.scatter(*traj.goal, color="gold", s=80, marker="*", edgecolor="k", label="goal")
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_zlim(0.0, max(hi[2], 30.0))
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")
    ax.set_title(title, fontsize=10)
    ax.legend(loc="upper left", fontsize=8)
    fig.savefig(path, dpi=110, bbox_inches="tight")


def _plot_history(path: Path, times: np.ndarray, values: np.ndarray, quantity: str, unit: str, title: str) -> None:
    fig, ax = _figure(7, 4.5)
    for k, name in enumerate("xyz"[: values.shape[1]]):
        ax.plot(times[: len(values)], values[:, k], lw=1.3, label=f"{quantity}_{name}")
    ax.set_xlabel("time (s)")
    ax.set_ylabel(f"{quantity} ({unit})")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(title, fontsize=10)
    fig.savefig(path, dpi=110, bbox_inches="tight")


def _plot_density(path: Path, density: Mapping[int, list[dict[str, Any]]]) -> None:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    dims = sorted(density)
    fig = Figure(figsize=(6 * len(dims), 4.5))
    FigureCanvasAgg(fig)
    for i, dim in enumerate(dims):
        ax = fig.add_subplot(1, len(dims), i + 1)
        rows = density[dim]
        for law in dict.fromkeys(r["law"] for r in rows):
            rs = sorted((r for r in rows if r["law"] == law), key=lambda r: r["density"])
            ax.plot([r["density"] for r in rs], [r["success_rate"] for r in rs], "o-", label=law)
        ax.set_xlabel("forest density (trees/m$^2$)" if dim == 2 else "mixed-field density scale")
        ax.set_ylabel("success rate")
        ax.set_ylim(-0.05, 1.05)
        ax.grid(alpha=0.3)
        ax.set_title(f"{dim}D: success against obstacle density", fontsize=10)
        ax.legend(fontsize=8)
    fig.savefig(path, dpi=110, bbox_inches="tight")


# ---------------------------------------------------------------------------- tables
def _density_table(rows: Sequence[EpisodeResult], keys: Mapping[str, tuple[int, str, float]]) -> dict[int, list[dict[str, Any]]]:
    groups: dict[tuple[int, str, float], list[EpisodeResult]] = {}
    for r in rows:
        if r.label in keys:
            groups.setdefault(keys[r.label], []).append(r)
    out: dict[int, list[dict[str, Any]]] = {}
    for (dim, law, dens), rs in sorted(groups.items(), key=lambda kv: (kv[0][0], kv[0][1], kv[0][2])):
        ok = [r for r in rs if r.success]
        out.setdefault(dim, []).append({
            "dim": dim,
            "law": law,
            "density": dens,
            "episodes": len(rs),
            "success_rate": _rate(rs, "success"),
            "collision_rate": _rate(rs, "collision"),
            "timeout_rate": _rate(rs, "timeout"),
            "min_clearance_median": float(np.median([r.min_clearance for r in rs])),
            "path_ratio_median": float(np.median([r.path_ratio for r in ok])) if ok else float("nan"),
            "time_to_goal_median": float(np.median([r.time_to_goal for r in ok])) if ok else float("nan"),
        })
    return out


def _write_csv(path: Path, dicts: Sequence[Mapping[str, Any]]) -> None:
    if not dicts:
        path.write_text("")
        return
    with path.open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(dicts[0]))
        w.writeheader()
        for d in dicts:
            w.writerow(d)


def _density_markdown(density: Mapping[int, list[dict[str, Any]]]) -> str:
    out = []
    for dim in sorted(density):
        rows = density[dim]
        dens = sorted({r["density"] for r in rows})
        laws = list(dict.fromkeys(r["law"] for r in rows))
        unit = "trees/m^2" if dim == 2 else "mixed density scale"
        out.append(f"### {dim}D success rate ({unit})\n")
        out.append("| law | " + " | ".join(f"{d:g}" for d in dens) + " |")
        out.append("|---|" + "---|" * len(dens))
        for law in laws:
            cells = []
            for d in dens:
                m = [r for r in rows if r["law"] == law and r["density"] == d]
                cells.append(f"{m[0]['success_rate']:.2f}" if m else "-")
            out.append(f"| {law} | " + " | ".join(cells) + " |")
        out.append("")
    return "\n".join(out) + "\n"


def _pick(*runs: Sequence[EpisodeResult]) -> int:
    """Index of the seed a figure shows: the first seed (in the given order) where every run of
    ``runs`` reached the goal and the first came within ``NEAR_WALL`` metres of an obstacle (so
    the figure shows an avoidance), else the first where every run succeeded, else the first
    where the first run did, else the first seed. The metrics always use every seed."""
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


def _at(result: tuple[list[EpisodeResult], list[Trajectory]], i: int) -> tuple[EpisodeResult, Trajectory]:
    return result[0][i], result[1][i]


def _outcome(r: EpisodeResult) -> str:
    what = "goal reached" if r.success else ("collision" if r.collision else "time-out")
    return f"seed {r.seed}: {what}, min clearance {r.min_clearance:.2f} m"


# ---------------------------------------------------------------------------- entry point
def main(
    out_dir: Union[str, os.PathLike],
    seeds: Optional[Sequence[int]] = None,
    quick: bool = False,
    workers: Optional[int] = None,
    sweep_seeds: Optional[Sequence[int]] = None,
) -> FiguresReport:
    """Run the paper's scenarios and the density sweep; write figures, tables and the claims table.

    :param out_dir: output folder (created).
    :param seeds: seeds of the figure scenarios; default 0..9 (``quick``: 0, 1, 2).
    :param quick: CI size (see the module docstring).
    :param workers: worker processes (default: the CPU count, at most 8; 1 runs inline).
    :param sweep_seeds: seeds of each density-sweep cell; default ``seeds``.
    :returns: the :class:`FiguresReport` (claims, files, density tables, decision times).
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    seeds = list(seeds) if seeds is not None else list(QUICK_SEEDS if quick else DEFAULT_SEEDS)
    if not seeds:
        raise ValueError("seeds must not be empty")
    sweep = list(sweep_seeds) if sweep_seeds is not None else seeds
    if workers is None:
        workers = max(1, min(8, os.cpu_count() or 1))

    specs = scenario_specs(quick)
    jobs: list[tuple] = [(k, s, seed) for k, s in specs.items() for seed in seeds]
    dkeys: dict[str, tuple[int, str, float]] = {}
    for dim, (option, values, laws, base, max_steps) in density_specs(quick).items():
        env_id = ENV_2D if dim == 2 else ENV_3D
        for law in laws:
            for v in values:
                key = f"density{dim}d_{law}_{v:g}"
                dkeys[key] = (dim, law, v)
                spec = Spec(key, env_id, {**base, option: v}, law, max_episode_steps=max_steps)
                jobs += [(key, spec, seed) for seed in sweep]
    # longest first, for load balance: 3D, then the rest
    jobs.sort(key=lambda j: 0 if j[1].env_id == ENV_3D else 1)
    results = _run_all(jobs, workers)

    all_rows = [r for rows, _ in results.values() for r in rows]
    density = _density_table(all_rows, dkeys)
    per_law: dict[str, list[float]] = {}
    for r in all_rows:  # every run is a single-env run: decision_ms is per step of one vehicle
        per_law.setdefault(f"{r.policy} ({'2D' if r.env_id == ENV_2D else '3D'})", []).append(r.decision_ms)
    decision_ms = {k: float(np.mean(v)) for k, v in sorted(per_law.items())}
    claims = evaluate_claims(results, density, decision_ms)

    files: dict[str, Path] = {}
    i5 = _pick(results["fig5"][0], results["fig6"][0])
    (r5, t5), (r6, t6) = _at(results["fig5"], i5), _at(results["fig6"], i5)
    files["fig5"] = out / "fig5.png"
    _plot_2d(files["fig5"], [t5], ["random augmentation"], f"Fig. 5: random augmentation, forest, {_outcome(r5)}")
    files["fig6"] = out / "fig6.png"
    _plot_2d(files["fig6"], [t6, t5], ["systematic right turn, gamma = 90 deg", "random (fig. 5)"],
             f"Fig. 6: systematic turn right, gamma = 90 deg, {_outcome(r6)}")
    i7 = _pick(results["fig7"][0], results["fig7_random"][0])
    (r7, t7), (_, t7r) = _at(results["fig7"], i7), _at(results["fig7_random"], i7)
    files["fig7"] = out / "fig7.png"
    _plot_2d(files["fig7"], [t7, t7r], ["systematic right turn, gamma = 90 deg", "random augmentation"],
             f"Fig. 7: wall, start (10, 0), turn right: {_outcome(r7)}")
    r8, t8 = _at(results["fig8"], _pick(results["fig8"][0]))
    files["fig8"] = out / "fig8.png"
    _plot_3d(files["fig8"], t8, f"Fig. 8: perpendicular augmentation (eq. 13, gamma = 40 deg), sparse 3D field, {_outcome(r8)}")
    files["fig9"] = out / "fig9.png"
    _plot_history(files["fig9"], t8.times, t8.positions, "x", "m", f"Fig. 9: position history ({_outcome(r8)})")
    files["fig10"] = out / "fig10.png"
    _plot_history(files["fig10"], t8.times, t8.velocities, "v", "m/s", f"Fig. 10: velocity history ({_outcome(r8)})")
    files["fig11"] = out / "fig11.png"
    _plot_history(files["fig11"], t8.times, t8.accelerations, "a", "m/s$^2$",
                  f"Fig. 11: commanded acceleration history ({_outcome(r8)})")
    files["density_png"] = out / "density.png"
    _plot_density(files["density_png"], density)

    files["claims_md"] = out / "claims.md"
    header = (
        "# Claims of the paper, measured\n\n"
        f"Seeds per figure scenario: {len(seeds)} ({seeds[0]}..{seeds[-1]}); density sweep: "
        f"{len(sweep)} per cell; quick = {quick}. Criteria fixed in `radar_avoid_gym.figures.CRITERIA`.\n\n"
    )
    files["claims_md"].write_text(header + _claims_markdown(claims))
    files["claims_csv"] = out / "claims.csv"
    _write_csv(files["claims_csv"], [{**asdict(c), "verdict": c.verdict} for c in claims])
    files["claims_json"] = out / "claims.json"
    files["claims_json"].write_text(json.dumps([{**asdict(c), "verdict": c.verdict} for c in claims], indent=1))
    files["episodes_csv"] = write_rows(all_rows, out / "episodes.csv")
    for dim in density:
        files[f"density_{dim}d_csv"] = out / f"density_{dim}d.csv"
        _write_csv(files[f"density_{dim}d_csv"], density[dim])
    files["density_md"] = out / "density.md"
    files["density_md"].write_text(_density_markdown(density))
    files["decision_csv"] = out / "decision_times.csv"
    _write_csv(files["decision_csv"], [{"law": k, "decision_ms_per_step": v} for k, v in decision_ms.items()])
    return FiguresReport(out, claims, files, density, decision_ms, all_rows)


if __name__ == "__main__":  # pragma: no cover
    import sys

    rep = main(sys.argv[1] if len(sys.argv) > 1 else "figures_out", quick="--quick" in sys.argv)
    print(rep.claims_markdown())
