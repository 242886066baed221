"""``radar-avoid train --backend rllib``: RLlib's PPO (new API stack) on the RadarAvoid envs.

Example::

    radar-avoid train --backend rllib --algo ppo --env RadarAvoid2D-v0 --timesteps 200000 --seed 0 --out runs/rl2d
    radar-avoid train --backend rllib ... --ray HOST:PORT --num-env-runners 8   # env runners on a cluster
    radar-avoid bench --run rl2d=runs/rl2d                                      # bench it like any run

Environments: :func:`register_envs` registers each id with RLlib (``radar_avoid_gym/<id>``,
see :func:`rllib_env_name`). The env creator builds the package's native batched vector env when
RLlib asks for a vector env (``gym_env_vectorize_mode="vector_entry_point"``, the default here:
one batched core per env runner for all its ``n_envs``; its NEXT_STEP autoreset is what RLlib's
``SingleAgentEnvRunner`` expects) and a single ``gymnasium.make`` env otherwise
(``--rllib-sync``: RLlib's ``SyncVectorEnv`` over single envs, a reference). Observations reach the
policy raw (they are already bounded to [-1, 1]; no filter connector), so the checkpoint's
RLModule alone is the policy.

Hyperparameters: ``hyperparams/rllib_ppo.yml`` (keyed by env id; mirrors SB3's ``ppo.yml``),
overridden by ``--hyperparams key:value``; an unknown key is an error. Training env kwargs default
to ``radar_avoid.yml``'s, as for SB3. Not supported with this backend (an error): the shield in
training, frame stacking, the curriculum, a residual law, SAC/TD3/recurrent PPO.

Output folder ``--out``::

    rllib_checkpoint/          the final Algorithm checkpoint (Algorithm.save_to_path)
    best_checkpoint/           the checkpoint with the best evaluation success
    checkpoints/step_<N>/      every ``checkpoint_freq`` env steps (``--resume`` continues from the last)
    eval/evaluations.npz       timesteps, results (returns), ep_lengths, successes -- as SB3's EvalCallback
    train_meta.json            ``"backend": "rllib"`` (how :func:`.agents.load_run` knows to load it here)

Evaluation during training: every ``eval_freq`` env steps, the evaluation harness
(:func:`radar_avoid_gym.evaluation.evaluate`) plays ``eval_episodes`` episodes on seeds
``EVAL_SEED_OFFSET + seed + i`` with the current deterministic policy (the mean action).

:class:`RLlibPolicy` is the ``predict``-style adapter (the same signature as the SB3 agents'
:class:`~.agents.AgentPolicy`), so ``evaluate``, the bench (``--run LABEL=DIR``) and the shield
wrapper take an RLlib checkpoint unchanged. Loading a checkpoint needs Ray installed, not running.

Loading unpickles nothing: every checkpoint folder above also holds ``radar_avoid_module.pt`` (the
policy module's state dict, ``torch.save``) and ``radar_avoid_module.json`` (its class, spaces and
``model_config``, checked field by field); :func:`load_checkpoint` rebuilds the module from them and
reads the weights with ``weights_only=True``. RLlib's own ``RLModule.from_checkpoint`` (which
unpickles ``class_and_ctor_args.pkl``) is used only for a checkpoint without them and only with
``trust_pickle=True`` (``--trust-pickle``), with a warning. (``--resume`` restores the run's own
checkpoint with RLlib's ``restore_from_path``.)
"""

from __future__ import annotations

import argparse
import copy
import functools
import inspect
import json
import re
import shutil
import time
from importlib import resources
from pathlib import Path
from typing import Any, Callable, Optional

import numpy as np

from radar_avoid_gym.jsonio import RecordError

from .checkpoints import RunMismatchError, read_identity, write_identity
from .hyperparams_parser import check_rllib_hyperparams, read_yaml
from .meta import read_meta
from .modelio import (MAX_ENTRY_BYTES, MAX_LAYERS, MAX_PARAMS, MAX_WIDTH, box_from_record, box_record,
                      load_state_dict_checked, torch_load_weights)
from .seeds import EVAL_SEED_OFFSET
from .settings import default_eval_freq, load_extras, parse_env_kwargs

ALGOS = ("ppo",)
#: keys of an entry of ``rllib_ppo.yml`` that are not ``PPOConfig.training()`` keywords
MODEL_KEYS = ("fcnet_hiddens", "fcnet_activation")
META_KEYS = ("n_envs", "n_timesteps")
FINAL_CHECKPOINT = "rllib_checkpoint"
BEST_CHECKPOINT = "best_checkpoint"


# ----------------------------------------------------------------------------------- envs
def rllib_env_name(env_id: str) -> str:
    """The name an env id is registered under with RLlib (``radar_avoid_gym/<env_id>``)."""
    return f"radar_avoid_gym/{env_id}"


