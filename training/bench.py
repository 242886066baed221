"""``radar-avoid bench``: every reactive law, every shipped agent and the shielded policies, side by side.

Policies (names in the table):

* ``law:<name>`` -- every law of :mod:`radar_avoid_gym.baselines` for the env's dimension (``laws_for(dim)``);
* ``agent:<name>`` -- every shipped agent (:func:`~.agents.list_agents`) of that dimension
  (a shipped agent trained with the shield in the loop is a shielded policy: ``shield`` in its json);
* ``shielded:<name>`` -- a shipped unshielded agent whose command passes through eqs. 6-8 at run time;
* ``run:<label>`` -- a training output folder given with ``--run LABEL=DIR`` (and ``shielded-run:``);
* ``memshield:<name>`` -- every shipped agent through the memory shield
  (:class:`~.shield.MemoryShield`: eqs. 6-8 plus a margin from returns seen before; ``memshield-run:``);
* ``law:<name>@dt=0.01`` -- each law again at the control period ``dt`` = 0.01 s (:data:`LAW_DT`; same
  flight-time limit, so 5x the steps): at 0.05 s the sampled laws suffer the period-2 cycle of
  ``docs/paper.md``, so a learned agent's win must also hold against them at 0.01 s. The table adds
  ``law:<name>@best``, the better of its settings on that field (column ``setting``), and marks the best
  policy of each field (column ``best``, a star in ``bench.md``: highest success, then fewest collisions).

Every (policy, field) cell is one call of the evaluation harness
:func:`radar_avoid_gym.evaluation.evaluate` with ``num_envs`` = the cell's episodes (one batched
wave on the native vector env); on a field of several vehicles, of
:func:`radar_avoid_gym.multi.evaluate.evaluate_vehicles` (the law in every vehicle, one row per vehicle
and episode, contacts between vehicles in the column ``vehicle_collision``; a shipped agent flies there
too, one batched call for the field's vehicles, each seeing its own single-vehicle observation). The
cells are spread over ``--workers`` processes.

Fields: the default suite (2D forest from sparse to :data:`DENSE_DENSITY`, wall, urban; 3D village
and mixed at three densities; in 2D and 3D the moving and multi-vehicle fields of
:func:`.suites.moving_cases`; 16 episodes per cell, 32 on the dense forest, the registered 2000-step
limit); ``--full`` adds densities, fields and episodes (64 per cell); ``--tiny`` is for tests.
Seeds start at :data:`BENCH_SEED_BASE`; training uses seeds ``< 1000`` and evaluation during
training seeds from ``EVAL_SEED_OFFSET`` = 1,000,000 (see :mod:`.train`), so no agent trained
or was selected on them.

The dense forest: :data:`DENSE_DENSITY` = 0.08 trees/m^2 is where the reactive laws break down.
Measured with the harness (16 episodes, seeds 3,000,000+, 2000 steps): the best law (``safe``)
succeeds 94% at 0.04, 44% at 0.06 (``turn`` 38%), 6% at 0.08 and 0% at 0.12; the laws fail by
timing out (stuck in front of the trees), not by collision (``random`` aside). 0.04 was the
previous "dense" level and is not dense for ``safe``.

Writes to ``--out``: ``bench.md`` (the table), ``bench.csv`` (one row per policy and field),
``episodes.csv`` (one row per episode, the harness's columns), ``bench.json`` (with ``cells_done``
and ``cells_total``) -- replaced as one set after every finished cell (they are links into
``.results/current/``, switched by one atomic rename, :func:`radar_avoid_gym.atomic.atomic_write_set`),
``cells/`` (each finished cell, written at once; a rerun into the folder continues from them),
``success_vs_density.png`` (matplotlib) and ``.svg``: success against density per policy, for the
2D forest and the 3D mixed field. ``--out`` itself may be a symbolic link (it is followed); a
linked folder inside it (``cells``, ``.results``) is refused with an error, so nothing is ever
written outside ``--out`` (:func:`radar_avoid_gym.atomic.real_dir`). A finished cell in ``cells/``
that is unreadable or malformed (not the bench's JSON, wrong fields, out-of-range values, another
key) is a broken cache entry: a warning line names it and the cell runs again.

Workers: ``--workers`` is 1 to the number of CPUs this process may use (:func:`max_workers`):
each worker runs one single-threaded cell at a time and holds a few hundred MB, so more
processes than CPUs only cost memory. The pool's processes exit when the bench dies, even by
SIGKILL (:func:`radar_avoid_gym.workers.exit_with_parent`).
"""

from __future__ import annotations

import argparse
import csv
import functools
import json
import math
import os
import sys
import time
from concurrent.futures import Executor, Future, ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Optional, Sequence

from radar_avoid_gym.argtypes import OneLineParser, int_in, one_line
from radar_avoid_gym.atomic import (
    SET_STORE,
    atomic_save,
    atomic_write_json,
    atomic_write_set,
    atomic_write_text,
    check_writable,
    json_text,
    real_dir,
    remove_stale_temps,
)
from radar_avoid_gym.baselines import laws_for
from radar_avoid_gym.evaluation import EpisodeResult, evaluate, rows_to_dicts
from radar_avoid_gym.jsonio import (
    RecordError,
    expect_bool,
    expect_dict,
    expect_float,
    expect_int,
    expect_keys,
    expect_list,
    expect_str,
    read_json,
)
from radar_avoid_gym.stats import fmt_cell, wilson  # noqa: F401  (wilson: the bench's interval, re-exported)
from radar_avoid_gym.workers import exit_with_parent, max_workers

from .agents import agent_files, agent_info, list_agents, load_agent, load_run
from .envs import env_info
from .generalisation import (
    allround,
    best_laws,
    family,
    held_out,
    markdown_sections,
    meets,
    rank,
    trained_families,
)
from .seeds import BENCH_SEED_BASE
from .settings import RESUME_HELP
from .shield import ShieldedPolicy
from .suites import DENSE_DENSITY, DENSE_FOREST, SUITES, Case, case_seeds, suite, summarize_cell  # noqa: F401

#: the extra control periods (s) at which every law is benched (beside the env's default 0.05 s)
LAW_DT = (0.01,)
DEFAULT_DT = 0.05
#: the most episodes per field (``--seeds``): 10,000 give a Wilson half-width below 1 point
MAX_SEEDS = 10_000


def check_workers(workers: Any) -> int:
    """``workers`` if it is an integer in ``1..max_workers()``; else ValueError naming ``--workers`` and the range."""
    hi = max_workers()
    if isinstance(workers, bool) or not isinstance(workers, int) or not 1 <= workers <= hi:
        raise ValueError(
            f"--workers must be an integer in 1..{hi} (the CPUs this process may use), got {workers!r:.80}"
        )
    return workers


def _workers_arg(text: str) -> int:
    """argparse type of ``--workers`` (:func:`check_workers`)."""
    try:
        return check_workers(int(text))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected an integer in 1..{max_workers()} (the CPUs this process may use), got {text!r:.80}"
        ) from None


# ----------------------------------------------------------------------------------- policies
def policy_names(dim: int, runs: dict[str, str], include_laws: bool = True, include_agents: bool = True) -> list[str]:
    names: list[str] = []
    if include_laws:
        for n in laws_for(dim):
            names += [f"law:{n}"] + [f"law:{n}@dt={dt:g}" for dt in LAW_DT]
    if include_agents:
        for a in list_agents():
            info = agent_info(a)
            if int(info.get("dim", 0)) != dim:
                continue
            names.append(f"agent:{a}")
            if not info.get("shield"):
                names.append(f"shielded:{a}")
            names.append(f"memshield:{a}")
    for label, d in runs.items():
        what = f"--run {label}: {Path(d) / 'train_meta.json'}"
        meta = read_json(Path(d) / "train_meta.json", what, expect=dict)  # bounded; RecordError names the file
        if ("2D" in expect_str(meta.get("env_id"), what, "env_id", max_len=200)) == (dim == 2):
            names.append(f"run:{label}")
            if not meta.get("shield"):
                names.append(f"shielded-run:{label}")
            names.append(f"memshield-run:{label}")
    return names


def trained_policies(runs: dict[str, str], include_agents: bool = True) -> dict[str, frozenset[str]]:
    """Each trained policy (``agent:<name>``, ``run:<label>``) -> the field families it trained on
    (:func:`.generalisation.trained_families` of its json or ``train_meta.json``)."""
    out = {}
    if include_agents:
        for a in list_agents():
            out[f"agent:{a}"] = trained_families(agent_info(a))
    for label, d in runs.items():
        what = f"--run {label}: {Path(d) / 'train_meta.json'}"
        out[f"run:{label}"] = trained_families(read_json(Path(d) / "train_meta.json", what, expect=dict))
    return out


def case_families(cases: Sequence[Case]) -> dict[str, str]:
    """Field label -> its family (:func:`.generalisation.family`)."""
    return {c.label: family(c.kwargs, c.dim) for c in cases}


