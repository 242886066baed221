"""The falsification search: CMA-ES minimising the least clearance over the ball-field family.

A *cell* is (law, dim, envelope, rep): ``envelope`` is ``"inside"`` (fields and configuration
inside the law's stated condition, :mod:`.envelope`; the family's inside map builds them, and
any field the predicate still rejects is not flown and scores the radar range) or
``"outside"`` (:data:`OUTSIDE` says what is dropped). A cell runs ``instances`` independent
CMA-ES searches (package ``cma``) of ``popsize`` fields for ``generations`` generations; each
generation is flown as one batch on the vector core (:func:`.rollout.fly`). The objective is
the episode's least clearance, -1 for a collision. Every draw comes from generators seeded by
the cell's seed (CMA-ES samples through its ``randn`` option from the cell's generator; the
episode seeds are drawn from it too), so a cell's result is a function of its spec.

:func:`run_cell` is the picklable job (a dict in, a dict out) that :func:`run` maps over the
cells, locally or as Ray tasks.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any, Optional

import numpy as np

from radar_avoid_gym.envs.setup import build_config

from .envelope import LAW_CONDITIONS, condition_for
from .family import FieldFamily
from .fields import BallField
from .rollout import fly

__all__ = ["Size", "SIZES", "LAW_CELLS", "INSIDE", "OUTSIDE", "cell_specs", "run_cell", "cell_name", "FORMAT"]

#: Version of a cell record's layout (a cached cell of another format is run again).
FORMAT = 1


@dataclass(frozen=True)
class Size:
    """Search size: CMA-ES instances per cell, population, generations; cells per law inside and outside."""

    instances: int
    popsize: int
    generations: int
    reps_inside: int
    reps_outside: int
    max_flight_time: float
    n_obstacles: int = 6
    #: generations of an outside cell (None: ``generations``)
    generations_outside: Optional[int] = None

    def generations_of(self, envelope: str) -> int:
        """Generations of a cell of ``envelope`` ("inside" or "outside")."""
        if envelope == "outside" and self.generations_outside is not None:
            return self.generations_outside
        return self.generations


SIZES: dict[str, Size] = {
    "quick": Size(instances=2, popsize=8, generations=2, reps_inside=1, reps_outside=1, max_flight_time=20.0),
    "standard": Size(
        instances=16,
        popsize=32,
        generations=50,
        reps_inside=1,
        reps_outside=1,
        max_flight_time=20.0,
        generations_outside=12,
    ),
    "full": Size(
        instances=16,
        popsize=32,
        generations=50,
        reps_inside=4,
        reps_outside=1,
        max_flight_time=20.0,
        generations_outside=12,
    ),
}

#: (law, dim) of every cell, in table order.
LAW_CELLS: tuple[tuple[str, int], ...] = (
    ("nominal", 2),
    ("basic", 2),
    ("random", 2),
    ("random_cycle", 2),
    ("safe", 2),
    ("turn", 2),
    ("turn_follow", 2),
    ("nominal", 3),
    ("basic", 3),
    ("random", 3),
    ("random_cycle", 3),
    ("climb", 3),
    ("turn", 3),
    ("perpendicular", 3),
    ("combined", 3),
)

#: Env configuration per condition, inside (the sensor and envelope the search flies; the
#: defaults where none is named) and outside.
INSIDE: dict[str, dict[str, Any]] = {}
#: Outside: ``(env kwargs, whether the field condition is dropped, what is violated)``.
OUTSIDE: dict[str, tuple[dict[str, Any], bool, str]] = {
    "clear-route": ({}, True, "obstacles anywhere"),
    "kick-free": ({}, True, "obstacles anywhere (the law kicks)"),
    "never-critical": ({}, True, "obstacles anywhere (critical phases)"),
    "silent": ({}, True, "obstacles anywhere (the augmentation acts)"),
}
#: How many colliding fields a cell keeps (the lowest scores; ties: the first found).
KEEP_COUNTEREXAMPLES = 3


def cell_name(spec: dict) -> str:
    """The cell's file stem, e.g. ``basic-2d-inside-0``."""
    return f"{spec['law']}-{spec['dim']}d-{spec['envelope']}-{spec['rep']}"


def cell_specs(size: Size, seed: int, laws: Optional[list[str]] = None) -> list[dict]:
    """Every cell of a search of ``size`` under ``seed`` (only ``laws``, when given), as JSON-ready dicts."""
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < 2**32:
        raise ValueError(f"seed must be an integer in [0, 2**32), got {seed!r}")
    cells = [lc for lc in LAW_CELLS if laws is None or lc[0] in laws]
    if laws is not None:
        unknown = sorted(set(laws) - {law for law, _ in LAW_CELLS})
        if unknown:
            raise ValueError(f"laws must be among {', '.join(sorted({law for law, _ in LAW_CELLS}))}, got {unknown}")
    out = []
    for rep in range(max(size.reps_inside, size.reps_outside)):  # rep by rep, so a partial run covers every law
        for index, (law, dim) in enumerate(LAW_CELLS):
            if (law, dim) not in cells:
                continue
            cond = LAW_CONDITIONS[law]
            for envelope, reps in (("inside", size.reps_inside), ("outside", size.reps_outside)):
                if rep >= reps:
                    continue
                kwargs = dict(INSIDE.get(cond, {})) if envelope == "inside" else dict(OUTSIDE[cond][0])
                cell_seed = int(
                    np.random.SeedSequence([seed, index, 0 if envelope == "inside" else 1, rep]).generate_state(1)[0]
                )
                cell_size = {
                    "instances": size.instances,
                    "popsize": size.popsize,
                    "generations": size.generations_of(envelope),
                    "max_flight_time": size.max_flight_time,
                    "n_obstacles": size.n_obstacles,
                }
                out.append(
                    {
                        "format": FORMAT,
                        "law": law,
                        "dim": dim,
                        "envelope": envelope,
                        "rep": rep,
                        "condition": cond,
                        "seed": cell_seed,
                        "search_seed": seed,
                        "env_kwargs": kwargs,
                        "size": cell_size,
                    }
                )
    return out