def make_env(env_id: str, env_config: Optional[dict] = None) -> Any:
    """RLlib's env creator: a vector env of ``num_envs`` (native core) when the key is given, else one env.

    :param env_config: the env kwargs (an RLlib ``EnvContext`` or a dict), plus ``num_envs``
        when RLlib builds a vector env through the vector entry point.
    """
    import gymnasium as gym

    import radar_avoid_gym  # noqa: F401  (registers the ids in this worker)

    kwargs = dict(env_config or {})
    n = kwargs.pop("num_envs", None)
    if n is None:
        return gym.make(env_id, **kwargs)
    return gym.make_vec(env_id, num_envs=int(n), vectorization_mode="vector_entry_point", **kwargs)


def register_envs() -> list[str]:
    """Register every RadarAvoid id with RLlib (:func:`rllib_env_name`); returns the names."""
    from ray.tune.registry import register_env

    import radar_avoid_gym

    names = []
    for env_id in radar_avoid_gym.ENV_IDS:
        register_env(rllib_env_name(env_id), functools.partial(make_env, env_id))
        names.append(rllib_env_name(env_id))
    return names


# ----------------------------------------------------------------------------------- config
def hyperparams_path() -> Path:
    return Path(str(resources.files("radar_avoid_gym.training") / "hyperparams" / "rllib_ppo.yml"))


def load_hyperparams(env_id: str, path: Optional[str] = None) -> dict:
    """The ``rllib_ppo.yml`` entry of ``env_id`` (or of another file ``path``).

    :raises ValueError: one line naming the file: unreadable, not (safe) YAML, no mapping entry for ``env_id``.
    """
    p = Path(path) if path else hyperparams_path()
    data = read_yaml(p, "--conf-file" if path else "RLlib hyperparameter file") or {}
    if not isinstance(data, dict) or env_id not in data or not isinstance(data[env_id], dict):
        keys = ", ".join(map(str, data))[:300] if isinstance(data, dict) else type(data).__name__
        raise ValueError(f"no RLlib hyperparameters (a mapping) for {env_id!r} in {p}; keys: {keys}")
    return copy.deepcopy(data[env_id])


def training_keys() -> set[str]:
    """The keywords ``PPOConfig.training()`` accepts (its own and AlgorithmConfig's)."""
    from ray.rllib.algorithms.algorithm_config import AlgorithmConfig
    from ray.rllib.algorithms.ppo import PPOConfig

    keys = set()
    for fn in (PPOConfig.training, AlgorithmConfig.training):
        keys |= {n for n, p in inspect.signature(fn).parameters.items()
                 if n != "self" and p.kind is inspect.Parameter.KEYWORD_ONLY}
    return keys


def build_config(env_id: str, *, env_kwargs: Optional[dict] = None, n_envs: int = 16, seed: int = 0,
                 hyperparams: Optional[dict] = None, num_env_runners: int = 0, vector: bool = True) -> Any:
    """The ``PPOConfig`` of a run (new API stack, torch, one local learner).

    :param n_envs: envs per env runner (one native vector env of this size with ``vector``).
    :param num_env_runners: remote env runners (0: sample in the driver's local env runner).
    :param hyperparams: ``PPOConfig.training()`` keywords plus ``fcnet_hiddens``/``fcnet_activation``.
    :raises ValueError: an unknown hyperparameter, a value out of its range (the ranges of the SB3
        keys of the same meaning, :func:`.hyperparams_parser.check_rllib_hyperparams`), or a count out of range.
    """
    from ray.rllib.algorithms.ppo import PPOConfig

    if int(n_envs) < 1:
        raise ValueError(f"n_envs must be >= 1, got {n_envs}")
    if int(num_env_runners) < 0:
        raise ValueError(f"num_env_runners must be >= 0, got {num_env_runners}")
    hp = check_rllib_hyperparams(dict(hyperparams or {}))
    model = {k: hp.pop(k) for k in MODEL_KEYS if k in hp}
    for k in META_KEYS:
        hp.pop(k, None)
    allowed = training_keys()
    unknown = sorted(set(hp) - allowed)
    if unknown:
        raise ValueError(f"unknown RLlib PPO hyperparameter(s) {', '.join(unknown)}; allowed: "
                         f"{', '.join(sorted(allowed | set(MODEL_KEYS) | set(META_KEYS)))}")
    register_envs()
    cfg = (PPOConfig()
           .framework("torch")
           .environment(rllib_env_name(env_id), env_config=dict(env_kwargs or {}))
           .env_runners(num_env_runners=int(num_env_runners), num_envs_per_env_runner=int(n_envs),
                        gym_env_vectorize_mode="vector_entry_point" if vector else "sync")
           .learners(num_learners=0)
           .training(**hp)
           .rl_module(model_config={k: (list(v) if k == "fcnet_hiddens" else v) for k, v in model.items()})
           .debugging(seed=int(seed), log_level="ERROR"))
    return cfg


