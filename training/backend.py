"""One training path for every backend: resolve -> build -> resume -> learn -> write.

:func:`execute` runs a :class:`~.spec.RunSpec` through a :class:`Backend` (Stable-Baselines3:
:class:`.train.SB3Backend`; RLlib: :class:`.rllib_backend.RLlibBackend`). What is the same for
both lives here, once:

* the output folder and the resume rule: ``run.json`` holds the run's identity; a folder of
  another run, or of this run without ``resume``, is refused unless ``force``; ``resume``
  continues from the newest complete checkpoint up to ``timesteps``, the run's total
  (:func:`.checkpoints.check_identity`);
* the checkpoint cadence (:func:`.spec.default_checkpoint_freq`), the checkpoint record's shared
  part (:func:`checkpoint_record`: evaluation history, best mean reward, curriculum, field mix),
  a checkpoint on SIGINT/SIGTERM and a final one;
* the evaluation history on held-out seeds ``EVAL_SEED_OFFSET + seed + i``, in SB3's
  ``EvalCallback`` arrays (``timesteps``, ``results``, ``ep_lengths``, ``successes``), written to
  ``eval/evaluations.npz``; the best model is the one of the highest mean evaluation reward;
* ``sessions.json`` (the wall time of every session) and the one metadata writer
  (:func:`run_meta`, ``train_meta.json``).
"""

from __future__ import annotations

import signal
import threading
import time
from datetime import datetime, timezone
from pathlib import Path
from typing import Any, Callable, Optional

import numpy as np

from radar_avoid_gym.atomic import atomic_save, atomic_write_json, check_writable, remove_stale_temps

from . import checkpoints as ckp
from .seeds import EVAL_SEED_OFFSET
from .spec import RunSpec

EVAL_KEYS = ("timesteps", "results", "ep_lengths", "successes")


def empty_history() -> dict:
    return {k: [] for k in EVAL_KEYS}


def history_upto(history: dict, upto: Optional[int] = None) -> dict:
    """The evaluations of ``history`` at or before ``upto`` steps, as plain JSON data."""
    ts = list(history.get("timesteps", []))
    n = len(ts) if upto is None else sum(int(t) <= upto for t in ts)
    succ = history.get("successes") or []
    return {
        "timesteps": [int(t) for t in ts[:n]],
        "results": [[float(x) for x in r] for r in history.get("results", [])[:n]],
        "ep_lengths": [[int(x) for x in r] for r in history.get("ep_lengths", [])[:n]],
        "successes": [[bool(x) for x in r] for r in succ[:n]],
    }


def write_evaluations(outp: Path, history: dict) -> None:
    """``eval/evaluations.npz`` (SB3 EvalCallback's arrays), atomically; nothing before the first evaluation."""
    h = history_upto(history)
    if not h["timesteps"]:
        return
    extra = {"successes": h["successes"]} if h["successes"] else {}
    (outp / "eval").mkdir(parents=True, exist_ok=True)
    atomic_save(
        outp / "eval" / "evaluations.npz",
        lambda buf: np.savez(buf, timesteps=h["timesteps"], results=h["results"], ep_lengths=h["ep_lengths"], **extra),
    )


def eval_summary(history: dict) -> Optional[dict]:
    """``train_meta.json``'s ``eval``: timesteps, mean reward and success rate of each evaluation (None: none)."""
    h = history_upto(history)
    if not h["timesteps"]:
        return None
    out = {"timesteps": h["timesteps"], "mean_reward": [float(np.mean(r)) for r in h["results"]]}
    if h["successes"]:
        out["success_rate"] = [float(np.mean(r)) for r in h["successes"]]
    return out


def best_reward(record: dict) -> float:
    """A checkpoint record's best mean reward; -inf when there is none yet (written as null, or absent)."""
    best = record.get("best_mean_reward")
    return -np.inf if best is None else float(best)