def policy_setting(name: str) -> tuple[str, dict]:
    """``"law:turn@dt=0.01"`` -> ``("law:turn", {"dt": 0.01})``: a policy name and its env overrides.

    :raises ValueError: a setting other than ``dt=<seconds>``.
    """
    base, sep, setting = name.partition("@")
    if not sep:
        return name, {}
    key, eq, val = setting.partition("=")
    if key != "dt" or not eq:
        raise ValueError(f"policy {name!r}: the only setting is '@dt=<seconds>', got {setting!r}")
    try:
        dt = float(val)
    except ValueError:
        raise ValueError(f"policy {name!r}: dt must be a number of seconds, got {val!r}") from None
    return base, {"dt": dt}


def cell_env(policy: str, case: Case) -> tuple[dict, Optional[int]]:
    """The env kwargs and step limit of a cell: the case's, with the policy's setting applied.

    A ``@dt=`` setting keeps the flight time: a step limit override scales by ``case dt / dt``.
    """
    _, over = policy_setting(policy)
    if not over:
        return case.kwargs, case.max_steps
    kwargs = {**case.kwargs, **over}
    steps = case.max_steps
    if steps is not None and "dt" in over:
        steps = max(1, int(round(steps * float(case.kwargs.get("dt", DEFAULT_DT)) / over["dt"])))
    return kwargs, steps


def build_policy(name: str, case: Case, runs: dict[str, str], trust_pickle: bool = False) -> Any:
    """The policy called ``name``: a law name (the harness builds it for the env), an agent, a shielded one."""
    kind, _, key = policy_setting(name)[0].partition(":")
    if kind == "law":
        return key
    if kind in ("agent", "shielded", "memshield"):
        base = load_agent(key)
    elif kind in ("run", "shielded-run", "memshield-run"):
        base = load_run(runs[key], trust_pickle=trust_pickle)
    else:
        raise ValueError(f"unknown policy {name!r}")
    if kind.startswith(("shielded", "memshield")):
        info = env_info(case.env_id, case.kwargs)
        return ShieldedPolicy(
            base, info["dim"], info["bins"], info["params"], name=name, memory=kind.startswith("memshield")
        )
    return base


@dataclass(frozen=True)
class CellJob:
    """One (policy, field) cell: everything :func:`run_cell` needs, picklable, results a function of it alone."""

    policy: str
    case: Case
    runs: tuple = ()  #: ((label, run folder), ...) for ``run:``/``shielded-run:`` policies
    batch: int = 64
    trust_pickle: bool = False  #: accept a run's old ``vecnormalize.pkl`` (unpickled, with a warning)

    @property
    def key(self) -> dict:
        """The identity of the cell's results (what a finished cell on disk must match to be reused)."""
        runs = dict(self.runs)
        kind, _, name = policy_setting(self.policy)[0].partition(":")
        kwargs, steps = cell_env(self.policy, self.case)
        multi = {"vehicles": self.case.vehicles, "layout": self.case.layout} if self.case.vehicles > 1 else {}
        return {
            "policy": self.policy,
            "field": self.case.label,
            "env_id": self.case.env_id,
            "kwargs": kwargs,
            **multi,
            "seeds": case_seeds(self.case),
            "max_steps": steps,
            "policy_files": _policy_fingerprint(kind, name, runs),
            "version": _version(),
        }


def _version() -> str:
    from radar_avoid_gym import __version__

    return __version__


def _policy_fingerprint(kind: str, name: str, runs: dict) -> Optional[str]:
    """sha256 of the files behind an agent or a run (a retrained model does not reuse old cells)."""
    import hashlib

    if kind in ("agent", "shielded", "memshield"):
        files = agent_files(name)
    elif kind in ("run", "shielded-run", "memshield-run"):
        d = Path(runs[name])
        rl = d / "rllib_checkpoint"  # an RLlib run's weights and their record (training/rllib_backend.py)
        files = [
            p
            for p in (
                d / "model.zip",
                d / "model.json",
                d / "vecnormalize.json",
                d / "vecnormalize.pkl",
                d / "train_meta.json",
                rl / "radar_avoid_module.pt",
                rl / "radar_avoid_module.json",
                rl / "learner_group/learner/rl_module/default_policy/module_state.pkl",
            )
            if p.is_file()
        ]
    else:
        return None
    h = hashlib.sha256()
    for p in files:
        h.update(p.name.encode())
        h.update(Path(p).read_bytes())
    return h.hexdigest()[:16]


def run_cell(job: CellJob) -> dict:
    """Run one cell (the job function of the executor): ``{"key", "rows", "wall_s"}``.

    A top-level function whose result depends only on ``job`` (seeded episodes), so that any
    :class:`concurrent.futures.Executor` -- local processes, a cluster -- gives the same rows.
    """
    try:
        import torch

        torch.set_num_threads(1)
    except Exception:  # noqa: BLE001
        pass
    case = job.case
    policy = build_policy(job.policy, case, dict(job.runs), job.trust_pickle)
    seeds = case_seeds(case)
    kwargs, steps = cell_env(job.policy, case)
    t0 = time.perf_counter()
    if case.vehicles > 1:
        from radar_avoid_gym.multi.evaluate import evaluate_vehicles

        rows = evaluate_vehicles(
            policy,
            seeds,
            {**case.multi_kwargs, **kwargs},
            env_id=case.env_id,
            label=case.label,
            max_episode_steps=steps,
        )
    else:
        rows = evaluate(
            policy,
            case.env_id,
            kwargs,
            seeds=seeds,
            num_envs=min(len(seeds), job.batch),
            max_episode_steps=steps,
            label=case.label,
        )
    rows = rows_to_dicts(rows)
    for r in rows:
        r.update({"policy": job.policy, "field": case.label})
    return {"key": job.key, "rows": rows, "wall_s": time.perf_counter() - t0}


class SerialExecutor(Executor):
    """An :class:`~concurrent.futures.Executor` that runs each job in the calling process at ``submit``."""

    def submit(self, fn, /, *args, **kwargs) -> Future:  # type: ignore[override]
        f: Future = Future()
        try:
            f.set_result(fn(*args, **kwargs))
        except BaseException as e:  # noqa: BLE001  (handed to the caller through the future)
            f.set_exception(e)
        return f


# ----------------------------------------------------------------------------------- run
#: result files of a bench folder (rewritten atomically as cells finish); finished cells live in ``cells/``
RESULT_FILES = ("bench.md", "bench.csv", "episodes.csv", "bench.json")
CELLS_DIR = "cells"


def plan(
    kind: str = "default",
    seeds: Optional[int] = None,
    runs: Optional[dict] = None,
    include_laws: bool = True,
    include_agents: bool = True,
    only: Optional[Sequence[str]] = None,
    fields: Optional[Sequence[str]] = None,
    batch: int = 64,
    trust_pickle: bool = False,
) -> tuple[list[Case], list[CellJob]]:
    """The fields and the cells of a bench, in submission order (longest first).

    :raises ValueError: a ``fields`` or ``only`` term that matches nothing, or an empty selection; ``seeds``
        outside ``1..MAX_SEEDS``.
    """
    if seeds is not None and (isinstance(seeds, bool) or not isinstance(seeds, int) or not 1 <= seeds <= MAX_SEEDS):
        raise ValueError(f"--seeds must be an integer in 1..{MAX_SEEDS}, got {seeds!r:.80}")
    runs = dict(runs or {})
    all_cases = suite(kind, seeds)
    cases = all_cases
    if fields is not None:
        if not fields:
            raise ValueError("--fields: give at least one field label (or leave the option out)")
        for f in fields:
            if not any(f in c.label for c in all_cases):
                raise ValueError(
                    f"--fields: {f!r} matches no field of the {kind} suite; fields: "
                    f"{', '.join(c.label for c in all_cases)}"
                )
        cases = [c for c in all_cases if any(f in c.label for f in fields)]
    names = {c.dim: policy_names(c.dim, runs, include_laws, include_agents) for c in cases}
    if only is not None:
        if not only:
            raise ValueError("--only: give at least one policy name part (or leave the option out)")
        known = sorted({p for ps in names.values() for p in ps})
        for o in only:
            if not any(o in p for p in known):
                raise ValueError(
                    f"--only: {o!r} matches no policy of the selected fields; policies: {', '.join(known)}"
                )
    jobs = []
    for c in cases:
        for p in names[c.dim]:
            if only and not any(o in p for o in only):
                continue
            jobs.append(CellJob(p, c, tuple(sorted(runs.items())), batch, trust_pickle))
    if not jobs:
        raise ValueError("nothing to bench: the selection (--fields/--only/--no-laws/--no-agents) leaves no cell")
    # longest first for a better balance over the workers
    jobs.sort(key=lambda j: -(j.case.seeds**0.5) * (1.5 if j.case.dim == 3 else 1.0))
    return cases, jobs