# ----------------------------------------------------------------------------------- policy
class RLlibPolicy:
    """An RLlib RLModule as a policy on raw env observations, SB3's ``predict`` signature.

    ``predict(observation, state=None, episode_start=None, deterministic=True) -> (actions, None)``
    takes one observation or an (N, obs) batch; deterministic actions are the mean of the
    Gaussian, stochastic ones a sample (torch's generator). Actions are mapped to the env's
    action box as RLlib's env runners do (``normalize_actions``: from [-1, 1], then clipped).

    :param module: a torch RLModule (``forward_inference``).
    :param meta: the run's metadata (``env_id``, ``name``, ...).
    """

    recurrent = False

    def __init__(self, module: Any, meta: Optional[dict] = None) -> None:
        self.module = module
        self.meta = dict(meta or {})
        self.name = self.meta.get("name", "rllib")
        space = module.action_space
        self.low = np.asarray(space.low, dtype=np.float32)
        self.high = np.asarray(space.high, dtype=np.float32)
        self.normalize_actions = bool(self.meta.get("normalize_actions", True))

    def reset(self, seed: Optional[int] = None) -> None:
        """Stateless (an MLP); nothing to forget."""

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        import torch
        from ray.rllib.core.columns import Columns

        obs = np.asarray(observation, dtype=np.float32)
        single = obs.ndim == 1
        x = torch.from_numpy(np.ascontiguousarray(np.atleast_2d(obs)))
        with torch.no_grad():
            out = self.module.forward_inference({Columns.OBS: x})
            dist = self.module.get_inference_action_dist_cls().from_logits(out[Columns.ACTION_DIST_INPUTS])
            if deterministic:
                dist = dist.to_deterministic()
            act = dist.sample().numpy().astype(np.float32).reshape(len(x), -1)
        if self.normalize_actions:
            act = self.low + (act + 1.0) * (self.high - self.low) / 2.0
        act = np.clip(act, self.low, self.high).astype(np.float32)
        return (act[0] if single else act), None


def module_path(checkpoint: Path) -> Path:
    """The RLModule inside an Algorithm checkpoint folder."""
    from ray.rllib.core import COMPONENT_LEARNER, COMPONENT_LEARNER_GROUP, COMPONENT_RL_MODULE, DEFAULT_MODULE_ID

    return Path(checkpoint) / COMPONENT_LEARNER_GROUP / COMPONENT_LEARNER / COMPONENT_RL_MODULE / DEFAULT_MODULE_ID


#: the safe copy of a checkpoint's policy module, written beside RLlib's own files by :func:`save_module_safely`
#: (RLlib's ``RLModule.from_checkpoint`` unpickles ``class_and_ctor_args.pkl``; these are read as data)
MODULE_STATE = "radar_avoid_module.pt"
MODULE_RECORD = "radar_avoid_module.json"
MODULE_FORMAT = "radar-avoid-gym/rllib-module/1"
#: the RLModule classes the safe loader rebuilds
MODULE_CLASSES = ("DefaultPPOTorchRLModule",)
#: the ``model_config`` keys a module record may hold (any other key must have RLlib's default value)
MODULE_CONFIG_KEYS = ("fcnet_hiddens", "fcnet_activation", "fcnet_use_layernorm", "head_fcnet_hiddens",
                      "head_fcnet_activation", "head_fcnet_use_layernorm", "free_log_std", "log_std_clip_param",
                      "vf_share_layers")
#: activations by name (RLlib's ``get_activation_fn`` for torch)
MODULE_ACTIVATIONS = ("tanh", "relu", "elu", "swish", "silu", "linear")


def _config_dict(model_config: Any) -> dict:
    import dataclasses

    if model_config is None:
        return {}
    if dataclasses.is_dataclass(model_config):
        return dataclasses.asdict(model_config)
    return dict(model_config)


def module_record(module: Any) -> dict:
    """The JSON record a policy module is rebuilt from: class, spaces, ``inference_only``, ``model_config``.

    :raises ValueError: a module class other than :data:`MODULE_CLASSES`, or a ``model_config``
        setting outside :data:`MODULE_CONFIG_KEYS` that differs from RLlib's default.
    """
    import dataclasses

    from ray.rllib.core.rl_module.default_model_config import DefaultModelConfig

    name = type(module).__name__
    if name not in MODULE_CLASSES:
        raise ValueError(f"module_record: {name} is not one of {', '.join(MODULE_CLASSES)}")
    defaults = dataclasses.asdict(DefaultModelConfig())
    cfg = _config_dict(module.model_config)
    other = sorted(k for k, v in cfg.items() if k not in MODULE_CONFIG_KEYS and v != defaults.get(k, None))
    if other:
        raise ValueError(f"module_record: model_config settings {', '.join(other)} are not recorded")
    mc = {k: (list(v) if isinstance(v, (list, tuple)) else v) for k, v in cfg.items() if k in MODULE_CONFIG_KEYS}
    rec = {"format": MODULE_FORMAT, "module_class": name,
           "observation_space": box_record(module.observation_space, "observation_space"),
           "action_space": box_record(module.action_space, "action_space"),
           "inference_only": bool(module.inference_only), "model_config": mc}
    validate_module_record(rec, "module record")
    return rec