class TrainingStopped(RuntimeError):
    """Training cannot go on (for example every RLlib env runner was lost with its node); the
    newest complete checkpoint stays for ``--resume``. The command line reports it in one line
    and exits with status 2."""


class Backend:
    """What :func:`execute` needs of a training library (one instance per run).

    ``plan`` resolves and checks the spec (nothing built or written); ``build`` makes the envs and
    the model; ``resume`` loads the newest complete checkpoint; ``learn`` trains up to a total,
    calling ``checkpoint()`` every ``checkpoint_freq`` steps and stopping when ``stop["signal"]``
    is set; ``save_checkpoint`` / ``save`` write; :meth:`load` (a class method) reads a finished
    run back as a policy with SB3's ``predict``; :meth:`predict` acts with the model being trained.
    """

    #: the spec's backend this class trains
    name = ""

    # ------------------------------------------------------------------ resolve
    def plan(self, spec: RunSpec) -> dict:
        """The run's resolved settings: at least ``identity``, ``timesteps``, ``n_envs``, ``env_kwargs``,
        ``eval_freq``, ``eval_episodes``, ``checkpoint_freq``, ``warnings``; ``ValueError`` on bad input."""
        raise NotImplementedError

    def preflight(self) -> None:
        """What must hold before anything is written (e.g. the library is installed); raises otherwise."""

    def checkpoint_steps(self, outp: Path) -> list[int]:
        """The step counts of the checkpoints in ``outp``, newest first."""
        raise NotImplementedError

    def guard(self, outp: Path, resume: bool) -> None:
        """Before ``outp``'s records are read (e.g. refuse to resume from a folder this user did not make)."""

    def open(self, outp: Path, resume: bool) -> None:
        """After the identity check, before anything is built in ``outp`` (e.g. mark the folder as this user's)."""

    # ------------------------------------------------------------------ build, resume
    def build(self, plan: dict, outp: Path) -> None:
        raise NotImplementedError

    def resume(self, outp: Path, log: Callable[[str], Any]) -> tuple[int, dict]:
        """Load the newest complete checkpoint: (its steps, its record); ``ResumeError`` when none loads."""
        raise NotImplementedError

    def start(self, done: int, record: dict) -> None:
        """Set up the evaluation (its history from ``record``) and what learning needs, at ``done`` steps."""
        raise NotImplementedError

    # ------------------------------------------------------------------ learn
    @property
    def steps(self) -> int:
        """The env steps learned from so far."""
        raise NotImplementedError

    def learn(
        self, done: int, total: int, checkpoint: Callable[[], None], stop: dict, heartbeat: Callable[[], None]
    ) -> None:
        raise NotImplementedError

    def history(self) -> dict:
        """The evaluations so far (:data:`EVAL_KEYS`)."""
        raise NotImplementedError

    def best(self) -> float:
        """The best mean evaluation reward so far (-inf before the first evaluation)."""
        raise NotImplementedError

    def state(self) -> dict:
        """``curriculum`` and ``field_mix`` states for the checkpoint record (None where the run has none)."""
        return {"curriculum": None, "field_mix": None}

    # ------------------------------------------------------------------ write, read
    def save_checkpoint(self, outp: Path, steps: int, record: dict) -> None:
        raise NotImplementedError

    def save(self, outp: Path) -> None:
        """The final model files."""
        raise NotImplementedError

    def meta(self) -> dict:
        """The backend's own ``train_meta.json`` keys."""
        return {}

    def close(self) -> None:
        """Release envs, workers (also after a failure)."""

    def curriculum_meta(self) -> Optional[dict]:
        """``train_meta.json``'s ``curriculum`` (stages, threshold, history); None without one."""
        return None

    @classmethod
    def load(cls, outp: Path, best: bool = False, trust_pickle: bool = False) -> Any:
        """The trained policy of a finished run folder (SB3's ``predict``)."""
        raise NotImplementedError

    def predict(self, observation: Any, deterministic: bool = True) -> Any:
        """Actions of the model being trained for raw env observations (N, obs)."""
        raise NotImplementedError


