"""``radar-avoid train``: train an SB3 / sb3-contrib agent on a RadarAvoid env.

Example::

    radar-avoid train --algo ppo --env RadarAvoid2D-v0 --timesteps 300000 --seed 0 --out runs/ppo2d
    radar-avoid train --algo ppo --env RadarAvoid2D-v0 --shield --curriculum ...   # shielded policy
    radar-avoid train --algo recurrent-ppo --env RadarAvoid2D-v0 ...                # memory: LSTM
    radar-avoid train --algo ppo --frame-stack 4 ...                                # memory: frame stack
    radar-avoid train ... --resume                                                  # from the last checkpoint

One path for both backends: the arguments become a :class:`~.spec.RunSpec` (frozen, validated), and
:func:`run` trains it through :func:`.backend.execute` -- resolve, build, resume, learn, write --
with :class:`SB3Backend` here or :class:`.rllib_backend.RLlibBackend` (``--backend rllib``).
``--vehicles N`` (N >= 2) trains one policy shared by every vehicle of the multi-vehicle env
(:class:`~radar_avoid_gym.multi.sb3.MultiVehicleVecEnv`: ``--n-envs`` fields of N vehicles, every
vehicle a VecEnv slot).

Environments: the native batched vector env through :mod:`radar_avoid_gym.sb3` (one core for
all ``n_envs``; ``backend: "native"`` in the metadata), for training, for the EvalCallback env
(held-out seeds, ``is_success`` logged) and for the curriculum (the vector env's
``set_field_options``). ``--dummy`` trains on SB3's ``DummyVecEnv`` over ``gymnasium.make``
instead (a fallback and a reference; same seeds, same data).

Throughput (2-core machine, PPO 64x64, ``n_envs=16``, shield on, sparse forest): about 6,500
env steps/s for one run with 2 torch threads; two runs side by side, each with
``OMP_NUM_THREADS=1``, about 3,000 steps/s each (do set it: two runs with 2 threads each on 2
cores drop to ~250 steps/s from thread oversubscription).

Hyperparameters come from ``hyperparams/<algo>.yml`` (rl-zoo3 format, keyed by env id; the
same files train with ``python -m rl_zoo3.train --gym-packages radar_avoid_gym``) and the
extras in ``hyperparams/radar_avoid.yml`` (training env kwargs, curriculum, eval frequency).

Output folder ``--out``::

    model.zip, vecnormalize.json (when normalising; data only, :mod:`.normstats`), train_meta.json,
    run.json (the run's identity), sessions.json (wall time of every session),
    checkpoints/rl_model_<N>_steps.zip + rl_model_vecnormalize_<N>_steps.json + rl_model_<N>_steps.json
    (the record, see :mod:`.checkpoints`), curriculum.json,
    eval/evaluations.npz (EvalCallback: rewards, lengths, successes; kept across resumes), best_model.zip,
    tb/ (tensorboard)

Every file is written to a temporary name and renamed into place (:mod:`radar_avoid_gym.atomic`).
Checkpoints come every 10% of the run by default and on SIGINT/SIGTERM (then the run stops;
``--resume`` continues it). ``--timesteps`` is the run's total, also on resume; PPO collects whole
rollouts (``n_steps * n_envs`` steps; SAC/TD3 ``train_freq * n_envs``), as SB3's ``learn()`` does, so
a total between two of them runs to the next: the run says so before training and
``train_meta.json`` records both (``timesteps`` run, ``target_timesteps`` asked). A start that failed
before its first checkpoint does not own ``--out``: the next start takes it over (with a log line).

Every argument is checked before anything is built (:func:`prepare`; ``radar-avoid train`` runs it
through :func:`validate_args`): sizes are bounded (``n_envs`` by the vector env's ``MAX_NUM_ENVS``,
the step counts by :data:`MAX_TIMESTEPS`, ...), hyperparameters are checked by key
(:mod:`.hyperparams_parser`), and bad input is a one-line ``ValueError`` / CLI error.

Seeds: training env i is seeded ``seed + i``; evaluation envs ``EVAL_SEED_OFFSET + seed + i``,
never used in training; the benchmark uses seeds from ``BENCH_SEED_BASE`` on (see :mod:`.bench`).
"""

from __future__ import annotations

import argparse
import json
import shlex
import sys
import time
from pathlib import Path
from typing import Any, Callable, Optional, Sequence

import numpy as np

from radar_avoid_gym.argtypes import OneLineParser, count_text, float_in, int_in, one_line

from radar_avoid_gym import ENV_IDS
from radar_avoid_gym.atomic import atomic_save, atomic_write_json
from radar_avoid_gym.envs.vector import MAX_NUM_ENVS

from . import checkpoints as ckp
from .checkpoints import ResumeError, RunMismatchError
from .envs import env_info, field_mix_state, make_vec, new_field_mix, wrap_normalize
from .hyperparams_parser import MAX_FRAME_STACK, check_hyperparams, parse_hyperparams, to_jsonable
from .modelio import load_state_into, write_sidecar
from .normstats import load_stats, save_stats
from .residual import MAX_SCALE, ResidualSpec
from .rllib_backend import ALGOS as RLLIB_ALGOS
from .rllib_backend import main_from_args  # noqa: F401  (re-exported: the earlier entry of --backend rllib)
from .backend import Backend, TrainingStopped, best_reward, empty_history, execute, write_evaluations
from .rllib_backend import RLlibBackend, unsupported_options
from .seeds import EVAL_SEED_OFFSET, MAX_TRAIN_SEED
from .spec import MAX_EVAL_EPISODES, MAX_TIMESTEPS, MAX_VEHICLES, RunSpec, default_checkpoint_freq, split_multi_kwargs
from .settings import (
    ALGOS,
    MIN_EVALUATIONS,
    RESUME_HELP,
    ZOO_NAMES,  # noqa: F401  (re-exported)
    algo_class,
    default_eval_freq,  # noqa: F401
    hyperparams_path,  # noqa: F401  (re-exported)
    load_extras,
    load_hyperparams,
    parse_env_kwargs,
)

#: bounds of the size arguments (checked before anything is built): a run's total env steps and the
#: step counts between evaluations and checkpoints; episodes per evaluation; the training seed (the
#: eval seeds ``EVAL_SEED_OFFSET + seed + i`` stay below 2**32, numpy's limit); SB3's verbosity
MAX_SEED = MAX_TRAIN_SEED
MAX_VERBOSE = 2
MAX_ENV_RUNNERS = 1024
#: the most env steps of one on-policy rollout (``n_steps * n_envs``) and the most bytes of
#: observations a rollout or replay buffer may ask for (both are allocated at once)
MAX_ROLLOUT = 2**22
MAX_BUFFER_BYTES = 16 * 2**30
#: model arguments ``train`` sets itself or that need Python objects (not hyperparameter values)
_NOT_HYPERPARAMS = (
    "self",
    "policy",
    "env",
    "seed",
    "verbose",
    "tensorboard_log",
    "device",
    "_init_setup_model",
    "action_noise",
    "replay_buffer_class",
    "rollout_buffer_class",
)
#: Keys of an rl-zoo3 hyperparameter entry that are not model-constructor arguments.
ZOO_KEYS = (
    "n_envs",
    "n_timesteps",
    "policy",
    "normalize",
    "env_wrapper",
    "frame_stack",
    "callback",
    "vec_env_wrapper",
    "noise_type",
    "noise_std",
    "normalize_kwargs",
)