def validate_module_record(rec: Any, what: str) -> dict:
    """The constructor arguments of a module record (:func:`module_record`), every field checked.

    :raises RecordError: a field missing, of the wrong type or out of range (named), unknown keys.
    """
    from radar_avoid_gym.jsonio import (RecordError, expect_bool, expect_dict, expect_float, expect_int, expect_keys,
                                        expect_list, expect_str)

    keys = ("format", "module_class", "observation_space", "action_space", "inference_only", "model_config")
    expect_keys(expect_dict(rec, what), what, keys)
    for k in keys:
        if k not in rec:
            raise RecordError(f"{what} has no {k!r}")
    expect_str(rec["format"], what, "format", allowed=(MODULE_FORMAT,))
    cls = expect_str(rec["module_class"], what, "module_class", allowed=MODULE_CLASSES)
    obs = box_from_record(rec["observation_space"], f"{what}: 'observation_space'")
    act = box_from_record(rec["action_space"], f"{what}: 'action_space'")
    if len(obs.shape) != 1 or len(act.shape) != 1:
        raise RecordError(f"{what}: the MLP module takes flat spaces; got shapes {list(obs.shape)}, {list(act.shape)}")
    mc_in = expect_dict(rec["model_config"], what, "model_config")
    expect_keys(mc_in, f"{what}: 'model_config'", MODULE_CONFIG_KEYS)
    mc: dict[str, Any] = {}
    widths = []
    for k, v in mc_in.items():
        key = f"model_config: {k!r}"
        if k.endswith("_hiddens"):
            mc[k] = [expect_int(n, what, key, 1, MAX_WIDTH) for n in expect_list(v, what, key, max_len=MAX_LAYERS)]
            widths += mc[k]
        elif k.endswith("_activation"):
            mc[k] = expect_str(v, what, key, allowed=MODULE_ACTIVATIONS)
        elif k == "log_std_clip_param":
            if isinstance(v, int) and not isinstance(v, bool) and abs(v) > 1e300:
                raise RecordError(f"{what}: {key} must be a number in [0, 1000], got {v!r:.40}")
            mc[k] = expect_float(v, what, key, 0.0, 1000.0)
        else:
            mc[k] = expect_bool(v, what, key)
    n_in, n_out = int(obs.shape[0]), int(act.shape[0])
    params, prev = 0, n_in
    for w in widths + [2 * n_out + 1]:
        params += (prev + 1) * w
        prev = max(prev, w)
    if 3 * params > MAX_PARAMS:
        raise RecordError(f"{what}: 'model_config' describes about {3 * params:,} parameters; at most "
                          f"{MAX_PARAMS:,} are allowed")
    return {"module_class": cls, "observation_space": obs, "action_space": act,
            "inference_only": expect_bool(rec["inference_only"], what, "inference_only"), "model_config": mc}


def save_module_safely(module: Any, folder: Path) -> Path:
    """Write :data:`MODULE_STATE` (the module's state dict, ``torch.save``) and :data:`MODULE_RECORD` (written last) into ``folder``."""
    import torch

    from radar_avoid_gym.atomic import atomic_save, atomic_write_json

    rec = module_record(module)
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    sd = {k: v.detach().cpu() for k, v in module.state_dict().items()}
    atomic_save(folder / MODULE_STATE, lambda buf: torch.save(sd, buf))
    return atomic_write_json(folder / MODULE_RECORD, rec, indent=1)


def load_module_safely(folder: str | Path, what: Optional[str] = None) -> Any:
    """The policy module of a checkpoint folder, rebuilt from :data:`MODULE_RECORD`, weights read with ``weights_only``.

    :raises RecordError: the record is invalid, or the state is missing, unreadable or of another architecture.
    """
    from radar_avoid_gym.jsonio import RecordError, read_json

    d = Path(folder)
    what = what or str(d / MODULE_RECORD)
    kw = validate_module_record(read_json(d / MODULE_RECORD, what, expect=dict), what)
    sp = d / MODULE_STATE
    if not sp.is_file():
        raise RecordError(f"{d}: {MODULE_STATE} is missing (the module record names no weights)")
    if sp.stat().st_size > MAX_ENTRY_BYTES:
        raise RecordError(f"{sp} is {sp.stat().st_size:,} bytes; at most {MAX_ENTRY_BYTES:,} are read")
    sd = torch_load_weights(sp.read_bytes(), str(sp))
    from ray.rllib.algorithms.ppo.ppo_catalog import PPOCatalog
    from ray.rllib.algorithms.ppo.torch.default_ppo_torch_rl_module import DefaultPPOTorchRLModule

    kw.pop("module_class")
    try:
        module = DefaultPPOTorchRLModule(catalog_class=PPOCatalog, **kw)
    except Exception as e:  # noqa: BLE001 - RLlib's catalog raises many kinds for a bad config
        raise RecordError(f"{what}: the module cannot be built from its record ({type(e).__name__}: {e})") from None
    load_state_dict_checked(module, sd, str(sp))
    module.eval()
    return module