def cell_path(outp: Path, job: CellJob) -> Path:
    """Where a finished cell is stored: ``cells/<policy>__<field>__<hash of its key>.json``."""
    import hashlib
    import re

    h = hashlib.sha256(json.dumps(job.key, sort_keys=True, default=str).encode()).hexdigest()[:12]
    stem = re.sub(r"[^A-Za-z0-9._-]+", "-", f"{job.policy}__{job.case.label}")
    return outp / CELLS_DIR / f"{stem}__{h}.json"


#: keys of a finished cell on disk (what :func:`run_cell` returns)
CELL_KEYS = ("key", "rows", "wall_s")
#: float columns of a cell's rows that are NaN (JSON null) where undefined (no success, no straight line)
NULLABLE_COLUMNS = frozenset({"path_ratio", "time_to_goal"})
#: float columns of a cell's rows that may be negative (every other float column is >= 0)
SIGNED_COLUMNS = frozenset({"sum_reward", "min_clearance"})
#: the most steps (and episode index) a row may claim
_MAX_COUNT = 10**9


def row_columns() -> dict[str, str]:
    """The columns of a cell's rows and their types (``bool``, ``int``, ``seed``, ``float``, ``str``):
    :class:`~radar_avoid_gym.evaluation.EpisodeResult`'s fields plus ``field``."""
    from dataclasses import fields as dc_fields

    out = {}
    for f in dc_fields(EpisodeResult):
        t = f.type if isinstance(f.type, str) else getattr(f.type, "__name__", str(f.type))
        out[f.name] = "seed" if f.name == "seed" else t
    out["field"] = "str"
    return out


def _row_type(name: str, t: str) -> str:
    """The :func:`_check_columns` type of a cell row's column ``name`` of :func:`row_columns` type ``t``."""
    if t == "float":
        return "float?" if name in NULLABLE_COLUMNS else ("float" if name in SIGNED_COLUMNS else "distance")
    return "count" if t == "int" else t


def _check_row(row: Any, what: str, columns: dict[str, str]) -> dict:
    """One episode row of a cell, checked column by column (null -> NaN where allowed)."""
    return _check_columns(row, what, {k: _row_type(k, t) for k, t in columns.items()})


def read_cell(path: Path, job: CellJob) -> dict:
    """The finished cell of ``job`` in ``path``, validated: ``{"key", "rows", "wall_s"}``.

    Checked: bounded, data-only JSON (:func:`radar_avoid_gym.jsonio.read_json`), exactly the keys
    :data:`CELL_KEYS`, the key of ``job``, ``wall_s`` >= 0, one row per seed of the cell (the
    cell's seeds, policy, field and env), each with every column of :func:`row_columns` of its
    type and range (counts and distances >= 0; null only in :data:`NULLABLE_COLUMNS`, read as NaN).

    :raises RecordError: naming the file and what is wrong (also for a symbolic link: not followed).
    :raises OSError: unreadable.
    """
    what = f"bench cell {path}"
    if Path(path).is_symlink():
        raise RecordError(f"{what} is a symbolic link (not followed)")
    data = read_json(path, what, expect=dict)
    expect_keys(data, what, (), required=CELL_KEYS)
    key = json.loads(json_text(job.key, default=str))
    if data["key"] != key:
        raise RecordError(f"{what} holds another cell (its 'key' is not that of {job.policy} on {job.case.label})")
    wall = expect_float(data["wall_s"], what, "wall_s", lo=0.0)
    rows = expect_list(data["rows"], what, "rows")
    nv = job.case.vehicles
    if len(rows) != job.case.seeds * nv:
        raise RecordError(
            f"{what}: 'rows' must hold the cell's {job.case.seeds} episodes"
            + (f" of {nv} vehicles each" if nv > 1 else "")
            + f", got {len(rows)}"
        )
    columns = row_columns()
    rows = [_check_row(r, f"{what}: rows[{i}]", columns) for i, r in enumerate(rows)]
    want = {"policy": job.policy, "field": job.case.label, "env_id": job.case.env_id}
    for i, r in enumerate(rows):
        for k, v in want.items():
            if r[k] != v:
                raise RecordError(f"{what}: rows[{i}]: {k!r} must be {v!r}, got {r[k]!r:.80}")
    if sorted((r["seed"], r["vehicle"]) for r in rows) != [(sd, k) for sd in case_seeds(job.case) for k in range(nv)]:
        raise RecordError(
            f"{what}: the rows' seeds are not the cell's {case_seeds(job.case)[0]}.."
            f"{case_seeds(job.case)[-1]}" + (f", each with vehicles 0..{nv - 1}" if nv > 1 else "")
        )
    return {"key": data["key"], "rows": rows, "wall_s": wall}


def load_cell(path: Path, job: CellJob, log: Optional[Any] = None) -> Optional[dict]:
    """A finished cell of ``job`` from disk (:func:`read_cell`), or None: absent, or broken.

    A broken cell (unreadable, malformed, out of range, another key) is a broken cache entry:
    it is run again (its file is replaced when it finishes); ``log`` (a ``str -> None``), if
    given, gets one line naming the file and why.
    """
    path = Path(path)
    if not path.is_symlink() and not path.exists():
        return None
    try:
        return read_cell(path, job)
    except (ValueError, OSError) as e:  # (RecordError is a ValueError)
        if log is not None:
            log(f"{e}; running the cell again")
        return None


def _warn(msg: str) -> None:
    print(f"radar-avoid bench: warning: {msg}", file=sys.stderr, flush=True)


#: the columns of a result set's ``summary`` rows (bench.json) and their kinds
SUMMARY_COLUMNS = {
    "field": "str",
    "env": "str",
    "density": "float?",
    "policy": "str",
    "episodes": "count",
    "success": "rate",
    "success_lo": "rate",
    "success_hi": "rate",
    "collision": "rate",
    "vehicle_collision": "rate",
    "timeout": "rate",
    "min_clearance_m": "float?",
    "mean_min_clearance_m": "float?",
    "path_ratio": "float?",
    "time_to_goal_s": "float?",
    "cost": "float?",
    "decision_ms": "float?",
    "setting": "str",
    "best": "bool",
}
TARGET_COLUMNS = {
    "field": "str",
    "best_law": "str",
    "law_success": "rate",
    "law_lo": "rate",
    "law_hi": "rate",
    "law_collision": "rate",
    "best_learned": "str",
    "learned_success": "rate",
    "learned_lo": "rate",
    "learned_hi": "rate",
    "learned_collision": "rate",
    "needed_points": "points",
    "gap_points": "points",
    "met": "bool",
}
AIM_COLUMNS = {
    "best_law": "str",
    "best_law_success": "rate",
    "best_law_collision": "rate",
    "best_learned": "str",
    "best_learned_success": "rate",
    "best_learned_collision": "rate",
    "gap_points": "points",
    "met": "bool",
}
#: an ``allround`` row (:func:`.generalisation.allround`) but its ``missed`` list, of :data:`MISSED_COLUMNS`
ALLROUND_COLUMNS = {"policy": "str", "fields": "count", "met": "count"}
MISSED_COLUMNS = {
    "field": "str",
    "gap_points": "points",
    "needed_points": "points",
    "collision": "rate",
    "law_collision": "rate",
}
#: a ``held_out`` row (:func:`.generalisation.held_out`)
HELD_OUT_COLUMNS = {
    "policy": "str",
    "field": "str",
    "family": "str",
    "success": "rate",
    "success_lo": "rate",
    "success_hi": "rate",
    "collision": "rate",
    "law": "str",
    "law_success": "rate",
    "law_collision": "rate",
    "met": "bool",
}
RESULT_KEYS = ("summary", "aim", "targets", "wall_s", "suite", "cells_done", "cells_total")
#: keys a result set may hold (older ones lack them): ``scope``, what the run covered (:meth:`Scope.as_dict`);
#: ``allround`` and ``held_out``, the per-policy verdicts (:mod:`.generalisation`)
OPTIONAL_RESULT_KEYS = ("scope", "allround", "held_out")


def _check_columns(rec: Any, what: str, columns: dict[str, str]) -> dict:
    """``rec`` (a JSON object with exactly the keys of ``columns``), each value checked by its column's type.

    Types: ``str``, ``bool``, ``count`` (an integer in [0, 1e9]), ``seed`` (an integer >= 0),
    ``rate`` ([0, 1]), ``points`` ([-100, 100]), ``distance`` (a number >= 0), ``float`` (any
    finite number), ``float?`` (such a number, or null or a bare NaN, read as NaN).
    """
    expect_dict(rec, what)
    expect_keys(rec, what, (), required=columns)
    checks = {
        "str": lambda v, k: expect_str(v, what, k),
        "bool": lambda v, k: expect_bool(v, what, k),
        "count": lambda v, k: expect_int(v, what, k, 0, _MAX_COUNT),
        "seed": lambda v, k: expect_int(v, what, k, 0, 2**63 - 1),
        "rate": lambda v, k: expect_float(v, what, k, 0.0, 1.0),
        "points": lambda v, k: expect_float(v, what, k, -100.0, 100.0),
        "distance": lambda v, k: expect_float(v, what, k, 0.0),
        "float": lambda v, k: expect_float(v, what, k),
        "float?": lambda v, k: (
            math.nan if v is None or (isinstance(v, float) and math.isnan(v)) else expect_float(v, what, k)
        ),
    }
    return {k: checks[t](rec[k], k) for k, t in columns.items()}


