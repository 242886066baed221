"""The paper's claims checked over several seeds: criteria, intervals, verdicts and reasons.

:func:`evaluate_claims` turns the episodes of the figure scenarios (and the 3D density sweep and
the decision times) into :class:`Claim` rows: the metric over every seed, a 95 % interval (Wilson
for rates, :func:`bootstrap_median` for medians), the criterion of :data:`CRITERIA` (fixed before
any run), holds / does not hold and, where it does not hold, the reason with its number
(:func:`failure_modes`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from radar_avoid_gym.evaluation import EpisodeResult, Trajectory
from radar_avoid_gym.stats import wilson

__all__ = ["CRITERIA", "NEAR_WALL", "Claim", "bootstrap_median", "evaluate_claims", "failure_modes"]

#: "Near the wall" for the oscillation claim: clearance below this (m).
NEAR_WALL = 3.0

#: The thresholds behind every holds / does not hold, fixed before running anything.
CRITERIA: Mapping[str, float] = {
    "straight_ratio": 1.05,  # median path length / straight line over successful seeds at most this
    "works_success": 0.9,  # a law "avoids the obstacles" when at least this share of seeds reach the goal
    "longer_ratio": 1.0,  # median paired path ratio turn / random above this: "longer"
    "dense_success": 0.5,  # success below this at the densest 3D field: "breaks down"
    "milliseconds": 1.0,  # mean decision time per step below this (ms): "computable in milliseconds"
}


def bootstrap_median(values: Sequence[float], n_boot: int = 2000, seed: int = 0) -> tuple[float, float]:
    """95 % percentile-bootstrap interval of the median (fixed generator, so reruns agree)."""
    v = np.asarray([x for x in values if np.isfinite(x)], dtype=float)
    if len(v) == 0:
        return float("nan"), float("nan")
    rng = np.random.default_rng(seed)
    med = np.median(v[rng.integers(0, len(v), (n_boot, len(v)))], axis=1)
    return float(np.quantile(med, 0.025)), float(np.quantile(med, 0.975))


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
    return {
        "Box": "building",
        "Segment": "wall",
        "Sphere": "sphere",
        "Cylinder": "tree or pole",
        "Capsule": "wire",
        "Circle": "tree",
        "Polygon": "block",
    }.get(name, name)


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
        parts.append(
            f"{len(g)} end at rest {np.median([c for _, c, _ in g]):.2f} m from a "
            f"{max(set(k for *_, k in g), key=[k for *_, k in g].count)} (command cancelled: the rest point)"
        )
    if groups["creep"]:
        g = groups["creep"]
        parts.append(
            f"{len(g)} creep along a {max(set(k for *_, k in g), key=[k for *_, k in g].count)} at "
            f"{np.median([s for s, _, _ in g]):.2f} m/s, {np.median([c for _, c, _ in g]):.2f} m from it, "
            "when the time runs out"
        )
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
    claims.append(
        Claim(
            "fig5_straight",
            "5",
            "random augmentation: the path looks straight at this scale",
            "path length / straight line, median over the successful seeds",
            f"{med5:.3f} over {len(ok5)} successes (max {max(ok5) if ok5 else float('nan'):.3f})",
            f"[{lo:.3f}, {hi:.3f}]",
            f"<= {c['straight_ratio']:.2f}",
            holds,
            n5,
            "" if holds else f"the median path ratio is {med5:.3f}",
        )
    )
    miss = [r.min_clearance for r in r5 if r.success]
    med_miss = float(np.median(miss)) if miss else float("nan")
    lo, hi = bootstrap_median(miss)
    holds = bool(miss) and 0.0 < med_miss < r_avoid
    claims.append(
        Claim(
            "fig5_miss",
            "5",
            "minimum miss distance about 0.4 m, below r_avoid = 1 m",
            "closest approach (m) to any tree point over the episode, median over the successful seeds",
            f"{med_miss:.2f} (min {min(miss) if miss else float('nan'):.2f}, max {max(miss) if miss else float('nan'):.2f})",
            f"[{lo:.2f}, {hi:.2f}]",
            f"0 < median < r_avoid = {r_avoid:g}",
            holds,
            n5,
            "" if holds else f"median closest approach {med_miss:.2f} m",
        )
    )
    s5 = _rate(r5, "success")
    holds = s5 >= c["works_success"]
    claims.append(
        Claim(
            "fig5_reaches",
            "5",
            "the random augmentation crosses the forest of points",
            "success rate (goal reached, no collision)",
            f"{s5:.2f}; collisions {_rate(r5, 'collision'):.2f}",
            _rate_ci(r5, "success"),
            f"success >= {c['works_success']:.1f}",
            holds,
            n5,
            "" if holds else f"{_rate(r5, 'collision'):.2f} of the seeds collide",
        )
    )

    pairs = [a.path_length / b.path_length for a, b in zip(r6, r5) if a.success and b.success and a.seed == b.seed]
    med_pair = float(np.median(pairs)) if pairs else float("nan")
    lo, hi = bootstrap_median(pairs)
    longer = sum(p > 1.0 for p in pairs)
    holds = bool(pairs) and med_pair > c["longer_ratio"]
    claims.append(
        Claim(
            "fig6_longer",
            "6",
            "systematic right turn: the path is longer than with the random augmentation",
            "path length turn / random on the same field, median over the seeds where both succeed",
            f"{med_pair:.4f} over {len(pairs)} pairs ({longer} longer)",
            f"[{lo:.4f}, {hi:.4f}]",
            f"> {c['longer_ratio']:.2f}",
            holds,
            len(r6),
            "" if holds else f"the turn's path is not longer: median ratio {med_pair:.4f}",
        )
    )
    s6 = _rate(r6, "success")
    holds = s6 >= c["works_success"]
    claims.append(
        Claim(
            "fig6_reaches",
            "6",
            "the systematic right turn crosses the forest of points",
            "success rate",
            f"{s6:.2f}; collisions {_rate(r6, 'collision'):.2f}",
            _rate_ci(r6, "success"),
            f"success >= {c['works_success']:.1f}",
            holds,
            len(r6),
            "" if holds else f"{_rate(r6, 'collision'):.2f} collide, {_rate(r6, 'timeout'):.2f} time out",
        )
    )

    s7 = _rate(r7, "success")
    holds = s7 >= c["works_success"]
    claims.append(
        Claim(
            "fig7_wall",
            "7",
            "the systematic right turn avoids a long wall (40 m, shifted +-5 m per seed)",
            "success rate",
            f"{s7:.2f}; collisions {_rate(r7, 'collision'):.2f}; time-outs {_rate(r7, 'timeout'):.2f}",
            _rate_ci(r7, "success"),
            f"success >= {c['works_success']:.1f}",
            holds,
            len(r7),
            "" if holds else failure_modes(r7, t7) + " (see the wall map)",
        )
    )
    near_t, near_r = _near_time(t7, NEAR_WALL), _near_time(t7r, NEAR_WALL)
    mt, mr = float(np.median(near_t)), float(np.median(near_r))
    sr = _rate(r7r, "success")
    holds = mr > mt or sr < s7
    claims.append(
        Claim(
            "fig7_random_oscillates",
            "7",
            "the random augmentation can keep the vehicle near the wall; the turn avoids that",
            f"median time (s) with clearance < {NEAR_WALL:g} m, random vs turn; success random vs turn",
            f"{mr:.1f} vs {mt:.1f} s; {sr:.2f} vs {s7:.2f} (random collides in {_rate(r7r, 'collision'):.2f})",
            _rate_ci(r7r, "success") + " (random)",
            "random near the wall longer, or less successful, than the turn",
            holds,
            len(r7r),
            ""
            if holds
            else f"the random law does no worse: success {sr:.2f} vs {s7:.2f}, {mr:.1f} vs {mt:.1f} s near the wall",
        )
    )

    s8 = _rate(r8, "success")
    holds = s8 >= c["works_success"]
    claims.append(
        Claim(
            "fig8_avoided",
            "8-11",
            "perpendicular augmentation (eq. 13, gamma = 40 deg) avoids a sparse 3D field",
            "success rate",
            f"{s8:.2f}; collisions {_rate(r8, 'collision'):.2f}; time-outs {_rate(r8, 'timeout'):.2f}",
            _rate_ci(r8, "success"),
            f"success >= {c['works_success']:.1f}",
            holds,
            len(r8),
            "" if holds else failure_modes(r8, t8),
        )
    )
    d3 = sorted((d for d in density3 if d["law"] == "perpendicular"), key=lambda d: d["x"])
    if d3:
        lo_d, hi_d = d3[0], d3[-1]
        k = int(round(hi_d["success_rate"] * hi_d["episodes"]))
        a, b = wilson(k, int(hi_d["episodes"]))
        holds = hi_d["success_rate"] < c["dense_success"] and hi_d["success_rate"] < lo_d["success_rate"]
        claims.append(
            Claim(
                "fig8_dense",
                "8",
                "the perpendicular law breaks down when the obstacles are dense",
                "success rate against the mixed-field density scale",
                ", ".join(f"{d['x']:g}: {d['success_rate']:.2f}" for d in d3),
                f"[{a:.2f}, {b:.2f}] at {hi_d['x']:g}",
                f"success at density {hi_d['x']:g} < {c['dense_success']:.1f} and below density {lo_d['x']:g}",
                holds,
                int(hi_d["episodes"]),
                "" if holds else f"success {hi_d['success_rate']:.2f} at the densest field",
            )
        )
    if decision_ms:
        worst = max(decision_ms, key=decision_ms.get)
        holds = decision_ms[worst] < c["milliseconds"]
        claims.append(
            Claim(
                "conclusion_ms",
                "VI",
                "the laws are computable in milliseconds",
                "mean decision time per step and vehicle (ms), batched runs on this machine (a benchmark printout)",
                ", ".join(f"{k}: {v:.4f}" for k, v in decision_ms.items()),
                "-",
                f"every law < {c['milliseconds']:g} ms",
                holds,
                0,
                "" if holds else f"{worst} takes {decision_ms[worst]:.3f} ms",
            )
        )
    return claims


def _claims_markdown(claims: Sequence[Claim]) -> str:
    lines = [
        "| fig | claim | metric | measured | 95 % interval | criterion | seeds | verdict | reason |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for c in claims:
        lines.append(
            f"| {c.figure} | {c.claim} | {c.metric} | {c.measured} | {c.interval} | {c.criterion} | "
            f"{c.seeds or '-'} | **{c.verdict}** | {c.reason} |"
        )
    return "\n".join(lines) + "\n"
