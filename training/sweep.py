"""``radar-avoid sweep SWEEP.yml --ray ADDRESS``: a grid or random search of training runs on Ray Tune.

Each trial is the existing training function -- :func:`.train.train` (``backend: sb3``) or
:func:`.rllib_backend.train_rllib` (``backend: rllib``) -- with its checkpoints and its
evaluation on held-out seeds during training; every evaluation's success rate is reported to
Tune (``eval_success``), and at the end the trained policy is evaluated on bench fields on
the held-out seeds of :data:`.agents.HELDOUT_SEED_BASE` (``heldout_success``). The sweep writes one
table of the trials and their held-out success (``sweep.md``, ``sweep.csv``).

The sweep file (YAML; an unknown key is an error)::

    name: ppo-2d-density          # experiment name: results in STORAGE/NAME/
    storage: out/sweeps           # storage path (default out/sweeps; --storage overrides)
    num_samples: 1                # repeats of the grid, each with fresh random draws
    max_concurrent: 2             # trials at once (default: as many as the CPUs allow)
    cpus_per_trial: 1
    search_seed: 0                # seed of the random draws (reproducible random search)
    metric: heldout_success       # how the table is sorted and the best trial chosen (or eval_success)
    train:                        # fixed keyword arguments of the training function
      backend: sb3                # or rllib
      algo: ppo
      env_id: RadarAvoid2D-v0
      timesteps: 50000
      env_kwargs: {density: 0.02}
    search:                       # parameter -> one of grid / choice / uniform / loguniform / randint
      seed: {grid: [0, 1]}
      env_kwargs.density: {grid: [0.01, 0.03]}          # a dotted key sets one entry of a dict argument
      hyperparams.learning_rate: {loguniform: [1.0e-4, 1.0e-3]}
    heldout:                      # the final evaluation of each trial
      suite: default              # a bench suite (tiny, default, full) ...
      fields: [forest-0.02]       # ... and fields of it with the trial's env id (default: all of them)
      episodes: 16                # episodes per field (default: the suite's)

Results: ``STORAGE/NAME/`` is Tune's experiment folder (its state, one folder per trial with
Tune's ``result.json``); each trial's training output is ``runs/<trial id>/`` beside them (the
usual ``train_meta.json``, checkpoints, ``eval/``, and ``trial_result.json``), benchable with
``radar-avoid bench --run``; ``sweep.md`` / ``sweep.csv`` is the table.

Resuming: ``radar-avoid sweep SWEEP.yml --resume`` after an interruption (a killed driver,
a lost node) restores the experiment with Tune's ``Tuner.restore``: finished trials stay
finished, unfinished and errored ones run again, and each of those continues from its last
training checkpoint (the training functions' ``resume``). On a cluster of several machines the
storage path must be on a filesystem every node sees (NFS) or Tune's cloud storage.
"""

from __future__ import annotations

import argparse
import copy
import csv
import dataclasses
import inspect
import io
import json
import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Optional, Sequence

from radar_avoid_gym.argtypes import count_text
from radar_avoid_gym.atomic import atomic_write_json
from radar_avoid_gym.jsonio import RecordError, read_json
from radar_avoid_gym.stats import fmt_cell

from . import suites
from .settings import RESUME_HELP
from .suites import heldout_total

SPEC_KEYS = (
    "name",
    "storage",
    "num_samples",
    "max_concurrent",
    "cpus_per_trial",
    "search_seed",
    "metric",
    "train",
    "search",
    "heldout",
)
SEARCH_KINDS = ("grid", "choice", "uniform", "loguniform", "randint")
METRICS = ("heldout_success", "eval_success")
HELDOUT_KEYS = ("suite", "fields", "episodes")
#: bounds of the sweep file's counts: repeats of the grid, trials in all, trials at once, CPUs per
#: trial, values of one grid / choice, episodes per held-out field
MAX_SAMPLES = 10_000
MAX_TRIALS = 10_000
MAX_CONCURRENT = 1024
MAX_CPUS_PER_TRIAL = 1024
MAX_GRID = 1000
MAX_HELDOUT_EPISODES = 10_000
#: arguments the sweep sets itself (not allowed in ``train`` or ``search``)
RESERVED = (
    "out",
    "resume",
    "force",
    "progress_bar",
    "command",
    "verbose",
    "extra_callbacks",
    "on_eval",
    "ray_address",
    "handle_signals",
    "log",
)


