"""``radar-avoid ablation``: algorithm, memory and shield, side by side at equal budgets.

Every *variant* (a row name -> the arguments of ``radar-avoid train``, :data:`VARIANTS`) is trained
on each *field* (a :class:`~.bench.Case` of the default bench suite, taken by label, so that its
env kwargs are the bench's) alone: seed 0, no curriculum, the same ``--timesteps`` budget for every
variant, ``n_envs`` from the hyperparameter YAMLs. Each trained run is then evaluated twice on the
bench's held-out seeds (from :data:`~.bench.BENCH_SEED_BASE`), through the bench's own cell code
(:class:`~.bench.CellJob`, :func:`~.bench.run_cell`): as trained (the bench's ``run:`` policy,
``agent`` in the table) and through the memory shield at run time (``memshield-run:``,
``memshield``). Success comes with its 95% Wilson interval (:func:`~.bench.summarize_cell`).

Adding a row is one line of :data:`VARIANTS` (e.g. ``"residual-turn": "--algo ppo --frame-stack 4
--residual turn"``); the columns algo / memory / train shield are read from the parsed arguments.

Output folder ``--out`` (default ``ablation-out/``)::

    runs/<field>__<variant>__<hash>/    the training run (radar-avoid train --out; its own checkpoints)
    runs/<field>__<variant>__<hash>.json the record of a finished run: command, args, seed, budget,
                                         train wall time, n_envs (written last: its presence = done)
    cells/                               each evaluated cell (the bench's format and keys)
    ablation.json, ablation.md           rewritten (as one set, atomically) after every run and cell

Crash-safe and resumable like the bench: a rerun into the same folder skips the finished runs and
cells (a run killed mid-way continues from its newest checkpoint, ``train --resume``); ``--fresh``
trains and evaluates everything again. The run's folder name holds a hash of its arguments and of
the hyperparameter files, so another budget or changed hyperparameters train a new run; a cell's
key holds the sha256 of the model files (the bench's), so a retrained model is evaluated again.

One training process at a time, torch on ``--threads`` threads (default 1; ``OMP_NUM_THREADS`` /
``MKL_NUM_THREADS`` are set to it when unset): the numbers are meant to be reproduced on a small,
shared machine.
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import json
import math
import os
import platform
import shlex
import sys
import time
from pathlib import Path
from typing import Any, Optional, Sequence

from radar_avoid_gym.argtypes import OneLineParser, count_text, int_in, one_line

#: row name -> the arguments of ``radar-avoid train`` (everything but env, field, budget, seed and output,
#: which the ablation sets alike for every row). Adding a row is one line.
VARIANTS: dict[str, str] = {
    "ppo": "--algo ppo",
    "ppo-fs4": "--algo ppo --frame-stack 4",
    "sac-fs4": "--algo sac --frame-stack 4",
    "recurrent-ppo": "--algo recurrent-ppo",
    "ppo-fs4-shield": "--algo ppo --frame-stack 4 --shield",
    "residual-turn": "--algo ppo --frame-stack 4 --residual turn",
    "ppo-fs8": "--algo ppo --frame-stack 8",
}
#: the rows a run without ``--variants`` trains (``ppo-fs8`` is asked for by name: the memory
#: rows on moving fields)
DEFAULT_VARIANTS = ("ppo", "ppo-fs4", "sac-fs4", "recurrent-ppo", "ppo-fs4-shield", "residual-turn")
#: the fields of the table: labels of :func:`~.bench.suite` ``("default")``
FIELDS = ("forest-dense", "village-3D")
DEFAULT_TIMESTEPS = 400_000
DEFAULT_EPISODES = 32
#: bounds of the budget (``radar-avoid train``'s), of the episodes per cell and of torch's threads
MAX_TIMESTEPS = 10**10
MAX_EPISODES = 10_000
MAX_THREADS = 256
SEED = 0
#: how each trained run is evaluated: table name -> the bench's policy kind (``<kind>:<label>``)
EVAL_MODES = {"agent": "run", "memshield": "memshield-run"}
RESULT_FILES = ("ablation.md", "ablation.json")
RUNS_DIR = "runs"
CELLS_DIR = "cells"


# ----------------------------------------------------------------------------------- plan
@dataclasses.dataclass(frozen=True)
class Run:
    """One training run: a variant on a field."""

    variant: str
    variant_args: str  #: the row's own train arguments (its entry of the variant table)
    case: Any  #: the bench's Case (with this ablation's episode count as ``seeds``)
    args: tuple  #: the full ``radar-avoid train`` argv (without --resume/--force)
    parsed: dict  #: algo, frame_stack, shield, n_envs of the parsed args (n_envs None: the YAML's)
    key: str  #: hash of args and hyperparameter files

    @property
    def name(self) -> str:
        return f"{self.case.label}__{self.variant}__{self.key}"

    def dir(self, outp: Path) -> Path:
        return outp / RUNS_DIR / self.name

    def record_path(self, outp: Path) -> Path:
        return outp / RUNS_DIR / f"{self.name}.json"


class Interrupted(RuntimeError):
    """Training stopped by SIGINT/SIGTERM (its checkpoint is saved; a rerun continues): ``code`` = 128 + signal."""

    def __init__(self, message: str, code: int) -> None:
        super().__init__(message)
        self.code = code


def _arg_error(msg: str) -> None:
    raise ValueError(msg)


def _train_parser() -> argparse.ArgumentParser:
    from .train import build_parser

    p = build_parser()
    p.error = _arg_error  # type: ignore[method-assign]  (a ValueError, not an exit)
    return p


def _env_kwargs_args(kwargs: dict) -> list[str]:
    return [f"{k}:{v!r}" for k, v in kwargs.items()]


def _hyperparams_hash(algo: str) -> str:
    from importlib import resources

    from .settings import hyperparams_path

    h = hashlib.sha256()
    for p in (
        hyperparams_path(algo),
        Path(str(resources.files("radar_avoid_gym.training") / "hyperparams" / "radar_avoid.yml")),
    ):
        h.update(p.name.encode())
        h.update(p.read_bytes())
    return h.hexdigest()


def make_run(variant: str, variant_args: str, case: Any, timesteps: int, seed: int = SEED) -> Run:
    """The training run of ``variant`` on ``case``: its argv, checked by ``train``'s own parser.

    :raises ValueError: arguments ``train`` does not accept, or that set what the ablation sets.
    """
    own = shlex.split(variant_args)
    fixed = {
        "--env",
        "--env-kwargs",
        "--timesteps",
        "--seed",
        "--out",
        "--curriculum",
        "--no-curriculum",
        "--resume",
        "--force",
        "--eval-freq",
    }
    clash = sorted({a.split("=", 1)[0] for a in own} & fixed)
    if clash:
        raise ValueError(
            f"--variants: variant {variant!r} sets {', '.join(clash)}, which the ablation sets for every row"
        )
    argv = [*own, "--env", case.env_id]
    if case.kwargs:
        argv += ["--env-kwargs", *_env_kwargs_args(case.kwargs)]
    # the field alone (no curriculum), the same budget for every row, one evaluation during training (at
    # the end: the ablation evaluates model.zip on the bench seeds, the EvalCallback's choice is unused)
    argv += [
        "--no-curriculum",
        "--timesteps",
        str(timesteps),
        "--seed",
        str(seed),
        "--eval-freq",
        str(timesteps),
        "--no-progress",
        "--no-tensorboard",
        "-v",
        "0",
    ]
    try:
        a = _train_parser().parse_args([*argv, "--out", "-"])
    except ValueError as e:
        raise ValueError(f"--variants: variant {variant!r} ({variant_args!r}): {e}") from None
    if a.backend != "sb3":
        raise ValueError(f"--variants: variant {variant!r}: only the sb3 backend is supported")
    _check_variant(variant, variant_args, [*argv, "--out", "-"])
    parsed = {"algo": a.algo, "frame_stack": int(a.frame_stack or 0), "shield": bool(a.shield), "n_envs": a.n_envs}
    h = hashlib.sha256(json.dumps({"argv": argv, "hyperparams": _hyperparams_hash(a.algo)}).encode()).hexdigest()[:10]
    return Run(variant, variant_args, case, tuple(argv), parsed, h)


def _check_variant(variant: str, variant_args: str, argv: list) -> None:
    """Every check ``radar-avoid train`` runs before training (:func:`.train.validate_args`), on a variant's argv."""
    import contextlib
    import io

    from .train import validate_args

    err = io.StringIO()
    try:
        with contextlib.redirect_stderr(err):
            validate_args(argv)
    except SystemExit:
        msg = err.getvalue().strip().splitlines()[-1:] or ["invalid arguments"]
        raise ValueError(
            f"--variants: variant {variant!r} ({variant_args!r}): {msg[0].split('error: ', 1)[-1]}"
        ) from None