def read_results(path: Any) -> dict:
    """A bench result set (``bench.json``, or the ``--out`` folder holding it), validated.

    Bounded, data-only JSON (:func:`radar_avoid_gym.jsonio.read_json`) with exactly the keys
    :data:`RESULT_KEYS`: ``summary`` rows of :data:`SUMMARY_COLUMNS` (rates in [0, 1], the
    Wilson interval around the success rate; null -> NaN), ``targets`` rows of
    :data:`TARGET_COLUMNS`, ``aim`` (null or :data:`AIM_COLUMNS`), ``wall_s`` >= 0, the suite,
    and ``0 <= cells_done <= cells_total``; optionally ``allround`` (:func:`_allround_row`) and
    ``held_out`` rows (:data:`HELD_OUT_COLUMNS`), empty lists when absent.

    :raises RecordError: naming the file and the field.
    :raises OSError: unreadable.
    """
    p = Path(path)
    if p.is_dir():
        p = p / "bench.json"
    what = f"bench result set {p}"
    data = read_json(p, what, expect=dict)
    expect_keys(data, what, OPTIONAL_RESULT_KEYS, required=RESULT_KEYS)
    summary = [
        _check_columns(r, f"{what}: summary[{i}]", SUMMARY_COLUMNS)
        for i, r in enumerate(expect_list(data["summary"], what, "summary"))
    ]
    for i, s in enumerate(summary):
        if not s["success_lo"] <= s["success"] <= s["success_hi"]:
            raise RecordError(
                f"{what}: summary[{i}]: the interval [success_lo, success_hi] = "
                f"[{s['success_lo']}, {s['success_hi']}] must hold success = {s['success']}"
            )
    targets_ = [
        _check_columns(r, f"{what}: targets[{i}]", TARGET_COLUMNS)
        for i, r in enumerate(expect_list(data["targets"], what, "targets"))
    ]
    aim = None if data["aim"] is None else _check_columns(data["aim"], f"{what}: aim", AIM_COLUMNS)
    total = expect_int(data["cells_total"], what, "cells_total", 0, _MAX_COUNT)
    return {
        "summary": summary,
        "aim": aim,
        "targets": targets_,
        "allround": [
            _allround_row(r, f"{what}: allround[{i}]") for i, r in enumerate(_list_of(data, "allround", what))
        ],
        "held_out": [
            _check_columns(r, f"{what}: held_out[{i}]", HELD_OUT_COLUMNS)
            for i, r in enumerate(_list_of(data, "held_out", what))
        ],
        "wall_s": expect_float(data["wall_s"], what, "wall_s", lo=0.0),
        "suite": expect_str(data["suite"], what, "suite", allowed=("tiny", "default", "full")),
        "cells_done": expect_int(data["cells_done"], what, "cells_done", 0, total),
        "cells_total": total,
    }


def _list_of(data: dict, key: str, what: str) -> list:
    """``data[key]``, a list (an older result set without it: empty)."""
    return expect_list(data.get(key, []), what, key)


def _allround_row(rec: Any, what: str) -> dict:
    """An ``allround`` row: :data:`ALLROUND_COLUMNS` plus ``missed``, a list of :data:`MISSED_COLUMNS`, met <= fields."""
    expect_dict(rec, what)
    if "missed" not in rec:
        raise RecordError(f"{what} lacks missed")
    row = _check_columns({k: v for k, v in rec.items() if k != "missed"}, what, ALLROUND_COLUMNS)
    row["missed"] = [
        _check_columns(m, f"{what}: missed[{j}]", MISSED_COLUMNS)
        for j, m in enumerate(expect_list(rec["missed"], what, "missed"))
    ]
    if not row["met"] + len(row["missed"]) == row["fields"]:
        raise RecordError(
            f"{what}: met ({row['met']}) and missed ({len(row['missed'])}) must add up to fields ({row['fields']})"
        )
    return row


def _progress(total: int, initial: int, verbose: bool):
    """A tqdm bar ``cell i of N [elapsed, ETA]`` (None without tqdm or when quiet)."""
    if not verbose:
        return None
    try:
        from tqdm.auto import tqdm
    except ImportError:  # pragma: no cover - tqdm comes with the train extra
        return None
    return tqdm(
        total=total,
        initial=initial,
        unit="cell",
        dynamic_ncols=True,
        bar_format="cell {n} of {total} |{bar}| elapsed {elapsed}, ETA {remaining}",
    )


#: the record of a bench folder's settings, written before any cell runs (what ``--resume`` checks)
RUN_RECORD = "bench-run.json"
RUN_FORMAT = "radar-avoid-gym/bench-run/1"


def run_settings(scope: "Scope", runs: dict) -> dict:
    """The settings that make a bench run what it is (``--resume`` refuses another): its scope and its ``--run`` folders."""
    return {
        **{k: v for k, v in scope.as_dict().items() if k not in ("default_suite", "judged")},
        "runs": {str(k): str(Path(v).resolve()) for k, v in sorted(dict(runs).items())},
    }


def check_resume(outp: Path, settings: dict) -> None:
    """Refuse ``--resume`` into ``outp`` unless it holds a bench (:data:`RUN_RECORD`) of exactly these settings.

    :raises ValueError: no bench there (nothing to resume), an unreadable record, or other settings
        (naming each that differs, there and now).
    """
    p = outp / RUN_RECORD
    if not p.exists():
        raise ValueError(
            f"--resume: nothing to resume: {outp} holds no bench ({RUN_RECORD} is missing); run without "
            "--resume to start one"
        )
    try:
        rec = read_json(p, str(p), expect=dict)
    except (RecordError, OSError) as e:
        raise ValueError(f"--resume: {e}; run without --resume (or with --fresh) to start over") from None
    if rec.get("format") != RUN_FORMAT or not isinstance(rec.get("settings"), dict):
        raise ValueError(f"--resume: {p} is not a bench record (format {RUN_FORMAT!r}); run without --resume")
    old = rec["settings"]
    new = json.loads(json.dumps(settings))
    if old != new:
        diff = [k for k in sorted(set(old) | set(new)) if old.get(k) != new.get(k)]
        detail = "; ".join(f"{k}: {old.get(k)!r:.120} there, {new.get(k)!r:.120} now" for k in diff[:4])
        raise ValueError(
            f"--resume: {outp} holds a bench of other settings ({detail}); resume it with its own "
            "settings, or run without --resume"
        )