def train_arguments(backend: str) -> set[str]:
    """The keyword arguments a sweep may give the training function of ``backend`` (plus ``backend``)."""
    if backend == "sb3":
        from .train import train as fn
    elif backend == "rllib":
        from .rllib_backend import train_rllib as fn
    else:
        raise ValueError(f"sweep train.backend must be 'sb3' or 'rllib', got {backend!r}")
    params = inspect.signature(fn).parameters
    return ({"algo", "env_id"} | {n for n, p in params.items() if p.kind is inspect.Parameter.KEYWORD_ONLY}) - set(
        RESERVED
    ) | {"backend"}


@dataclass(frozen=True)
class SweepSpec:
    """A validated sweep file (see the module docstring)."""

    name: str
    train: dict
    search: dict = field(default_factory=dict)
    storage: str = "out/sweeps"
    num_samples: int = 1
    max_concurrent: Optional[int] = None
    cpus_per_trial: float = 1.0
    search_seed: int = 0
    metric: str = "heldout_success"
    heldout: dict = field(default_factory=dict)

    @classmethod
    def from_dict(cls, data: Any, source: str = "sweep") -> "SweepSpec":
        """Validate ``data``; :class:`ValueError` naming the key and what is allowed."""
        if not isinstance(data, dict):
            raise ValueError(f"{source}: expected a mapping at the top level, got {type(data).__name__}")
        unknown = sorted(set(data) - set(SPEC_KEYS))
        if unknown:
            raise ValueError(f"{source}: unknown key(s) {', '.join(unknown)}; allowed: {', '.join(SPEC_KEYS)}")
        for k in ("name", "train"):
            if k not in data:
                raise ValueError(f"{source}: missing key {k!r}")
        name = data["name"]
        from .agents import check_name

        check_name(name, f"{source}: name")
        train = data["train"]
        if not isinstance(train, dict):
            raise ValueError(f"{source}: train must be a mapping of training arguments")
        train = copy.deepcopy(train)
        train.setdefault("backend", "sb3")
        allowed = train_arguments(train["backend"])
        bad = sorted(set(train) - allowed)
        if bad:
            raise ValueError(
                f"{source}: train: unknown argument(s) {', '.join(bad)} for backend "
                f"{train['backend']!r}; allowed: {', '.join(sorted(allowed))}"
            )
        search = data.get("search") or {}
        if not isinstance(search, dict):
            raise ValueError(f"{source}: search must be a mapping of parameter -> {{kind: values}}")
        for key, spec in search.items():
            head = str(key).split(".", 1)[0]
            if head not in allowed or head == "backend":
                raise ValueError(
                    f"{source}: search: {key!r} is not a training argument; allowed: "
                    f"{', '.join(sorted(allowed - {'backend'}))} (dotted: env_kwargs.X, hyperparams.X)"
                )
            if "." in str(key) and head not in ("env_kwargs", "hyperparams"):
                raise ValueError(f"{source}: search: dotted key {key!r}: only env_kwargs.X and hyperparams.X")
            _check_search(key, spec, source)
        if "env_id" not in train and "env_id" not in search:
            raise ValueError(f"{source}: train.env_id (or search.env_id) is required")
        if "algo" not in train and "algo" not in search:
            raise ValueError(f"{source}: train.algo (or search.algo) is required")
        for key, value in train.items():
            _check_train_value(train["backend"], key, value, f"{source}: train.{key}", train.get("algo"))
        for key, spec in search.items():
            kind, values = next(iter(spec.items()))
            for value in _search_values(kind, values):
                _check_train_value(
                    train["backend"], str(key), value, f"{source}: search.{key}.{kind}", train.get("algo")
                )
        num_samples = _int(data.get("num_samples", 1), "num_samples", source, 1, MAX_SAMPLES)
        trials = num_samples * math.prod(len(next(iter(sp.values()))) for sp in search.values() if "grid" in sp)
        if trials > MAX_TRIALS:
            raise ValueError(
                f"{source}: the sweep has {trials:,} trials (num_samples x the grid sizes); at most {MAX_TRIALS:,}"
            )
        max_concurrent = data.get("max_concurrent")
        if max_concurrent is not None:
            max_concurrent = _int(max_concurrent, "max_concurrent", source, 1, MAX_CONCURRENT)
        cpus = data.get("cpus_per_trial", 1)
        if not isinstance(cpus, (int, float)) or isinstance(cpus, bool) or not 0 < cpus <= MAX_CPUS_PER_TRIAL:
            raise ValueError(
                f"{source}: cpus_per_trial must be a number in (0, {MAX_CPUS_PER_TRIAL}], got {cpus!r:.80}"
            )
        metric = data.get("metric", "heldout_success")
        if metric not in METRICS:
            raise ValueError(f"{source}: metric must be one of {', '.join(METRICS)}, got {metric!r}")
        heldout = data.get("heldout") or {}
        if not isinstance(heldout, dict):
            raise ValueError(f"{source}: heldout must be a mapping ({', '.join(HELDOUT_KEYS)})")
        bad = sorted(set(heldout) - set(HELDOUT_KEYS))
        if bad:
            raise ValueError(f"{source}: heldout: unknown key(s) {', '.join(bad)}; allowed: {', '.join(HELDOUT_KEYS)}")
        heldout = {
            "suite": heldout.get("suite", "default"),
            "fields": heldout.get("fields"),
            "episodes": heldout.get("episodes"),
        }
        if heldout["suite"] not in ("tiny", "default", "full"):
            raise ValueError(f"{source}: heldout.suite must be tiny, default or full, got {heldout['suite']!r}")
        if heldout["episodes"] is not None:
            _int(heldout["episodes"], "heldout.episodes", source, 1, MAX_HELDOUT_EPISODES)
        if heldout["fields"] is not None:
            labels = [c.label for c in suites.suite(heldout["suite"])]
            if not isinstance(heldout["fields"], list) or not heldout["fields"]:
                raise ValueError(f"{source}: heldout.fields must be a non-empty list of field labels")
            for f in heldout["fields"]:
                if f not in labels:
                    raise ValueError(
                        f"{source}: heldout.fields: {f!r} is no field of the {heldout['suite']} suite; "
                        f"fields: {', '.join(labels)}"
                    )
        return cls(
            name=name,
            train=train,
            search=dict(search),
            storage=str(data.get("storage", "out/sweeps")),
            num_samples=num_samples,
            max_concurrent=max_concurrent,
            cpus_per_trial=float(cpus),
            search_seed=_int(data.get("search_seed", 0), "search_seed", source, 0, 2**32 - 1),
            metric=metric,
            heldout=heldout,
        )

    @classmethod
    def from_yaml(cls, path: str) -> "SweepSpec":
        """The validated sweep file ``path``; :class:`ValueError` on one line naming the file (also for broken YAML)."""
        from .hyperparams_parser import read_yaml

        p = Path(path)
        if not p.is_file():
            raise ValueError(f"sweep file {path!r:.200} does not exist")
        return cls.from_dict(read_yaml(p, "sweep file"), str(path))