def select_cases(fields: Optional[Sequence[str]], episodes: int, suite_kind: str = "default") -> list:
    """The bench cases of ``fields`` (labels of the suite), each with ``episodes`` seeds.

    :raises ValueError: an unknown or repeated label, or none.
    """
    from .bench import suite

    cases = {c.label: c for c in suite(suite_kind)}
    fields = _check_names(
        "--fields", FIELDS if fields is None else fields, cases, f"field label of the {suite_kind} bench suite"
    )
    return [dataclasses.replace(cases[f], seeds=episodes) for f in fields]


def _check_names(option: str, names: Sequence[str], known: Any, what: str) -> list[str]:
    """``names`` as a list if it is non-empty, every name is in ``known`` and none repeats; else a ``ValueError``."""
    names = list(names)
    if not names:
        raise ValueError(f"{option}: give at least one {what} (or leave the option out)")
    for n in names:
        if n not in known:
            raise ValueError(f"{option}: {n!r} is no {what}; known: {', '.join(known)}")
    if len(set(names)) != len(names):
        raise ValueError(f"{option}: a name is given twice: {' '.join(names)}")
    return names


def select_variants(variants: Optional[Sequence[str]], table: Optional[dict] = None) -> dict[str, str]:
    if table is None:
        table, default = VARIANTS, DEFAULT_VARIANTS
    else:
        default = tuple(table)
    names = _check_names("--variants", default if variants is None else variants, table, "variant")
    return {v: table[v] for v in names}


