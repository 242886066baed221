"""Running the sensor study: one cell at a time, each cached on disk so that a rerun resumes.

Every cell runs through :func:`radar_avoid_gym.evaluation.evaluate` on the package's vector env
(waves of at most :data:`BATCH` episodes), on the plan's seeds: the same fields for every sensor
and policy, so that two sensors are compared on the same forests. The law's generator is
reseeded from the episode seeds (the harness's rule), so the study is a function of its plan.

A finished cell is written to ``CACHE/<hash>.json`` (temporary name, then an atomic rename) with
its key: the policy, env id and arguments, the law's arguments, the seeds, the step limit, the
batch, the package version and, for an agent, the sha256 of its files. A later run reuses a cell
whose file holds the same key and a complete set of rows; anything else (another key, a torn or
foreign file) is computed again and overwritten.
"""

from __future__ import annotations

import hashlib
import json
import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Optional, Sequence

from radar_avoid_gym.atomic import atomic_write_json, check_writable
from radar_avoid_gym.stats import wilson

from .plan import Cell, Sensor, StudyPlan

__all__ = [
    "BATCH",
    "CellResult",
    "StudyResult",
    "AgentEntry",
    "cell_key",
    "cell_path",
    "run_cell",
    "run_study",
    "shipped_agents",
]

#: Most episodes flown at once on the vector env.
BATCH = 64
#: Format tag of a cached cell.
CELL_FORMAT = "radar-avoid-gym/sensor-cell/1"
#: The per-episode columns a cell keeps.
ROW_COLUMNS = ("seed", "success", "collision", "timeout", "steps", "min_clearance", "time_to_goal")


@dataclass(frozen=True)
class CellResult:
    """The outcome of one cell: counts of ``n`` episodes and the per-episode rows.

    Rates are fractions in [0, 1]; ``*_lo``/``*_hi`` the 95 % Wilson interval.
    """

    cell: Cell
    rows: tuple[dict, ...]
    wall_s: float
    reused: bool

    @property
    def n(self) -> int:
        return len(self.rows)

    def count(self, column: str) -> int:
        return int(sum(bool(r[column]) for r in self.rows))

    @property
    def success(self) -> float:
        return self.count("success") / self.n

    @property
    def collision(self) -> float:
        return self.count("collision") / self.n

    @property
    def timeout(self) -> float:
        return self.count("timeout") / self.n

    def interval(self, column: str = "success") -> tuple[float, float]:
        """The 95 % Wilson interval of the rate of ``column``."""
        return wilson(self.count(column), self.n)


@dataclass(frozen=True)
class AgentEntry:
    """A shipped agent, the sensor it was trained with and whether it can be flown here."""

    name: str
    dim: int
    sensor: Optional[Sensor]
    note: str = ""


@dataclass
class StudyResult:
    """All cells of a study run, with how many were computed and how many were read from the cache."""

    plan: StudyPlan
    cells: list[CellResult]
    agents: list[AgentEntry]
    computed: int
    reused: int

    def find(self, field: str, density: float, policy: str, sensor: Sensor) -> Optional[CellResult]:
        """The result of one cell, or None when it was not run."""
        for r in self.cells:
            c = r.cell
            if c.study_field.name == field and c.density == density and c.policy == policy and c.sensor == sensor:
                return r
        return None

    @property
    def wall_s(self) -> float:
        """Sum of the cells' compute times (s), cached ones at the time they were computed."""
        return float(sum(r.wall_s for r in self.cells))