def load_checkpoint(checkpoint: str | Path, meta: Optional[dict] = None, trust_pickle: bool = False) -> RLlibPolicy:
    """An :class:`RLlibPolicy` from an Algorithm checkpoint folder (no running Ray needed), without unpickling.

    The module is rebuilt from the checkpoint's :data:`MODULE_RECORD` and :data:`MODULE_STATE`
    (:func:`load_module_safely`). A checkpoint without them (an older run) loads only with
    ``trust_pickle``: RLlib's ``RLModule.from_checkpoint``, which unpickles, with a warning.

    :raises RecordError: no record and not ``trust_pickle`` (naming the trust flag), or an invalid record.
    """
    import warnings

    from .raysupport import require_ray

    require_ray("loading an RLlib checkpoint", rllib=True)
    ck = Path(checkpoint)
    if (ck / MODULE_RECORD).exists():
        return RLlibPolicy(load_module_safely(ck), meta)
    p = module_path(ck)
    if not p.is_dir():
        raise FileNotFoundError(f"{checkpoint} is not an RLlib Algorithm checkpoint (no {p})")
    if not trust_pickle:
        raise RecordError(f"{ck} has no {MODULE_RECORD} (an older run): loading its module would unpickle "
                          "class_and_ctor_args.pkl, which can run code: pass --trust-pickle (trust_pickle=True) only "
                          "for a checkpoint you trust")
    warnings.warn(f"{p}: loading with RLlib's RLModule.from_checkpoint, which unpickles and can run code, because the "
                  "caller trusts it (trust_pickle / --trust-pickle)", UserWarning, stacklevel=2)
    from ray.rllib.core.rl_module.rl_module import RLModule

    module = RLModule.from_checkpoint(str(p))
    module.eval()
    return RLlibPolicy(module, meta)


def load_rllib_run(run_dir: str | Path, best: bool = False, trust_pickle: bool = False,
                   meta: Optional[dict] = None) -> RLlibPolicy:
    """The policy of a ``--backend rllib`` output folder (final or best checkpoint); see :func:`load_checkpoint`.

    ``meta``: the run's ``train_meta.json``, already read and checked (:func:`.meta.read_meta`); read here if None.
    """
    d = Path(run_dir)
    if meta is None:
        meta = read_meta(d / "train_meta.json")
        meta.setdefault("name", d.name)
    ck = d / (BEST_CHECKPOINT if best else FINAL_CHECKPOINT)
    if best and not ck.exists():
        ck = d / FINAL_CHECKPOINT
    return load_checkpoint(ck, meta, trust_pickle=trust_pickle)


# ----------------------------------------------------------------------------------- train
def check_rllib_identity(outp: Path, identity: dict, resume: bool) -> None:
    """Write the run's identity (``run.json``) at a new start; with ``resume``, refuse a folder whose
    ``run.json`` holds another run (other algo, env, env kwargs, seed, n_envs, env vectorisation,
    hyperparameters). A folder of an older version (no ``run.json``) is resumed as it is.

    :raises RunMismatchError: ``resume`` into another run's folder (naming what differs), or an unusable ``run.json``.
    """
    if not resume:
        write_identity(outp, identity)
        return
    try:
        old = read_identity(outp)
    except (RecordError, OSError) as e:
        raise RunMismatchError(f"{outp} holds a run whose run.json cannot be used ({e}); use another --out, or "
                               "--force to replace it") from None
    if old is None:
        return
    new = json.loads(json.dumps(identity, sort_keys=True, default=str))
    if old != new:
        diff = [k for k in sorted(set(old) | set(new)) if old.get(k) != new.get(k)]
        detail = ", ".join(f"{k}: {old.get(k)!r:.200} there, {new.get(k)!r:.200} now" for k in diff[:4])
        raise RunMismatchError(f"{outp} holds a different run ({detail}); use another --out, or --force to replace it")


