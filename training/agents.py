"""Shipped agents: small trained models inside the package (``training/agents/``).

Each agent ``NAME`` is three files: ``NAME.zip`` (the SB3 model), ``NAME.vecnormalize.json``
(VecNormalize statistics in a data-only format, :mod:`.normstats`, when used) and ``NAME.json`` (metadata: env id, algo, whether the shield and frame
stacking are part of the policy, the exact training command, seed, timesteps, training wall time
and its evaluation on the default suite).

``load_agent(name)`` returns an :class:`AgentPolicy` with SB3's ``predict``: it applies the
observation stack of training (frame stack, then VecNormalize's observation statistics), the
model, for residual agents the law it corrects (:mod:`.residual`: ``sat(law(obs) + scale * action)``),
and, for shielded agents, the shield (eqs. 6-8) on the raw observation.

Batched use: ``predict`` takes (N, obs) arrays (one row per env of a vector env) as well as a
single observation. Frame stacking keeps one stack per row; a row whose ``episode_start`` is
True starts a new stack (zeros, then its observation), as SB3's ``VecFrameStack`` does at a
reset. The evaluation harness passes ``episode_start`` (all True at the first step of each
wave, where it resets every env). A caller that passes no ``episode_start`` must call
:meth:`AgentPolicy.reset` between episodes.

Shipping (``python -m radar_avoid_gym.training.agents RUN_DIR NAME [--best]``) copies a training run
and adds its evaluation on held-out seeds (:data:`HELDOUT_SEED_BASE`: neither training,
nor the evaluations during training, nor the bench use them).
"""

from __future__ import annotations

import json
import re
from importlib import resources
from pathlib import Path
from typing import Any, Optional

import numpy as np


#: seeds of the evaluation stored in a shipped agent's metadata (training < 1000, EvalCallback
#: 1,000,000+, bench 2,000,000+)
HELDOUT_SEED_BASE = 1_500_000


_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]*")


def check_name(name: str, what: str = "agent name") -> str:
    """``name`` if it is a plain file name stem (letters, digits, ``.``, ``_``, ``-``; no separators, no ``..``).

    :raises ValueError: otherwise (``"../x"``, ``"a/b"``, ``""``, ...).
    """
    if not isinstance(name, str) or not _NAME.fullmatch(name) or ".." in name or len(name) > 100:
        raise ValueError(f"{what} {name!r} is not allowed: use letters, digits, '.', '_' and '-' (no path separators, "
                         "no '..', at most 100 characters)")
    return name


def agents_dir() -> Path:
    return Path(str(resources.files("radar_avoid_gym.training") / "agents"))


def list_agents() -> list[str]:
    """Names of the shipped agents (sorted)."""
    d = agents_dir()
    return sorted(p.stem for p in d.glob("*.json") if (d / f"{p.stem}.zip").exists())


def agent_info(name: str) -> dict:
    """The metadata of a shipped agent."""
    check_name(name)
    p = agents_dir() / f"{name}.json"
    if not p.exists():
        raise KeyError(f"unknown agent {name!r}; shipped: {', '.join(list_agents()) or 'none'}")
    return json.loads(p.read_text())


def agent_files(name: str) -> list[Path]:
    """The files of the shipped agent ``name`` that exist (model, statistics, metadata)."""
    check_name(name)
    d = agents_dir()
    return [p for p in (d / f"{name}.zip", d / f"{name}.vecnormalize.json", d / f"{name}.json") if p.exists()]