def checkpoint_record(backend: Backend, steps: int) -> dict:
    """The part of a checkpoint record every backend writes (:data:`.checkpoints.RECORD_KEYS` but the files)."""
    best = backend.best()
    return {
        "evaluations": history_upto(backend.history(), upto=steps),
        "best_mean_reward": None if not np.isfinite(best) else float(best),
        **backend.state(),
    }


def run_meta(
    spec: RunSpec,
    plan: dict,
    backend: Backend,
    *,
    steps: int,
    resumed_from: Optional[int],
    interrupted: Optional[str],
    sessions: list,
    session: dict,
    command: Optional[str],
) -> dict:
    """``train_meta.json``: the same keys for every backend, then the backend's own (:meth:`Backend.meta`)."""
    seed, n_eval = spec.seed, int(plan.get("eval_envs", plan["eval_episodes"]))
    st = backend.state()
    meta = {
        "algo": spec.algo,
        "env_id": spec.env_id,
        "env_kwargs": plan["env_kwargs"],
        "seed": seed,
        "eval_seeds": f"{EVAL_SEED_OFFSET + seed}..{EVAL_SEED_OFFSET + seed + n_eval - 1} (streams)",
        "timesteps": int(steps),
        "target_timesteps": int(plan["timesteps"]),
        "resumed_from": resumed_from,
        "interrupted": interrupted,
        "n_envs": int(plan["n_envs"]),
        "vehicles": spec.vehicles,
        "backend": plan.get("meta_backend", spec.backend),
        "shield": bool(plan.get("shield", spec.shield)),
        "memory_shield": spec.memory_shield,
        "frame_stack": int(plan.get("frame_stack", spec.frame_stack)),
        "residual": plan["residual"].as_dict() if plan.get("residual") is not None else None,
        "normalize": bool(plan.get("normalize", False)),
        "checkpoint_freq": int(plan["checkpoint_freq"]),
        "eval_freq": int(plan["eval_freq"]),
        "eval_episodes": int(plan["eval_episodes"]),
        "curriculum": backend.curriculum_meta(),
        "field_mix": st.get("field_mix"),
        "hyperparams": {
            k: (v if isinstance(v, (int, float, str, bool, type(None))) else str(v))
            for k, v in plan.get("raw_hyperparams", {}).items()
        },
        "train_wall_s": session["wall_s"],
        "train_wall_s_total": float(sum(float(s.get("wall_s", 0.0)) for s in sessions)),
        "sessions": sessions,
        "command": command,
        "eval": eval_summary(backend.history()),
        "spec": spec.as_dict(),
    }
    if spec.vehicles > 1:
        meta["multi"] = plan.get("multi")
    meta.update(backend.meta())
    return meta