def last_checkpoint(out: Path) -> Optional[tuple[Path, int]]:
    """(folder, env steps) of the newest ``checkpoints/step_<N>``, or None."""
    best = None
    for p in (out / "checkpoints").glob("step_*"):
        m = re.fullmatch(r"step_(\d+)", p.name)
        if m and p.is_dir() and (best is None or int(m.group(1)) > best[1]):
            best = (p, int(m.group(1)))
    return best


_SAVE_S = [0.0]  # seconds spent saving checkpoints in this process (for train_meta.json)


def _save(algo: Any, path: Path) -> Path:
    t0 = time.perf_counter()
    if path.exists():
        shutil.rmtree(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    algo.save_to_path(str(path.resolve()))
    save_module_safely(algo.get_module(), path)  # what load_checkpoint reads (RLlib's own files are pickles)
    _SAVE_S[0] += time.perf_counter() - t0
    return path


def _sampled(result: dict) -> int:
    """The env steps one ``Algorithm.train()`` result sampled."""
    from ray.rllib.utils.metrics import ENV_RUNNER_RESULTS, NUM_ENV_STEPS_SAMPLED

    return int(result.get(ENV_RUNNER_RESULTS, {}).get(NUM_ENV_STEPS_SAMPLED, 0) or 0)


def evaluate_policy(policy: Any, env_id: str, env_kwargs: dict, seed: int, episodes: int) -> dict:
    """The harness on ``episodes`` seeds ``EVAL_SEED_OFFSET + seed + i``: success, collision, returns, lengths."""
    from radar_avoid_gym.evaluation import evaluate, rows_to_dicts

    seeds = [EVAL_SEED_OFFSET + seed + i for i in range(episodes)]
    rows = rows_to_dicts(evaluate(policy, env_id, env_kwargs, seeds=seeds, num_envs=min(episodes, 16)))
    return {"success_rate": float(np.mean([bool(r["success"]) for r in rows])),
            "collision_rate": float(np.mean([bool(r["collision"]) for r in rows])),
            "returns": [float(r["sum_reward"]) for r in rows], "lengths": [int(r["steps"]) for r in rows],
            "successes": [bool(r["success"]) for r in rows]}


def _write_evals(outp: Path, evals: list[dict]) -> None:
    """``eval/history.json`` (all records) and ``eval/evaluations.npz`` (SB3 EvalCallback's arrays)."""
    d = outp / "eval"
    d.mkdir(parents=True, exist_ok=True)
    (d / "history.json").write_text(json.dumps(evals))
    np.savez(d / "evaluations.npz", timesteps=np.array([e["timesteps"] for e in evals]),
             results=np.array([e["returns"] for e in evals]), ep_lengths=np.array([e["lengths"] for e in evals]),
             successes=np.array([e["successes"] for e in evals]))


def train_rllib(
    algo: str,
    env_id: str,
    *,
    out: str,
    timesteps: Optional[int] = None,
    seed: int = 0,
    env_kwargs: Optional[dict] = None,
    n_envs: Optional[int] = None,
    num_env_runners: int = 0,
    vector: bool = True,
    resume: bool = False,
    force: bool = False,
    eval_freq: Optional[int] = None,
    eval_episodes: Optional[int] = None,
    checkpoint_freq: Optional[int] = None,
    hyperparams: Optional[dict] = None,
    hyperparams_file: Optional[str] = None,
    ray_address: Optional[str] = "local",
    on_eval: Optional[Callable[[dict], None]] = None,
    verbose: int = 1,
    command: Optional[str] = None,
    trust_pickle: bool = False,
) -> dict:
    """Train RLlib's PPO and save; returns the metadata written to ``out/train_meta.json``.

    :param algo: ``"ppo"`` (:data:`ALGOS`).
    :param timesteps: total env steps (default: the YAML's ``n_timesteps``); training stops at the
        first iteration that reaches it (an iteration samples ``train_batch_size_per_learner`` steps).
    :param seed: RLlib's seed (``debugging(seed=)``: env runners, module init); evaluation seeds
        ``EVAL_SEED_OFFSET + seed + i`` as in :func:`.train.train`.
    :param num_env_runners: remote env runners (Ray actors, one CPU each); 0 samples in this process.
    :param vector: the native vector env per env runner (else RLlib's sync vector over single envs).
    :param resume: continue from the last ``checkpoints/step_<N>`` up to ``timesteps``.
    :param force: start over in an ``out`` that holds a run (its files are removed); without it
        (or ``resume``) such a folder is refused.
    :param ray_address: where to run (:func:`.raysupport.init_ray`); an initialised Ray is reused.
    :param on_eval: called with each evaluation's record (``timesteps``, ``success_rate``, ...).
    :param trust_pickle: with ``resume``, restore a folder that is not marked as this user's
        (:mod:`radar_avoid_gym.provenance`): RLlib's ``restore_from_path`` unpickles its state.
    :raises UntrustedFolderError: ``resume`` in a folder not marked as this user's, without ``trust_pickle``.
    """
    from radar_avoid_gym.provenance import mark_own, require_own

    from .raysupport import init_ray, require_ray

    if algo not in ALGOS:
        raise ValueError(f"unknown algo {algo!r} for the rllib backend; allowed: {', '.join(ALGOS)}")
    ray = require_ray("--backend rllib", rllib=True)
    t_start = time.perf_counter()
    try:
        import torch

        torch.set_num_threads(max(1, min(2, torch.get_num_threads())))
    except Exception:  # noqa: BLE001
        pass
    outp = Path(out)
    outp.mkdir(parents=True, exist_ok=True)
    artifacts = [outp / n for n in (FINAL_CHECKPOINT, BEST_CHECKPOINT, "checkpoints", "eval", "train_meta.json")]
    if any(p.exists() for p in artifacts) and not resume:
        if not force:
            raise ValueError(f"{outp} already holds a run: --resume to continue it, or --force to start over")
        for p in artifacts:
            if p.is_dir():
                shutil.rmtree(p)
            elif p.exists():
                p.unlink()
    if not resume:
        mark_own(outp)  # a resume unpickles RLlib's state only in a folder this user's radar-avoid made
    elif last_checkpoint(outp) is not None:
        require_own(outp, "--resume", trust_pickle)  # (before any build) restore_from_path unpickles
    hp = load_hyperparams(env_id, hyperparams_file)
    hp.update(hyperparams or {})
    extras = load_extras(env_id)
    if env_kwargs is None:
        env_kwargs = dict(extras.get("env_kwargs") or {})
    n_envs = int(n_envs or hp.get("n_envs", 1))
    total = int(timesteps if timesteps is not None else float(hp.get("n_timesteps", 1e5)))
    if total < 1:
        raise ValueError(f"timesteps must be >= 1, got {total}")
    eval_freq = int(eval_freq or default_eval_freq(total, extras.get("eval_freq")))
    eval_episodes = int(eval_episodes or extras.get("eval_episodes", 10))
    checkpoint_freq = int(checkpoint_freq or extras.get("checkpoint_freq", 50000))
    for name, v in (("eval_freq", eval_freq), ("eval_episodes", eval_episodes), ("checkpoint_freq", checkpoint_freq)):
        if v < 1:
            raise ValueError(f"{name} must be >= 1, got {v}")
    identity = {"backend": "rllib", "algo": algo, "env_id": env_id, "env_kwargs": env_kwargs, "seed": seed,
                "n_envs": n_envs, "vector": bool(vector), "hyperparams": hp}
    check_rllib_identity(outp, identity, resume)
    cfg = build_config(env_id, env_kwargs=env_kwargs, n_envs=n_envs, seed=seed, hyperparams=hp,
                       num_env_runners=num_env_runners, vector=vector)
    t_init = time.perf_counter()
    started = init_ray(ray_address, what="--backend rllib")
    init_s = time.perf_counter() - t_init
    meta_path = outp / "train_meta.json"
    try:
        t_build = time.perf_counter()
        algorithm = cfg.build_algo()
        build_s = time.perf_counter() - t_build
        ckpt = last_checkpoint(outp) if resume else None
        done = 0
        if ckpt is not None:
            algorithm.restore_from_path(str(ckpt[0].resolve()))
            done = ckpt[1]
        evals: list[dict] = []
        if ckpt is not None and (outp / "eval" / "history.json").exists():
            evals = [e for e in json.loads((outp / "eval" / "history.json").read_text()) if e["timesteps"] <= done]
        best = max((e["success_rate"] for e in evals), default=-1.0)
        next_eval = (done // eval_freq + 1) * eval_freq
        next_ckpt = (done // checkpoint_freq + 1) * checkpoint_freq
        sample_s, sampled, eval_s = 0.0, 0, 0.0
        _SAVE_S[0] = 0.0
        while done < total:
            t0 = time.perf_counter()
            result = algorithm.train()
            sample_s += time.perf_counter() - t0
            n = _sampled(result)  # this iteration's env steps (a restored algorithm's counters may restart)
            if n <= 0:
                raise RuntimeError("an RLlib training iteration sampled no env steps")
            sampled += n
            done += n
            if verbose:
                print(f"  iteration {result.get('training_iteration')}: {done} / {total} env steps", flush=True)
            if done >= next_eval or done >= total:
                t_ev = time.perf_counter()
                policy = RLlibPolicy(algorithm.get_module(), {"env_id": env_id})
                ev = evaluate_policy(policy, env_id, env_kwargs, seed, eval_episodes)
                eval_s += time.perf_counter() - t_ev
                rec = {"timesteps": done, **ev}
                evals.append(rec)
                _write_evals(outp, evals)
                if verbose:
                    print(f"  eval at {done}: success {ev['success_rate']:.2f}, collision {ev['collision_rate']:.2f}",
                          flush=True)
                if ev["success_rate"] > best:
                    best = ev["success_rate"]
                    _save(algorithm, outp / BEST_CHECKPOINT)
                if on_eval is not None:
                    on_eval({"timesteps": done, "success_rate": ev["success_rate"],
                             "collision_rate": ev["collision_rate"], "mean_reward": float(np.mean(ev["returns"]))})
                next_eval = (done // eval_freq + 1) * eval_freq
            if done >= next_ckpt or done >= total:
                _save(algorithm, outp / "checkpoints" / f"step_{done}")
                next_ckpt = (done // checkpoint_freq + 1) * checkpoint_freq
        _save(algorithm, outp / FINAL_CHECKPOINT)
        if not (outp / BEST_CHECKPOINT).exists():
            _save(algorithm, outp / BEST_CHECKPOINT)
        algorithm.stop()
    finally:
        if started and ray.is_initialized():
            ray.shutdown()
    wall = time.perf_counter() - t_start
    prev_wall = 0.0
    if ckpt is not None and meta_path.exists():
        prev_wall = float(json.loads(meta_path.read_text()).get("train_wall_s_total", 0.0))
    meta = {
        "algo": algo,
        "env_id": env_id,
        "env_kwargs": env_kwargs,
        "seed": seed,
        "eval_seeds": f"{EVAL_SEED_OFFSET + seed}..{EVAL_SEED_OFFSET + seed + eval_episodes - 1}",
        "timesteps": int(done),
        "resumed_from": ckpt[1] if ckpt is not None else None,
        "n_envs": n_envs,
        "num_env_runners": int(num_env_runners),
        "backend": "rllib",
        "env_vectorization": "vector_entry_point" if vector else "sync",
        "ray_version": ray.__version__,
        "checkpoint": FINAL_CHECKPOINT,
        "shield": False,
        "frame_stack": 0,
        "normalize": False,
        "normalize_actions": True,
        "curriculum": None,
        "hyperparams": {k: (v if isinstance(v, (int, float, str, bool, type(None))) else str(v)) for k, v in hp.items()},
        "ray_init_s": init_s,
        "build_s": build_s,
        "train_iterations_s": sample_s,
        "eval_s": eval_s,
        "checkpoint_s": _SAVE_S[0],
        "train_steps_per_s": sampled / sample_s if sample_s > 0 else None,
        "train_wall_s": wall,
        "train_wall_s_total": prev_wall + wall,
        "command": command,
        "eval": {"timesteps": [e["timesteps"] for e in evals], "success_rate": [e["success_rate"] for e in evals],
                 "mean_reward": [float(np.mean(e["returns"])) for e in evals]} if evals else None,
    }
    meta_path.write_text(json.dumps(meta, indent=2))
    return meta


def main_from_args(a: argparse.Namespace, argv: list) -> int:
    """``radar-avoid train --backend rllib ...``: the parsed ``train`` arguments (see :func:`.train.build_parser`)."""
    import shlex
    import sys

    from .raysupport import RayMissing

    unsupported = [flag for flag, on in (("--shield", a.shield), ("--frame-stack", a.frame_stack > 1),
                                         ("--curriculum", a.curriculum), ("--dummy", a.dummy),
                                         ("--residual", a.residual is not None)) if on]
    if unsupported:
        print(f"radar-avoid train: error: {', '.join(unsupported)} not supported with --backend rllib", file=sys.stderr)
        return 2
    try:
        meta = train_rllib(
            a.algo, a.env, out=a.out, timesteps=a.timesteps, seed=a.seed,
            env_kwargs=parse_env_kwargs(a.env_kwargs) if a.env_kwargs is not None else None,
            n_envs=a.n_envs, num_env_runners=a.num_env_runners, vector=not a.rllib_sync, resume=a.resume,
            force=getattr(a, "force", False), trust_pickle=getattr(a, "trust_pickle", False),
            eval_freq=a.eval_freq, eval_episodes=a.eval_episodes, checkpoint_freq=a.checkpoint_freq,
            hyperparams=parse_env_kwargs(a.hyperparams) if a.hyperparams else None, hyperparams_file=a.conf_file,
            ray_address=a.ray or "local", verbose=a.verbose,
            command="radar-avoid train " + " ".join(shlex.quote(x) for x in argv))
    except RayMissing as e:
        print(f"radar-avoid train: error: {e}", file=sys.stderr)
        return 2
    except (ValueError, ConnectionError) as e:
        print(f"radar-avoid train: error: {e}", file=sys.stderr)
        return 2
    print(json.dumps({k: meta[k] for k in ("algo", "env_id", "timesteps", "train_wall_s", "backend", "build_s",
                                           "train_steps_per_s")}))
    return 0