def _int(v: Any, name: str, source: str, lo: int, hi: Optional[int] = None) -> int:
    if not isinstance(v, int) or isinstance(v, bool) or v < lo or (hi is not None and v > hi):
        raise ValueError(
            f"{source}: {name} must be an integer {f'in [{lo}, {count_text(hi)}]' if hi is not None else f'>= {lo}'}, "
            f"got {v!r:.80}"
        )
    return v


def _count_bounds() -> dict[str, tuple[int, int]]:
    """The range of each count argument of the training functions (as ``radar-avoid train`` checks them)."""
    from radar_avoid_gym.envs.vector import MAX_NUM_ENVS

    from .hyperparams_parser import MAX_FRAME_STACK
    from .train import MAX_ENV_RUNNERS, MAX_EVAL_EPISODES, MAX_SEED, MAX_TIMESTEPS

    return {
        "timesteps": (1, MAX_TIMESTEPS),
        "n_envs": (1, MAX_NUM_ENVS),
        "eval_freq": (1, MAX_TIMESTEPS),
        "eval_episodes": (1, MAX_EVAL_EPISODES),
        "checkpoint_freq": (1, MAX_TIMESTEPS),
        "seed": (0, MAX_SEED),
        "frame_stack": (0, MAX_FRAME_STACK),
        "num_env_runners": (0, MAX_ENV_RUNNERS),
    }