def memory_label(parsed: dict) -> str:
    parts = []
    if parsed["algo"] == "recurrent-ppo":
        parts.append("LSTM")
    if parsed["frame_stack"] > 1:
        parts.append(f"frame stack {parsed['frame_stack']}")
    return " + ".join(parts) or "none"


def shield_label(parsed: dict, mode: str) -> str:
    parts = ["trained with eqs. 6-8"] if parsed["shield"] else []
    if mode == "memshield":
        parts.append("memory shield")
    return " + ".join(parts) or "none"


def cell_job(run: Run, mode: str, outp: Path, batch: int = 64):
    from .bench import CellJob

    return CellJob(f"{EVAL_MODES[mode]}:{run.variant}", run.case, ((run.variant, str(run.dir(outp))),), batch)


# ----------------------------------------------------------------------------------- training
def _set_threads(threads: int) -> None:
    for var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(var, str(threads))
    try:
        import torch

        torch.set_num_threads(threads)  # train() keeps min(2, this)
    except Exception:  # noqa: BLE001
        pass


def load_record(run: Run, outp: Path) -> Optional[dict]:
    """The record of a finished ``run`` (None when absent, unreadable, of other args, or its model is gone)."""
    from radar_avoid_gym.jsonio import read_json

    try:
        rec = read_json(run.record_path(outp), expect=dict)
    except (OSError, ValueError):
        return None
    if not isinstance(rec, dict) or rec.get("args") != list(run.args) or not (run.dir(outp) / "model.zip").is_file():
        return None
    return rec