def _randn(rng: np.random.Generator):
    def randn(*shape: int) -> np.ndarray:
        return rng.standard_normal(shape)

    return randn


def run_cell(spec: dict) -> dict:
    """Run one cell (a dict from :func:`cell_specs`) and return its record (JSON-ready)."""
    import cma

    size = spec["size"]
    law, dim, envelope = spec["law"], int(spec["dim"]), spec["envelope"]
    kwargs = dict(spec["env_kwargs"])
    config = build_config(dim, **kwargs)
    cond = condition_for(law)
    family = FieldFamily(dim, int(size["n_obstacles"]))
    inside = envelope == "inside"
    if inside and not cond.config_holds(config, law):
        raise ValueError(f"the inside configuration {kwargs} of {law!r} fails {cond.check(config, None, law).failed}")
    corridor = cond.corridor(config, law) if inside else None
    rng = np.random.default_rng(spec["seed"])
    randn = _randn(rng)
    opts = {
        "popsize": int(size["popsize"]),
        "seed": math.nan,
        "randn": randn,
        "verbose": -9,
        "tolfun": 0.0,
        "tolx": 0.0,
        "tolfunhist": 0.0,
        "tolstagnation": 10**9,
        "tolflatfitness": 10**9,
        "tolconditioncov": math.inf,
    }

    def new_es():
        return cma.CMAEvolutionStrategy(rng.uniform(0.0, 2.0, family.n_params), 0.5, dict(opts))

    searches = [new_es() for _ in range(int(size["instances"]))]
    flown = rejected = collisions = restarts = 0
    worst = math.inf
    kept: list[tuple[float, int, dict]] = []
    t0 = time.perf_counter()
    fly_s = 0.0
    for gen in range(int(size["generations"])):
        for k, es in enumerate(searches):
            if es.stop():
                searches[k] = new_es()
                restarts += 1
        asks = [np.asarray(es.ask()) for es in searches]
        thetas = np.concatenate(asks)
        batch = family.decode_batch(thetas, corridor, config.radar.half_angle)
        ok = cond.inside_batch(config, batch, law) if inside else np.ones(len(thetas), dtype=bool)
        seeds = rng.integers(0, 2**63 - 1, len(thetas)).tolist()
        scores = np.full(len(thetas), config.radar.range)
        idx = np.flatnonzero(ok)
        rejected += int(len(thetas) - len(idx))
        if len(idx):
            fields = batch.fields()
            t1 = time.perf_counter()
            out = fly(law, [fields[i] for i in idx], [seeds[i] for i in idx], kwargs, float(size["max_flight_time"]))
            fly_s += time.perf_counter() - t1
            scores[idx] = out.score
            flown += len(idx)
            collisions += int(out.collision.sum())
            clear = out.min_clearance[~out.collision]
            if len(clear):
                worst = min(worst, float(clear.min()))
            for j in np.flatnonzero(out.collision):
                i = int(idx[j])
                kept.append(
                    (
                        float(scores[i]),
                        len(kept),
                        {
                            "params": thetas[i].tolist(),
                            "episode_seed": int(seeds[i]),
                            "field": fields[i].to_dict(),
                            "steps": int(out.steps[j]),
                            "generation": gen,
                        },
                    )
                )
                kept.sort(key=lambda t: (t[0], t[1]))
                del kept[KEEP_COUNTEREXAMPLES:]
        start = 0
        for es, a in zip(searches, asks):
            es.tell(list(a), scores[start : start + len(a)].tolist())
            start += len(a)
    wall = time.perf_counter() - t0
    return {
        "format": FORMAT,
        "spec": spec,
        "episodes": flown,
        "rejected": rejected,
        "collisions": collisions,
        "worst_clearance": worst if math.isfinite(worst) else None,
        "restarts": restarts,
        "wall_s": wall,
        "fly_s": fly_s,
        "episodes_per_s": flown / wall if wall > 0 else None,
        "counterexamples": [c for _, _, c in kept],
    }


def counterexample_record(cell: dict, index: int = 0) -> dict:
    """A replayable counterexample (field parameters, the field, episode seed, law, env configuration)
    from a cell record's ``counterexamples[index]``."""
    spec = cell["spec"]
    c = cell["counterexamples"][index]
    config = build_config(int(spec["dim"]), **spec["env_kwargs"])
    verdict = condition_for(spec["law"]).check(config, BallField.from_dict(c["field"]), spec["law"])
    return {
        "law": spec["law"],
        "dim": int(spec["dim"]),
        "envelope": spec["envelope"],
        "condition": spec["condition"],
        "env_kwargs": spec["env_kwargs"],
        "max_flight_time": spec["size"]["max_flight_time"],
        "family": {"dim": int(spec["dim"]), "n_obstacles": spec["size"]["n_obstacles"]},
        "params": c["params"],
        "episode_seed": c["episode_seed"],
        "field": c["field"],
        "steps": c["steps"],
        "search_seed": spec["search_seed"],
        "cell": cell_name(spec),
        "outside_because": list(verdict.failed),
    }