def _check_train_value(backend: str, key: str, value: Any, where: str, algo: Any = None) -> None:
    """One training argument of the sweep (``key``, or ``hyperparams.X`` / ``env_kwargs.X``), before any trial runs.

    Counts are checked against the ranges of ``radar-avoid train``, hyperparameters against their
    ranges (:mod:`.hyperparams_parser`), the other arguments for their type.
    :raises ValueError: naming ``where`` and what is allowed.
    """
    from radar_avoid_gym import ENV_IDS

    from .hyperparams_parser import check_hyperparams, check_rllib_hyperparams, parse_hyperparams

    head, _, rest = key.partition(".")
    counts = _count_bounds()

    def hyper(name: str, v: Any) -> None:
        try:
            if backend == "rllib":
                check_rllib_hyperparams({name: v})
            else:
                check_hyperparams(parse_hyperparams({name: v}), algo if isinstance(algo, str) else None)
        except ValueError as e:
            raise ValueError(f"{where}: {e}") from None

    if head in counts and not rest:
        lo, hi = counts[head]
        if value is not None or head == "seed":
            if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
                raise ValueError(f"{where} must be an integer in [{lo}, {count_text(hi)}], got {value!r:.80}")
    elif head in ("hyperparams", "env_kwargs") and not rest:
        if value is not None and (not isinstance(value, dict) or not all(isinstance(k, str) for k in value)):
            raise ValueError(f"{where} must be a mapping with string keys, got {value!r:.80}")
        if head == "hyperparams":
            for k, v in (value or {}).items():
                hyper(k, v)
    elif head == "hyperparams":
        hyper(rest, value)
    elif head == "env_id" and value not in ENV_IDS:
        raise ValueError(f"{where}: unknown env id {value!r:.80}; allowed: {', '.join(ENV_IDS)}")
    elif head == "algo":
        from .rllib_backend import ALGOS as RLLIB_ALGOS
        from .train import ALGOS

        allowed = RLLIB_ALGOS if backend == "rllib" else ALGOS
        if value not in allowed:
            raise ValueError(
                f"{where}: unknown algo {value!r:.80} for backend {backend}; allowed: {', '.join(allowed)}"
            )
    elif head in ("shield", "native", "vector", "tensorboard") and not isinstance(value, bool):
        raise ValueError(f"{where} must be true or false, got {value!r:.80}")
    elif head == "curriculum" and value is not None and not isinstance(value, bool):
        raise ValueError(f"{where} must be true, false or null, got {value!r:.80}")
    elif head == "residual_scale":
        from .residual import MAX_SCALE

        if isinstance(value, bool) or not isinstance(value, (int, float)) or not 0 < value <= MAX_SCALE:
            raise ValueError(f"{where} must be a number in (0, {MAX_SCALE:g}], got {value!r:.80}")


def _search_values(kind: str, values: list) -> list:
    """The values of a search entry a trial may get, as far as they can be checked: every grid / choice
    value; the endpoints of a uniform / loguniform range; the lowest and highest integer of a randint."""
    if kind == "randint":
        return [values[0], values[1] - 1]
    return list(values)


def _check_search(key: str, spec: Any, source: str) -> None:
    if not isinstance(spec, dict) or len(spec) != 1 or next(iter(spec)) not in SEARCH_KINDS:
        raise ValueError(
            f"{source}: search.{key}: expected one of {{{', '.join(k + ': ...' for k in SEARCH_KINDS)}}}, "
            f"got {spec!r:.200}"
        )
    kind, v = next(iter(spec.items()))
    if kind in ("grid", "choice"):
        if not isinstance(v, list) or not v or len(v) > MAX_GRID:
            raise ValueError(f"{source}: search.{key}.{kind} must be a non-empty list of at most {MAX_GRID} values")
        return
    if not (
        isinstance(v, list)
        and len(v) == 2
        and all(isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for x in v)
        and v[0] < v[1]
    ):
        raise ValueError(
            f"{source}: search.{key}.{kind} must be [low, high] of finite numbers with low < high, got {v!r:.200}"
        )
    if kind == "loguniform" and v[0] <= 0:
        raise ValueError(f"{source}: search.{key}.loguniform needs low > 0, got {v!r:.200}")
    if kind == "randint" and not all(isinstance(x, int) for x in v):
        raise ValueError(f"{source}: search.{key}.randint needs integers [low, high), got {v!r:.200}")