# ---------------------------------------------------------------------------- agents
def shipped_agents() -> list[AgentEntry]:
    """The shipped agents with the sensor their JSON says they were trained with.

    The sensor is read from the training env's arguments (``radar_range``, ``radar_fov_deg``,
    ``radar_bins``; the env's defaults where absent) and checked against the recorded
    observation ``bins``. An agent that cannot be loaded here (no ``train`` extra) keeps a note.
    """
    try:
        from radar_avoid_gym.training.agents import agent_info, list_agents
    except ImportError as e:  # pragma: no cover - the training package ships with the core
        return [AgentEntry("(none)", 0, None, f"the agents cannot be listed: {e}")]
    from radar_avoid_gym.config import RadarConfig

    default = RadarConfig()
    out = []
    for name in list_agents():
        info = agent_info(name)
        kw = info.get("env_kwargs") or {}
        dim = int(info.get("dim", 0))
        try:
            sensor = Sensor(
                float(kw.get("radar_range", default.range)),
                float(kw.get("radar_fov_deg", default.fov_deg)),
                int(kw.get("radar_bins", default.bins)),
            )
        except ValueError as e:
            out.append(AgentEntry(name, dim, None, f"its training sensor is outside the study's bounds: {e}"))
            continue
        if int(info.get("bins", sensor.bins)) != sensor.bins:
            out.append(AgentEntry(name, dim, None, f"its record has {info.get('bins')} bins, its env {sensor.bins}"))
            continue
        out.append(AgentEntry(name, dim, sensor))
    return out


def agent_cells(plan: StudyPlan, agents: Sequence[AgentEntry]) -> list[Cell]:
    """One cell per agent and density of its dimension, at the agent's own training sensor."""
    cells = []
    for f, densities in plan.fields():
        for a in agents:
            if a.sensor is None or a.dim != f.dim:
                continue
            for d in densities:
                cells.append(Cell(f, d, f"agent:{a.name}", a.sensor))
    return cells


def _agent_fingerprint(name: str) -> str:
    from radar_avoid_gym.training.agents import agent_files

    h = hashlib.sha256()
    for p in agent_files(name):
        h.update(p.name.encode())
        h.update(Path(p).read_bytes())
    return h.hexdigest()[:16]


# ---------------------------------------------------------------------------- cache
def cell_key(cell: Cell, plan: StudyPlan) -> dict[str, Any]:
    """The identity of a cell's results: what a cached file must match to be reused."""
    from radar_avoid_gym import __version__

    seeds = plan.seeds()
    return {
        "format": CELL_FORMAT,
        "policy": cell.policy,
        "env_id": cell.study_field.env_id,
        "env_kwargs": cell.env_kwargs(),
        "law_params": cell.sensor.law_params() if cell.kind == "law" else {},
        "seeds": [seeds[0], len(seeds)],
        "max_steps": plan.max_steps,
        "batch": min(len(seeds), BATCH),
        "version": __version__,
        "policy_files": _agent_fingerprint(cell.name) if cell.kind == "agent" else None,
    }


def _key_text(key: dict) -> str:
    return json.dumps(key, sort_keys=True, separators=(",", ":"))


def cell_path(cache: Path, key: dict) -> Path:
    """The cache file of a cell: ``CACHE/<sha256 of its key>.json``."""
    return Path(cache) / f"{hashlib.sha256(_key_text(key).encode()).hexdigest()[:24]}.json"


def _load_cell(path: Path, key: dict, episodes: int) -> Optional[tuple[tuple[dict, ...], float]]:
    """The cached rows and wall time of a cell, or None when the file is missing, foreign or torn."""
    if not path.is_file():
        return None
    try:
        data = json.loads(path.read_text())
        if not isinstance(data, dict) or _key_text(data.get("key")) != _key_text(key):
            return None
        rows = data["rows"]
        if not isinstance(rows, list) or len(rows) != episodes:
            return None
        clean = []
        for r in rows:
            if not isinstance(r, dict) or set(r) != set(ROW_COLUMNS):
                return None
            if not all(isinstance(r[c], bool) for c in ("success", "collision", "timeout")):
                return None
            clean.append(r)
        wall = float(data.get("wall_s", 0.0))
    except (OSError, ValueError, KeyError, TypeError):
        return None
    return tuple(clean), wall if math.isfinite(wall) else 0.0