def bench(
    out: str,
    kind: str = "default",
    seeds: Optional[int] = None,
    workers: int = 2,
    runs: Optional[dict] = None,
    include_laws: bool = True,
    include_agents: bool = True,
    only: Optional[Sequence[str]] = None,
    batch: int = 64,
    verbose: bool = True,
    fields: Optional[Sequence[str]] = None,
    executor: Optional[Executor] = None,
    fresh: bool = False,
    trust_pickle: bool = False,
    resume: bool = False,
) -> dict:
    """Run the suite; write the files; return ``{"summary": rows, "aim": ..., "wall_s": ..., "cells": ...}``.

    Crash-safe and resumable: the output folder is checked for writability first; each finished
    cell is written at once (atomically) to ``cells/`` and the result files are rewritten
    (atomically) from all finished cells; a rerun into the same folder reuses the finished cells
    whose key (policy, field, seeds, env kwargs, model files, package version) matches and runs
    only the others (``fresh=True``: run them all again).

    :param executor: where the cells run: any :class:`concurrent.futures.Executor` (the job,
        :func:`run_cell`, is a picklable top-level function of a :class:`CellJob`); default: a
        ``ProcessPoolExecutor`` of ``workers`` processes, or in this process for ``workers=1``.
    :param batch: the most envs of one harness call (a cell with more episodes runs in waves).
    :param workers: local worker processes, 1..:func:`max_workers` (not checked with an ``executor``).
    :param resume: continue the bench in ``out`` from its finished cells, refusing a bench of other
        settings there (suite, ``fields``, ``seeds``, ``only``, laws, agents, ``runs``: its
        :data:`RUN_RECORD`) and a folder that holds none. Without it a rerun also reuses the matching
        finished cells, but takes any folder.
    :raises ValueError: bad input (named), a symbolic link to a folder inside ``out``
        (:class:`~radar_avoid_gym.atomic.UnsafePathError`), ``resume`` with ``fresh``, ``resume``
        into a folder without a bench or with another bench's settings.
    """
    if executor is None:
        check_workers(workers)
    if resume and fresh:
        raise ValueError(
            "--resume and --fresh contradict each other (--resume continues the bench in --out, "
            "--fresh runs every cell again); give one of them"
        )
    outp = Path(out)
    cases, jobs = plan(kind, seeds, runs, include_laws, include_agents, only, fields, batch, trust_pickle)
    scope = Scope(
        kind,
        tuple(fields) if fields is not None else None,
        seeds,
        tuple(only) if only is not None else None,
        bool(include_laws),
        bool(include_agents),
    )
    settings = run_settings(scope, runs or {})
    if resume:
        check_resume(outp, settings)
    check_writable(outp, "bench --out")
    for sub in (CELLS_DIR, SET_STORE):  # real folders, never links to elsewhere (before anything is read or removed)
        real_dir(outp / sub, outp, "bench --out")
    atomic_write_json(outp / RUN_RECORD, {"format": RUN_FORMAT, "settings": settings}, root=outp, indent=1)
    check_writable(outp / CELLS_DIR, "bench --out")
    for sub in (outp, outp / CELLS_DIR, outp / SET_STORE):
        remove_stale_temps(sub)  # left by a killed run
    t0 = time.perf_counter()
    done: dict[int, dict] = {}
    if not fresh:
        for i, j in enumerate(jobs):
            cell = load_cell(cell_path(outp, j), j, log=_warn)
            if cell is not None:
                done[i] = cell
    todo = [i for i in range(len(jobs)) if i not in done]
    trained = trained_policies(runs or {}, include_agents)
    if done:
        if verbose:
            print(f"resuming: {len(done)} of {len(jobs)} cells already finished in {outp}", flush=True)
        # the result files of every finished cell at once (a kill may have left them a cell behind)
        _write_results(
            outp,
            kind,
            cases,
            [done[k] for k in sorted(done)],
            len(jobs),
            wall=0.0,
            workers=workers,
            scope=scope,
            trained=trained,
        )
    bar = _progress(len(jobs), len(done), verbose)
    say = bar.write if bar is not None else print

    def finished(i: int, cell: dict) -> None:
        cell = dict(cell, key=jobs[i].key)  # the local key (an executor elsewhere may see other paths)
        atomic_write_json(cell_path(outp, jobs[i]), cell, root=outp, default=str)
        done[i] = cell
        _write_results(
            outp,
            kind,
            cases,
            [done[k] for k in sorted(done)],
            len(jobs),
            wall=time.perf_counter() - t0,
            workers=workers,
            scope=scope,
            trained=trained,
        )
        if bar is not None:
            bar.update(1)
        if verbose:
            rows = cell["rows"]
            say(
                f"  {jobs[i].policy:28s} {jobs[i].case.label:16s} {sum(bool(x['success']) for x in rows)}/{len(rows)}"
                f"  ({cell['wall_s']:.1f}s)"
            )

    own = executor is None
    if own and (workers <= 1 or len(todo) <= 1):
        executor = SerialExecutor()
    elif own:
        executor = ProcessPoolExecutor(
            max_workers=min(workers, len(todo)), initializer=exit_with_parent, initargs=(os.getpid(),)
        )
    try:
        if isinstance(executor, SerialExecutor):  # one cell after the other, each saved before the next starts
            for i in todo:
                finished(i, executor.submit(run_cell, jobs[i]).result())
        else:
            futures = {executor.submit(run_cell, jobs[i]): i for i in todo}
            for fut in as_completed(futures):
                finished(futures[fut], fut.result())
    finally:
        if bar is not None:
            bar.close()
        if own:
            executor.shutdown(wait=True, cancel_futures=True)
    wall = time.perf_counter() - t0
    res = _write_results(
        outp,
        kind,
        cases,
        [done[k] for k in sorted(done)],
        len(jobs),
        wall=wall,
        workers=workers,
        final=True,
        scope=scope,
        trained=trained,
    )
    if verbose:
        print((outp / "bench.md").read_text())
    return res


def _write_results(
    outp: Path,
    kind: str,
    cases: list[Case],
    cells: list[dict],
    total: int,
    wall: float,
    workers: int,
    final: bool = False,
    scope: Optional[Scope] = None,
    trained: Optional[dict[str, frozenset[str]]] = None,
) -> dict:
    """Summaries of the finished cells -> the result files, each written to a temporary name and renamed.

    ``scope`` (default: the whole suite ``kind``): the targets and the aim are judged (and written) only
    when :attr:`Scope.judged`; otherwise ``targets`` is empty and ``aim`` null. ``trained``: the
    field families of each trained policy (:func:`trained_policies`), for the held-out table.
    """
    trained = trained or {}
    scope = scope or Scope(kind)
    order = {c.label: i for i, c in enumerate(cases)}
    by_label = {c.label: c for c in cases}
    summary, episodes = [], []
    for cell in cells:
        rows = cell["rows"]
        label, pname = cell["key"]["field"], cell["key"]["policy"]
        c = by_label[label]
        summary.append({"field": label, "env": c.env_id, "density": c.density, "policy": pname, **summarize_cell(rows)})
        episodes.extend(rows)
    summary = mark_best(summary)
    summary.sort(key=lambda s: (order[s["field"]], s["policy"]))
    episodes.sort(key=lambda r: (order[r["field"]], r["policy"], r.get("seed") or 0, r.get("vehicle", 0)))
    aim = aim_check(summary) if scope.judged else None
    status = {"cells_done": len(cells), "cells_total": total}
    md = markdown(
        summary, aim, kind, wall, workers, cases, scope, cell_s=sum(float(c["wall_s"]) for c in cells), trained=trained
    )
    if len(cells) < total:
        md = md.replace(
            "\n", f"\n\n**Partial: {len(cells)} of {total} cells finished** (rerun into this folder to continue).\n", 1
        )
    texts = {
        "bench.csv": _csv_text(summary),
        "episodes.csv": _csv_text(episodes),
        "bench.md": md,
        "bench.json": json_text(
            {
                "summary": summary,
                "aim": aim,
                "targets": targets(summary) if scope.judged else [],
                "allround": allround(summary) if scope.judged else [],
                "held_out": held_out(summary, case_families(cases), trained) if scope.judged else [],
                "wall_s": wall,
                "suite": kind,
                "scope": scope.as_dict(),
                **status,
            },
            indent=2,
            default=str,
        ),
    }  # strict JSON: NaN (no density, no success) as null
    atomic_write_set(outp, {name: texts[name].encode() for name in RESULT_FILES}, root=outp)
    if final:
        plot(summary, cases, outp)
    return {"summary": summary, "aim": aim, "wall_s": wall, **status}


def mark_best(summary: list[dict]) -> list[dict]:
    """Add ``law:<name>@best`` rows and the ``setting`` / ``best`` columns to the cell summaries.

    ``law:<name>@best`` (per field, for a law benched at several settings) copies its best setting's
    row, named in ``setting`` (``dt=0.05`` is the env's default period). ``best`` is true on the
    benched rows (not the ``@best`` copies) of the highest success, then fewest collisions, of each field.
    """
    rows = [dict(s) for s in summary if not s["policy"].endswith("@best")]
    for s in rows:
        over = policy_setting(s["policy"])[1]
        s["setting"] = (
            f"dt={over['dt']:g}" if "dt" in over else (f"dt={DEFAULT_DT:g}" if s["policy"].startswith("law:") else "")
        )
    extra = []
    for fld in dict.fromkeys(s["field"] for s in rows):
        laws: dict[str, list[dict]] = {}
        for s in rows:
            if s["field"] == fld and s["policy"].startswith("law:"):
                laws.setdefault(policy_setting(s["policy"])[0], []).append(s)
        for base, variants in laws.items():
            if len(variants) > 1:
                extra.append(dict(max(variants, key=rank), policy=f"{base}@best"))
        top = max((rank(s) for s in rows if s["field"] == fld), default=None)
        for s in rows:
            if s["field"] == fld:
                s["best"] = rank(s) == top
    for s in extra:
        s["best"] = False
    return rows + extra


#: the text of the rule that picks the learned policy answering a target (bench.md, docstrings)
TARGET_RULE = (
    "the answer is the most successful learned or shielded policy (then fewest collisions) among "
    "those with some success that collide no more than the best law; when none of those collides "
    "that little, the most successful learned policy (the target is then not met: too many "
    "collisions); a policy with 0% success is never the answer ('-' when no learned policy "
    "succeeded at all)"
)


def _best_learned(learned: list[dict], law_collision: float) -> Optional[dict]:
    """The learned/shielded row that answers a target, or None when no learned row succeeded at all.

    The rule (:data:`TARGET_RULE`): among the rows with success > 0, the most successful (then fewest
    collisions) of those that collide no more than the best law; if none of them does, the most
    successful row with success > 0. A 0 %-success row never answers: it would "win" on
    collisions alone (a policy that never leaves the start collides with nothing).
    """
    succeeded = [s for s in learned if s["success"] > 0.0]
    if not succeeded:
        return None
    safe = [s for s in succeeded if s["collision"] <= law_collision + 1e-12]
    return max(safe or succeeded, key=rank)


def _no_answer(learned: list[dict]) -> dict:
    """The stand-in row of "no learned policy succeeded": 0 % success, the widest interval and the fewest collisions."""
    return {
        "policy": "-",
        "success": 0.0,
        "success_lo": 0.0,
        "success_hi": max(s["success_hi"] for s in learned),
        "collision": min(s["collision"] for s in learned),
    }


