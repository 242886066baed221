"""``radar-avoid train``: train an SB3 / sb3-contrib agent on a RadarAvoid env.

Example::

    radar-avoid train --algo ppo --env RadarAvoid2D-v0 --timesteps 300000 --seed 0 --out runs/ppo2d
    radar-avoid train --algo ppo --env RadarAvoid2D-v0 --shield --curriculum ...   # shielded policy
    radar-avoid train --algo recurrent-ppo --env RadarAvoid2D-v0 ...                # memory: LSTM
    radar-avoid train --algo ppo --frame-stack 4 ...                                # memory: frame stack
    radar-avoid train ... --resume                                                  # from the last checkpoint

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

    model.zip, vecnormalize.pkl (when normalising), train_meta.json,
    checkpoints/rl_model_<N>_steps.zip (+ rl_model_vecnormalize_<N>_steps.pkl), curriculum.json,
    eval/evaluations.npz (EvalCallback: rewards, lengths, successes), best_model.zip, tb/ (tensorboard)

Seeds: training env i is seeded ``seed + i``; evaluation envs ``EVAL_SEED_OFFSET + seed + i``,
never used in training; the benchmark uses seeds from ``BENCH_SEED_BASE`` on (see :mod:`.bench`).
"""

from __future__ import annotations

import argparse
import ast
import copy
import glob
import json
import re
import shlex
import sys
import time
from importlib import resources
from pathlib import Path
from typing import Any, Optional, Sequence

import numpy as np
import yaml

ALGOS = ("ppo", "sac", "td3", "recurrent-ppo")
#: rl-zoo3's algorithm names (hyperparameter file stems).
ZOO_NAMES = {"ppo": "ppo", "sac": "sac", "td3": "td3", "recurrent-ppo": "ppo_lstm"}
EVAL_SEED_OFFSET = 1_000_000
#: Keys of an rl-zoo3 hyperparameter entry that are not model-constructor arguments.
ZOO_KEYS = ("n_envs", "n_timesteps", "policy", "normalize", "env_wrapper", "frame_stack", "callback",
            "vec_env_wrapper", "noise_type", "noise_std", "normalize_kwargs")


def algo_class(algo: str):
    if algo == "ppo":
        from stable_baselines3 import PPO as cls
    elif algo == "sac":
        from stable_baselines3 import SAC as cls
    elif algo == "td3":
        from stable_baselines3 import TD3 as cls
    elif algo == "recurrent-ppo":
        from sb3_contrib import RecurrentPPO as cls
    else:
        raise ValueError(f"unknown algo {algo!r}; allowed: {', '.join(ALGOS)}")
    return cls


def hyperparams_path(algo: str) -> Path:
    return Path(str(resources.files("radar_avoid_gym.training") / "hyperparams" / f"{ZOO_NAMES[algo]}.yml"))


def load_hyperparams(algo: str, env_id: str, path: Optional[str] = None) -> dict:
    """The rl-zoo3 entry for ``env_id`` in ``<algo>.yml`` (or ``path``)."""
    p = Path(path) if path else hyperparams_path(algo)
    data = yaml.safe_load(p.read_text())
    if env_id not in data:
        raise ValueError(f"no hyperparameters for {env_id!r} in {p}; keys: {', '.join(data)}")
    return copy.deepcopy(data[env_id])


def load_extras(env_id: str) -> dict:
    p = Path(str(resources.files("radar_avoid_gym.training") / "hyperparams" / "radar_avoid.yml"))
    data = yaml.safe_load(p.read_text()) or {}
    return copy.deepcopy(data.get(env_id, {}))


def _eval_str(value: Any) -> Any:
    """rl-zoo3 writes dicts as strings (``"dict(net_arch=[64, 64])"``); evaluate them safely."""
    if not isinstance(value, str):
        return value
    import torch.nn as nn

    return eval(value, {"__builtins__": {}}, {"dict": dict, "nn": nn, "True": True, "False": False, "None": None})  # noqa: S307


def parse_env_kwargs(items: Optional[Sequence[str]]) -> dict:
    """rl-zoo3 style ``key:value`` pairs (values are Python literals) -> dict."""
    out: dict[str, Any] = {}
    for item in items or []:
        if ":" not in item:
            raise ValueError(f"--env-kwargs expects key:value, got {item!r}")
        k, v = item.split(":", 1)
        try:
            out[k] = ast.literal_eval(v)
        except (ValueError, SyntaxError):
            out[k] = v
    return out