def _episode_row(r: Any) -> dict:
    ttg = float(r.time_to_goal)
    return {
        "seed": r.seed,
        "success": bool(r.success),
        "collision": bool(r.collision),
        "timeout": bool(r.timeout),
        "steps": int(r.steps),
        "min_clearance": float(r.min_clearance),
        "time_to_goal": ttg if math.isfinite(ttg) else None,
    }


def run_cell(cell: Cell, plan: StudyPlan) -> tuple[tuple[dict, ...], float]:
    """Fly one cell: its rows (one per seed, in seed order) and its wall time (s)."""
    from radar_avoid_gym.evaluation import evaluate

    seeds = plan.seeds()
    if cell.kind == "law":
        policy: Any = cell.name
        law_params = cell.sensor.law_params() or None
    elif cell.kind == "agent":
        from radar_avoid_gym.training.agents import load_agent

        policy, law_params = load_agent(cell.name), None
    else:
        raise ValueError(f"cell policy must be 'law:<name>' or 'agent:<name>', got {cell.policy!r:.80}")
    t0 = time.perf_counter()
    rows = evaluate(
        policy,
        cell.study_field.env_id,
        cell.env_kwargs(),
        seeds=seeds,
        law_params=law_params,
        num_envs=min(len(seeds), BATCH),
        max_episode_steps=plan.max_steps,
        label=cell.sensor.key,
    )
    return tuple(_episode_row(r) for r in rows), time.perf_counter() - t0


def run_study(
    plan: StudyPlan,
    cache: Optional[Path] = None,
    *,
    log: Optional[Callable[[str], None]] = None,
    runner: Callable[[Cell, StudyPlan], tuple[tuple[dict, ...], float]] = run_cell,
) -> StudyResult:
    """Run (or resume) every cell of ``plan``; finished cells are read from ``cache`` when given.

    :param plan: the study.
    :param cache: folder of the finished cells (created; None: nothing is cached).
    :param log: called with one progress line per computed cell (None: quiet).
    :param runner: flies one cell (the default :func:`run_cell`).
    """
    if cache is not None:
        cache = check_writable(Path(cache), "sensor study cache")
    agents = shipped_agents()
    known = [a.name for a in agents]
    unknown = [a for a in plan.agents if a not in known]
    if unknown:
        raise ValueError(f"agents must name shipped agents ({', '.join(known) or 'none'}), got {unknown!r:.80}")
    flown = [a for a in agents if a.name in plan.agents and a.sensor is not None]
    if flown:
        try:
            import torch  # (the agents need the train extra)

            torch.set_num_threads(1)
        except ImportError:
            flown = []
            agents = [
                AgentEntry(a.name, a.dim, None, "not flown: the train extra (torch) is not installed")
                if a.name in plan.agents
                else a
                for a in agents
            ]
    cells = plan.law_cells() + agent_cells(plan, flown)
    results: list[CellResult] = []
    computed = reused = 0
    t_start = time.perf_counter()
    for i, cell in enumerate(cells):
        key = cell_key(cell, plan)
        path = cell_path(cache, key) if cache is not None else None
        got = _load_cell(path, key, plan.episodes) if path is not None else None
        if got is not None:
            rows, wall = got
            results.append(CellResult(cell, rows, wall, True))
            reused += 1
            continue
        rows, wall = runner(cell, plan)
        if path is not None:
            atomic_write_json(path, {"key": key, "rows": list(rows), "wall_s": wall}, indent=None)
        results.append(CellResult(cell, tuple(rows), wall, False))
        computed += 1
        if log is not None:
            spent = time.perf_counter() - t_start
            left = spent / computed * (len(cells) - i - 1)
            s = results[-1]
            log(
                f"[{i + 1}/{len(cells)}] {cell.study_field.name} {cell.density:g} {cell.policy} {cell.sensor.key}: "
                f"success {s.success:.0%}, collision {s.collision:.0%} ({wall:.1f} s; about {left / 60:.0f} min left)"
            )
    return StudyResult(plan, results, agents, computed, reused)


def _stderr(line: str) -> None:
    print(line, file=sys.stderr, flush=True)