def execute(
    backend: Backend,
    spec: RunSpec,
    *,
    out: str,
    resume: bool = False,
    force: bool = False,
    command: Optional[str] = None,
    handle_signals: bool = True,
    log: Callable[[str], Any] = print,
) -> dict:
    """Train ``spec`` with ``backend`` into ``out``; returns the metadata written to ``out/train_meta.json``.

    :param resume: continue the run in ``out`` from its newest complete checkpoint up to ``spec.timesteps``.
    :param force: start over in an ``out`` that holds a run (its files are removed first).
    :param handle_signals: catch SIGINT/SIGTERM (main thread only): checkpoint, then return with
        ``meta["interrupted"]`` set to the signal's name (a second signal stops at once).
    :raises ValueError: a bad spec for this backend, ``resume`` with ``force``; :class:`.checkpoints.RunMismatchError`:
        ``out`` holds another run; :class:`.checkpoints.ResumeError`: nothing to resume.
    """
    if not isinstance(spec, RunSpec):
        raise ValueError(f"spec must be a RunSpec, got {type(spec).__name__}")
    if spec.backend != backend.name:
        raise ValueError(f"spec.backend is {spec.backend!r}, but this backend trains {backend.name!r}")
    if not isinstance(out, (str, Path)) or not str(out).strip():
        raise ValueError(f"out must name a folder, got {out!r:.80}")
    if resume and force:
        raise ValueError(
            "resume and force contradict each other (--resume continues the run in --out, --force "
            "removes it and starts over); give one of them"
        )
    t_start = time.perf_counter()
    plan = backend.plan(spec)  # every check; nothing is built or written yet
    backend.preflight()
    outp = check_writable(out, "train --out")
    for sub in (outp, outp / "checkpoints", outp / "eval"):
        if sub.is_dir():
            remove_stale_temps(sub)  # left by a killed write; never read
    backend.guard(outp, resume)
    ckp.check_identity(outp, plan["identity"], resume, force, log=log, steps_of=backend.checkpoint_steps)
    for w in plan["warnings"]:
        log(f"warning: {w}")
    backend.open(outp, resume)
    total = int(plan["timesteps"])
    try:
        backend.build(plan, outp)
        if resume:
            done, record = backend.resume(outp, log)
            resumed_from: Optional[int] = done
            log(
                f"resuming at {done:,} of {total:,} steps"
                if done < total
                else f"nothing to do: already at {done:,} of {total:,} steps (a larger --timesteps continues the run)"
            )
        else:
            ckp.write_identity(outp, plan["identity"])
            done, record, resumed_from = 0, {}, None
        backend.start(done, record)
        sessions = ckp.read_sessions(outp, log) if resume else []
        session = {
            "started_utc": datetime.now(timezone.utc).isoformat(timespec="seconds"),
            "from_steps": done,
            "steps": done,
            "wall_s": 0.0,
            "end": "running",
        }
        sessions.append(session)

        def heartbeat(end: Optional[str] = None) -> None:
            session["wall_s"] = time.perf_counter() - t_start
            session["steps"] = int(backend.steps)
            if end:
                session["end"] = end
            ckp.write_sessions(outp, sessions)

        heartbeat()

        def checkpoint() -> None:
            steps = int(backend.steps)
            backend.save_checkpoint(outp, steps, checkpoint_record(backend, steps))
            heartbeat()

        stop: dict = {"signal": None}
        previous: dict = {}
        if handle_signals and threading.current_thread() is threading.main_thread():

            def on_signal(signum, frame):
                if stop["signal"] is not None:  # a second signal: stop at once
                    signal.signal(signum, previous.get(signum, signal.SIG_DFL))
                    raise KeyboardInterrupt
                stop["signal"] = signum
                log(
                    f"{signal.Signals(signum).name}: saving a checkpoint, then stopping (send it again to stop at once)"
                )

            for sig in (signal.SIGINT, signal.SIGTERM):
                previous[sig] = signal.signal(sig, on_signal)
        try:
            if total - done > 0:
                backend.learn(done, total, checkpoint, stop, heartbeat)
        except BaseException as e:  # a full disk, a second signal, ...: the session's record says so
            try:
                heartbeat(end=f"failed: {type(e).__name__}: {e}")
            except Exception:  # noqa: BLE001 - the disk may still be full
                pass
            raise
        finally:
            for sig, h in previous.items():
                signal.signal(sig, h)
        interrupted = signal.Signals(stop["signal"]).name if stop["signal"] is not None else None
        checkpoint()  # the final one (also after a signal), so that --resume always continues from here
        backend.save(outp)
        heartbeat(end=interrupted or "finished")
        meta = run_meta(
            spec,
            plan,
            backend,
            steps=backend.steps,
            resumed_from=resumed_from,
            interrupted=interrupted,
            sessions=sessions,
            session=session,
            command=command,
        )
        atomic_write_json(outp / "train_meta.json", meta, indent=2)
    finally:
        backend.close()
    if interrupted:
        log(
            f"stopped by {interrupted} at {meta['timesteps']:,} of {total:,} steps; checkpoint saved, --resume continues"
        )
    return meta