class AgentPolicy:
    """A trained model as a policy on raw env observations, SB3 ``predict`` signature.

    :param model: an SB3 model (``predict``).
    :param meta: metadata (``env_id``, ``algo``, ``shield``, ``frame_stack``, ...).
    :param vecnormalize: observation statistics with ``normalize_obs`` (a :class:`~.normstats.NormStats`
        or an SB3 VecNormalize), or None.
    """

    def __init__(self, model: Any, meta: dict, vecnormalize: Any = None) -> None:
        from .residual import ResidualSpec
        from .shield import ShieldParams, layout_for

        self.model = model
        self.meta = meta
        self.name = meta.get("name", "agent")
        self.vecnormalize = vecnormalize
        self.frame_stack = int(meta.get("frame_stack") or 0)
        self.recurrent = meta.get("algo") == "recurrent-ppo"
        self.dim = int(meta.get("dim", 2 if "2D" in meta.get("env_id", "") else 3))
        self.bins = int(meta.get("bins", 1))
        self.params = ShieldParams(**meta["shield_params"]) if meta.get("shield_params") else ShieldParams()
        self.layout = layout_for(self.dim, self.bins, self.params)
        self.shield = bool(meta.get("shield"))
        self.residual = ResidualSpec.from_meta(meta.get("residual"))
        self._combiner = self._make_combiner() if self.residual is not None else None
        self._stack: Optional[np.ndarray] = None

    def _make_combiner(self):
        import gymnasium as gym

        import radar_avoid_gym  # noqa: F401  (registers the ids)

        from .envs import gym_kwargs
        from .residual import ResidualCombiner

        env = gym.make(self.meta["env_id"], **gym_kwargs(self.meta.get("env_kwargs")))
        try:
            return ResidualCombiner.for_env(self.residual, env, seed=int(self.meta.get("seed", 0)))
        finally:
            env.close()

    def reset(self, seed: Optional[int] = None) -> None:
        """Forget the frame stacks and the residual law's state (the next call starts new episodes)."""
        self._stack = None
        if self._combiner is not None:
            self._combiner.reset()

    def _stacked(self, obs: np.ndarray, episode_start: Optional[np.ndarray]) -> np.ndarray:
        if self.frame_stack <= 1:
            return obs
        n = obs.shape[1]
        if self._stack is None or self._stack.shape[0] != obs.shape[0]:
            self._stack = np.zeros((obs.shape[0], n * self.frame_stack), dtype=np.float32)
        if episode_start is not None:
            self._stack[np.asarray(episode_start, dtype=bool)] = 0.0
        self._stack = np.concatenate([self._stack[:, n:], obs], axis=1)
        return self._stack

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        obs = np.asarray(observation, dtype=np.float32)
        single = obs.ndim == 1
        raw = np.atleast_2d(obs)
        x = self._stacked(raw, episode_start)
        if self.vecnormalize is not None:
            x = self.vecnormalize.normalize_obs(x).astype(np.float32)
        if self.recurrent:
            es = np.ones(len(x), dtype=bool) if episode_start is None else np.asarray(episode_start, dtype=bool)
            act, state = self.model.predict(x, state=state, episode_start=es, deterministic=deterministic)
        else:
            act, _ = self.model.predict(x, deterministic=deterministic)
            state = None
        act = np.clip(np.asarray(act, dtype=np.float32).reshape(len(x), -1), -1.0, 1.0)
        if self._combiner is not None:
            act = self._combiner(raw, act, episode_start)
        if self.shield:
            from .shield import shield_actions

            act = shield_actions(raw, act, self.layout, self.params)
        return (act[0] if single else act), state


def _load(zip_path: Path, stats_json: Path, stats_pkl: Optional[Path], meta: dict,
          trust_pickle: bool = False) -> AgentPolicy:
    """Model ``zip_path`` and the statistics ``stats_json`` (or the old ``stats_pkl``, when trusted)."""
    from .normstats import find_stats
    from .train import algo_class

    if not zip_path.exists():
        raise FileNotFoundError(f"no model file {zip_path}")
    stats = find_stats(stats_json, stats_pkl, trust_pickle=trust_pickle)
    if stats is None and meta.get("normalize"):
        raise FileNotFoundError(f"{zip_path} was trained with VecNormalize but {stats_json} is missing")
    model = algo_class(meta["algo"]).load(str(zip_path), device="cpu")
    return AgentPolicy(model, meta, stats)


def load_agent(name: str, trust_pickle: bool = False) -> AgentPolicy:
    """The shipped agent ``name`` as a policy with SB3's ``predict`` (see :func:`list_agents`).

    ``trust_pickle``: also accept statistics stored as an old ``NAME.pkl`` (unpickled, with a warning).
    """
    meta = agent_info(name)
    d = agents_dir()
    return _load(d / f"{name}.zip", d / f"{name}.vecnormalize.json", d / f"{name}.pkl", meta, trust_pickle)


def load_agent_from(store: str | Path, name: str, trust_pickle: bool = False) -> AgentPolicy:
    """The agent ``name`` of another agent store (a folder written by :func:`ship` with ``dest``)."""
    check_name(name)
    d = Path(store)
    p = d / f"{name}.json"
    if not p.exists():
        raise KeyError(f"no agent {name!r} in {d}")
    return _load(d / f"{name}.zip", d / f"{name}.vecnormalize.json", d / f"{name}.pkl", json.loads(p.read_text()),
                 trust_pickle)


def load_run(run_dir: str, best: bool = False, trust_pickle: bool = False) -> AgentPolicy:
    """A policy from a ``radar-avoid train`` output folder (``model.zip`` or ``best_model.zip``).

    Statistics come from ``vecnormalize.json``; an older run with only ``vecnormalize.pkl`` needs
    ``trust_pickle=True`` (a pickle can run code; a warning is issued).
    """
    d = Path(run_dir)
    meta = json.loads((d / "train_meta.json").read_text())
    meta.setdefault("name", d.name)
    if meta.get("backend") == "rllib":  # an RLlib checkpoint (the ray extra): same predict-style policy
        from .rllib_backend import load_rllib_run

        return load_rllib_run(d, best)
    return _load(d / ("best_model.zip" if best else "model.zip"), d / "vecnormalize.json", d / "vecnormalize.pkl", meta,
                 trust_pickle)