def last_checkpoint(out: Path) -> Optional[tuple[Path, Optional[Path], int]]:
    """(model zip, vecnormalize pkl or None, steps) of the newest checkpoint in ``out/checkpoints``."""
    best = None
    for f in glob.glob(str(out / "checkpoints" / "rl_model_*_steps.zip")):
        m = re.search(r"rl_model_(\d+)_steps\.zip$", f)
        if m and (best is None or int(m.group(1)) > best[2]):
            best = (Path(f), None, int(m.group(1)))
    if best is None:
        return None
    vn = out / "checkpoints" / f"rl_model_vecnormalize_{best[2]}_steps.pkl"
    return best[0], (vn if vn.exists() else None), best[2]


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
    curriculum: Optional[bool] = None,
    resume: bool = False,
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
    extra_callbacks: Optional[list] = None,
) -> dict:
    """Train and save; returns the metadata written to ``out/train_meta.json``.

    :param algo: one of :data:`ALGOS`.
    :param env_id: a registered id (``RadarAvoid2D-v0`` / ``RadarAvoid3D-v0``).
    :param out: output folder (see the module docstring).
    :param timesteps: total environment steps (default: ``n_timesteps`` of the YAML). With
        ``resume`` the run continues from the last checkpoint up to this total.
    :param seed: training seed (envs ``seed + i``; eval envs ``EVAL_SEED_OFFSET + seed + i``).
    :param env_kwargs: kwargs of the training and evaluation envs (default: ``radar_avoid.yml``'s).
    :param n_envs: parallel envs (default: the YAML's).
    :param shield: pass every command through the paper's eqs. 6-8 (:mod:`.shield`).
    :param frame_stack: stack this many observations (memory); 0/1 = off.
    :param curriculum: step field difficulty by eval success (default: on when the extras define one).
    :param hyperparams: overrides of the YAML entry (model kwargs or rl-zoo3 keys).
    :param extra_callbacks: more SB3 callbacks (e.g. the sweep's reporter, :mod:`.sweep`).
    """
    from stable_baselines3.common.callbacks import CallbackList, CheckpointCallback, EvalCallback

    from .curriculum import Curriculum, CurriculumCallback
    from .envs import make_vec, wrap_normalize

    if algo not in ALGOS:
        raise ValueError(f"unknown algo {algo!r}; allowed: {', '.join(ALGOS)}")
    t_start = time.perf_counter()
    try:
        import torch

        torch.set_num_threads(max(1, min(2, torch.get_num_threads())))
    except Exception:  # noqa: BLE001
        pass
    outp = Path(out)
    outp.mkdir(parents=True, exist_ok=True)
    hp = load_hyperparams(algo, env_id, hyperparams_file)
    hp.update(hyperparams or {})
    extras = load_extras(env_id)
    if env_kwargs is None:
        env_kwargs = dict(extras.get("env_kwargs") or {})
    n_envs = int(n_envs or hp.get("n_envs", 1))
    total = int(timesteps if timesteps is not None else float(hp.get("n_timesteps", 1e5)))
    normalize = _eval_str(hp.get("normalize", False))
    wrappers = hp.get("env_wrapper") or []
    if isinstance(wrappers, (str, dict)):
        wrappers = [wrappers]
    if any("ShieldWrapper" in str(w) for w in wrappers):
        shield = True
    frame_stack = int(frame_stack or hp.get("frame_stack", 0) or 0)
    cur_cfg = extras.get("curriculum")
    if curriculum is None:  # on by default, unless the field was overridden (its options may differ)
        curriculum = bool(cur_cfg) and "field" not in env_kwargs
    cur = Curriculum.from_config(cur_cfg) if curriculum else None
    if curriculum and cur is None:
        raise ValueError(f"no curriculum defined for {env_id} in radar_avoid.yml")
    eval_freq = int(eval_freq or extras.get("eval_freq", 20000))
    eval_episodes = int(eval_episodes or extras.get("eval_episodes", 10))
    checkpoint_freq = int(checkpoint_freq or extras.get("checkpoint_freq", 50000))

    ckpt = last_checkpoint(outp) if resume else None
    cur_history: list = []
    if ckpt is not None and cur is not None and (outp / "curriculum.json").exists():
        saved = json.loads((outp / "curriculum.json").read_text())
        cur.stage = int(saved.get("stage", 0))
        cur_history = list(saved.get("history") or [])

    venv, backend = make_vec(env_id, n_envs, seed, env_kwargs, shield=shield, frame_stack=frame_stack,
                             curriculum=cur is not None, native=native)
    eval_env, _ = make_vec(env_id, min(n_envs, eval_episodes), EVAL_SEED_OFFSET + seed, env_kwargs, shield=shield,
                           frame_stack=frame_stack, curriculum=cur is not None, native=native)
    if ckpt is not None and ckpt[1] is not None:
        venv = wrap_normalize(venv, normalize, str(ckpt[1]), training=True)
    else:
        venv = wrap_normalize(venv, normalize, training=True)
    if normalize or (ckpt is not None and ckpt[1] is not None):
        eval_env = wrap_normalize(eval_env, normalize or True, training=False)

    cls = algo_class(algo)
    tb = str(outp / "tb") if tensorboard else None
    model_kwargs = {k: _eval_str(v) for k, v in hp.items() if k not in ZOO_KEYS}
    if algo == "td3" or (algo == "sac" and hp.get("noise_type")):
        if hp.get("noise_type"):
            from stable_baselines3.common.noise import NormalActionNoise

            d = venv.action_space.shape[0]
            model_kwargs["action_noise"] = NormalActionNoise(np.zeros(d), float(hp.get("noise_std", 0.1)) * np.ones(d))
    if ckpt is not None:
        model = cls.load(str(ckpt[0]), env=venv, device="cpu", tensorboard_log=tb)
        done = int(model.num_timesteps)
    else:
        model = cls(hp.get("policy", "MlpPolicy"), venv, seed=seed, verbose=verbose, tensorboard_log=tb, device="cpu",
                    **model_kwargs)
        done = 0

    per_env = lambda n: max(1, int(n) // n_envs)  # noqa: E731 - callbacks count calls, not steps
    callbacks = []
    cur_cb = CurriculumCallback(cur, venv, eval_env, verbose=verbose) if cur is not None else None
    if cur_cb is not None:
        cur_cb.history = cur_history  # a resumed run keeps the earlier stage history
    eval_cb = EvalCallback(eval_env, n_eval_episodes=eval_episodes, eval_freq=per_env(eval_freq),
                           log_path=str(outp / "eval"), best_model_save_path=str(outp),
                           deterministic=True, callback_after_eval=cur_cb, verbose=verbose)
    callbacks.append(eval_cb)
    callbacks.append(CheckpointCallback(save_freq=per_env(checkpoint_freq), save_path=str(outp / "checkpoints"),
                                        save_vecnormalize=True, verbose=verbose))
    if cur is not None:
        from stable_baselines3.common.callbacks import BaseCallback

        class _SaveCurriculum(BaseCallback):
            def _on_step(self) -> bool:
                return True

            def _on_rollout_end(self) -> None:
                (outp / "curriculum.json").write_text(json.dumps({"stage": cur.stage, "options": cur.options,
                                                                   "history": cur_cb.history}))

        callbacks.append(_SaveCurriculum())
    callbacks += list(extra_callbacks or [])
    remaining = max(0, total - done)
    if remaining > 0:
        model.learn(remaining, callback=CallbackList(callbacks), progress_bar=progress_bar,
                    reset_num_timesteps=ckpt is None, tb_log_name=f"{algo}")
    model.save(str(outp / "model.zip"))
    from stable_baselines3.common.vec_env import VecNormalize

    if isinstance(venv, VecNormalize):
        from .normstats import save_stats

        save_stats(venv, outp / "vecnormalize.json")
    # a final checkpoint so that --resume can always continue from the end
    model.save(str(outp / "checkpoints" / f"rl_model_{model.num_timesteps}_steps.zip"))
    if isinstance(venv, VecNormalize):
        venv.save(str(outp / "checkpoints" / f"rl_model_vecnormalize_{model.num_timesteps}_steps.pkl"))
    if cur is not None:
        (outp / "curriculum.json").write_text(json.dumps({"stage": cur.stage, "options": cur.options,
                                                           "history": cur_cb.history}))
    wall = time.perf_counter() - t_start
    prev_wall = 0.0
    meta_path = outp / "train_meta.json"
    if ckpt is not None and meta_path.exists():
        prev_wall = float(json.loads(meta_path.read_text()).get("train_wall_s_total", 0.0))
    evals = None
    if (outp / "eval" / "evaluations.npz").exists():
        z = np.load(outp / "eval" / "evaluations.npz")
        evals = {"timesteps": z["timesteps"].tolist(), "mean_reward": z["results"].mean(axis=1).tolist()}
        if "successes" in z.files and len(z["successes"]):
            evals["success_rate"] = z["successes"].mean(axis=1).tolist()
    meta = {
        "algo": algo,
        "env_id": env_id,
        "env_kwargs": env_kwargs,
        "seed": seed,
        "eval_seeds": f"{EVAL_SEED_OFFSET + seed}..{EVAL_SEED_OFFSET + seed + min(n_envs, eval_episodes) - 1} (streams)",
        "timesteps": int(model.num_timesteps),
        "resumed_from": ckpt[2] if ckpt is not None else None,
        "n_envs": n_envs,
        "backend": backend,
        "shield": bool(shield),
        "frame_stack": frame_stack,
        "normalize": bool(normalize),
        "curriculum": {"stage": cur.stage, "options": cur.options, "stages": cur.stages, "threshold": cur.threshold,
                       "history": cur_cb.history} if cur is not None else None,
        "hyperparams": {k: (v if isinstance(v, (int, float, str, bool, type(None))) else str(v)) for k, v in hp.items()},
        "train_wall_s": wall,
        "train_wall_s_total": prev_wall + wall,
        "command": command,
        "eval": evals,
    }
    meta_path.write_text(json.dumps(meta, indent=2))
    venv.close()
    eval_env.close()
    return meta


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="radar-avoid train", description="train an SB3 agent on a RadarAvoid env")
    p.add_argument("--algo", required=True, choices=ALGOS)
    p.add_argument("--env", required=True, help="env id, e.g. RadarAvoid2D-v0")
    p.add_argument("--env-kwargs", nargs="*", default=None, metavar="KEY:VALUE",
                   help="env kwargs, rl-zoo3 style (density:0.02 start:'[0,0]'); default: radar_avoid.yml's")
    p.add_argument("--timesteps", type=int, default=None, help="total env steps (default: the YAML's n_timesteps)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--n-envs", type=int, default=None)
    p.add_argument("--shield", action="store_true", help="shielded policy: commands pass through eqs. 6-8")
    p.add_argument("--frame-stack", type=int, default=0, help="stack N observations (memory)")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--curriculum", dest="curriculum", action="store_true", default=None)
    g.add_argument("--no-curriculum", dest="curriculum", action="store_false")
    p.add_argument("--resume", action="store_true", help="continue from the last checkpoint in --out")
    p.add_argument("--eval-freq", type=int, default=None, help="env steps between evaluations")
    p.add_argument("--eval-episodes", type=int, default=None)
    p.add_argument("--checkpoint-freq", type=int, default=None, help="env steps between checkpoints")
    p.add_argument("--hyperparams", nargs="*", default=None, metavar="KEY:VALUE", help="override YAML entries")
    p.add_argument("--conf-file", default=None, help="another rl-zoo3 style YAML file")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--no-tensorboard", action="store_true")
    p.add_argument("--dummy", action="store_true", help="fallback: SB3 DummyVecEnv over gymnasium.make instead of the native vector env")
    p.add_argument("-v", "--verbose", type=int, default=1)
    # RLlib (optional, the ray extra): radar_avoid_gym.training.rllib_backend
    p.add_argument("--backend", choices=("sb3", "rllib"), default="sb3", help="sb3 (default) or rllib (RLlib's PPO)")
    p.add_argument("--ray", default=None, metavar="ADDRESS", help="rllib: local (default), auto or HOST:PORT")
    p.add_argument("--num-env-runners", type=int, default=0, help="rllib: remote env runners (0: sample here)")
    p.add_argument("--rllib-sync", action="store_true", help="rllib: sync vector over single envs, not the native one")
    return p


def main(argv: Optional[Sequence[str]] = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    a = build_parser().parse_args(argv)
    if a.backend == "rllib":
        from .rllib_backend import main_from_args

        return main_from_args(a, argv)
    meta = train(
        a.algo, a.env, out=a.out, timesteps=a.timesteps, seed=a.seed,
        env_kwargs=parse_env_kwargs(a.env_kwargs) if a.env_kwargs is not None else None,
        n_envs=a.n_envs, shield=a.shield, frame_stack=a.frame_stack, curriculum=a.curriculum, resume=a.resume,
        eval_freq=a.eval_freq, eval_episodes=a.eval_episodes, checkpoint_freq=a.checkpoint_freq,
        hyperparams=parse_env_kwargs(a.hyperparams) if a.hyperparams else None, hyperparams_file=a.conf_file,
        progress_bar=not a.no_progress, tensorboard=not a.no_tensorboard, native=not a.dummy, verbose=a.verbose,
        command="radar-avoid train " + " ".join(shlex.quote(x) for x in argv),
    )
    print(json.dumps({k: meta[k] for k in ("algo", "env_id", "timesteps", "train_wall_s", "backend")}))
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
