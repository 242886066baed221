"""The bench's fields (suites), the summary of a cell's episodes, and the held-out evaluation on those fields.

Used by the bench (:mod:`.bench`), the ablation, the sweeps' final evaluation and the evaluation
stored with a shipped agent (:mod:`.agents`); it imports none of them.

Suites (:func:`suite`): ``default`` (the bench's targets are judged on it alone: 2D forests from
0.01 trees/m^2 to :data:`DENSE_DENSITY`, a wall, urban; 3D village and mixed fields at three
densities; and in 2D and 3D the fields of :func:`moving_cases`: crossing flows at two speeds, a
forest with random walkers, a four-vehicle swap and eight vehicles crossing a forest; 16 episodes
per field, 32 on :data:`DENSE_FOREST`), ``full`` (more densities and fields, 64 episodes) and
``tiny`` (tests). Episode seeds: :mod:`.seeds`. A field of several vehicles (``Case.vehicles > 1``)
is flown by one policy in every vehicle, one row per vehicle and episode; the held-out evaluation
(:func:`heldout_eval`) covers the single-vehicle fields.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Optional, Sequence

from radar_avoid_gym.evaluation import evaluate, rows_to_dicts, summarize
from radar_avoid_gym.stats import wilson

from .seeds import BENCH_SEED_BASE, HELDOUT_SEED_BASE

#: the suites of :func:`suite`
SUITES = ("tiny", "default", "full")
#: the dense forest's density (trees/m^2): the best reactive law succeeds <= 10% there (module doc)
DENSE_DENSITY = 0.08


@dataclass(frozen=True)
class Case:
    """One field of the suite."""

    label: str
    env_id: str
    kwargs: dict = field(default_factory=dict)
    family: str = ""  #: curve of the density plot ("" = not plotted)
    density: float = math.nan
    seeds: int = 16
    max_steps: Optional[int] = None  #: time limit override (None: the registered 2000 steps)
    vehicles: int = 1  #: vehicles in the field (> 1: :mod:`radar_avoid_gym.multi`, one row per vehicle)
    layout: str = "lanes"  #: their endpoint layout (:data:`radar_avoid_gym.multi.LAYOUTS`)

    @property
    def dim(self) -> int:
        return 2 if "2D" in self.env_id else 3

    @property
    def multi_kwargs(self) -> dict:
        """The :class:`~radar_avoid_gym.multi.parallel.RadarAvoidParallelEnv` arguments of a multi-vehicle field."""
        return {"dim": self.dim, "num_vehicles": self.vehicles, "layout": self.layout, **self.kwargs}


#: the speeds (m/s) of the two crossing flows of the default suite
CROSSING_SPEEDS = (0.5, 2.0)
#: random walkers in the forests with wanderers
WANDERERS = 16


def moving_cases(n: int) -> list[Case]:
    """The default suite's fields with moving obstacles and with several vehicles, in 2D and 3D, ``n`` episodes
    each: a crossing flow at each of :data:`CROSSING_SPEEDS`, a forest with :data:`WANDERERS` random walkers,
    a four-vehicle swap in an open field and eight vehicles crossing a forest side by side."""
    out = []
    for env_id, tag, forest in (
        ("RadarAvoid2D-v0", "", {"density": 0.02}),
        ("RadarAvoid3D-v0", "-3D", {"field": "forest", "density": 0.01}),
    ):
        for v in CROSSING_SPEEDS:
            out.append(Case(f"crossing-{v:g}{tag}", env_id, {"field": "crossing", "speed": [v, v]}, "", math.nan, n))
        out.append(Case(f"forest-wanderers{tag}", env_id, {**forest, "moving": WANDERERS}, "", math.nan, n))
        out.append(Case(f"swap-4{tag}", env_id, {"field": "empty"}, "", math.nan, n, vehicles=4, layout="swap"))
        out.append(Case(f"forest-8-vehicles{tag}", env_id, forest, "", math.nan, n, vehicles=8, layout="lanes"))
    return out


DENSE_FOREST = "forest-dense"


def suite(kind: str = "default", seeds: Optional[int] = None) -> list[Case]:
    """The benchmark fields: ``tiny`` (tests), ``default`` (<= 5 min on 2 cores), ``full``."""
    E2, E3 = "RadarAvoid2D-v0", "RadarAvoid3D-v0"
    if kind == "tiny":
        s = seeds or 2
        return [
            Case(
                "forest-tiny",
                E2,
                {"start": [0.0, 0.0], "goal": [15.0, 0.0], "density": 0.02},
                "forest-2D",
                0.02,
                s,
                200,
            ),
            Case(
                "empty-3D-tiny",
                E3,
                {"field": "empty", "start": [0.0, 0.0, 5.0], "goal": [10.0, 0.0, 5.0]},
                "",
                math.nan,
                s,
                200,
            ),
        ]
    n = seeds or (16 if kind == "default" else 64)
    nd = seeds or (32 if kind == "default" else 128)
    if kind == "default":
        forest = [0.01, 0.02, 0.04, 0.06, DENSE_DENSITY]
        mixed = [0.5, 1.0, 2.0]
    else:
        forest = [0.005, 0.01, 0.02, 0.03, 0.04, 0.05, 0.06, 0.07, DENSE_DENSITY, 0.1, 0.12]
        mixed = [0.25, 0.5, 1.0, 1.5, 2.0, 3.0]
    cases = []
    for d in forest:
        dense = d == DENSE_DENSITY
        cases.append(
            Case(DENSE_FOREST if dense else f"forest-{d:g}", E2, {"density": d}, "forest-2D", d, nd if dense else n)
        )
    cases += [
        Case("wall", E2, {"field": "wall"}, "", math.nan, n),
        Case("urban", E2, {"field": "urban"}, "", math.nan, n),
        Case("village-3D", E3, {"field": "village"}, "", math.nan, n),
    ]
    for d in mixed:
        cases.append(Case(f"mixed-3D-{d:g}", E3, {"field": "mixed", "density": d}, "mixed-3D", d, n))
    cases += moving_cases(n)
    if kind == "full":
        cases += [
            Case("wall-gaps", E2, {"field": "wall", "n_gaps": 2}, "", math.nan, n),
            Case("forest-3D", E3, {"field": "forest", "density": 0.01}, "", math.nan, n),
            Case("urban-3D", E3, {"field": "urban"}, "", math.nan, n),
        ]
    return cases


def case_seeds(case: Case) -> list[int]:
    """The bench seeds of a field: ``BENCH_SEED_BASE + i`` for its ``seeds`` episodes."""
    return [BENCH_SEED_BASE + i for i in range(case.seeds)]


def summarize_cell(rows: list[dict]) -> dict:
    """The harness's :func:`~radar_avoid_gym.evaluation.summarize` plus the Wilson interval, in the table's names."""
    rows = rows_to_dicts(rows)
    s = summarize(rows)
    n = int(s["episodes"])
    k = sum(bool(r["success"]) for r in rows)
    lo, hi = wilson(k, n)
    return {
        "episodes": n,
        "success": s["success_rate"],
        "success_lo": lo,
        "success_hi": hi,
        "collision": s["collision_rate"],
        "vehicle_collision": s["vehicle_collision_rate"],
        "timeout": s["timeout_rate"],
        "min_clearance_m": s["min_clearance_min"],
        "mean_min_clearance_m": s["min_clearance_mean"],
        "path_ratio": s["path_ratio_mean"],
        "time_to_goal_s": s["time_to_goal_mean"],
        "cost": s["sum_cost_mean"],
        "decision_ms": s["decision_ms_mean"],
    }


def heldout_eval(
    policy: Any,
    env_id: str,
    kind: str = "default",
    fields: Optional[Sequence[str]] = None,
    episodes: Optional[int] = None,
    batch: int = 64,
) -> list[dict]:
    """``policy`` on the fields of suite ``kind`` with ``env_id``, on the held-out seeds ``HELDOUT_SEED_BASE + i``.

    The seeds from :data:`.seeds.HELDOUT_SEED_BASE` are used neither in training, nor by the
    evaluations during training, nor by the bench.

    :param fields: field labels to keep (default: every field of the suite with ``env_id``).
    :param episodes: episodes per field (default: the suite's for that field).
    :param batch: the most envs of one harness call.
    :returns: one row per field: ``field``, ``kwargs``, ``seeds`` (``"first..last"``), ``successes`` and
        the :func:`summarize_cell` columns ``episodes``, ``success``, ``success_lo``, ``success_hi``,
        ``collision``, ``timeout`` (rates in [0, 1]).
    :raises ValueError: ``kind`` not a suite, or no field of it with ``env_id`` (and ``fields``).
    """
    if kind not in SUITES:
        raise ValueError(f"heldout suite must be one of {', '.join(SUITES)}, got {kind!r:.80}")
    cases = [c for c in suite(kind) if c.env_id == env_id and c.vehicles == 1 and (not fields or c.label in fields)]
    if not cases:
        raise ValueError(f"heldout: no field of the {kind} suite for {env_id} (fields {list(fields or [])})")
    out = []
    for c in cases:
        n = int(episodes or c.seeds)
        seeds = [HELDOUT_SEED_BASE + i for i in range(n)]
        rows = rows_to_dicts(
            evaluate(
                policy,
                env_id,
                c.kwargs,
                seeds=seeds,
                num_envs=min(n, batch),
                max_episode_steps=c.max_steps,
                label=c.label,
            )
        )
        s = summarize_cell(rows)
        out.append(
            {
                "field": c.label,
                "kwargs": c.kwargs,
                "seeds": f"{seeds[0]}..{seeds[-1]}",
                "successes": sum(bool(r["success"]) for r in rows),
                **{k: s[k] for k in ("episodes", "success", "success_lo", "success_hi", "collision", "timeout")},
            }
        )
    return out


def heldout_total(rows: Sequence[dict]) -> dict:
    """The pooled success of :func:`heldout_eval` rows: ``heldout_success`` with its Wilson interval
    (``heldout_lo``, ``heldout_hi``), ``heldout_episodes`` and ``heldout_fields`` (field -> success rate)."""
    k = sum(int(r["successes"]) for r in rows)
    n = sum(int(r["episodes"]) for r in rows)
    lo, hi = wilson(k, n)
    return {
        "heldout_success": k / n if n else math.nan,
        "heldout_lo": lo,
        "heldout_hi": hi,
        "heldout_episodes": n,
        "heldout_fields": {r["field"]: r["success"] for r in rows},
    }