def targets(summary: list[dict]) -> list[dict]:
    """The bench's target per field: the best learned/shielded policy against the best law at any setting.

    Where the best law succeeds < 90%, the learned one must succeed >= 10 points more; where it
    succeeds >= 90%, not less; in both cases with a collision rate not above the law's. The learned
    policy that answers is chosen by :func:`_best_learned` (:data:`TARGET_RULE`). Only the default
    suite, unnarrowed, is judged (:func:`judged_scope`); the caller decides.
    """
    out = []
    law_of = best_laws(summary)
    for fld in dict.fromkeys(s["field"] for s in summary):
        learned = [
            s
            for s in summary
            if s["field"] == fld and not s["policy"].startswith("law:") and not s["policy"].endswith("@best")
        ]
        if fld not in law_of or not learned:
            continue
        bl = law_of[fld]
        ba = _best_learned(learned, bl["collision"])
        found = ba is not None
        ba = ba if found else _no_answer(learned)
        ok, need = meets(ba, bl)
        met = found and ok
        out.append(
            {
                "field": fld,
                "best_law": bl["policy"],
                "law_success": bl["success"],
                "law_lo": bl["success_lo"],
                "law_hi": bl["success_hi"],
                "law_collision": bl["collision"],
                "best_learned": ba["policy"],
                "learned_success": ba["success"],
                "learned_lo": ba["success_lo"],
                "learned_hi": ba["success_hi"],
                "learned_collision": ba["collision"],
                "needed_points": 100 * need,
                "gap_points": 100 * (ba["success"] - bl["success"]),
                "met": bool(met),
            }
        )
    return out


def aim_check(summary: list[dict]) -> Optional[dict]:
    """Best learned/shielded (:func:`_best_learned`) vs best law on the dense forest: success gap (points) and collision rates."""
    dense = [s for s in summary if s["field"] == DENSE_FOREST]
    laws = [s for s in dense if s["policy"].startswith("law:")]  # every setting (dt 0.05 and LAW_DT)
    learned = [s for s in dense if not s["policy"].startswith("law:") and not s["policy"].endswith("@best")]
    if not laws or not learned:
        return None
    bl = max(laws, key=rank)
    ba = _best_learned(learned, bl["collision"])
    found = ba is not None
    ba = ba if found else _no_answer(learned)
    gap = 100 * (ba["success"] - bl["success"])
    return {
        "best_law": bl["policy"],
        "best_law_success": bl["success"],
        "best_law_collision": bl["collision"],
        "best_learned": ba["policy"],
        "best_learned_success": ba["success"],
        "best_learned_collision": ba["collision"],
        "gap_points": gap,
        "met": bool(found and gap >= 10 - 1e-9 and ba["collision"] <= bl["collision"] + 1e-12),
    }


# ----------------------------------------------------------------------------------- scope
@dataclass(frozen=True)
class Scope:
    """What a bench run covers, and so whether its results are judged against the targets.

    :param kind: the suite (``tiny``, ``default``, ``full``).
    :param fields: the ``--fields`` terms (None: every field of the suite).
    :param seeds: the ``--seeds`` override (None: the suite's episodes).
    :param only: the ``--only`` terms (None: every policy).
    :param laws: whether the reactive laws are benched (not ``--no-laws``).
    :param agents: whether the shipped agents are benched (not ``--no-agents``).
    """

    kind: str = "default"
    fields: Optional[tuple] = None
    seeds: Optional[int] = None
    only: Optional[tuple] = None
    laws: bool = True
    agents: bool = True

    @property
    def default_suite(self) -> bool:
        """Whether the run covers the project's default suite as it is: every field, its episodes."""
        return self.kind == "default" and self.fields is None and self.seeds is None

    @property
    def judged(self) -> bool:
        """Whether the targets are judged: the default suite with every law and every shipped agent
        (``--run`` folders may be added); a narrowed or custom suite has no target verdicts."""
        return self.default_suite and self.only is None and self.laws and self.agents

    def title(self, n_cases: int) -> str:
        """The suite's name in ``bench.md``: "default suite" only for the default suite as it is."""
        if self.default_suite:
            return "default suite"
        what = [f"{self.kind} suite" if self.kind != "default" else "custom suite: the default suite's fields"]
        if self.fields is not None:
            what.append(f"narrowed to {n_cases} field(s) by --fields {' '.join(self.fields)}")
        if self.seeds is not None:
            what.append(f"{self.seeds} episode(s) per field (--seeds)")
        return ", ".join(what)

    def as_dict(self) -> dict:
        return {
            "kind": self.kind,
            "fields": list(self.fields) if self.fields is not None else None,
            "seeds": self.seeds,
            "only": list(self.only) if self.only is not None else None,
            "laws": self.laws,
            "agents": self.agents,
            "default_suite": self.default_suite,
            "judged": self.judged,
        }


# ----------------------------------------------------------------------------------- field notes
def geometry_notes(case: Case) -> list[str]:
    """Reasons, computed from the field and the sensor configuration, why a field may defeat a reactive law.

    Built from the env of the case (its config and the field of the first bench seed), flying level
    toward the goal. So far: in 3D, the ground (the solid plane z = 0) is inside the radar cone at
    the start (or at the goal's altitude) when the cone's lower edge, ``half_angle`` below the
    heading, meets the ground at ``h / sin(half_angle - pitch)`` m, nearer than the radar range
    (``h``: the altitude, m; ``pitch``: the heading's climb angle toward the goal): the radar then
    returns the ground, and a law that turns away from every return (e.g. ``perpendicular``) is
    pushed off its path from the first step.
    """
    return list(_geometry_notes(case.env_id, json.dumps(case.kwargs, sort_keys=True, default=str)))


@functools.lru_cache(maxsize=256)
def _geometry_notes(env_id: str, kwargs_json: str) -> tuple[str, ...]:
    import gymnasium as gym
    import numpy as np

    from .envs import gym_kwargs

    env = gym.make(env_id, **gym_kwargs(json.loads(kwargs_json)))
    try:
        env.reset(seed=BENCH_SEED_BASE)
        u = env.unwrapped
        if u.dim != 3 or not getattr(u.world, "ground", False):
            return ()
        start = np.asarray(u.core.position, dtype=float).reshape(-1, 3)[0]
        goal = np.asarray(u.goal, dtype=float).reshape(-1, 3)[0]
        rng_m, half = float(u.config.radar.range), float(u.config.radar.half_angle)
    finally:
        env.close()
    d = goal - start
    horiz = float(np.hypot(d[0], d[1]))
    pitch = math.atan2(float(d[2]), horiz) if horiz > 0 or d[2] != 0 else 0.0
    notes = []
    for where, h in (("at the start", float(start[2])), ("at the goal's altitude", float(goal[2]))):
        down = half - pitch  # the lower edge's angle below the horizontal
        if h <= 0 or down <= 0:
            continue
        reach = h / math.sin(down)
        if reach < rng_m:
            notes.append(
                f"the ground is inside the radar cone {where}: at {h:g} m altitude the cone's lower edge "
                f"({math.degrees(half):g} deg below the heading"
                + (f", {math.degrees(pitch):+.1f} deg climb" if abs(pitch) > 1e-9 else "")
                + f") meets the ground {h:g} / sin({math.degrees(down):g} deg) = {reach:.1f} m ahead, "
                f"within the {rng_m:g} m range, so the radar returns the ground"
            )
        if where == "at the start" and abs(goal[2] - start[2]) < 1e-9:
            break  # level flight: the goal's altitude is the start's
    return tuple(notes)


def defeated_laws(summary: list[dict]) -> dict[str, list[str]]:
    """Field -> the laws (every setting) with 0 % success there, in the summary's order."""
    out: dict[str, list[str]] = {}
    for s in summary:
        if s["policy"].startswith("law:") and not s["policy"].endswith("@best") and s["success"] <= 0.0:
            out.setdefault(s["field"], []).append(s["policy"])
    return out


def field_notes(summary: list[dict], cases: Sequence[Case]) -> list[str]:
    """One line per field that defeats a law (0 % success) and has a geometric reason (:func:`geometry_notes`)."""
    by_label = {c.label: c for c in cases}
    lines = []
    for fld, laws in defeated_laws(summary).items():
        case = by_label.get(fld)
        reasons = geometry_notes(case) if case is not None else []
        if reasons:
            lines.append(
                f"- {fld}: {', '.join(laws)} {'fails' if len(laws) == 1 else 'fail'} (0% success); "
                + "; ".join(reasons)
                + "."
            )
    return lines