def param_space(spec: SweepSpec) -> dict:
    """Tune's search space of ``spec.search`` (flat keys, dotted ones kept as they are)."""
    from ray import tune

    space = {}
    for key, s in spec.search.items():
        kind, v = next(iter(s.items()))
        space[key] = (
            {"grid": tune.grid_search, "choice": tune.choice}[kind](list(v))
            if kind in ("grid", "choice")
            else {"uniform": tune.uniform, "loguniform": tune.loguniform, "randint": tune.randint}[kind](*v)
        )
    return space


def trial_kwargs(base: dict, config: dict) -> dict:
    """The training arguments of one trial: ``base`` with the sampled ``config`` set (dotted keys into dicts)."""
    kw = copy.deepcopy(base)
    for key, value in config.items():
        head, _, rest = str(key).partition(".")
        if rest:
            d = kw.get(head)
            kw[head] = d = dict(d or {})
            d[rest] = value
        else:
            kw[head] = value
    return kw


# ----------------------------------------------------------------------------------- trial
def heldout_eval(policy: Any, env_id: str, heldout: dict) -> dict:
    """Pooled success of ``policy`` on the held-out seeds over the sweep file's ``heldout`` fields
    (:func:`.suites.heldout_eval`, :func:`.suites.heldout_total`)."""
    return heldout_total(
        suites.heldout_eval(
            policy, env_id, heldout.get("suite") or "default", heldout.get("fields"), heldout.get("episodes")
        )
    )


class _SB3Reporter:
    """An SB3 callback that reports each evaluation of the EvalCallback (``eval/evaluations.npz``) to Tune."""

    def __new__(cls, out: Path):
        from stable_baselines3.common.callbacks import BaseCallback

        class Reporter(BaseCallback):
            def __init__(self) -> None:
                super().__init__()
                self.path = out / "eval" / "evaluations.npz"
                self.seen = 0

            def _on_step(self) -> bool:
                return True

            def _on_rollout_end(self) -> None:
                self.check()

            def check(self) -> None:
                import numpy as np

                if not self.path.exists():
                    return
                try:
                    z = np.load(self.path)
                    ts = z["timesteps"]
                    succ = z["successes"] if "successes" in z.files else None
                except (OSError, ValueError, KeyError):
                    return  # being written
                if len(ts) > self.seen:
                    self.seen = len(ts)
                    s = float(np.mean(succ[-1])) if succ is not None and len(succ) else math.nan
                    _report(
                        {"timesteps": int(ts[-1]), "eval_success": s, "eval_reward": float(np.mean(z["results"][-1]))}
                    )

        return Reporter()


def _report(metrics: dict) -> None:
    from ray import tune

    tune.report(dict(metrics))


def run_trial(config: dict, base: dict, heldout: dict, root: str) -> None:
    """One Tune trial: train into ``root/runs/<trial id>`` (resuming from its last checkpoint), evaluate held out, report."""
    from ray import tune

    from .agents import load_run

    ctx = tune.get_context()
    out = Path(root) / "runs" / ctx.get_trial_id()
    out.mkdir(parents=True, exist_ok=True)
    with open(out / "starts.txt", "a") as f:  # one line per (re)start of the trial: resumes are visible
        f.write(f"{time.time():.3f}\n")
    kw = trial_kwargs(base, config)
    backend = kw.pop("backend", "sb3")
    algo, env_id = kw.pop("algo"), kw.pop("env_id")
    last: dict = {}
    if backend == "rllib":
        from .rllib_backend import last_checkpoint as rllib_last
        from .rllib_backend import train_rllib

        def on_eval(rec: dict) -> None:
            last.update(eval_success=rec["success_rate"])
            _report(
                {"timesteps": rec["timesteps"], "eval_success": rec["success_rate"], "eval_reward": rec["mean_reward"]}
            )

        resume = rllib_last(out) is not None
        # trust_pickle: the trial folder lies in the sweep's experiment folder, which sweep() made or
        # checked as this user's (a trial may restart on another node, under another user's key)
        meta = train_rllib(
            algo,
            env_id,
            out=str(out),
            resume=resume,
            force=not resume,
            verbose=0,
            on_eval=on_eval,
            command=f"sweep trial {ctx.get_trial_id()}",
            trust_pickle=True,
            **kw,
        )
    else:
        from .checkpoints import ResumeError, candidates
        from .train import train

        reporter = _SB3Reporter(out)
        common = dict(
            out=str(out),
            progress_bar=False,
            verbose=0,
            extra_callbacks=[reporter],
            handle_signals=False,
            command=f"sweep trial {ctx.get_trial_id()}",
            log=lambda *a, **k: None,
            **kw,
        )
        resume = bool(candidates(out))  # a restarted trial continues from its newest complete checkpoint
        try:
            meta = train(algo, env_id, resume=resume, force=not resume, **common)
        except ResumeError:  # none loads completely: start the trial over
            meta = train(algo, env_id, resume=False, force=True, **common)
        reporter.check()
    ev = meta.get("eval") or {}
    eval_success = (ev.get("success_rate") or [math.nan])[-1]
    ho = heldout_eval(load_run(str(out)), env_id, heldout)
    result = {
        "timesteps": int(meta["timesteps"]),
        "eval_success": float(eval_success),
        "train_wall_s_total": float(meta.get("train_wall_s_total", math.nan)),
        "run": str(out),
        "done": True,
        **ho,
    }
    (out / "trial_result.json").write_text(json.dumps(result, indent=2))
    _report(result)