#: the folder (in ``OUT/eval``) where SB3's EvalCallback writes its own copy of the evaluations
WORK_DIR = ".evaluations-in-progress"


def remove_work_dir(outp: Path) -> None:
    """Remove ``OUT/eval/.evaluations-in-progress`` (SB3's copy of the evaluations, or an empty folder it made):
    ``eval/evaluations.npz`` is the record, written atomically; the work folder never stays behind."""
    import shutil

    shutil.rmtree(Path(outp) / "eval" / WORK_DIR, ignore_errors=True)
    try:
        (Path(outp) / "eval").rmdir()  # only when empty (no evaluation yet)
    except OSError:
        pass


class _SafeEval:
    """Factory of an SB3 ``EvalCallback`` subclass (imported lazily) that keeps its history across resumes.

    The subclass writes ``eval/evaluations.npz`` and ``best_model.zip`` atomically, starts from a
    restored history (a resumed run appends to the evaluations before the kill), and counts its
    calls from the resumed step so that evaluations fall on the same steps as in one uninterrupted run.
    """

    @staticmethod
    def make(eval_env, outp: Path, history: dict, best: float, calls: int, **kw):
        from stable_baselines3.common.callbacks import EvalCallback

        work = outp / "eval" / WORK_DIR  # SB3 writes its own (non-atomic) copy here: made and removed per evaluation

        class SafeEval(EvalCallback):
            def __init__(self) -> None:
                super().__init__(eval_env, log_path=str(work), best_model_save_path=None, **kw)

            def _init_callback(self) -> None:
                super()._init_callback()  # (makes the work folder; it stays only while an evaluation writes)
                remove_work_dir(outp)
                self.evaluations_timesteps = list(history.get("timesteps", []))
                self.evaluations_results = [list(r) for r in history.get("results", [])]
                self.evaluations_length = [list(r) for r in history.get("ep_lengths", [])]
                self.evaluations_successes = [list(r) for r in history.get("successes", [])]
                self.best_mean_reward = best
                self.n_calls = calls

            def history(self, upto: Optional[int] = None) -> dict:
                """The evaluations so far; ``upto``: only those at or before that many steps."""
                n = (
                    len(self.evaluations_timesteps)
                    if upto is None
                    else sum(int(t) <= upto for t in self.evaluations_timesteps)
                )
                return {
                    "timesteps": [int(t) for t in self.evaluations_timesteps[:n]],
                    "results": [[float(x) for x in r] for r in self.evaluations_results[:n]],
                    "ep_lengths": [[int(x) for x in r] for r in self.evaluations_length[:n]],
                    "successes": [[bool(x) for x in r] for r in self.evaluations_successes[:n]],
                }

            def write_npz(self) -> None:
                write_evaluations(outp, self.history())  # (the one writer of every backend: .backend)

            def _on_step(self) -> bool:
                n, best = len(self.evaluations_timesteps), self.best_mean_reward
                due = self.eval_freq > 0 and self.n_calls % self.eval_freq == 0  # (SB3's own condition)
                if due:
                    work.mkdir(parents=True, exist_ok=True)
                try:
                    cont = super()._on_step()
                finally:
                    if due:
                        remove_work_dir(outp)
                if len(self.evaluations_timesteps) != n:
                    self.write_npz()
                if self.best_mean_reward > best:
                    atomic_save(outp / "best_model.zip", self.model.save)
                    write_sidecar(outp / "best_model.zip", self.model)  # best_model.json: its model record
                return cont

        return SafeEval()


def steps_per_round(model: Any) -> Optional[int]:
    """The env steps SB3 collects between two checks of ``total_timesteps`` (None when it varies).

    On-policy (PPO, recurrent PPO): one rollout, ``n_steps * n_envs``; off-policy (SAC, TD3) with
    ``train_freq`` in steps: ``train_freq * n_envs``; ``train_freq`` in episodes: None.
    """
    n_envs = int(getattr(model, "n_envs", 1) or 1)
    if getattr(model, "n_steps", None):
        return int(model.n_steps) * n_envs
    tf = getattr(model, "train_freq", None)
    if tf is not None and getattr(getattr(tf, "unit", None), "value", None) == "step":
        return int(tf.frequency) * n_envs
    return None