def markdown(
    summary: list[dict],
    aim: Optional[dict],
    kind: str,
    wall: float,
    workers: int,
    cases: Optional[list[Case]] = None,
    scope: Optional[Scope] = None,
    cell_s: Optional[float] = None,
    trained: Optional[dict[str, frozenset[str]]] = None,
) -> str:
    """``bench.md``: the table, then (only for the judged default suite, :attr:`Scope.judged`) the
    targets per field and the dense-forest aim, then notes on fields that defeat a law. ``cell_s``: the
    cells' own run times, summed (a rerun that reuses finished cells takes less ``wall`` than they did).
    ``trained``: each trained policy's field families (:func:`trained_policies`), for the held-out table."""
    cases = cases or []
    scope = scope or Scope(kind)
    per_cell = sorted({c.seeds for c in cases})
    limits = sorted({c.max_steps or 2000 for c in cases})
    lines = [
        f"# radar-avoid bench ({scope.title(len(cases))})",
        "",
        f"Episodes per cell: {', '.join(map(str, per_cell))} ({DENSE_FOREST}: "
        f"{next((c.seeds for c in cases if c.label == DENSE_FOREST), '-')}); time limit "
        f"{'/'.join(map(str, limits))} steps (dt 0.05 s). Seeds from {BENCH_SEED_BASE} (never used in training "
        f"or in evaluation during training). Harness: radar_avoid_gym.evaluation.evaluate, batched on the native "
        f"vector env. {wall:.0f} s wall on {workers} worker(s)"
        + (f" (the cells' own run times sum to {cell_s:.0f} s)" if cell_s is not None else "")
        + f". {DENSE_FOREST} = forest density {DENSE_DENSITY:g} "
        "trees/m^2, where the reactive laws break down.",
        "",
        "| field | policy | setting | n | success [95% Wilson] | collision | of which vehicle | timeout | "
        "min clearance (m) | path ratio | time to goal (s) | cost | decision (ms) |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for s in summary:
        name = f"**{s['policy']}** \u2605" if s.get("best") else s["policy"]
        lines.append(
            f"| {s['field']} | {name} | {s.get('setting', '')} | {s['episodes']} | {fmt_cell(s['success'], True)} "
            f"[{fmt_cell(s['success_lo'], True)}, {fmt_cell(s['success_hi'], True)}] | {fmt_cell(s['collision'], True)} | "
            f"{fmt_cell(s['vehicle_collision'], True)} | {fmt_cell(s['timeout'], True)} | {fmt_cell(s['min_clearance_m'], nd=2)} | {fmt_cell(s['path_ratio'], nd=2)} | "
            f"{fmt_cell(s['time_to_goal_s'], nd=1)} | {fmt_cell(s['cost'], nd=0)} | {fmt_cell(s['decision_ms'], nd=3)} |"
        )
    lines += [
        "",
        "\u2605 (bold): the best policy of the field (highest success, then fewest collisions; ties all "
        "marked). setting: the law's control period (``@dt=`` cells fly the same 100 s at that period); "
        "`law:X@best` repeats the better setting of law X on that field.",
        "",
        "min clearance: the smallest over the episodes (0 after a collision); path ratio and time to goal: "
        "successful episodes; cost: steps with clearance below r_avoid per episode; decision: predict time per "
        "vehicle-step (one batched call for the cell's envs, divided by their number).",
        "",
        "Fields of several vehicles ("
        + ", ".join(f"{c.label}: {c.vehicles} vehicles, layout {c.layout}" for c in cases if c.vehicles > 1)
        + "): every vehicle flies the "
        "same policy, each seeing the others only through its radar (a shipped agent trained as a policy shared "
        "by several vehicles records their number as `vehicles` in its json; the others were trained alone); "
        "n counts vehicle flights (episodes x vehicles), and 'of which vehicle' is the share of flights that "
        "ended in a contact with another vehicle (counted in 'collision' too). The flights of one episode "
        "are not independent (a contact ends two of them), so their interval is narrower than it should "
        "be."
        if any(c.vehicles > 1 for c in cases)
        else "",
        "",
    ]
    tg = targets(summary) if scope.judged else []
    if tg:
        lines += [
            "**Targets per field** (best law at any of its settings, best learned or shielded "
            "policy; success [95% Wilson], collisions). Rule: " + TARGET_RULE + ".",
            "",
            "| field | best law | success | coll. | best learned | success | coll. | gap (needed) | met |",
            "|---|---|---|---|---|---|---|---|---|",
        ]
        for t in tg:
            lines.append(
                f"| {t['field']} | {t['best_law']} | {fmt_cell(t['law_success'], True)} [{fmt_cell(t['law_lo'], True)}, "
                f"{fmt_cell(t['law_hi'], True)}] | {fmt_cell(t['law_collision'], True)} | {t['best_learned']} | "
                f"{fmt_cell(t['learned_success'], True)} [{fmt_cell(t['learned_lo'], True)}, {fmt_cell(t['learned_hi'], True)}] | "
                f"{fmt_cell(t['learned_collision'], True)} | {t['gap_points']:+.0f} (>= {t['needed_points']:+.0f}) | "
                f"{'yes' if t['met'] else 'NO'} |"
            )
        lines.append("")
    elif not scope.judged:
        lines += [
            "No target verdicts: the targets are judged on the default suite as it is, with every law and "
            "shipped agent (`radar-avoid bench`, optionally with `--run`), not on a narrowed or custom suite.",
            "",
        ]
    if aim and scope.judged:
        lines += [
            f"**Aim (dense forest, {DENSE_FOREST})**: best learned/shielded `{aim['best_learned']}` "
            f"{100 * aim['best_learned_success']:.0f}% success ({100 * aim['best_learned_collision']:.0f}% collisions) vs best "
            f"law `{aim['best_law']}` {100 * aim['best_law_success']:.0f}% ({100 * aim['best_law_collision']:.0f}% collisions): "
            f"{aim['gap_points']:+.0f} points -> aim {'MET' if aim['met'] else 'NOT met'} "
            "(needs >= +10 points at no higher collision rate).",
            "",
        ]
    if scope.judged:
        lines += markdown_sections(allround(summary), held_out(summary, case_families(cases), trained or {}))
    lines += shield_tables(summary)
    notes = field_notes(summary, cases)
    if notes:
        lines += [
            "**Fields that defeat a law, and why** (from the field and the radar's configuration):",
            "",
            *notes,
            "",
        ]
    return "\n".join(lines)


def _count_cell(s: Optional[dict]) -> str:
    """``"94% [72, 99], 0 coll."``: a summary row's success with its interval and its collision count."""
    if s is None:
        return "-"
    n = int(s["episodes"])
    return (
        f"{100 * s['success']:.0f}% [{100 * s['success_lo']:.0f}, {100 * s['success_hi']:.0f}], "
        f"{round(s['collision'] * n)} coll."
    )


def _share(k: int, of: int) -> str:
    """``"26 (54%)"``: a count and its share of ``of`` (``"-"`` when there is none)."""
    return f"{k} ({100 * k / of:.0f}%)" if of else "-"


def shield_tables(summary: list[dict]) -> list[str]:
    """bench.md's "The memory shield, measured": each shipped agent as shipped (``agent:``), through eqs.
    6-8 at run time (``shielded:``, for an agent trained without them) and with the memory shield
    (``memshield:``), summed over the fields it flies, then per field; [] without agents."""
    by = {(s["field"], s["policy"]): s for s in summary}
    fields = list(dict.fromkeys(s["field"] for s in summary))
    names = list(dict.fromkeys(s["policy"].split(":", 1)[1] for s in summary if s["policy"].startswith("agent:")))
    if not names:
        return []
    lines = [
        "**The memory shield, measured** (each shipped agent on the fields of its dimension: as shipped, "
        "through eqs. 6-8 at run time where it was trained without them, and with the memory shield; "
        "successes and collisions summed over the fields, n = flights):",
        "",
        "| agent | n | success as shipped | collisions as shipped | success with memory shield | "
        "collisions with memory shield |",
        "|---|---|---|---|---|---|",
    ]

    def counts(rows: list[dict]) -> tuple[int, int, int]:
        n = sum(int(r["episodes"]) for r in rows)
        return (
            n,
            sum(round(r["success"] * r["episodes"]) for r in rows),
            sum(round(r["collision"] * r["episodes"]) for r in rows),
        )

    for a in names:
        plain = [by[(f, f"agent:{a}")] for f in fields if (f, f"agent:{a}") in by]
        mem = [by[(f, f"memshield:{a}")] for f in fields if (f, f"memshield:{a}") in by]
        n, ok, hit = counts(plain)
        m_n, m_ok, m_hit = counts(mem)
        lines.append(f"| {a} | {n} | {_share(ok, n)} | {_share(hit, n)} | {_share(m_ok, m_n)} | {_share(m_hit, m_n)} |")
    lines += [
        "",
        "| field | n | agent | as shipped | + eqs. 6-8 at run time | + memory shield |",
        "|---|---|---|---|---|---|",
    ]
    for f in fields:
        for a in names:
            plain = by.get((f, f"agent:{a}"))
            if plain is None:
                continue
            lines.append(
                f"| {f} | {plain['episodes']} | {a} | {_count_cell(plain)} | {_count_cell(by.get((f, f'shielded:{a}')))} | "
                f"{_count_cell(by.get((f, f'memshield:{a}')))} |"
            )
    lines.append("")
    return lines


def _csv_text(rows: list[dict]) -> str:
    """CSV text of dict rows (the union of their keys as the header); "" for no rows."""
    import io

    if not rows:
        return ""
    keys: list[str] = []
    for r in rows:
        keys += [k for k in r if k not in keys]
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=keys)
    w.writeheader()
    w.writerows(rows)
    return buf.getvalue()