# ----------------------------------------------------------------------------------- driver
#: the sweep file's settings, written into a new sweep's experiment folder (what ``--resume`` checks)
SPEC_RECORD = "sweep-spec.json"
SPEC_FORMAT = "radar-avoid-gym/sweep-spec/1"


def spec_settings(spec: SweepSpec) -> dict:
    """The settings that make a sweep what it is (``--resume`` refuses another): every key of the sweep
    file but ``storage`` (where it lies) and ``max_concurrent`` / ``cpus_per_trial`` (how it is spread)."""
    d = dataclasses.asdict(spec)
    for k in ("storage", "max_concurrent", "cpus_per_trial"):
        d.pop(k)
    return json.loads(json.dumps(d, sort_keys=True, default=str))


def check_resume(exp: Path, spec: SweepSpec) -> None:
    """Refuse ``--resume`` of ``exp`` unless it holds a sweep of exactly ``spec``'s settings (:func:`spec_settings`).

    A sweep folder without :data:`SPEC_RECORD` (an older version) is resumed as it is.

    :raises ValueError: nothing to resume (no folder), an unreadable record, or another sweep's
        settings (naming each key that differs, there and now).
    """
    if not exp.is_dir():
        raise ValueError(f"--resume: no sweep to restore in {exp}")
    p = exp / SPEC_RECORD
    if not p.exists():
        return
    try:
        rec = read_json(p, str(p), expect=dict)
    except (RecordError, OSError) as e:
        raise ValueError(f"--resume: {e}") from None
    old, new = rec.get("spec"), spec_settings(spec)
    if rec.get("format") != SPEC_FORMAT or not isinstance(old, dict):
        raise ValueError(f"--resume: {p} is not a sweep record (format {SPEC_FORMAT!r})")
    if old != new:
        diff = [k for k in sorted(set(old) | set(new)) if old.get(k) != new.get(k)]
        detail = "; ".join(
            f"{k}: {json.dumps(old.get(k), default=str):.120} there, {json.dumps(new.get(k), default=str):.120} now"
            for k in diff[:4]
        )
        raise ValueError(
            f"--resume: {exp} holds a sweep of other settings ({detail}); resume it with its own "
            "sweep file, or give this sweep another name or --storage"
        )


def experiment_dir(spec: SweepSpec, storage: Optional[str] = None) -> Path:
    return Path(storage or spec.storage).expanduser().resolve() / spec.name