def _say_rounding(model: Any, algo: str, done: int, total: int, log: Any) -> None:
    """Say, before training, where the run will stop when ``total`` is not a whole number of rounds."""
    chunk = steps_per_round(model)
    remaining = total - done
    if chunk and remaining > 0 and remaining % chunk:
        reach = done + -(-remaining // chunk) * chunk
        per = (
            f"n_steps {model.n_steps} x n_envs {model.n_envs}"
            if getattr(model, "n_steps", None)
            else f"train_freq {model.train_freq.frequency} x n_envs {model.n_envs}"
        )
        log(
            f"{algo} collects {chunk:,} env steps per round ({per}) and, as SB3's learn() does, runs whole rounds: "
            f"this session runs to {reach:,} steps for --timesteps {total:,} (train_meta.json records both: "
            f"timesteps {reach:,}, target_timesteps {total:,})"
        )


_default_checkpoint_freq = default_checkpoint_freq  # (one rule for every backend: .spec)


def _count(name: str, v: Any, lo: int, hi: int) -> int:
    """``v`` if it is an integer in ``[lo, hi]``; else a ``ValueError`` naming ``name`` and the range."""
    if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or not lo <= v <= hi:
        raise ValueError(f"{name} must be an integer in [{lo}, {count_text(hi)}], got {v!r:.80}")
    return int(v)


def _max_num_envs() -> int:
    return MAX_NUM_ENVS


def _check_model_arguments(algo: str, hp: dict, model_kwargs: dict) -> None:
    """Refuse hyperparameters the algorithm's constructor does not take, and policies other than its MLP ones."""
    import inspect

    cls = algo_class(algo)
    allowed = set(inspect.signature(cls.__init__).parameters) - set(_NOT_HYPERPARAMS)
    unknown = sorted(set(model_kwargs) - allowed)
    if unknown:
        raise ValueError(
            f"hyperparameter(s) {', '.join(map(repr, unknown))[:300]} are not arguments of "
            f"{cls.__name__}; allowed: {', '.join(sorted(allowed))}"
        )
    policies = sorted(k for k in getattr(cls, "policy_aliases", {}) if k.startswith("Mlp"))
    policy = hp.get("policy", "MlpPolicy")
    if policy not in policies:
        raise ValueError(
            f"hyperparameter 'policy' must be one of {', '.join(policies)} for {algo} (vector "
            f"observations), got {policy!r:.80}"
        )


def _check_buffers(
    algo: str, hp: dict, n_envs: int, obs_size: int, frame_stack: int, total: Optional[int] = None
) -> None:
    """Refuse rollout / replay buffers beyond :data:`MAX_ROLLOUT` / :data:`MAX_BUFFER_BYTES` (allocated at once),
    and an on-policy ``total`` below one rollout (SB3 would run a whole rollout: several times what was asked)."""
    import inspect

    defaults = {n: p.default for n, p in inspect.signature(algo_class(algo).__init__).parameters.items()}
    obs_bytes = 4 * obs_size * max(1, frame_stack)
    if algo in ("ppo", "recurrent-ppo"):
        n_steps = int(hp.get("n_steps", defaults.get("n_steps", 2048)))
        rollout = n_steps * n_envs
        if not 2 <= rollout <= MAX_ROLLOUT:
            raise ValueError(
                f"n_steps x n_envs = {n_steps} x {n_envs} = {rollout:,} env steps per rollout; it must "
                f"be in [2, {MAX_ROLLOUT:,}] (the rollout buffer is allocated at once)"
            )
        if total is not None and total < rollout:
            raise ValueError(
                f"--timesteps {total:,} is less than one rollout, n_steps x n_envs = {n_steps} x {n_envs} "
                f"= {rollout:,} env steps, which {algo} always runs whole: give --timesteps >= {rollout:,}, "
                "or fewer n_steps (--hyperparams n_steps:N) or --n-envs"
            )
        need = rollout * obs_bytes
    else:
        size = int(hp.get("buffer_size", defaults.get("buffer_size", 1_000_000)))
        need = 2 * size * obs_bytes  # observations and next observations
    if need > MAX_BUFFER_BYTES:
        raise ValueError(
            f"the {'rollout' if algo in ('ppo', 'recurrent-ppo') else 'replay'} buffer would hold "
            f"{need / 2**30:.1f} GiB of observations; at most {MAX_BUFFER_BYTES / 2**30:.0f} GiB "
            "(fewer n_steps / n_envs / buffer_size / frame stack)"
        )


def prepare(
    algo: str,
    env_id: str,
    *,
    out: str = "-",
    timesteps: Optional[int] = None,
    seed: int = 0,
    env_kwargs: Optional[dict] = None,
    n_envs: Optional[int] = None,
    shield: bool = False,
    frame_stack: int = 0,
    residual: Optional[str] = None,
    residual_scale: float = 0.5,
    curriculum: Optional[bool] = None,
    resume: bool = False,
    force: bool = False,
    eval_freq: Optional[int] = None,
    eval_episodes: Optional[int] = None,
    checkpoint_freq: Optional[int] = None,
    hyperparams: Optional[dict] = None,
    hyperparams_file: Optional[str] = None,
    native: bool = True,
    verbose: int = 0,
    memory_shield: bool = False,
    normalize: Optional[bool] = None,
    vehicles: int = 1,
) -> dict:
    """Every check of :func:`train`'s arguments, without training: the run's settings, or a ``ValueError``.

    Reads the hyperparameter files and builds one env (``gymnasium.make``, to check the env kwargs);
    writes nothing and builds no vector env or model. :func:`train` runs it first; ``radar-avoid
    train`` runs it (:func:`validate_args`) before anything else, so that a bad value is one line.

    :returns: a dict of the resolved settings: ``residual`` (a ResidualSpec or None),
        ``raw_hyperparams``, ``hyperparams`` (parsed and range-checked), ``env_kwargs``, ``n_envs``,
        ``timesteps``, ``normalize``, ``shield``, ``frame_stack``, ``curriculum_config``,
        ``curriculum`` (a :class:`.curriculum.Curriculum` or None), ``eval_freq``, ``eval_episodes``,
        ``checkpoint_freq``, ``identity`` (``run.json``'s), ``env_info``, ``warnings`` (lines to show the
        user before training, e.g. an ``eval_freq`` beyond the run's total).
    :raises ValueError: naming the parameter and the allowed range (also for a bad hyperparameter
        file or value, or env kwargs the env refuses).
    """

    # (.curriculum imports stable-baselines3 and torch, seconds of import time that `--help` does not need)
    from .curriculum import resolve_curriculum

    if algo not in ALGOS:
        raise ValueError(f"unknown algo {algo!r:.80}; allowed: {', '.join(ALGOS)}")
    if env_id not in ENV_IDS:
        raise ValueError(f"unknown env id {env_id!r:.80}; allowed: {', '.join(ENV_IDS)}")
    if not isinstance(out, (str, Path)) or not str(out).strip():
        raise ValueError(f"out must name a folder, got {out!r:.80}")
    if resume and force:
        raise ValueError(
            "resume and force contradict each other (--resume continues the run in --out, --force "
            "removes it and starts over); give one of them"
        )
    max_envs = _max_num_envs()
    for name, v, hi in (
        ("timesteps", timesteps, MAX_TIMESTEPS),
        ("n_envs", n_envs, max_envs),
        ("eval_freq", eval_freq, MAX_TIMESTEPS),
        ("eval_episodes", eval_episodes, MAX_EVAL_EPISODES),
        ("checkpoint_freq", checkpoint_freq, MAX_TIMESTEPS),
    ):
        if v is not None:
            _count(name, v, 1, hi)
    _count("seed", seed, 0, MAX_SEED)
    _count("frame_stack", frame_stack, 0, MAX_FRAME_STACK)
    _count("verbose", verbose, 0, MAX_VERBOSE)
    if curriculum is not None and not isinstance(curriculum, bool):
        raise ValueError(f"curriculum must be True, False or None, got {curriculum!r:.80}")
    for name, v in (("env_kwargs", env_kwargs), ("hyperparams", hyperparams)):
        if v is not None and (not isinstance(v, dict) or not all(isinstance(k, str) for k in v)):
            raise ValueError(f"{name} must be a dict with string keys, got {v!r:.80}")
    spec = ResidualSpec(residual, residual_scale) if residual is not None else None
    raw_hp = load_hyperparams(algo, env_id, hyperparams_file)
    raw_hp.update(hyperparams or {})
    if not all(isinstance(k, str) for k in raw_hp):
        raise ValueError(f"hyperparameter names must be strings, got {sorted(map(repr, raw_hp))[:5]}")
    hp = check_hyperparams(parse_hyperparams(raw_hp), algo)
    _count("vehicles", vehicles, 1, MAX_VEHICLES)
    for name, v in (("memory_shield", memory_shield), ("normalize", normalize)):
        if v is not None and not isinstance(v, bool) or (name == "memory_shield" and v is None):
            raise ValueError(f"{name} must be True or False{' or None' if name == 'normalize' else ''}, got {v!r:.80}")
    extras = load_extras(env_id)
    if env_kwargs is None:
        env_kwargs = dict(extras.get("env_kwargs") or {})
    multi: Optional[dict] = None
    if vehicles > 1:  # the multi-vehicle env: its own kwargs apart, the single env's checked as usual
        if "field_mix" in env_kwargs or spec is not None or curriculum:
            raise ValueError(
                "vehicles >= 2 (the multi-vehicle env) trains without a field mix, a curriculum or a residual law"
            )
        env_kwargs, multi = split_multi_kwargs(env_kwargs)
        multi["num_vehicles"] = vehicles
        curriculum = False
    info = env_info(env_id, env_kwargs)  # the env checks its kwargs (one env, no vector env)
    new_field_mix(env_kwargs)  # an unknown field mix is an error here
    if spec is not None:
        spec.check_dim(info["dim"])
    n_envs = int(n_envs or hp.get("n_envs", 1))
    if multi is not None:
        from radar_avoid_gym.multi.sb3 import MultiVehicleVecEnv

        dim = int(info["dim"])
        probe = MultiVehicleVecEnv(
            dim, 1, vehicles, **{**env_kwargs, **{k: v for k, v in multi.items() if k != "num_vehicles"}}
        )  # it checks its kwargs
        probe.close()
        if n_envs * vehicles > MAX_NUM_ENVS:
            raise ValueError(f"n_envs x vehicles = {n_envs} x {vehicles} slots; at most {MAX_NUM_ENVS} (fewer n_envs)")
    slots = n_envs * vehicles
    total = int(timesteps if timesteps is not None else float(hp.get("n_timesteps", 1e5)))
    asked_normalize = normalize
    normalize = hp.get("normalize", False) if normalize is None else normalize
    if hp.get("env_wrapper"):  # the shield (the only wrapper check_hyperparams lets through)
        shield = True
    frame_stack = int(frame_stack or hp.get("frame_stack", 0) or 0)
    model_kwargs = {k: v for k, v in hp.items() if k not in ZOO_KEYS}
    _check_model_arguments(algo, hp, model_kwargs)
    _check_buffers(algo, hp, slots, int(info["obs_size"]), frame_stack, total)
    cur_cfg, cur = resolve_curriculum(env_id, extras, env_kwargs, curriculum)
    warnings = []
    if eval_freq is not None and eval_freq > total:
        warnings.append(
            f"--eval-freq {eval_freq:,} exceeds --timesteps {total:,}: this run never evaluates (no "
            "best_model.zip, no evaluation history, no curriculum step); give --eval-freq <= "
            f"{total:,}, or leave it out (default: {default_eval_freq(total, extras.get('eval_freq')):,} "
            "for this run)"
        )
    eval_freq = _count(
        "eval_freq", int(eval_freq or default_eval_freq(total, extras.get("eval_freq"))), 1, MAX_TIMESTEPS
    )
    eval_episodes = _count("eval_episodes", int(eval_episodes or extras.get("eval_episodes", 10)), 1, MAX_EVAL_EPISODES)
    checkpoint_freq = int(checkpoint_freq or _default_checkpoint_freq(total, extras.get("checkpoint_freq")))
    identity = {
        "algo": algo,
        "env_id": env_id,
        "env_kwargs": env_kwargs,
        "seed": seed,
        "n_envs": n_envs,
        "shield": bool(shield),
        "frame_stack": frame_stack,
        "backend": "native" if native else "dummy",
        "curriculum": cur_cfg if cur is not None else None,
        "hyperparams": {k: to_jsonable(v) for k, v in hp.items() if k != "n_timesteps"},
    }
    if spec is not None:  # only then, so that earlier runs keep their identity
        identity["residual"] = spec.as_dict()
    if memory_shield:
        identity["memory_shield"] = True
    if asked_normalize is not None:  # (an override of the file's normalize: part of the run)
        identity["normalize"] = bool(asked_normalize)
    if multi is not None:
        identity["multi"] = multi
    return {
        "residual": spec,
        "raw_hyperparams": raw_hp,
        "hyperparams": hp,
        "env_kwargs": env_kwargs,
        "n_envs": n_envs,
        "timesteps": total,
        "normalize": normalize,
        "shield": bool(shield),
        "frame_stack": frame_stack,
        "curriculum_config": cur_cfg,
        "curriculum": cur,
        "eval_freq": eval_freq,
        "eval_episodes": eval_episodes,
        "checkpoint_freq": checkpoint_freq,
        "identity": identity,
        "env_info": info,
        "warnings": warnings,
        "multi": multi,
        "memory_shield": bool(memory_shield),
    }


_best_reward = best_reward  # (the name earlier versions used)


class SB3Backend(Backend):
    """Stable-Baselines3 / sb3-contrib as a :class:`~.backend.Backend`: the native batched vector env (or
    DummyVecEnv, or the multi-vehicle :class:`~radar_avoid_gym.multi.sb3.MultiVehicleVecEnv`), the
    wrappers of :func:`.envs.make_vec`, ``EvalCallback`` on held-out seeds, checkpoints of :mod:`.checkpoints`.

    :param native: the native vector env (False: ``DummyVecEnv`` over ``gymnasium.make``).
    :param extra_callbacks: more SB3 callbacks (e.g. the sweep's reporter, :mod:`.sweep`).
    """

    name = "sb3"

    def __init__(
        self,
        *,
        native: bool = True,
        verbose: int = 0,
        progress_bar: bool = True,
        tensorboard: bool = True,
        extra_callbacks: Optional[list] = None,
        log: Any = print,
    ) -> None:
        self.native, self.verbose, self.progress_bar = bool(native), verbose, progress_bar
        self.tensorboard, self.extra_callbacks, self.log = tensorboard, list(extra_callbacks or []), log
        self.model = self.venv = self.eval_env = self.vn = None
        self.eval_cb = self.cur_cb = None

    # ------------------------------------------------------------------ resolve
    def plan(self, spec: RunSpec) -> dict:
        plan = prepare(
            spec.algo,
            spec.env_id,
            timesteps=spec.timesteps,
            seed=spec.seed,
            env_kwargs=spec.gym_env_kwargs(),
            n_envs=spec.n_envs,
            shield=spec.shield,
            frame_stack=spec.frame_stack,
            residual=spec.residual,
            residual_scale=spec.residual_scale,
            curriculum=spec.curriculum,
            eval_freq=spec.eval_freq,
            eval_episodes=spec.eval_episodes,
            checkpoint_freq=spec.checkpoint_freq,
            hyperparams=spec.hyperparams,
            hyperparams_file=spec.hyperparams_file,
            native=self.native,
            verbose=self.verbose,
            memory_shield=spec.memory_shield,
            normalize=spec.normalize,
            vehicles=spec.vehicles,
        )
        plan["spec"] = spec
        plan["meta_backend"] = plan["identity"]["backend"]
        plan["eval_envs"] = min(plan["n_envs"], plan["eval_episodes"])
        return plan

    def checkpoint_steps(self, outp: Path) -> list[int]:
        return ckp.candidates(outp)

    # ------------------------------------------------------------------ build
    def build(self, plan: dict, outp: Path) -> None:
        from stable_baselines3.common.vec_env import VecNormalize

        try:
            import torch

            torch.set_num_threads(max(1, min(2, torch.get_num_threads())))
        except Exception:  # noqa: BLE001
            pass
        remove_work_dir(outp)  # a killed session's SB3 work folder (never read)
        spec: RunSpec = plan["spec"]
        self.plan_, self.outp, self.spec = plan, outp, spec
        env_kwargs, cur = plan["env_kwargs"], plan["curriculum"]
        self.mix = mix = new_field_mix(env_kwargs)  # shared by this run's training and evaluation envs
        common = dict(
            shield=plan["shield"],
            memory_shield=spec.memory_shield,
            frame_stack=plan["frame_stack"],
            curriculum=cur is not None,
            native=self.native,
            residual=plan["residual"],
            field_mix=mix,
            vehicles=spec.vehicles,
            multi_kwargs=plan["multi"],
        )
        n_envs = plan["n_envs"]
        self.venv, self.backend_kind = make_vec(spec.env_id, n_envs, spec.seed, env_kwargs, **common)
        self.eval_env, _ = make_vec(spec.env_id, plan["eval_envs"], EVAL_SEED_OFFSET + spec.seed, env_kwargs, **common)
        self.venv = wrap_normalize(self.venv, plan["normalize"], training=True)
        if plan["normalize"]:
            self.eval_env = wrap_normalize(self.eval_env, plan["normalize"], training=False)
        self.vn = self.venv if isinstance(self.venv, VecNormalize) else None
        hp = plan["hyperparams"]
        self.cls = algo_class(spec.algo)
        self.tb = str(outp / "tb") if self.tensorboard else None
        self.model_kwargs = {k: v for k, v in hp.items() if k not in ZOO_KEYS}
        if hp.get("noise_type") and spec.algo in ("td3", "sac"):
            from stable_baselines3.common.noise import NormalActionNoise

            d = self.venv.action_space.shape[0]
            self.model_kwargs["action_noise"] = NormalActionNoise(
                np.zeros(d), float(hp.get("noise_std", 0.1)) * np.ones(d)
            )

    def _new_model(self) -> Any:
        return self.cls(
            self.plan_["hyperparams"].get("policy", "MlpPolicy"),
            self.venv,
            seed=self.spec.seed,
            verbose=self.verbose,
            tensorboard_log=self.tb,
            device="cpu",
            **self.model_kwargs,
        )

    def resume(self, outp: Path, log: Callable[[str], Any]) -> tuple[int, dict]:
        cur, mix, spec = self.plan_["curriculum"], self.mix, self.spec

        def load(ck):
            # a fresh model of this run's own (validated) hyperparameters, the checkpoint's state dicts loaded
            # into it with weights_only and its counters from the record: nothing of the zip is unpickled
            st = load_stats(ck.stats) if ck.stats is not None else None
            loaded = load_state_into(self._new_model(), ck.model, ck.record.get("model"), ck.model.name, ck.steps)
            if ck.replay_buffer is not None:  # SAC, TD3: the transitions of the checkpoint (data, no pickle)
                ckp.load_replay_buffer(ck.replay_buffer, loaded)
            return loaded, st

        env_kwargs = self.plan_["env_kwargs"]
        shape = ckp.RunShape(
            cur.stages if cur is not None else None,
            (str(env_kwargs["field_mix"]), len(mix.stages)) if mix is not None else None,
        )
        ckpt, (model, stats), skipped = ckp.find_resumable(outp, self.vn is not None, load, shape)
        for why in skipped:
            log(f"skipping checkpoint at {why}")
        if stats is not None:
            stats.apply_to(self.vn)
        record = ckpt.record
        self.model = model
        done = int(model.num_timesteps)
        model.set_random_seed((spec.seed + done) % 2**32)  # a resumed run is reproducible from its checkpoint
        if cur is not None:  # the record was validated for this run's curriculum and field mix (shape)
            cur.restore(record["curriculum"])
        if mix is not None:
            mix.restore(record["field_mix"])
        if ckpt.replay_buffer is not None:
            rb = model.replay_buffer
            log(f"replay buffer restored: {(rb.buffer_size if rb.full else rb.pos) * rb.n_envs:,} transitions")
        elif getattr(model, "replay_buffer", None) is not None:
            log("the checkpoint holds no replay buffer (written by an older version): resuming with an empty one")
        return done, record

    def start(self, done: int, record: dict) -> None:
        from .curriculum import CurriculumCallback

        if self.model is None:
            self.model = self._new_model()
        plan, cur = self.plan_, self.plan_["curriculum"]
        _say_rounding(self.model, self.spec.algo, done, plan["timesteps"], self.log)
        self.cur_cb = (
            CurriculumCallback(cur, self.venv, self.eval_env, verbose=self.verbose) if cur is not None else None
        )
        if self.cur_cb is not None:
            self.cur_cb.history = list((record.get("curriculum") or {}).get("history") or [])
        n_slots = int(self.venv.num_envs)
        self.eval_cb = _SafeEval.make(
            self.eval_env,
            self.outp,
            record.get("evaluations") or {},
            best_reward(record),
            done // n_slots,
            n_eval_episodes=plan["eval_episodes"],
            eval_freq=max(1, plan["eval_freq"] // n_slots),
            deterministic=True,
            callback_after_eval=self.cur_cb,
            verbose=self.verbose,
        )
        if done:
            self.eval_cb.write_npz()  # the history up to the checkpoint (a killed session's later evaluations are redone)

    # ------------------------------------------------------------------ learn
    @property
    def steps(self) -> int:
        return int(self.model.num_timesteps) if self.model is not None else 0

    def history(self) -> dict:
        return self.eval_cb.history() if self.eval_cb is not None else empty_history()

    def best(self) -> float:
        return float(self.eval_cb.best_mean_reward) if self.eval_cb is not None else -np.inf

    def _curriculum_state(self) -> Optional[dict]:
        from .curriculum import curriculum_state

        cur = self.plan_["curriculum"]
        return curriculum_state(cur, self.cur_cb.history if cur is not None else [])

    def state(self) -> dict:
        return {
            "curriculum": self._curriculum_state(),
            "field_mix": field_mix_state(self.mix, self.plan_["env_kwargs"].get("field_mix")),
        }

    def curriculum_meta(self) -> Optional[dict]:
        from .curriculum import curriculum_meta

        cur = self.plan_["curriculum"]
        return curriculum_meta(cur, self.cur_cb.history if cur is not None else [])

    def learn(
        self, done: int, total: int, checkpoint: Callable[[], None], stop: dict, heartbeat: Callable[[], None]
    ) -> None:
        from stable_baselines3.common.callbacks import BaseCallback, CallbackList

        freq, outp, backend = int(self.plan_["checkpoint_freq"]), self.outp, self

        class Keeper(BaseCallback):
            """Checkpoints at the first rollout start after every ``checkpoint_freq`` steps (the model has
            then learned from every step it counts); stops learning after a signal; heartbeats."""

            def __init__(self) -> None:
                super().__init__()
                self.next = (done // freq + 1) * freq
                self.last_beat = time.perf_counter()
                self.rollout_start = done

            def _on_rollout_start(self) -> None:
                self.rollout_start = int(self.model.num_timesteps)
                if self.rollout_start >= self.next:
                    checkpoint()
                    self.next = (self.rollout_start // freq + 1) * freq

            def _on_step(self) -> bool:
                if stop["signal"] is not None:
                    # the steps of the unfinished rollout were not learned from: do not count them
                    self.model.num_timesteps = self.rollout_start
                    return False
                return True

            def _on_rollout_end(self) -> None:
                if time.perf_counter() - self.last_beat > 5.0:
                    self.last_beat = time.perf_counter()
                    heartbeat()
                    if backend.plan_["curriculum"] is not None:
                        atomic_write_json(outp / "curriculum.json", backend._curriculum_state())

        self.model.learn(
            total - done,
            callback=CallbackList([self.eval_cb, Keeper(), *self.extra_callbacks]),
            progress_bar=self.progress_bar,
            reset_num_timesteps=done == 0,
            tb_log_name=f"{self.spec.algo}",
        )

    # ------------------------------------------------------------------ write, read
    def save_checkpoint(self, outp: Path, steps: int, record: dict) -> None:
        # (after a signal the unfinished rollout's steps are not counted: nor are its evaluations,
        # which the resumed run does again)
        ckp.save_checkpoint(outp, self.model, self.vn, record)

    def save(self, outp: Path) -> None:
        atomic_save(outp / "model.zip", self.model.save)
        write_sidecar(outp / "model.zip", self.model)  # model.json: the record the model loads from without unpickling
        if self.vn is not None:
            save_stats(self.vn, outp / "vecnormalize.json")
        if self.plan_["curriculum"] is not None:
            atomic_write_json(outp / "curriculum.json", self._curriculum_state())

    def close(self) -> None:
        for v in (self.venv, self.eval_env):
            if v is not None:
                v.close()

    @classmethod
    def load(cls, outp: Path, best: bool = False, trust_pickle: bool = False) -> Any:
        from .agents import load_run

        return load_run(str(outp), best=best, trust_pickle=trust_pickle)

    def predict(self, observation: Any, deterministic: bool = True) -> Any:
        obs = np.asarray(observation, dtype=np.float32)
        if self.vn is not None:
            obs = self.vn.normalize_obs(obs)
        return self.model.predict(obs, deterministic=deterministic)[0]


def train(
    algo: str,
    env_id: str,
    *,
    out: str,
    timesteps: Optional[int] = None,
    seed: int = 0,
    env_kwargs: Optional[dict] = None,
    n_envs: Optional[int] = None,
    shield: bool = False,
    frame_stack: int = 0,
    residual: Optional[str] = None,
    residual_scale: float = 0.5,
    curriculum: Optional[bool] = None,
    resume: bool = False,
    force: bool = False,
    eval_freq: Optional[int] = None,
    eval_episodes: Optional[int] = None,
    checkpoint_freq: Optional[int] = None,
    hyperparams: Optional[dict] = None,
    hyperparams_file: Optional[str] = None,
    progress_bar: bool = True,
    tensorboard: bool = True,
    native: bool = True,
    verbose: int = 0,
    command: Optional[str] = None,
    handle_signals: bool = True,
    log: Any = print,
    extra_callbacks: Optional[list] = None,
    memory_shield: bool = False,
    normalize: Optional[bool] = None,
    vehicles: int = 1,
) -> dict:
    """Train with Stable-Baselines3 and save; returns the metadata written to ``out/train_meta.json``.

    A thin wrapper: the arguments become a :class:`~.spec.RunSpec` (``backend="sb3"``), trained by
    :class:`SB3Backend` through :func:`.backend.execute`, the one path of every backend.

    :param algo: one of :data:`ALGOS`.
    :param env_id: a registered id (``RadarAvoid2D-v0`` / ``RadarAvoid3D-v0``).
    :param out: output folder (see the module docstring); checked for writability first. A folder
        that holds another run (other algo, env, seed, kwargs or hyperparameters), or this run
        without ``resume``, is refused unless ``force`` (which removes the old run's files).
    :param timesteps: the run's *total* environment steps (default: ``n_timesteps`` of the YAML);
        with ``resume`` the run continues from its newest complete checkpoint up to this total.
    :param seed: training seed (envs ``seed + i``; eval envs ``EVAL_SEED_OFFSET + seed + i``).
    :param env_kwargs: kwargs of the training and evaluation envs (default: ``radar_avoid.yml``'s).
    :param n_envs: parallel envs (default: the YAML's); with ``vehicles`` >= 2 the number of fields.
    :param shield: pass every command through the paper's eqs. 6-8 (:mod:`.shield`).
    :param memory_shield: pass every command through the :class:`~.shield.MemoryShield` (eqs. 6-8 and
        the remembered returns), in training and in the trained policy.
    :param frame_stack: stack this many observations (memory); 0/1 = off.
    :param residual: a law name: the policy's action corrects that law's command (:mod:`.residual`),
        with authority ``residual_scale`` (action units, in (0, 2]).
    :param curriculum: step field difficulty by eval success (default: on when the extras define one
        and ``env_kwargs`` set neither the field, a field mix, nor an option the stages set, such as
        ``density``; asked for with such an option, a ``ValueError``).
    :param normalize: observation normalisation (default: the YAML's ``normalize``).
    :param vehicles: 1, or 2 and more: the multi-vehicle env, every vehicle of every field one VecEnv slot
        of one shared policy (:class:`~radar_avoid_gym.multi.sb3.MultiVehicleVecEnv`).
    :param checkpoint_freq: env steps between checkpoints (default: 10% of ``timesteps``, or the
        YAML's ``checkpoint_freq`` if smaller). SIGINT/SIGTERM also write a checkpoint, then stop.
    :param hyperparams: overrides of the YAML entry (model kwargs or rl-zoo3 keys), parsed by the
        whitelist of :mod:`.hyperparams_parser`.
    :param handle_signals: catch SIGINT/SIGTERM (main thread only): checkpoint, then return with
        ``meta["interrupted"]`` set to the signal's name.
    :param extra_callbacks: more SB3 callbacks (e.g. the sweep's reporter, :mod:`.sweep`).
    """
    _count("verbose", verbose, 0, MAX_VERBOSE)
    if curriculum is not None and not isinstance(curriculum, bool):
        raise ValueError(f"curriculum must be True, False or None, got {curriculum!r:.80}")
    for name, v in (("env_kwargs", env_kwargs), ("hyperparams", hyperparams)):
        if v is not None and (not isinstance(v, dict) or not all(isinstance(k, str) for k in v)):
            raise ValueError(f"{name} must be a dict with string keys, got {v!r:.80}")
    spec = RunSpec(
        algo=algo,
        env_id=env_id,
        backend="sb3",
        env_kwargs=env_kwargs,
        curriculum=curriculum,
        shield=shield,
        memory_shield=memory_shield,
        frame_stack=frame_stack,
        residual=residual,
        residual_scale=residual_scale,
        normalize=normalize,
        timesteps=timesteps,
        seed=seed,
        n_envs=n_envs,
        checkpoint_freq=checkpoint_freq,
        eval_freq=eval_freq,
        eval_episodes=eval_episodes,
        vehicles=vehicles,
        hyperparams=hyperparams,
        hyperparams_file=hyperparams_file,
    )
    backend = SB3Backend(
        native=native,
        verbose=verbose,
        progress_bar=progress_bar,
        tensorboard=tensorboard,
        extra_callbacks=extra_callbacks,
        log=log,
    )
    return execute(
        backend, spec, out=out, resume=resume, force=force, command=command, handle_signals=handle_signals, log=log
    )


def run(
    spec: RunSpec,
    *,
    out: str,
    resume: bool = False,
    force: bool = False,
    command: Optional[str] = None,
    handle_signals: bool = True,
    log: Any = print,
    **options: Any,
) -> dict:
    """Train ``spec`` with the backend it names (:class:`SB3Backend` or :class:`.rllib_backend.RLlibBackend`).

    ``options``: the backend's own settings (SB3: ``native``, ``verbose``, ``progress_bar``,
    ``tensorboard``, ``extra_callbacks``; RLlib: ``num_env_runners``, ``vector``, ``ray_address``,
    ``on_eval``, ``verbose``, ``trust_pickle``).
    """
    if not isinstance(spec, RunSpec):
        raise ValueError(f"spec must be a RunSpec, got {type(spec).__name__}")
    if spec.backend == "rllib":
        backend: Backend = RLlibBackend(**options)
    else:
        backend = SB3Backend(log=log, **options)
    return execute(
        backend, spec, out=out, resume=resume, force=force, command=command, handle_signals=handle_signals, log=log
    )


def _extras_text(key: str) -> str:
    """The value of ``key`` in ``radar_avoid.yml`` for the help texts: one number when every env id has the same."""
    vals = {env_id: load_extras(env_id).get(key) for env_id in ENV_IDS}
    if len(set(vals.values())) == 1:
        v = next(iter(vals.values()))
        return f"{v:,}" if isinstance(v, int) else str(v)
    return ", ".join(f"{v:,} for {k}" if isinstance(v, int) else f"{v} for {k}" for k, v in vals.items())


def build_parser() -> argparse.ArgumentParser:

    p = OneLineParser(
        prog="radar-avoid train",
        description="train an agent on a RadarAvoid env (SB3 or RLlib; one or several vehicles)",
        epilog="Checkpoints (every 10% of the run by default, and on SIGINT/SIGTERM) go to OUT/checkpoints; "
        "--resume continues from the newest complete one up to --timesteps, the run's total. Evaluations "
        f"(held-out seeds) run at least {MIN_EVALUATIONS} times per run by default.",
    )
    p.add_argument("--algo", required=True, choices=ALGOS, help="algorithm")
    p.add_argument("--env", required=True, choices=ENV_IDS, metavar="ENV_ID", help=f"env id: {', '.join(ENV_IDS)}")
    p.add_argument(
        "--env-kwargs",
        nargs="*",
        default=None,
        metavar="KEY:VALUE",
        help="env kwargs, rl-zoo3 style (density:0.02 start:'[0,0]'); default: radar_avoid.yml's",
    )
    p.add_argument(
        "--timesteps",
        type=int_in(1, MAX_TIMESTEPS),
        default=None,
        help="the run's total env steps, also on --resume (default: the YAML's n_timesteps)",
    )
    p.add_argument("--seed", type=int_in(0, MAX_SEED), default=0, help="training seed (envs seed+i; default 0)")
    p.add_argument("--out", required=True, help="output folder (refused if it holds another run, see --force)")
    p.add_argument(
        "--n-envs",
        type=int_in(1, _max_num_envs()),
        default=None,
        help=f"parallel envs, at most {_max_num_envs()} (default: the YAML's)",
    )
    p.add_argument("--shield", action="store_true", help="shielded policy: commands pass through eqs. 6-8")
    p.add_argument(
        "--memory-shield",
        action="store_true",
        help="the memory shield in the loop: eqs. 6-8 and a margin from the returns seen before",
    )
    ng = p.add_mutually_exclusive_group()
    ng.add_argument(
        "--normalize",
        dest="normalize",
        action="store_true",
        default=None,
        help="normalise observations (sb3: VecNormalize; rllib: its MeanStdFilter connector; default: the "
        "hyperparameter file's normalize)",
    )
    ng.add_argument("--no-normalize", dest="normalize", action="store_false", help="no observation normalisation")
    p.add_argument(
        "--vehicles",
        type=int_in(1, MAX_VEHICLES),
        default=1,
        help=f"vehicles per field, at most {MAX_VEHICLES}: 2 or more train one policy shared by every "
        "vehicle on the multi-vehicle env (--n-envs fields; default 1: the single-vehicle env)",
    )
    p.add_argument(
        "--independent",
        action="store_true",
        help="rllib with --vehicles >= 2: one policy per vehicle instead of a shared one",
    )
    p.add_argument(
        "--frame-stack",
        type=int_in(0, MAX_FRAME_STACK),
        default=0,
        help=f"stack N observations, at most {MAX_FRAME_STACK} (memory; default 0 = off)",
    )
    p.add_argument(
        "--residual",
        default=None,
        metavar="LAW",
        help="residual agent: the policy's action corrects this law's command (e.g. turn)",
    )
    p.add_argument(
        "--residual-scale",
        type=float_in(0.0, MAX_SCALE, lo_open=True),
        default=0.5,
        help="residual authority in action units (fractions of v_max), in (0, 2]; default 0.5",
    )
    g = p.add_mutually_exclusive_group()
    g.add_argument(
        "--curriculum",
        dest="curriculum",
        action="store_true",
        default=None,
        help="step the field density up by evaluation success (default: on unless --env-kwargs sets field, field_mix or density)",
    )
    g.add_argument("--no-curriculum", dest="curriculum", action="store_false", help="no curriculum")
    rf = p.add_mutually_exclusive_group()
    rf.add_argument(
        "--resume",
        action="store_true",
        help=RESUME_HELP.format(
            what="run",
            record="checkpoint in --out, up to --timesteps (the total)",
            settings="algo, env, env kwargs, seed, n_envs, shield, frame stack, curriculum, hyperparameters",
        ),
    )
    rf.add_argument(
        "--force",
        action="store_true",
        help="start over in an --out that holds a run (its checkpoints, evaluations and model are removed)",
    )
    yml_freq, yml_episodes = _extras_text("eval_freq"), _extras_text("eval_episodes")
    p.add_argument(
        "--eval-freq",
        type=int_in(1, MAX_TIMESTEPS),
        default=None,
        help=f"env steps between evaluations (default: radar_avoid.yml's eval_freq, {yml_freq}, or a fifth of "
        f"--timesteps, whichever is smaller, so that a run evaluates at least {MIN_EVALUATIONS} times; a "
        "value above --timesteps is warned about: that run never evaluates)",
    )
    p.add_argument(
        "--eval-episodes",
        type=int_in(1, MAX_EVAL_EPISODES),
        default=None,
        help=f"episodes per evaluation, at most {MAX_EVAL_EPISODES:,} (default: radar_avoid.yml's "
        f"eval_episodes, {yml_episodes})",
    )
    p.add_argument(
        "--checkpoint-freq",
        type=int_in(1, MAX_TIMESTEPS),
        default=None,
        help="env steps between checkpoints (default: 10%% of --timesteps)",
    )
    p.add_argument(
        "--hyperparams",
        nargs="*",
        default=None,
        metavar="KEY:VALUE",
        help="override YAML entries (values: numbers, lists, dicts, nn.<activation>, lin_<x>; never code)",
    )
    p.add_argument("--conf-file", default=None, help="another rl-zoo3 style YAML file")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--no-tensorboard", action="store_true", help="no tensorboard logs")
    p.add_argument(
        "--dummy",
        action="store_true",
        help="fallback: SB3 DummyVecEnv over gymnasium.make instead of the native vector env",
    )
    p.add_argument("-v", "--verbose", type=int_in(0, MAX_VERBOSE), default=1, help="SB3 verbosity (0, 1, 2; default 1)")
    # RLlib (optional, the ray extra): radar_avoid_gym.training.rllib_backend
    p.add_argument("--backend", choices=("sb3", "rllib"), default="sb3", help="sb3 (default) or rllib (RLlib's PPO)")
    p.add_argument("--ray", default=None, metavar="ADDRESS", help="rllib: local (default), auto or HOST:PORT")
    p.add_argument(
        "--num-env-runners",
        type=int_in(0, MAX_ENV_RUNNERS),
        default=None,
        help="rllib: remote env runners (default 0: sample here)",
    )
    p.add_argument("--rllib-sync", action="store_true", help="rllib: sync vector over single envs, not the native one")
    p.add_argument(
        "--trust-pickle",
        action="store_true",
        help="rllib --resume: restore a run folder not made by radar-avoid under this user account "
        "(RLlib's saved state is unpickled, which can run code; a warning is issued): only for folders "
        "you trust",
    )
    return p


#: options of the rllib backend only (an error with ``--backend sb3``, where they would be ignored)
RLLIB_OPTIONS = (
    ("--ray", "ray", None),
    ("--num-env-runners", "num_env_runners", None),
    ("--rllib-sync", "rllib_sync", False),
    ("--trust-pickle", "trust_pickle", False),
)


def _check_cli(a: argparse.Namespace) -> None:
    """Contradictory or unused options of ``radar-avoid train`` (``ValueError``)."""
    if a.resume and a.force:
        raise ValueError(
            "--resume and --force contradict each other (--resume continues the run in --out, "
            "--force removes it and starts over); give one of them"
        )
    if not a.out.strip():
        raise ValueError("--out must name a folder, got ''")
    if a.backend == "sb3":  # (the sb3-only options with --backend rllib: rllib_backend.main_from_args)
        unused = [flag for flag, dest, default in RLLIB_OPTIONS if getattr(a, dest) != default]
        if unused:
            raise ValueError(
                f"{', '.join(unused)} {'is' if len(unused) == 1 else 'are'} for --backend rllib only "
                "(the sb3 backend trains here, in this process); drop it, or add --backend rllib"
            )


def _check_rllib(a: argparse.Namespace, env_kwargs: Optional[dict], hyper: Optional[dict]) -> None:
    """The checks of ``--backend rllib`` that need no Ray: the options it does not train with, the
    hyperparameter ranges, env kwargs (:meth:`.rllib_backend.RLlibBackend.plan`)."""

    if a.algo not in RLLIB_ALGOS:
        raise ValueError(f"--algo {a.algo} is not supported with --backend rllib; allowed: {', '.join(RLLIB_ALGOS)}")
    if not unsupported_options(a):  # (those: main's one-line error, exit code 2)
        RLlibBackend().plan(spec_from_args(a, env_kwargs, hyper))


def spec_from_args(a: argparse.Namespace, env_kwargs: Optional[dict], hyper: Optional[dict]) -> RunSpec:
    """The :class:`~.spec.RunSpec` of parsed ``radar-avoid train`` arguments (``ValueError`` on a bad combination)."""
    if a.independent and a.backend != "rllib":
        raise ValueError(
            "--independent (one policy per vehicle) is for --backend rllib only; the sb3 backend "
            "trains one policy shared by every vehicle"
        )
    return RunSpec(
        algo=a.algo,
        env_id=a.env,
        backend=a.backend,
        env_kwargs=env_kwargs,
        curriculum=a.curriculum,
        shield=a.shield,
        memory_shield=a.memory_shield,
        frame_stack=a.frame_stack,
        residual=a.residual,
        residual_scale=a.residual_scale,
        normalize=a.normalize,
        timesteps=a.timesteps,
        seed=a.seed,
        n_envs=a.n_envs,
        checkpoint_freq=a.checkpoint_freq,
        eval_freq=a.eval_freq,
        eval_episodes=a.eval_episodes,
        vehicles=a.vehicles,
        independent=a.independent,
        hyperparams=hyper,
        hyperparams_file=a.conf_file,
    )


def validate_args(argv: Sequence[str]) -> tuple[argparse.Namespace, Optional[dict]]:
    """Parse ``radar-avoid train`` arguments and run every check that comes before training.

    Nothing is written and nothing trains: the arguments, then :func:`prepare` (sb3) or the
    hyperparameter and env checks of the rllib backend. Bad input exits with code 2 and one line
    ``radar-avoid train: error: ...`` (argparse's usage line above it for a bad option).

    :returns: the parsed arguments and :func:`prepare`'s settings (None for ``--backend rllib``).
    """
    parser = build_parser()
    a = parser.parse_args(list(argv))
    try:
        _check_cli(a)
        env_kwargs = parse_env_kwargs(a.env_kwargs) if a.env_kwargs is not None else None
        hyper = parse_env_kwargs(a.hyperparams, "--hyperparams") if a.hyperparams else None
        if a.backend == "rllib":
            _check_rllib(a, env_kwargs, hyper)
            if a.num_env_runners is None:
                a.num_env_runners = 0
            a.parsed_env_kwargs, a.parsed_hyperparams = env_kwargs, hyper
            return a, None
        spec_from_args(a, env_kwargs, hyper)
        plan = prepare(
            a.algo,
            a.env,
            out=a.out,
            timesteps=a.timesteps,
            seed=a.seed,
            env_kwargs=env_kwargs,
            n_envs=a.n_envs,
            shield=a.shield,
            frame_stack=a.frame_stack,
            residual=a.residual,
            residual_scale=a.residual_scale,
            curriculum=a.curriculum,
            resume=a.resume,
            force=a.force,
            eval_freq=a.eval_freq,
            eval_episodes=a.eval_episodes,
            checkpoint_freq=a.checkpoint_freq,
            hyperparams=hyper,
            hyperparams_file=a.conf_file,
            native=not a.dummy,
            verbose=a.verbose,
            memory_shield=a.memory_shield,
            vehicles=a.vehicles,
            normalize=a.normalize,
        )
    except (ValueError, TypeError, OSError) as e:
        parser.exit(2, f"{parser.prog}: error: {one_line(e)}\n")
    a.parsed_env_kwargs, a.parsed_hyperparams = env_kwargs, hyper
    return a, plan


def main(argv: Optional[Sequence[str]] = None) -> int:
    """``radar-avoid train``: the arguments become a :class:`~.spec.RunSpec`, trained by :func:`run` (either backend)."""
    from .raysupport import RayMissing

    argv = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser()
    a, _ = validate_args(argv)
    command = "radar-avoid train " + " ".join(shlex.quote(x) for x in argv)
    if a.backend == "rllib" and unsupported_options(a):
        print(
            f"{parser.prog}: error: {', '.join(unsupported_options(a))} not supported with --backend rllib",
            file=sys.stderr,
        )
        return 2
    try:
        spec = spec_from_args(a, a.parsed_env_kwargs, a.parsed_hyperparams)
        if a.backend == "rllib":
            options = dict(
                num_env_runners=a.num_env_runners,
                vector=not a.rllib_sync,
                ray_address=a.ray or "local",
                verbose=a.verbose,
                trust_pickle=a.trust_pickle,
            )
        else:
            options = dict(
                native=not a.dummy, verbose=a.verbose, progress_bar=not a.no_progress, tensorboard=not a.no_tensorboard
            )
        meta = run(spec, out=a.out, resume=a.resume, force=a.force, command=command, **options)
    except (
        ResumeError,
        RunMismatchError,
        ValueError,
        TypeError,
        OSError,
        RayMissing,
        ConnectionError,
        TrainingStopped,
    ) as e:
        if a.backend == "rllib":  # (the rllib backend's errors return 2, as its earlier entry did)
            print(f"{parser.prog}: error: {one_line(e)}", file=sys.stderr)
            return 2
        parser.exit(2, f"{parser.prog}: error: {one_line(e)}\n")
    keys = ("algo", "env_id", "timesteps", "target_timesteps", "train_wall_s", "backend", "vehicles")
    if a.backend == "rllib":
        keys += ("build_s", "train_steps_per_s")
    print(json.dumps({k: meta.get(k) for k in keys}))
    if meta.get("interrupted"):
        import signal

        return 128 + int(signal.Signals[meta["interrupted"]])
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