_COLORS = [
    "#1f77b4",
    "#ff7f0e",
    "#2ca02c",
    "#d62728",
    "#9467bd",
    "#8c564b",
    "#e377c2",
    "#7f7f7f",
    "#bcbd22",
    "#17becf",
    "#000000",
    "#aa3377",
]


def plot(summary: list[dict], cases: list[Case], outp: Path) -> list[Path]:
    """success against density per policy, one panel per family; SVG always, PNG with matplotlib."""
    fams = sorted({c.family for c in cases if c.family})
    panels = []
    for fam in fams:
        labels = {c.label: c.density for c in cases if c.family == fam}
        curves: dict[str, list[tuple[float, float, float, float]]] = {}
        for s in summary:
            if s["field"] in labels and not s["policy"].endswith("@best"):
                curves.setdefault(s["policy"], []).append(
                    (labels[s["field"]], s["success"], s["success_lo"], s["success_hi"])
                )
        panels.append((fam, {k: sorted(v) for k, v in curves.items()}))
    written = []
    if not panels:
        return written
    # ---- SVG (no dependency)
    W, H, pad = 460, 320, 50
    svg = [
        f'<svg xmlns="http://www.w3.org/2000/svg" width="{W * len(panels)}" height="{H + 20 * 8}" font-family="sans-serif" font-size="11">',
        '<rect width="100%" height="100%" fill="white"/>',
    ]
    for pi, (fam, curves) in enumerate(panels):
        x0 = pi * W
        xs = [p[0] for c in curves.values() for p in c]
        xmin, xmax = (min(xs), max(xs)) if xs else (0, 1)
        if xmax == xmin:
            xmax = xmin + 1
        X = lambda x: x0 + pad + (x - xmin) / (xmax - xmin) * (W - 2 * pad)  # noqa: E731
        Y = lambda y: H - pad + (pad - H + pad) * y  # noqa: E731  (y in [0, 1])
        svg.append(
            f'<text x="{x0 + W / 2}" y="18" text-anchor="middle" font-size="13">success vs density: {fam}</text>'
        )
        svg.append(f'<line x1="{X(xmin)}" y1="{Y(0)}" x2="{X(xmax)}" y2="{Y(0)}" stroke="black"/>')
        svg.append(f'<line x1="{X(xmin)}" y1="{Y(0)}" x2="{X(xmin)}" y2="{Y(1)}" stroke="black"/>')
        for t in (0, 0.25, 0.5, 0.75, 1.0):
            svg.append(f'<text x="{X(xmin) - 5}" y="{Y(t) + 4}" text-anchor="end">{int(100 * t)}%</text>')
        for x in sorted(set(xs)):
            svg.append(f'<text x="{X(x)}" y="{Y(0) + 14}" text-anchor="middle">{x:g}</text>')
        svg.append(f'<text x="{x0 + W / 2}" y="{H - 12}" text-anchor="middle">density</text>')
        for ci, (name, pts) in enumerate(sorted(curves.items())):
            col = _COLORS[ci % len(_COLORS)]
            d = " ".join(f"{X(x):.1f},{Y(y):.1f}" for x, y, _, _ in pts)
            dash = ' stroke-dasharray="5,3"' if name.startswith("law:") else ""
            svg.append(f'<polyline points="{d}" fill="none" stroke="{col}" stroke-width="2"{dash}/>')
            for x, y, lo, hi in pts:
                svg.append(
                    f'<line x1="{X(x):.1f}" y1="{Y(lo):.1f}" x2="{X(x):.1f}" y2="{Y(hi):.1f}" stroke="{col}" stroke-opacity="0.4"/>'
                )
                svg.append(f'<circle cx="{X(x):.1f}" cy="{Y(y):.1f}" r="3" fill="{col}"/>')
            svg.append(f'<text x="{x0 + pad}" y="{H + 12 + 14 * ci}" fill="{col}">{name}</text>')
    svg.append("</svg>")
    p = outp / "success_vs_density.svg"
    atomic_write_text(p, "\n".join(svg))
    written.append(p)
    try:  # one style per policy, legend outside the panels, success in % with its Wilson interval
        from radar_avoid_gym.figures.plots import success_vs_density_figure

        fig = success_vs_density_figure(panels, episodes=[int(s["episodes"]) for s in summary if "episodes" in s])
    except ImportError:  # no matplotlib: the SVG only
        return written
    atomic_save(outp / "success_vs_density.png", lambda buf: fig.savefig(buf, format="png", dpi=100))
    written.append(outp / "success_vs_density.png")
    return written


def build_parser() -> argparse.ArgumentParser:
    p = OneLineParser(
        prog="radar-avoid bench",
        description="benchmark reactive laws, shipped agents and the shielded policy",
        epilog="Each finished cell is saved at once in OUT/cells/; a rerun into the same folder continues from the "
        "finished cells (--fresh runs them all again).",
    )
    p.add_argument("--out", default="out/bench", help="output folder (default out/bench)")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--full", action="store_true", help="the full suite (more densities and seeds; longer)")
    g.add_argument("--tiny", action="store_true", help="a tiny suite (tests)")
    p.add_argument(
        "--seeds",
        type=int_in(1, MAX_SEEDS),
        default=None,
        help=f"episodes per field, 1..{MAX_SEEDS} (default: the suite's)",
    )
    p.add_argument(
        "--workers",
        type=_workers_arg,
        default=min(2, max_workers()),
        help=f"worker processes, 1..{max_workers()} (the CPUs here; default: min(2, CPUs))",
    )
    p.add_argument(
        "--run",
        action="append",
        default=[],
        metavar="LABEL=DIR",
        type=_run_arg,
        help="also bench a training output folder under the name LABEL (repeatable)",
    )
    p.add_argument("--no-laws", action="store_true", help="skip the reactive laws")
    p.add_argument("--no-agents", action="store_true", help="skip the shipped agents")
    p.add_argument(
        "--only",
        nargs="+",
        default=None,
        metavar="NAME",
        help="only policies whose name contains one of these (e.g. law:safe agent:)",
    )
    p.add_argument(
        "--fields",
        nargs="+",
        default=None,
        metavar="LABEL",
        help="only fields whose label contains one of these (e.g. forest wall)",
    )
    r = p.add_mutually_exclusive_group()
    r.add_argument(
        "--resume",
        action="store_true",
        help=RESUME_HELP.format(
            what="bench",
            record="records (the finished cells in --out)",
            settings="suite, --fields, --seeds, --only, --no-laws, --no-agents, --run",
        ),
    )
    r.add_argument("--fresh", action="store_true", help="ignore the finished cells in --out and run every cell again")
    p.add_argument(
        "--trust-pickle",
        action="store_true",
        help="accept, in a --run folder, an old vecnormalize.pkl and a model zip or RLlib checkpoint without "
        "a model record (they are unpickled, which can run code; a warning is issued): only for files "
        "you trust",
    )
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar, no per-cell lines, no table")
    p.add_argument(
        "--ray",
        default=None,
        metavar="ADDRESS",
        help="run the cells as Ray tasks: 'local' (start Ray "
        "here), 'auto' (RAY_ADDRESS / this node's cluster) or HOST:PORT (needs the ray extra)",
    )
    return p


def _run_arg(text: str) -> tuple[str, str]:
    label, sep, d = text.partition("=")
    if not sep or not label or not d:
        raise argparse.ArgumentTypeError(f"expected LABEL=DIR, got {text!r}")
    if not (Path(d) / "train_meta.json").is_file():
        raise argparse.ArgumentTypeError(f"{d!r} is not a training output folder (no train_meta.json)")
    return label, d


def main(argv: Optional[Sequence[str]] = None) -> int:
    parser = build_parser()
    a = parser.parse_args(list(sys.argv[1:] if argv is None else argv))
    runs = dict(a.run)
    kind = "full" if a.full else "tiny" if a.tiny else "default"
    executor = None
    if a.ray is not None:  # Ray is optional: imported only here
        from .distributed import make_executor

        executor = make_executor(a.ray)
    try:
        bench(
            a.out,
            kind,
            a.seeds,
            a.workers if executor is None else executor.workers,
            runs,
            not a.no_laws,
            not a.no_agents,
            a.only,
            verbose=not a.quiet,
            fields=a.fields,
            fresh=a.fresh,
            executor=executor,
            trust_pickle=a.trust_pickle,
            resume=a.resume,
        )
    except (ValueError, OSError) as e:
        parser.exit(2, f"{parser.prog}: error: {one_line(e)}\n")
    finally:
        if executor is not None:
            executor.shutdown(cancel_futures=True)
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