def train_run(run: Run, outp: Path, fresh: bool = False, log: Any = print) -> dict:
    """Train ``run`` (``radar-avoid train`` in this process), write and return its record.

    A folder left by a killed run continues from its newest checkpoint; ``fresh`` starts over.
    :raises RuntimeError: training failed or was stopped by a signal (the checkpoint stays; a rerun continues).
    """
    from radar_avoid_gym.atomic import atomic_write_json, check_no_linked_dirs

    from . import train as train_mod

    d = check_no_linked_dirs(run.dir(outp), outp, "ablation --out")  # (a planted link would take the run elsewhere)
    argv = [*run.args, "--out", str(d)]
    if fresh:
        tries = [["--force"]]
    elif (d / "checkpoints").is_dir() and any((d / "checkpoints").glob("rl_model_*_steps.json")):
        tries = [["--resume"], ["--force"]]  # continue; a checkpoint that cannot be resumed: start over
    else:
        tries = [["--force"]] if (d / "run.json").exists() else [[]]
    rc: Any = None
    for extra in tries:
        log(f"training {run.variant} on {run.case.label}: radar-avoid train {shlex.join(argv + extra)}")
        try:
            rc = train_mod.main(argv + extra)
        except SystemExit as e:  # train's parser or its one-line error
            rc = e.code
        if rc == 0:
            break
        if isinstance(rc, int) and rc > 128:  # stopped by a signal, checkpoint saved
            raise Interrupted(
                f"training {run.variant} on {run.case.label} stopped by signal {rc - 128}; "
                "rerun the same command to continue from its checkpoint",
                rc,
            )
    if rc != 0:
        raise RuntimeError(f"training {run.variant} on {run.case.label} failed (exit {rc}); see the messages above")
    from radar_avoid_gym.jsonio import read_json

    meta = read_json(d / "train_meta.json", expect=dict)
    rec = {
        "variant": run.variant,
        "field": run.case.label,
        "env_id": run.case.env_id,
        "env_kwargs": run.case.kwargs,
        "command": "radar-avoid train " + shlex.join(argv),
        "args": list(run.args),
        "variant_args": run.variant_args,
        "algo": meta["algo"],
        "frame_stack": meta["frame_stack"],
        "shield": meta["shield"],
        "seed": meta["seed"],
        "budget": meta["target_timesteps"],
        "timesteps": meta["timesteps"],
        "n_envs": meta["n_envs"],
        "train_wall_s": meta["train_wall_s_total"],
        "sessions": len(meta.get("sessions") or []),
        "backend": meta["backend"],
        "run_dir": str(d),
        "torch_threads": _torch_threads(),
    }
    atomic_write_json(run.record_path(outp), rec, root=outp, indent=1)
    return rec


def _torch_threads() -> Optional[int]:
    try:
        import torch

        return int(torch.get_num_threads())
    except Exception:  # noqa: BLE001
        return None


# ----------------------------------------------------------------------------------- table
def machine_note(threads: int) -> str:
    return (
        f"{os.cpu_count()} CPU cores ({platform.machine()}), one training process at a time, torch {threads} thread(s)"
    )


def summarize(runs: list[Run], records: dict[str, dict], cells: dict[tuple, dict]) -> list[dict]:
    """One row per (field, variant, evaluation mode), in plan order; rows without a cell yet are left out."""
    from .bench import summarize_cell

    rows = []
    for r in runs:
        rec = records.get(r.name)
        for mode in EVAL_MODES:
            cell = cells.get((r.name, mode))
            if cell is None:
                continue
            rows.append(
                {
                    "field": r.case.label,
                    "env_id": r.case.env_id,
                    "variant": r.variant,
                    "algo": r.parsed["algo"],
                    "memory": memory_label(r.parsed),
                    "shield": shield_label(r.parsed, mode),
                    "mode": mode,
                    "policy": cell["key"]["policy"],
                    **summarize_cell(cell["rows"]),
                    "train_wall_s": rec["train_wall_s"] if rec else math.nan,
                    "n_envs": rec["n_envs"] if rec else None,
                    "budget": rec["budget"] if rec else None,
                }
            )
    return rows