def sweep(
    spec: SweepSpec,
    ray_address: Optional[str] = "local",
    storage: Optional[str] = None,
    resume: bool = False,
    verbose: int = 1,
    trust_pickle: bool = False,
) -> dict:
    """Run (or with ``resume``, restore and finish) the sweep; write the table; return ``{"rows", "path", ...}``.

    A new sweep marks its experiment folder as this user's (:mod:`radar_avoid_gym.provenance`);
    ``resume`` restores only such a folder (Tune's ``Tuner.restore`` unpickles its state), or
    another one with ``trust_pickle``.

    :raises ValueError: ``resume`` without an experiment to restore, or a new sweep into an
        existing experiment folder.
    :raises UntrustedFolderError: ``resume`` of a folder not marked as this user's, without ``trust_pickle``.
    """
    from radar_avoid_gym.provenance import mark_own, require_own

    from .raysupport import init_ray, require_ray

    ray = require_ray("radar-avoid sweep")
    from ray import tune
    from ray.tune.search.basic_variant import BasicVariantGenerator

    exp = experiment_dir(spec, storage)
    if resume and exp.is_dir():
        require_own(exp, "sweep --resume", trust_pickle)  # (before Ray starts)
    if resume:
        check_resume(exp, spec)  # (before Ray starts) the same sweep, or a one-line refusal
    started = init_ray(ray_address, what="radar-avoid sweep")
    t0 = time.perf_counter()
    try:
        trainable = tune.with_resources(
            tune.with_parameters(run_trial, base=spec.train, heldout=spec.heldout, root=str(exp)),
            {"cpu": spec.cpus_per_trial},
        )
        if resume:
            if not tune.Tuner.can_restore(str(exp)):
                raise ValueError(f"--resume: no sweep to restore in {exp}")
            tuner = tune.Tuner.restore(str(exp), trainable, resume_unfinished=True, resume_errored=True)
        else:
            if (exp / "tuner.pkl").exists() or tune.Tuner.can_restore(str(exp)):
                raise ValueError(f"{exp} holds a sweep already: --resume to continue it, or another name/--storage")
            exp.mkdir(parents=True, exist_ok=True)
            mark_own(exp)
            atomic_write_json(exp / SPEC_RECORD, {"format": SPEC_FORMAT, "spec": spec_settings(spec)}, indent=1)
            tuner = tune.Tuner(
                trainable,
                param_space=param_space(spec),
                # max_concurrent on the generator itself: Tune ignores max_concurrent_trials with a given one
                tune_config=tune.TuneConfig(
                    num_samples=spec.num_samples,
                    search_alg=BasicVariantGenerator(
                        random_state=spec.search_seed, max_concurrent=spec.max_concurrent or 0
                    ),
                ),
                run_config=tune.RunConfig(
                    name=spec.name,
                    storage_path=str(exp.parent),
                    verbose=verbose,
                    failure_config=tune.FailureConfig(max_failures=2),
                ),
            )
        grid = tuner.fit()
        rows = table_rows(grid, spec)
    finally:
        if started and ray.is_initialized():
            ray.shutdown()
    wall = time.perf_counter() - t0
    write_table(exp, spec, rows, wall)
    return {"rows": rows, "path": str(exp), "wall_s": wall}


def table_rows(grid: Any, spec: SweepSpec) -> list[dict]:
    """One row per trial of a Tune ``ResultGrid``: its parameters, status and results."""
    rows = []
    for r in grid:
        m = dict(r.metrics or {})
        cfg = dict(r.config or {})
        row = {
            "trial": m.get("trial_id") or (Path(str(r.path)).name if r.path else "?"),
            "status": "ERROR" if r.error is not None else ("DONE" if m.get("done") else "UNFINISHED"),
        }
        row.update({k: cfg.get(k) for k in spec.search})
        row.update(
            {
                "timesteps": m.get("timesteps"),
                "eval_success": m.get("eval_success"),
                "heldout_success": m.get("heldout_success"),
                "heldout_lo": m.get("heldout_lo"),
                "heldout_hi": m.get("heldout_hi"),
                "heldout_episodes": m.get("heldout_episodes"),
                "train_wall_s": m.get("train_wall_s_total"),
                "run": m.get("run"),
                "error": (str(r.error).splitlines() or [""])[0][:200] if r.error is not None else "",
            }
        )
        rows.append(row)
    key = spec.metric

    def order(row: dict) -> tuple:
        v = row.get(key)
        return (0 if isinstance(v, (int, float)) and not math.isnan(v) else 1, -(v or 0), str(row["trial"]))

    rows.sort(key=order)
    return rows