def heldout_eval(policy: Any, env_id: str, episodes: int = 16, fields: Optional[list] = None) -> list[dict]:
    """The policy on bench fields of its dimension (default: all of the default suite's) on :data:`HELDOUT_SEED_BASE` seeds."""
    from radar_avoid_gym.evaluation import evaluate

    from .bench import summarize_cell, suite

    out = []
    for c in suite("default"):
        if c.env_id != env_id or (fields and c.label not in fields):
            continue
        seeds = [HELDOUT_SEED_BASE + i for i in range(episodes)]
        rows = evaluate(policy, env_id, c.kwargs, seeds=seeds, num_envs=episodes, max_episode_steps=c.max_steps)
        s = summarize_cell(rows)
        out.append({"field": c.label, "kwargs": c.kwargs, "seeds": f"{seeds[0]}..{seeds[-1]}",
                    **{k: s[k] for k in ("episodes", "success", "success_lo", "success_hi", "collision", "timeout")}})
    return out


def ship(run_dir: str, name: str, *, best: bool = False, extra: Optional[dict] = None, dest: Optional[str] = None,
         evaluate_episodes: int = 0, trust_pickle: bool = False) -> Path:
    """Copy a training run into the agent store as ``name`` (model, statistics as JSON, metadata).

    ``name`` must be a plain name (:func:`check_name`). Every file is written atomically.
    ``evaluate_episodes > 0``: also evaluate it on the default suite's fields of its dimension on
    held-out seeds (:func:`heldout_eval`) and store the results as ``eval_heldout``.
    """
    from radar_avoid_gym.atomic import atomic_write_bytes, atomic_write_json, check_writable

    from .envs import env_info
    from .normstats import find_stats, save_stats

    check_name(name)
    d = Path(run_dir)
    out = check_writable(Path(dest) if dest else agents_dir(), "agent store")
    meta = json.loads((d / "train_meta.json").read_text())
    model = d / ("best_model.zip" if best else "model.zip")
    if not model.exists():
        raise FileNotFoundError(f"no model file {model}")
    stats = find_stats(d / "vecnormalize.json", d / "vecnormalize.pkl", trust_pickle=trust_pickle)
    info = env_info(meta["env_id"])
    meta.update({"name": name, "dim": info["dim"], "bins": info["bins"], "shield_params": info["params"].as_dict(),
                 "model_file": f"{name}.zip", "from_checkpoint": model.name})
    meta.update(extra or {})
    atomic_write_bytes(out / f"{name}.zip", model.read_bytes())
    if stats is not None:
        save_stats(stats, out / f"{name}.vecnormalize.json")
    atomic_write_json(out / f"{name}.json", meta, indent=2)
    if evaluate_episodes > 0:
        pol = _load(out / f"{name}.zip", out / f"{name}.vecnormalize.json", None, meta)
        meta["eval_heldout"] = heldout_eval(pol, meta["env_id"], evaluate_episodes)
        atomic_write_json(out / f"{name}.json", meta, indent=2)
    return out / f"{name}.json"


def main(argv: Optional[list] = None) -> int:
    import argparse

    p = argparse.ArgumentParser(prog="python -m radar_avoid_gym.training.agents", description="ship a training run")
    p.add_argument("run_dir", help="a radar-avoid train output folder")
    p.add_argument("name", help="the agent's name (letters, digits, '.', '_', '-')")
    p.add_argument("--best", action="store_true", help="ship best_model.zip (EvalCallback's) instead of model.zip")
    p.add_argument("--episodes", type=int, default=16, help="held-out evaluation episodes per field (0: none)")
    p.add_argument("--dest", default=None, help="agent store folder (default: the package's training/agents)")
    p.add_argument("--trust-pickle", action="store_true",
                   help="accept an old vecnormalize.pkl in the run (it is unpickled: only for files you trust)")
    a = p.parse_args(argv)
    try:
        print(ship(a.run_dir, a.name, best=a.best, dest=a.dest, evaluate_episodes=a.episodes,
                   trust_pickle=a.trust_pickle))
    except (ValueError, OSError) as e:
        p.exit(2, f"{p.prog}: error: {e}\n")
    return 0


if __name__ == "__main__":  # pragma: no cover
    import sys

    sys.exit(main())