def markdown(
    rows: list[dict], cases: list, timesteps: int, seed: int, episodes: int, note: str, done: int, total: int
) -> str:
    from radar_avoid_gym.stats import fmt_cell as fmt

    from .seeds import BENCH_SEED_BASE

    fields = "; ".join(f"{c.label} = {c.env_id} {json.dumps(c.kwargs)}" for c in cases)
    lines = [
        f"Budget {timesteps:,} env steps per run (training seed {seed}, each field alone, no curriculum; "
        f"n_envs from the YAMLs); evaluation on the bench seeds {BENCH_SEED_BASE:,}..{BENCH_SEED_BASE + episodes - 1:,} "
        f"({episodes} episodes per cell, 2000-step limit), success with its 95% Wilson interval; "
        f"machine: {note}. Fields: {fields}.",
        "",
    ]
    if done < total:
        lines += [f"**Partial: {done} of {total} cells finished** (rerun the same command to continue).", ""]
    lines += [
        "| field | variant | algo | memory | shield | n | success [95% CI] | collision | timeout | "
        "train wall s | n_envs |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for s in rows:
        lines.append(
            f"| {s['field']} | {s['variant']} | {s['algo']} | {s['memory']} | {s['shield']} | {s['episodes']} | "
            f"{fmt(s['success'], True)} [{fmt(s['success_lo'], True)}, {fmt(s['success_hi'], True)}] | "
            f"{fmt(s['collision'], True)} | {fmt(s['timeout'], True)} | {fmt(s['train_wall_s'], nd=0)} | "
            f"{s['n_envs'] if s['n_envs'] is not None else '-'} |"
        )
    lines.append("")
    return "\n".join(lines)


def _write_results(
    outp: Path,
    runs: list[Run],
    records: dict,
    cells: dict,
    cases: list,
    timesteps: int,
    seed: int,
    episodes: int,
    note: str,
    wall: float,
) -> dict:
    from radar_avoid_gym.atomic import atomic_write_set, json_text

    rows = summarize(runs, records, cells)
    total = len(runs) * len(EVAL_MODES)
    md = markdown(rows, cases, timesteps, seed, episodes, note, len(cells), total)
    res = {
        "budget": timesteps,
        "seed": seed,
        "episodes": episodes,
        "machine": note,
        "wall_s": wall,
        "fields": [{"label": c.label, "env_id": c.env_id, "kwargs": c.kwargs, "seeds": c.seeds} for c in cases],
        "variants": {r.variant: r.variant_args for r in runs},
        "runs": [records[r.name] for r in runs if r.name in records],
        "rows": rows,
        "runs_done": sum(r.name in records for r in runs),
        "runs_total": len(runs),
        "cells_done": len(cells),
        "cells_total": total,
    }
    atomic_write_set(
        outp, {"ablation.md": md.encode(), "ablation.json": json_text(res, indent=2, default=str).encode()}
    )
    return res


# ----------------------------------------------------------------------------------- run
def plan(
    fields: Optional[Sequence[str]] = None,
    variants: Optional[Sequence[str]] = None,
    timesteps: int = DEFAULT_TIMESTEPS,
    episodes: int = DEFAULT_EPISODES,
    seed: int = SEED,
    suite_kind: str = "default",
    table: Optional[dict] = None,
) -> tuple[list, list[Run]]:
    """The fields and the runs (field-major, in variant order) of an ablation.

    :raises ValueError: bad input, named by its parameter.
    """
    for name, v, hi in (("--timesteps", timesteps, MAX_TIMESTEPS), ("--episodes", episodes, MAX_EPISODES)):
        if isinstance(v, bool) or not isinstance(v, int) or not 1 <= v <= hi:
            raise ValueError(f"{name} must be an integer in [1, {count_text(hi)}], got {v!r:.80}")
    cases = select_cases(fields, episodes, suite_kind)
    chosen = select_variants(variants, table)
    return cases, [make_run(v, args, c, timesteps, seed) for c in cases for v, args in chosen.items()]


def ablation(
    out: str = "ablation-out",
    fields: Optional[Sequence[str]] = None,
    variants: Optional[Sequence[str]] = None,
    timesteps: int = DEFAULT_TIMESTEPS,
    episodes: int = DEFAULT_EPISODES,
    fresh: bool = False,
    seed: int = SEED,
    threads: int = 1,
    suite_kind: str = "default",
    verbose: bool = True,
    table: Optional[dict] = None,
) -> dict:
    """Train every variant on every field, evaluate each twice, write the table (see the module doc).

    Returns the content of ``ablation.json`` plus ``trained`` and ``evaluated``: the runs trained
    and the cells evaluated by this call (a rerun of a finished ablation: both empty).

    :param suite_kind: the bench suite the field labels come from (``"tiny"`` for tests).
    :param table: variant table (default :data:`VARIANTS`).
    :raises ValueError: bad input, named by its parameter.
    """
    from radar_avoid_gym.atomic import atomic_write_json, check_writable, real_dir, remove_stale_temps

    from .bench import cell_path, load_cell, run_cell

    if isinstance(threads, bool) or not isinstance(threads, int) or not 1 <= threads <= MAX_THREADS:
        raise ValueError(f"--threads must be an integer in [1, {MAX_THREADS}], got {threads!r:.80}")
    cases, runs = plan(fields, variants, timesteps, episodes, seed, suite_kind, table)
    outp = Path(out)
    for sub in (outp, outp / RUNS_DIR, outp / CELLS_DIR):
        if sub != outp:  # (--out itself may be a link: the user's choice; nothing below it may be)
            real_dir(sub, outp, "ablation --out")
        check_writable(sub, "ablation --out")
        remove_stale_temps(sub)  # left by a killed write
    _set_threads(threads)
    note = machine_note(threads)
    say = print if verbose else (lambda *a, **k: None)
    t0 = time.perf_counter()
    records: dict[str, dict] = {}
    cells: dict[tuple, dict] = {}
    if not fresh:
        for r in runs:
            rec = load_record(r, outp)
            if rec is None:
                continue
            records[r.name] = rec
            for mode in EVAL_MODES:
                job = cell_job(r, mode, outp)
                cell = load_cell(cell_path(outp, job), job, log=_warn)  # a broken cell: a warning, evaluated again
                if cell is not None:
                    cells[(r.name, mode)] = cell
        if records:
            say(
                f"resuming: {len(records)} of {len(runs)} runs and {len(cells)} of {len(runs) * len(EVAL_MODES)} "
                f"cells already finished in {outp}"
            )

    def write() -> dict:
        return _write_results(
            outp, runs, records, cells, cases, timesteps, seed, episodes, note, time.perf_counter() - t0
        )

    res = write()
    trained, evaluated = [], []
    for r in runs:
        if r.name not in records:
            records[r.name] = train_run(r, outp, fresh=fresh, log=say)
            trained.append(r.name)
            say(
                f"  trained {r.variant} on {r.case.label}: {records[r.name]['timesteps']:,} steps, "
                f"{records[r.name]['train_wall_s']:.0f} s, n_envs {records[r.name]['n_envs']}"
            )
            write()
        for mode in EVAL_MODES:
            if (r.name, mode) in cells:
                continue
            job = cell_job(r, mode, outp)
            cell = dict(run_cell(job), key=job.key)
            atomic_write_json(cell_path(outp, job), cell, root=outp, default=str)  # as the bench stores a finished cell
            cells[(r.name, mode)] = cell
            evaluated.append(f"{r.name}:{mode}")
            k = sum(bool(x["success"]) for x in cell["rows"])
            say(f"  {mode:9s} {r.variant:14s} {r.case.label:14s} {k}/{len(cell['rows'])}  ({cell['wall_s']:.1f} s)")
            res = write()
    res = write()
    if verbose:
        print((outp / "ablation.md").read_text())
    return {**res, "trained": trained, "evaluated": evaluated}


def _warn(msg: str) -> None:
    print(f"radar-avoid ablation: warning: {msg}", file=sys.stderr, flush=True)


def build_parser() -> argparse.ArgumentParser:
    p = OneLineParser(
        prog="radar-avoid ablation",
        description="PPO against SAC and recurrent PPO, frame stack against none, memory shield against none, "
        "on the dense forest and the 3D village, at equal budgets",
        epilog="Each finished run and cell is saved at once under OUT; a rerun into the same folder continues "
        f"(--fresh starts over). Variants: {'; '.join(f'{k} = {v}' for k, v in VARIANTS.items())}.",
    )
    p.add_argument("--out", default="ablation-out", help="output folder (default ablation-out)")
    p.add_argument(
        "--fields",
        nargs="+",
        default=None,
        metavar="LABEL",
        help=f"fields: labels of the default bench suite (default: {' '.join(FIELDS)})",
    )
    p.add_argument(
        "--variants",
        nargs="+",
        default=None,
        metavar="NAME",
        help=f"rows (default: {' '.join(DEFAULT_VARIANTS)}; known: {' '.join(VARIANTS)})",
    )
    p.add_argument(
        "--timesteps",
        type=int_in(1, MAX_TIMESTEPS),
        default=DEFAULT_TIMESTEPS,
        help=f"training budget of every run, env steps (default {DEFAULT_TIMESTEPS:,})",
    )
    p.add_argument(
        "--episodes",
        type=int_in(1, MAX_EPISODES),
        default=DEFAULT_EPISODES,
        help=f"evaluation episodes per cell, bench seeds (default {DEFAULT_EPISODES})",
    )
    p.add_argument(
        "--threads", type=int_in(1, MAX_THREADS), default=1, help=f"torch threads (default 1, at most {MAX_THREADS})"
    )
    r = p.add_mutually_exclusive_group()
    r.add_argument(
        "--resume",
        action="store_true",
        help="continue from the finished runs and cells in --out (what a rerun does anyway)",
    )
    r.add_argument("--fresh", action="store_true", help="train and evaluate every run again")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress lines, no table")
    return p


def validate_args(argv: Sequence[str]) -> tuple[argparse.Namespace, list, list]:
    """Parse ``radar-avoid ablation`` arguments and plan the runs (:func:`plan`), training nothing.

    Bad input exits with code 2 and one line ``radar-avoid ablation: error: ...``.
    :returns: the arguments, the fields and the runs.
    """
    parser = build_parser()
    a = parser.parse_args(list(argv))
    try:
        if not a.out.strip():
            raise ValueError("--out must name a folder, got ''")
        cases, runs = plan(a.fields, a.variants, a.timesteps, a.episodes)
    except (ValueError, TypeError, OSError) as e:
        parser.exit(2, f"{parser.prog}: error: {one_line(e)}\n")
    return a, cases, runs


def main(argv: Optional[Sequence[str]] = None) -> int:
    parser = build_parser()
    a, _, _ = validate_args(list(sys.argv[1:] if argv is None else argv))
    try:
        ablation(
            a.out, a.fields, a.variants, a.timesteps, a.episodes, fresh=a.fresh, threads=a.threads, verbose=not a.quiet
        )
    except Interrupted as e:
        print(f"{parser.prog}: {e}", file=sys.stderr)
        return e.code
    except (ValueError, OSError, RuntimeError) as e:
        parser.exit(2, f"{parser.prog}: error: {one_line(e)}\n")
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