def markdown(spec: SweepSpec, rows: list[dict], wall: float, where: Path) -> str:
    ho = spec.heldout
    lines = [
        f"# radar-avoid sweep {spec.name}",
        "",
        f"{len(rows)} trial(s), {sum(r['status'] == 'DONE' for r in rows)} done; sorted by {spec.metric}. "
        f"Held out: {ho.get('suite')} suite, fields {', '.join(ho.get('fields') or ['all of the env'])}, "
        f"{ho.get('episodes') or 'the suite'}'s episodes per field, seeds from the held-out base (never used "
        f"in training, in the evaluations during training or in the bench). Fixed: "
        f"{json.dumps(spec.train, default=str)}. {wall:.0f} s wall for this invocation. Results: {where}.",
        "",
    ]
    params = list(spec.search)
    head = [
        "trial",
        "status",
        *params,
        "timesteps",
        "eval success",
        "held-out success [95% Wilson]",
        "n",
        "train wall (s)",
        "run",
    ]
    lines += ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        cells = [
            str(r["trial"]),
            r["status"] + (f" ({r['error']})" if r["error"] else ""),
            *[fmt_cell(r.get(p)) for p in params],
            fmt_cell(r["timesteps"]),
            fmt_cell(r["eval_success"], True),
            f"{fmt_cell(r['heldout_success'], True)} [{fmt_cell(r['heldout_lo'], True)}, {fmt_cell(r['heldout_hi'], True)}]",
            fmt_cell(r["heldout_episodes"]),
            fmt_cell(r["train_wall_s"]),
            str(r["run"] or "-"),
        ]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def write_table(exp: Path, spec: SweepSpec, rows: list[dict], wall: float) -> None:
    """``sweep.md`` and ``sweep.csv`` in the experiment folder."""
    exp.mkdir(parents=True, exist_ok=True)
    (exp / "sweep.md").write_text(markdown(spec, rows, wall, exp))
    buf = io.StringIO()
    if rows:
        w = csv.DictWriter(buf, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    (exp / "sweep.csv").write_text(buf.getvalue())


def build_parser() -> argparse.ArgumentParser:
    from radar_avoid_gym.argtypes import OneLineParser

    p = OneLineParser(prog="radar-avoid sweep", description="a grid/random search of training runs on Ray Tune")
    p.add_argument(
        "spec",
        metavar="SWEEP.yml",
        help="the sweep file (see the module docstring; an example: radar_avoid_gym/training/sweeps/ppo-2d.yml)",
    )
    p.add_argument(
        "--ray",
        default="local",
        metavar="ADDRESS",
        help="local (default: start Ray here), auto (RAY_ADDRESS / this node's cluster) or HOST:PORT",
    )
    p.add_argument("--storage", default=None, help="storage path (default: the file's, else out/sweeps)")
    p.add_argument(
        "--resume",
        action="store_true",
        help=RESUME_HELP.format(
            what="sweep",
            record="records (Tune's experiment state, each unfinished trial from its newest complete checkpoint)",
            settings="the sweep file's name, train, search, heldout, num_samples, search_seed, metric",
        ),
    )
    p.add_argument(
        "--trust-pickle",
        action="store_true",
        help="--resume a sweep folder not made by radar-avoid under this user account (Tune's state is "
        "unpickled, which can run code; a warning is issued): only for folders you trust",
    )
    p.add_argument("-q", "--quiet", action="store_true", help="no Tune progress table")
    return p


def validate_args(argv: Sequence[str]) -> tuple[argparse.Namespace, SweepSpec]:
    """Parse ``radar-avoid sweep`` arguments and check the sweep file, without Ray and without running anything.

    Bad input exits with code 2 and one line ``radar-avoid sweep: error: ...``.
    """
    from radar_avoid_gym.argtypes import one_line

    from .raysupport import resolve_address

    parser = build_parser()
    a = parser.parse_args(list(argv))
    try:
        resolve_address(a.ray)
        if a.storage is not None and not a.storage.strip():
            raise ValueError("--storage must name a folder, got ''")
        spec = SweepSpec.from_yaml(a.spec)
    except (ValueError, TypeError, OSError) as e:
        parser.exit(2, f"{parser.prog}: error: {one_line(e)}\n")
    return a, spec


def main(argv: Optional[Sequence[str]] = None) -> int:
    from radar_avoid_gym.argtypes import one_line

    from .raysupport import RayMissing

    parser = build_parser()
    a, spec = validate_args(list(sys.argv[1:] if argv is None else argv))
    try:
        res = sweep(spec, a.ray, a.storage, a.resume, verbose=0 if a.quiet else 1, trust_pickle=a.trust_pickle)
    except RayMissing as e:
        parser.exit(2, f"{parser.prog}: error: {e}\n")
    except (ValueError, ConnectionError, OSError) as e:
        parser.exit(2, f"{parser.prog}: error: {one_line(e)}\n")
    print((Path(res["path"]) / "sweep.md").read_text())
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
