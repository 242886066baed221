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
policy raw (they are already bounded to [-1, 1]) unless the run normalises (``normalize``: RLlib's
``MeanStdFilter`` connector, its statistics saved beside the module).

Hyperparameters: ``hyperparams/rllib_ppo.yml`` (keyed by env id; mirrors SB3's ``ppo.yml``),
overridden by ``--hyperparams key:value``; an unknown key is an error. Training env kwargs default
to ``radar_avoid.yml``'s, as for SB3.

A run is a :class:`~.spec.RunSpec` trained by :class:`RLlibBackend` through
:func:`.backend.execute`, the path the SB3 backend takes too (one resume rule, checkpoint cadence,
checkpoint record, evaluation record and metadata writer). The training wrappers are the SB3
path's (:func:`make_env`): the shield and the memory shield, the frame stack and the field mix
(which trains on single envs, ``sync``; one mix per run and process, restored by ``--resume``).
Several vehicles (``vehicles`` >= 2): :class:`~radar_avoid_gym.multi.rllib.RadarAvoidMultiAgentEnv`
with one policy shared by every vehicle (``independent``: one per vehicle), the shields per vehicle
(:func:`make_multi_env`). Observation normalisation is RLlib's ``MeanStdFilter`` connector; its
statistics are saved beside every module as data (:data:`OBS_FILTER`) and applied by
:class:`RLlibPolicy`. The density curriculum is SB3's (:func:`.curriculum.resolve_curriculum`): after
each evaluation whose success rate reaches the threshold, the next stage's options go to every env
runner's envs (``foreach_env_runner``) and to the evaluation; its stage and history are in the
checkpoint record, and ``--resume`` restores them. Not supported with this backend (an error,
:data:`.spec.SUPPORT`): a residual law, SAC/TD3/recurrent PPO, and a frame stack or normalisation
with several vehicles.

Output folder ``--out``::

    rllib_checkpoint/          the final Algorithm checkpoint (Algorithm.save_to_path)
    best_checkpoint/           the checkpoint of the best mean evaluation reward (as SB3's best_model.zip)
    checkpoints/step_<N>/      every ``checkpoint_freq`` env steps (default 10% of the run, as SB3's), with
                               radar_avoid_record.json (the shared record, written last); ``--resume``
                               continues from the newest complete one
    eval/evaluations.npz       timesteps, results (returns), ep_lengths, successes -- as SB3's EvalCallback
    eval/history.json          every evaluation's rates, returns and lengths
    run.json, sessions.json    the run's identity and every session's wall time (as SB3's)
    train_meta.json            ``"backend": "rllib"`` (how :func:`.agents.load_run` knows to load it here)

With ``independent`` every vehicle's module is also in ``<checkpoint>/radar_avoid_modules/uav_<k>/``
(the checkpoint's own module record is ``uav_0``'s).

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
import math
import re
import shutil
import time
from importlib import resources
from pathlib import Path
from typing import Any, Callable, Optional, Sequence

import numpy as np

from radar_avoid_gym.jsonio import RecordError

from .checkpoints import RunMismatchError, _sha256, read_identity, write_identity
from .hyperparams_parser import check_rllib_hyperparams, read_yaml
from .meta import read_meta
from .rllib_actor import ActorNet
from .modelio import (
    MAX_ENTRY_BYTES,
    MAX_LAYERS,
    MAX_PARAMS,
    MAX_WIDTH,
    box_from_record,
    box_record,
    load_state_dict_checked,
    torch_load_weights,
)
from .backend import Backend, TrainingStopped, execute, write_evaluations
from .seeds import EVAL_SEED_OFFSET
from .settings import default_eval_freq, load_extras, parse_env_kwargs
from .spec import RunSpec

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


#: the key of an env config that holds the training wrappers (:func:`make_env`), never an env kwarg
WRAPPERS_KEY = "radar_avoid_wrappers"
#: the field mixes of this process's runs, by run token (one per run: its envs share the stage, as in SB3)
_FIELD_MIXES: dict[str, Any] = {}


def field_mix_for(token: str, name: str) -> Any:
    """The :class:`~.fieldmix.FieldMix` ``name`` of the run ``token`` in this process (made on first use)."""
    from .envs import new_field_mix

    if token not in _FIELD_MIXES:
        _FIELD_MIXES[token] = new_field_mix({"field_mix": name})
    return _FIELD_MIXES[token]


def make_env(env_id: str, env_config: Optional[dict] = None) -> Any:
    """RLlib's env creator: a vector env of ``num_envs`` (native core) when the key is given, else one env.

    The training wrappers (``env_config[WRAPPERS_KEY]``: ``shield``, ``memory_shield``, ``frame_stack``,
    ``field_mix`` and its run ``token``) are the SB3 path's, as Gymnasium wrappers: on the vector env
    the shields of :mod:`.shield` through :func:`.vecwrap.observed_action_vector_wrapper` and
    :func:`.vecwrap.frame_stack_vector_wrapper`; on a single env :class:`~.shield.ShieldWrapper`,
    :class:`~.envs.FieldMixWrapper` and :func:`.vecwrap.frame_stack_wrapper`. Order as in
    :func:`.envs.make_vec`: field mix, shield, frame stack.

    :param env_config: the env kwargs (an RLlib ``EnvContext`` or a dict), plus ``num_envs``
        when RLlib builds a vector env through the vector entry point.
    """
    import gymnasium as gym

    import radar_avoid_gym  # noqa: F401  (registers the ids in this worker)

    kwargs = dict(env_config or {})
    wrappers = dict(kwargs.pop(WRAPPERS_KEY, None) or {})
    n = kwargs.pop("num_envs", None)
    shield, memory = bool(wrappers.get("shield")), bool(wrappers.get("memory_shield"))
    stack = int(wrappers.get("frame_stack") or 0)
    if n is None:
        from .envs import FieldMixWrapper
        from .shield import ShieldWrapper
        from .vecwrap import frame_stack_wrapper

        e = gym.make(env_id, **kwargs)
        if wrappers.get("field_mix"):
            e = FieldMixWrapper(e, field_mix_for(str(wrappers.get("token")), str(wrappers["field_mix"])))
        if shield or memory:
            e = ShieldWrapper(e, memory=memory)
        return frame_stack_wrapper(e, stack) if stack > 1 else e
    if wrappers.get("field_mix"):
        raise ValueError(
            "a field mix trains on single envs (gym_env_vectorize_mode 'sync'), not the vector entry point"
        )
    v = gym.make_vec(env_id, num_envs=int(n), vectorization_mode="vector_entry_point", **kwargs)
    if shield or memory:
        from .envs import env_info
        from .shield import MemoryShield, layout_for, shield_actions
        from .vecwrap import observed_action_vector_wrapper

        info = env_info(env_id, kwargs)
        layout = layout_for(info["dim"], info["bins"], info["params"])
        mem = MemoryShield(info["dim"], info["bins"], info["params"]) if memory else None

        def transform(obs, actions, starts):
            return (
                mem(obs, actions, starts) if mem is not None else shield_actions(obs, actions, layout, info["params"])
            )

        v = observed_action_vector_wrapper(v, transform)
    if stack > 1:
        from .vecwrap import frame_stack_vector_wrapper

        v = frame_stack_vector_wrapper(v, stack)
    return v


#: the name the multi-vehicle env with the training wrappers is registered under (:func:`make_multi_env`)
MULTI_ENV_NAME = "radar_avoid_gym/multi"


def make_multi_env(env_config: Optional[dict] = None) -> Any:
    """RLlib's creator of the multi-vehicle env (:class:`~radar_avoid_gym.multi.rllib.RadarAvoidMultiAgentEnv`),
    its vehicles' commands through the shield (``env_config[WRAPPERS_KEY]``: ``shield``, ``memory_shield``),
    one row per vehicle: the per-observation shields of :mod:`.shield`, every vehicle on its own observation."""
    from radar_avoid_gym.multi.rllib import RadarAvoidMultiAgentEnv

    from .shield import MemoryShield, ShieldParams, layout_for, shield_actions

    kwargs = dict(env_config or {})
    wrappers = dict(kwargs.pop(WRAPPERS_KEY, None) or {})
    if int(wrappers.get("frame_stack") or 0) > 1 or wrappers.get("field_mix"):
        raise ValueError("the multi-vehicle env trains without a frame stack or a field mix on the rllib backend")
    shield, memory = bool(wrappers.get("shield")), bool(wrappers.get("memory_shield"))
    env = RadarAvoidMultiAgentEnv(kwargs)
    if not (shield or memory):
        return env

    class ShieldedMultiAgentEnv(type(env)):
        """Every vehicle's command through the shield, computed from that vehicle's last observation."""

        def __init__(self, inner):  # (wraps the built env: no second env is made)
            self.__dict__.update(inner.__dict__)
            core = self.par_env.batch.core
            cfg = self.par_env.config
            self.params = ShieldParams(
                cfg.radar.range,
                cfg.vehicle.v_max,
                cfg.vehicle.a_max,
                cfg.task.r_avoid,
                cfg.vehicle.dt,
                fov_deg=cfg.radar.fov_deg,
            )
            dim, bins = int(self.par_env.dim), int(cfg.radar.bins)
            self.layout = layout_for(dim, bins, self.params)
            self.memory = MemoryShield(dim, bins, self.params) if memory else None
            self._rows = {a: k for k, a in enumerate(self.possible_agents)}
            self._last = np.zeros((len(self.possible_agents), core.layout.size), np.float32)
            self._start = np.ones(len(self.possible_agents), bool)

        def reset(self, *, seed=None, options=None):
            obs, infos = super().reset(seed=seed, options=options)
            for a, o in obs.items():
                self._last[self._rows[a]] = o
            self._start[:] = True
            if self.memory is not None:
                self.memory.reset()
            return obs, infos

        def step(self, action_dict):
            agents = [a for a in action_dict]
            if agents:
                rows = np.array([self._rows[a] for a in agents])
                acts = np.stack([np.asarray(action_dict[a], np.float32).reshape(-1) for a in agents])
                if self.memory is not None:  # one memory row per vehicle, in a fixed order
                    full = np.zeros((len(self._rows), acts.shape[1]), np.float32)
                    full[rows] = acts
                    safe = self.memory(self._last, full, self._start)[rows]
                else:
                    safe = shield_actions(self._last[rows], acts, self.layout, self.params)
                action_dict = {a: safe[i] for i, a in enumerate(agents)}
                self._start[:] = False
            obs, rewards, terms, truncs, infos = super().step(action_dict)
            for a, o in obs.items():
                self._last[self._rows[a]] = o
            return obs, rewards, terms, truncs, infos

    return ShieldedMultiAgentEnv(env)


def register_envs() -> list[str]:
    """Register every RadarAvoid id with RLlib (:func:`rllib_env_name`); returns the names."""
    from ray.tune.registry import register_env

    import radar_avoid_gym

    names = []
    for env_id in radar_avoid_gym.ENV_IDS:
        register_env(rllib_env_name(env_id), functools.partial(make_env, env_id))
        names.append(rllib_env_name(env_id))
    register_env(MULTI_ENV_NAME, make_multi_env)
    return names + [MULTI_ENV_NAME]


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
        keys |= {
            n
            for n, p in inspect.signature(fn).parameters.items()
            if n != "self" and p.kind is inspect.Parameter.KEYWORD_ONLY
        }
    return keys


def build_config(
    env_id: str,
    *,
    env_kwargs: Optional[dict] = None,
    n_envs: int = 16,
    seed: int = 0,
    hyperparams: Optional[dict] = None,
    num_env_runners: int = 0,
    vector: bool = True,
    wrappers: Optional[dict] = None,
    vehicles: int = 1,
    independent: bool = False,
    multi_kwargs: Optional[dict] = None,
    normalize: bool = False,
) -> Any:
    """The ``PPOConfig`` of a run (new API stack, torch, one local learner).

    :param n_envs: envs per env runner (one native vector env of this size with ``vector``).
    :param num_env_runners: remote env runners (0: sample in the driver's local env runner).
    :param hyperparams: ``PPOConfig.training()`` keywords plus ``fcnet_hiddens``/``fcnet_activation``.
    :param wrappers: the training wrappers (:func:`make_env`): ``shield``, ``memory_shield``, ``frame_stack``,
        ``field_mix`` (with a run ``token``).
    :param vehicles: 2 or more: the multi-vehicle env (:class:`~radar_avoid_gym.multi.rllib.RadarAvoidMultiAgentEnv`,
        ``multi_kwargs``: its ``layout``, ``spacing``, ``max_episode_steps``), one policy shared by every
        vehicle (``independent``: one per vehicle); ``n_envs`` fields per env runner.
    :param normalize: observation normalisation by RLlib's own ``MeanStdFilter`` env-to-module connector
        (one vehicle; its statistics are saved beside the module as :data:`OBS_FILTER`).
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
        raise ValueError(
            f"unknown RLlib PPO hyperparameter(s) {', '.join(unknown)}; allowed: "
            f"{', '.join(sorted(allowed | set(MODEL_KEYS) | set(META_KEYS)))}"
        )
    env_config = dict(env_kwargs or {})
    wrappers = {k: v for k, v in (wrappers or {}).items() if v}
    if wrappers.get("field_mix"):
        vector = False  # FieldMixWrapper: single envs, as SB3's DummyVecEnv path
    if wrappers:
        env_config[WRAPPERS_KEY] = wrappers
    cfg = PPOConfig().framework("torch")
    if int(vehicles) > 1:
        from radar_avoid_gym.multi.rllib import multi_policies

        register_envs()
        dim = 2 if "2D" in env_id else 3
        env_config.update(dict(multi_kwargs or {}), dim=dim, num_vehicles=int(vehicles))
        policies, mapping = multi_policies(int(vehicles), independent=bool(independent))
        cfg = (
            cfg.environment(MULTI_ENV_NAME, env_config=env_config)
            .env_runners(num_env_runners=int(num_env_runners), num_envs_per_env_runner=int(n_envs))
            .multi_agent(policies=policies, policy_mapping_fn=mapping)
        )
    else:
        register_envs()
        cfg = cfg.environment(rllib_env_name(env_id), env_config=env_config).env_runners(
            num_env_runners=int(num_env_runners),
            num_envs_per_env_runner=int(n_envs),
            gym_env_vectorize_mode="vector_entry_point" if vector else "sync",
        )
    if normalize:
        if int(vehicles) > 1:
            raise ValueError("normalize with vehicles >= 2 is not supported on the rllib backend")
        cfg = cfg.env_runners(env_to_module_connector=_mean_std_filter)
    cfg = (
        cfg.learners(num_learners=0)
        .training(**hp)
        .rl_module(model_config={k: (list(v) if k == "fcnet_hiddens" else v) for k, v in model.items()})
        .debugging(seed=int(seed), log_level="ERROR")
    )
    return cfg


# ----------------------------------------------------------------------------------- policy
class RLlibPolicy:
    """An RLlib RLModule as a policy on raw env observations, SB3's ``predict`` signature.

    ``predict(observation, state=None, episode_start=None, deterministic=True) -> (actions, None)``
    takes one observation or an (N, obs) batch; deterministic actions are the mean of the
    Gaussian, stochastic ones a sample (torch's generator). Actions are mapped to the env's
    action box as RLlib's env runners do (``normalize_actions``: from [-1, 1], then clipped).

    :param module: a torch RLModule (``forward_inference``), or the :class:`~.rllib_actor.ActorNet` of a
        saved one (:func:`load_checkpoint`: no Ray needed).
    :param meta: the run's metadata (``env_id``, ``name``, ...).
    """

    recurrent = False

    def __init__(self, module: Any, meta: Optional[dict] = None, obs_stats: Optional[dict] = None) -> None:
        self.module = module
        self.obs_stats = obs_stats  #: the MeanStdFilter statistics of a normalising run (:func:`normalize_obs`)
        self.meta = dict(meta or {})
        self.name = self.meta.get("name", "rllib")
        space = module.action_space
        self.low = np.asarray(space.low, dtype=np.float32)
        self.high = np.asarray(space.high, dtype=np.float32)
        self.normalize_actions = bool(self.meta.get("normalize_actions", True))
        self.frame_stack = int(self.meta.get("frame_stack") or 0)
        self.shield = bool(self.meta.get("shield"))
        self.memory_shield = bool(self.meta.get("memory_shield"))
        self._stacker = None
        self._memory = None
        if self.frame_stack > 1:
            from .vecwrap import FrameStacker

            self._stacker = FrameStacker(self.frame_stack)
        if self.shield or self.memory_shield:  # the shield the run trained with is part of the policy
            from .shield import MemoryShield, ShieldParams, layout_for

            dim = int(self.meta.get("dim") or space.shape[0])
            bins = int(self.meta.get("bins") or 1)
            self.params = (
                ShieldParams(**self.meta["shield_params"]) if self.meta.get("shield_params") else ShieldParams()
            )
            self.layout = layout_for(dim, bins, self.params)
            if self.memory_shield:
                self._memory = MemoryShield(dim, bins, self.params)

    def reset(self, seed: Optional[int] = None) -> None:
        """Forget the frame stack and the memory shield's memory (an MLP has no other state)."""
        if self._stacker is not None:
            self._stacker.reset()
        if self._memory is not None:
            self._memory.reset()

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        import torch

        raw = np.asarray(observation, dtype=np.float32)
        single = raw.ndim == 1
        obs = np.atleast_2d(raw)
        starts = None if episode_start is None else np.asarray(episode_start, dtype=bool).reshape(len(obs))
        if self._stacker is not None:
            obs = self._stacker(obs, starts)
        if self.obs_stats is not None:
            obs = normalize_obs(obs, self.obs_stats)
        x = torch.from_numpy(np.ascontiguousarray(obs))
        if isinstance(self.module, ActorNet):  # a saved module, rebuilt without Ray
            act = self.module.act(x, deterministic).reshape(len(x), -1)
        else:  # RLlib's own module (a live algorithm's, or one loaded by RLlib)
            from ray.rllib.core.columns import Columns

            with torch.no_grad():
                out = self.module.forward_inference({Columns.OBS: x})
                dist = self.module.get_inference_action_dist_cls().from_logits(out[Columns.ACTION_DIST_INPUTS])
                if deterministic:
                    dist = dist.to_deterministic()
                act = dist.sample().numpy().astype(np.float32).reshape(len(x), -1)
        if self.normalize_actions:
            act = self.low + (act + 1.0) * (self.high - self.low) / 2.0
        act = np.clip(act, self.low, self.high).astype(np.float32)
        if self._memory is not None:
            act = self._memory(np.atleast_2d(raw), act, starts)
        elif self.shield:
            from .shield import shield_actions

            act = shield_actions(np.atleast_2d(raw), act, self.layout, self.params)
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
MODULE_CONFIG_KEYS = (
    "fcnet_hiddens",
    "fcnet_activation",
    "fcnet_use_layernorm",
    "head_fcnet_hiddens",
    "head_fcnet_activation",
    "head_fcnet_use_layernorm",
    "free_log_std",
    "log_std_clip_param",
    "vf_share_layers",
)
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
    rec = {
        "format": MODULE_FORMAT,
        "module_class": name,
        "observation_space": box_record(module.observation_space, "observation_space"),
        "action_space": box_record(module.action_space, "action_space"),
        "inference_only": bool(module.inference_only),
        "model_config": mc,
    }
    validate_module_record(rec, "module record")
    return rec


def validate_module_record(rec: Any, what: str) -> dict:
    """The constructor arguments of a module record (:func:`module_record`), every field checked.

    :raises RecordError: a field missing, of the wrong type or out of range (named), unknown keys.
    """
    from radar_avoid_gym.jsonio import (
        RecordError,
        expect_bool,
        expect_dict,
        expect_float,
        expect_int,
        expect_keys,
        expect_list,
        expect_str,
    )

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
        raise RecordError(
            f"{what}: 'model_config' describes about {3 * params:,} parameters; at most {MAX_PARAMS:,} are allowed"
        )
    return {
        "module_class": cls,
        "observation_space": obs,
        "action_space": act,
        "inference_only": expect_bool(rec["inference_only"], what, "inference_only"),
        "model_config": mc,
    }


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


#: the observation statistics of RLlib's ``MeanStdFilter`` beside a saved module (data: mean, std, clip)
OBS_FILTER = "radar_avoid_obs_filter.json"


def _mean_std_filter(env: Any = None, spaces: Any = None, device: Any = None) -> Any:
    """The env-to-module connector of a normalising run: RLlib's ``MeanStdFilter`` (running mean and std,
    clipped at 10 standard deviations)."""
    from ray.rllib.connectors.env_to_module import MeanStdFilter

    return MeanStdFilter(multi_agent=False)


def obs_filter_stats(algo: Any) -> Optional[dict]:
    """``{"mean", "std", "clip"}`` of the algorithm's local ``MeanStdFilter`` connector (None without one)."""
    from ray.rllib.connectors.env_to_module import MeanStdFilter

    pipe = getattr(algo.env_runner, "_env_to_module", None)
    for c in getattr(pipe, "connectors", None) or []:
        if isinstance(c, MeanStdFilter) and c._filters:
            f = next(iter(c._filters.values()))
            rs = f.running_stats
            return {
                "mean": np.asarray(rs.mean, float).ravel().tolist(),
                "std": np.asarray(rs.std, float).ravel().tolist(),
                "clip": float(f.clip) if f.clip else None,
                "demean": bool(f.demean),
                "destd": bool(f.destd),
            }
    return None


def read_obs_filter(folder: Path, size: int) -> Optional[dict]:
    """The observation statistics beside a module (:data:`OBS_FILTER`), checked as data; None when absent.

    :raises RecordError: not a record of ``size`` finite means and positive-or-zero stds, a bad clip.
    """
    from radar_avoid_gym.jsonio import expect_bool, expect_dict, expect_keys, expect_list, read_json

    p = Path(folder) / OBS_FILTER
    if not p.exists():
        return None
    rec = expect_dict(read_json(p, str(p), expect=dict), str(p))
    expect_keys(rec, str(p), (), required=("mean", "std", "clip", "demean", "destd"))
    out = {}
    for k in ("mean", "std"):
        v = np.asarray(expect_list(rec[k], str(p), k, size), dtype=float)
        if v.shape != (size,) or not np.all(np.isfinite(v)) or (k == "std" and np.any(v < 0)):
            raise RecordError(f"{p}: {k!r} must be {size} finite numbers{' >= 0' if k == 'std' else ''}")
        out[k] = v.astype(np.float32)
    clip = rec["clip"]
    if clip is not None and (isinstance(clip, bool) or not isinstance(clip, (int, float)) or not 0 < clip < 1e6):
        raise RecordError(f"{p}: 'clip' must be null or a number in (0, 1e6), got {clip!r:.80}")
    out["clip"] = None if clip is None else float(clip)
    out["demean"], out["destd"] = (
        expect_bool(rec["demean"], str(p), "demean"),
        expect_bool(rec["destd"], str(p), "destd"),
    )
    return out


def normalize_obs(obs: np.ndarray, stats: dict) -> np.ndarray:
    """``obs`` through the statistics of :func:`read_obs_filter`, as RLlib's ``MeanStdFilter`` computes it."""
    x = np.asarray(obs, dtype=np.float32)
    if stats["demean"]:
        x = x - stats["mean"]
    if stats["destd"]:
        x = x / (stats["std"] + 1e-8)
    if stats["clip"]:
        x = np.clip(x, -stats["clip"], stats["clip"])
    return x.astype(np.float32)


def _read_saved_module(folder: str | Path, what: Optional[str]) -> tuple[dict, Any, str, str]:
    """(constructor arguments, state dict, the record's name, the weights' name) of the module saved in
    ``folder`` (:data:`MODULE_RECORD` validated, :data:`MODULE_STATE` read with ``weights_only``).

    :raises RecordError: the record is invalid, or the weights are missing, too large or unreadable.
    """
    from radar_avoid_gym.jsonio import read_json

    d = Path(folder)
    what = what or str(d / MODULE_RECORD)
    kw = validate_module_record(read_json(d / MODULE_RECORD, what, expect=dict), what)
    sp = d / MODULE_STATE
    if not sp.is_file():
        raise RecordError(f"{d}: {MODULE_STATE} is missing (the module record names no weights)")
    if sp.stat().st_size > MAX_ENTRY_BYTES:
        raise RecordError(f"{sp} is {sp.stat().st_size:,} bytes; at most {MAX_ENTRY_BYTES:,} are read")
    return kw, torch_load_weights(sp.read_bytes(), str(sp)), what, str(sp)


def load_module_safely(folder: str | Path, what: Optional[str] = None) -> Any:
    """The policy module of a checkpoint folder, rebuilt by RLlib from :data:`MODULE_RECORD`, weights read with
    ``weights_only`` (Ray needed; :func:`load_actor_safely` rebuilds the actor without it).

    :raises RecordError: the record is invalid, or the state is missing, unreadable or of another architecture.
    """
    kw, sd, what, sp = _read_saved_module(folder, what)
    from ray.rllib.algorithms.ppo.ppo_catalog import PPOCatalog
    from ray.rllib.algorithms.ppo.torch.default_ppo_torch_rl_module import DefaultPPOTorchRLModule

    kw.pop("module_class")
    try:
        module = DefaultPPOTorchRLModule(catalog_class=PPOCatalog, **kw)
    except Exception as e:  # noqa: BLE001 - RLlib's catalog raises many kinds for a bad config
        raise RecordError(f"{what}: the module cannot be built from its record ({type(e).__name__}: {e})") from None
    load_state_dict_checked(module, sd, sp)
    module.eval()
    return module


def load_actor_safely(folder: str | Path, what: Optional[str] = None) -> ActorNet:
    """The actor of the policy module saved in ``folder`` (:data:`MODULE_RECORD`, :data:`MODULE_STATE`), as
    plain torch (:class:`~.rllib_actor.ActorNet`): no Ray needed, nothing unpickled (``weights_only``).

    :raises RecordError: the record is invalid, or the state is missing, unreadable or of another architecture.
    """
    import torch

    rec, sd, _, sp = _read_saved_module(folder, what)
    if not isinstance(sd, dict) or not all(isinstance(k, str) and isinstance(v, torch.Tensor) for k, v in sd.items()):
        raise RecordError(f"{sp}: not a state dict of named tensors")
    return ActorNet(rec, sd, sp)


def load_checkpoint(checkpoint: str | Path, meta: Optional[dict] = None, trust_pickle: bool = False) -> RLlibPolicy:
    """An :class:`RLlibPolicy` from an Algorithm checkpoint folder, without unpickling.

    The policy's actor is rebuilt in plain torch from the checkpoint's :data:`MODULE_RECORD` and
    :data:`MODULE_STATE` (:func:`load_actor_safely`; Ray need not be installed). A checkpoint without
    them (an older run) loads only with Ray and ``trust_pickle``: RLlib's ``RLModule.from_checkpoint``,
    which unpickles, with a warning.

    :raises RecordError: no record and not ``trust_pickle`` (naming the trust flag), or an invalid record.
    """
    import warnings

    from .raysupport import require_ray

    ck = Path(checkpoint)
    if (ck / MODULE_RECORD).exists():
        module = load_actor_safely(ck)
        stats = read_obs_filter(ck, int(np.prod(module.observation_space.shape)))
        if stats is None and (meta or {}).get("normalize"):
            raise FileNotFoundError(f"{ck} was trained with observation normalisation but {OBS_FILTER} is missing")
        return RLlibPolicy(module, meta, stats)
    require_ray("loading an RLlib checkpoint without its module record", rllib=True)
    p = module_path(ck)
    if not p.is_dir():
        raise FileNotFoundError(f"{checkpoint} is not an RLlib Algorithm checkpoint (no {p})")
    if not trust_pickle:
        raise RecordError(
            f"{ck} has no {MODULE_RECORD} (an older run): loading its module would unpickle "
            "class_and_ctor_args.pkl, which can run code: pass --trust-pickle (trust_pickle=True) only "
            "for a checkpoint you trust"
        )
    warnings.warn(
        f"{p}: loading with RLlib's RLModule.from_checkpoint, which unpickles and can run code, because the "
        "caller trusts it (trust_pickle / --trust-pickle)",
        UserWarning,
        stacklevel=2,
    )
    from ray.rllib.core.rl_module.rl_module import RLModule

    module = RLModule.from_checkpoint(str(p))
    module.eval()
    return RLlibPolicy(module, meta)


def load_rllib_run(
    run_dir: str | Path, best: bool = False, trust_pickle: bool = False, meta: Optional[dict] = None
) -> RLlibPolicy:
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
    if (meta.get("shield") or meta.get("memory_shield")) and meta.get("shield_params") is None:
        from .envs import env_info, gym_kwargs

        info = env_info(meta["env_id"], gym_kwargs(meta.get("env_kwargs")))  # the env's constants for the shield
        meta = dict(meta, bins=info["bins"], shield_params=info["params"].as_dict())
    return load_checkpoint(ck, meta, trust_pickle=trust_pickle)


# ----------------------------------------------------------------------------------- train
def check_rllib_identity(outp: Path, identity: dict, resume: bool) -> None:
    """(Earlier versions' identity check; :func:`.backend.execute` now applies the one rule of
    :func:`.checkpoints.check_identity` to every backend.) Write ``identity`` at a new start; with
    ``resume``, refuse a folder whose ``run.json`` holds another run.

    :raises RunMismatchError: ``resume`` into another run's folder (naming what differs), or an unusable ``run.json``.
    """
    if not resume:
        write_identity(outp, identity)
        return
    try:
        old = read_identity(outp)
    except (RecordError, OSError) as e:
        raise RunMismatchError(
            f"{outp} holds a run whose run.json cannot be used ({e}); use another --out, or --force to replace it"
        ) from None
    if old is None:
        return
    new = json.loads(json.dumps(identity, sort_keys=True, default=str))
    if old != new:
        diff = [k for k in sorted(set(old) | set(new)) if old.get(k) != new.get(k)]
        detail = ", ".join(f"{k}: {old.get(k)!r:.200} there, {new.get(k)!r:.200} now" for k in diff[:4])
        raise RunMismatchError(f"{outp} holds a different run ({detail}); use another --out, or --force to replace it")


#: the checkpoint record inside ``checkpoints/step_<N>/`` (the shared part of :func:`.backend.checkpoint_record`),
#: written last: a folder without it is incomplete
RECORD_NAME = "radar_avoid_record.json"
RECORD_FORMAT = "radar-avoid-gym/rllib-checkpoint/1"


def checkpoint_steps(out: Path) -> list[int]:
    """Step counts of the complete ``checkpoints/step_<N>`` folders (with :data:`MODULE_RECORD`), newest first."""
    steps = []
    for p in (Path(out) / "checkpoints").glob("step_*"):
        m = re.fullmatch(r"step_(\d+)", p.name)
        if m and p.is_dir() and (p / MODULE_RECORD).exists():
            steps.append(int(m.group(1)))
    return sorted(steps, reverse=True)


def last_checkpoint(out: Path) -> Optional[tuple[Path, int]]:
    """(folder, env steps) of the newest complete ``checkpoints/step_<N>``, or None."""
    steps = checkpoint_steps(Path(out))
    return (Path(out) / "checkpoints" / f"step_{steps[0]}", steps[0]) if steps else None


_SAVE_S = [0.0]  # seconds spent saving checkpoints in this process (for train_meta.json)


def _save(algo: Any, path: Path, module_id: Optional[str] = None, module_ids: Sequence[str] = ()) -> Path:
    """An Algorithm checkpoint in ``path`` with the safe copy of its policy module (``module_id``; None: the
    default one) and, for one policy per vehicle, of each of ``module_ids`` in ``radar_avoid_modules/<id>/``."""
    t0 = time.perf_counter()
    if path.exists():
        shutil.rmtree(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    algo.save_to_path(str(path.resolve()))
    for mid in module_ids:
        save_module_safely(algo.get_module(mid), path / MODULES_DIR / mid)
    stats = obs_filter_stats(algo)
    if stats is not None:
        from radar_avoid_gym.atomic import atomic_write_json

        atomic_write_json(path / OBS_FILTER, stats, indent=1)
    save_module_safely(
        algo.get_module(module_id) if module_id else algo.get_module(), path
    )  # what load_checkpoint reads
    _SAVE_S[0] += time.perf_counter() - t0
    return path


#: the folder of a checkpoint with the safe copy of every vehicle's module (``--independent``)
MODULES_DIR = "radar_avoid_modules"


def _sampled(result: dict) -> int:
    """The env steps one ``Algorithm.train()`` result sampled."""
    from ray.rllib.utils.metrics import ENV_RUNNER_RESULTS, NUM_ENV_STEPS_SAMPLED

    n = result.get(ENV_RUNNER_RESULTS, {}).get(NUM_ENV_STEPS_SAMPLED, 0) or 0
    n = float(n)
    return int(n) if math.isfinite(n) else 0  # NaN when every env runner is gone: nothing sampled


def evaluate_policy(policy: Any, env_id: str, env_kwargs: dict, seed: int, episodes: int) -> dict:
    """The harness on ``episodes`` seeds ``EVAL_SEED_OFFSET + seed + i``: success, collision, returns, lengths."""
    from radar_avoid_gym.evaluation import evaluate, rows_to_dicts

    from .envs import gym_kwargs

    seeds = [EVAL_SEED_OFFSET + seed + i for i in range(episodes)]
    rows = rows_to_dicts(evaluate(policy, env_id, gym_kwargs(env_kwargs), seeds=seeds, num_envs=min(episodes, 16)))
    return {
        "success_rate": float(np.mean([bool(r["success"]) for r in rows])),
        "collision_rate": float(np.mean([bool(r["collision"]) for r in rows])),
        "returns": [float(r["sum_reward"]) for r in rows],
        "lengths": [int(r["steps"]) for r in rows],
        "successes": [bool(r["success"]) for r in rows],
    }


def evaluate_multi(policies: dict, env_kwargs: dict, multi: dict, dim: int, seed: int, episodes: int) -> dict:
    """``episodes`` multi-vehicle episodes on seeds ``EVAL_SEED_OFFSET + seed + i``, every vehicle flown by its
    policy (``policies``: agent -> predict-style policy); one entry per vehicle and episode."""
    from radar_avoid_gym.multi.parallel import RadarAvoidParallelEnv

    env = RadarAvoidParallelEnv(dim=dim, **{**env_kwargs, **multi})
    returns, lengths, successes, collisions = [], [], [], []
    for i in range(episodes):
        obs, _ = env.reset(seed=EVAL_SEED_OFFSET + seed + i)
        for p in policies.values():
            p.reset()
        ret = dict.fromkeys(env.possible_agents, 0.0)
        steps = dict.fromkeys(env.possible_agents, 0)
        first = dict.fromkeys(env.possible_agents, True)
        end: dict = {}
        while env.agents:
            acts = {}
            for a in env.agents:
                act, _ = policies[a].predict(obs[a][None], episode_start=np.array([first[a]]), deterministic=True)
                acts[a] = np.asarray(act).reshape(-1)
                first[a] = False
            obs, rew, te, tr, infos = env.step(acts)
            for a, r in rew.items():
                ret[a] += float(r)
                steps[a] += 1
                if te.get(a) or tr.get(a):
                    end[a] = infos.get(a, {})
        for a in env.possible_agents:
            info = end.get(a, {})
            returns.append(ret[a])
            lengths.append(steps[a])
            successes.append(bool(info.get("is_success", False)))
            collisions.append(bool(info.get("collision", False)))
    env.close()
    return {
        "success_rate": float(np.mean(successes)),
        "collision_rate": float(np.mean(collisions)),
        "returns": returns,
        "lengths": lengths,
        "successes": successes,
    }


def _write_evals(outp: Path, evals: list[dict]) -> None:
    """``eval/history.json`` (every evaluation's record: rates, returns, lengths)."""
    from radar_avoid_gym.atomic import atomic_write_json

    d = outp / "eval"
    d.mkdir(parents=True, exist_ok=True)
    atomic_write_json(d / "history.json", evals)


def _set_runner_options(runner: Any, options: dict) -> int:
    """Generator options on the envs of one RLlib env runner (run there); the number of envs changed
    (0 for a runner without envs, as the driver's beside remote runners)."""
    from .envs import set_env_field_options

    env = getattr(runner, "env", None)
    return set_env_field_options(env, **options) if env is not None else 0


class RLlibBackend(Backend):
    """RLlib's PPO (new API stack) as a :class:`~.backend.Backend`.

    :param num_env_runners: remote env runners (Ray actors, one CPU each); 0 samples in this process.
    :param vector: the native vector env per env runner (else RLlib's sync vector over single envs;
        a field mix always trains on single envs).
    :param ray_address: where to run (:func:`.raysupport.init_ray`); an initialised Ray is reused.
    :param on_eval: called with each evaluation's record (``timesteps``, ``success_rate``, ...).
    :param trust_pickle: with ``resume``, restore a folder that is not marked as this user's
        (:mod:`radar_avoid_gym.provenance`): RLlib's ``restore_from_path`` unpickles its state.
    """

    name = "rllib"

    def __init__(
        self,
        *,
        num_env_runners: int = 0,
        vector: bool = True,
        ray_address: Optional[str] = "local",
        on_eval: Optional[Callable[[dict], None]] = None,
        verbose: int = 1,
        trust_pickle: bool = False,
    ) -> None:
        if (
            isinstance(num_env_runners, bool)
            or not isinstance(num_env_runners, int)
            or not 0 <= num_env_runners <= 1024
        ):
            raise ValueError(f"num_env_runners must be an integer in [0, 1024], got {num_env_runners!r:.80}")
        self.num_env_runners, self.vector, self.ray_address = num_env_runners, bool(vector), ray_address
        self.on_eval, self.verbose, self.trust_pickle = on_eval, verbose, bool(trust_pickle)
        self.algorithm = None
        self.started = False
        self._steps = 0
        self.evals: list[dict] = []
        self._best = -np.inf
        self.timing = {"ray_init_s": 0.0, "build_s": 0.0, "train_iterations_s": 0.0, "eval_s": 0.0}
        self.sampled = 0

    # ------------------------------------------------------------------ resolve
    def plan(self, spec: RunSpec) -> dict:
        from radar_avoid_gym.training.spec import default_checkpoint_freq, split_multi_kwargs

        from .envs import env_info

        hp = load_hyperparams(spec.env_id, spec.hyperparams_file)
        hp.update(spec.hyperparams or {})
        check_rllib_hyperparams(dict(hp))
        extras = load_extras(spec.env_id)
        env_kwargs = spec.gym_env_kwargs()
        if env_kwargs is None:
            env_kwargs = dict(extras.get("env_kwargs") or {})
        if spec.vehicles > 1 and "field_mix" in env_kwargs:
            raise ValueError("vehicles >= 2 (the multi-vehicle env) trains without a field mix")
        multi: Optional[dict] = None
        if spec.vehicles > 1:
            if spec.frame_stack > 1:
                raise ValueError(
                    "frame_stack with vehicles >= 2 is not supported on the rllib backend (the sb3 "
                    "backend stacks per vehicle); drop --frame-stack, or train with --backend sb3"
                )
            env_kwargs, multi = split_multi_kwargs(env_kwargs)
        from .envs import gym_kwargs

        info = env_info(spec.env_id, gym_kwargs(env_kwargs))  # the env checks its kwargs
        if env_kwargs.get("field_mix") is not None:
            from .envs import new_field_mix

            new_field_mix(env_kwargs)
        from .curriculum import resolve_curriculum

        cur_cfg, cur = (
            (None, None) if multi is not None else resolve_curriculum(spec.env_id, extras, env_kwargs, spec.curriculum)
        )
        n_envs = int(spec.n_envs or hp.get("n_envs", 1))
        total = int(spec.timesteps if spec.timesteps is not None else float(hp.get("n_timesteps", 1e5)))
        eval_freq = int(spec.eval_freq or default_eval_freq(total, extras.get("eval_freq")))
        eval_episodes = int(spec.eval_episodes or extras.get("eval_episodes", 10))
        checkpoint_freq = int(spec.checkpoint_freq or default_checkpoint_freq(total, extras.get("checkpoint_freq")))
        warnings = []
        if spec.eval_freq is not None and spec.eval_freq > total:
            warnings.append(
                f"--eval-freq {spec.eval_freq:,} exceeds --timesteps {total:,}: this run evaluates only at its end"
            )
        vector = self.vector and env_kwargs.get("field_mix") is None
        identity = {
            "backend": "rllib",
            "algo": spec.algo,
            "env_id": spec.env_id,
            "env_kwargs": env_kwargs,
            "seed": spec.seed,
            "n_envs": n_envs,
            "vector": bool(vector),
            "hyperparams": hp,
        }
        if spec.normalize and spec.vehicles > 1:
            raise ValueError(
                "normalize with vehicles >= 2 is not supported on the rllib backend (one filter per "
                "vehicle); drop it, or train with --backend sb3"
            )
        for k, v in (
            ("shield", spec.shield),
            ("memory_shield", spec.memory_shield),
            ("frame_stack", spec.frame_stack if spec.frame_stack > 1 else 0),
            ("normalize", spec.normalize),
        ):
            if v:  # only then, so that earlier runs keep their identity
                identity[k] = v
        if cur is not None:
            identity["curriculum"] = cur_cfg
        if multi is not None:
            identity["multi"] = dict(multi, num_vehicles=spec.vehicles, independent=spec.independent)
        return {
            "spec": spec,
            "hyperparams": hp,
            "raw_hyperparams": hp,
            "env_kwargs": env_kwargs,
            "n_envs": n_envs,
            "timesteps": total,
            "eval_freq": eval_freq,
            "eval_episodes": eval_episodes,
            "checkpoint_freq": checkpoint_freq,
            "identity": identity,
            "warnings": warnings,
            "env_info": info,
            "vector": vector,
            "multi": identity.get("multi"),
            "meta_backend": "rllib",
            "shield": spec.shield,
            "frame_stack": spec.frame_stack if spec.frame_stack > 1 else 0,
            "normalize": bool(spec.normalize),
            "eval_envs": eval_episodes,
            "curriculum": cur,
        }

    def checkpoint_steps(self, outp: Path) -> list[int]:
        return checkpoint_steps(outp)

    def preflight(self) -> None:
        from .raysupport import require_ray

        self.ray = require_ray("--backend rllib", rllib=True)  # (RayMissing before anything is written)

    def guard(self, outp: Path, resume: bool) -> None:
        from radar_avoid_gym.provenance import require_own

        if resume and any(p.is_dir() for p in (outp / "checkpoints").glob("step_*")):
            require_own(outp, "--resume", self.trust_pickle)  # (before any record is read) restore_from_path unpickles

    def open(self, outp: Path, resume: bool) -> None:
        from radar_avoid_gym.provenance import mark_own

        if not resume:
            mark_own(outp)  # a resume unpickles RLlib's state only in a folder this user's radar-avoid made

    # ------------------------------------------------------------------ build, resume
    def build(self, plan: dict, outp: Path) -> None:
        from .raysupport import init_ray, require_ray

        self.ray = require_ray("--backend rllib", rllib=True)
        try:
            import torch

            torch.set_num_threads(max(1, min(2, torch.get_num_threads())))
        except Exception:  # noqa: BLE001
            pass
        spec: RunSpec = plan["spec"]
        self.plan_, self.spec, self.outp = plan, spec, outp
        self.token = f"{Path(outp).resolve()}#{spec.seed}"
        _FIELD_MIXES.pop(self.token, None)  # a fresh mix for this run (a resume restores its state below)
        mix_name = plan["env_kwargs"].get("field_mix")
        self.mix = field_mix_for(self.token, str(mix_name)) if mix_name is not None else None
        wrappers = {
            "shield": spec.shield,
            "memory_shield": spec.memory_shield,
            "frame_stack": plan["frame_stack"],
            "field_mix": mix_name,
            "token": self.token,
        }
        if not any(wrappers[k] for k in ("shield", "memory_shield", "frame_stack", "field_mix")):
            wrappers = {}
        env_kwargs = {k: v for k, v in plan["env_kwargs"].items() if k != "field_mix"}
        multi = {k: v for k, v in (plan["multi"] or {}).items() if k not in ("num_vehicles", "independent")}
        self.cfg = build_config(
            spec.env_id,
            env_kwargs=env_kwargs,
            n_envs=plan["n_envs"],
            seed=spec.seed,
            hyperparams=plan["hyperparams"],
            num_env_runners=self.num_env_runners,
            vector=plan["vector"],
            wrappers=wrappers,
            vehicles=spec.vehicles,
            independent=spec.independent,
            multi_kwargs=multi,
            normalize=bool(spec.normalize),
        )
        t0 = time.perf_counter()
        self.started = init_ray(self.ray_address, what="--backend rllib")
        self.timing["ray_init_s"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        self.algorithm = self.cfg.build_algo()
        self.timing["build_s"] = time.perf_counter() - t0
        _SAVE_S[0] = 0.0
        self.curriculum_history: list[dict] = []
        self._apply_stage()

    def _apply_stage(self) -> None:
        """The curriculum's stage options on every env runner's envs (their next episodes)."""
        cur = self.plan_["curriculum"]
        if cur is None:
            return
        options = dict(cur.options)
        self.algorithm.env_runner_group.foreach_env_runner(functools.partial(_set_runner_options, options=options))

    def resume(self, outp: Path, log: Callable[[str], Any]) -> tuple[int, dict]:
        from radar_avoid_gym.jsonio import read_json

        from .checkpoints import ResumeError, RunShape, validate_shared_record

        mix_name = self.plan_["env_kwargs"].get("field_mix")
        cur = self.plan_["curriculum"]
        shape = RunShape(
            cur.stages if cur is not None else None,
            (str(mix_name), len(self.mix.stages)) if self.mix is not None else None,
        )
        skipped = []
        for n in checkpoint_steps(outp):
            folder = outp / "checkpoints" / f"step_{n}"
            record: dict = {}
            try:
                if (folder / RECORD_NAME).exists():
                    record = read_json(folder / RECORD_NAME, RECORD_NAME, expect=dict)
                    validate_shared_record(record, n, shape, f"{folder.name}/{RECORD_NAME}")
                elif (outp / "eval" / "history.json").exists():  # written by an earlier version: its history file
                    hist = [
                        e
                        for e in read_json(outp / "eval" / "history.json", "history.json", expect=list)
                        if e["timesteps"] <= n
                    ]
                    record = {
                        "evaluations": {
                            "timesteps": [e["timesteps"] for e in hist],
                            "results": [e["returns"] for e in hist],
                            "ep_lengths": [e["lengths"] for e in hist],
                            "successes": [e["successes"] for e in hist],
                        },
                        "best_mean_reward": None,
                        "curriculum": None,
                        "field_mix": None,
                    }
                self.algorithm.restore_from_path(str(folder.resolve()))
            except Exception as e:  # noqa: BLE001 - a broken checkpoint of any kind: try the previous one
                skipped.append(f"{n} steps: {type(e).__name__}: {e}")
                log(f"skipping checkpoint at {skipped[-1]}")
                continue
            if self.mix is not None and record.get("field_mix"):
                self.mix.restore(record["field_mix"])
            if cur is not None and record.get("curriculum"):
                cur.restore(record["curriculum"])
                self.curriculum_history = list(record["curriculum"].get("history") or [])
                self._apply_stage()
            self._steps = n
            return n, record
        raise ResumeError(f"no checkpoint in {outp / 'checkpoints'} loads completely: " + "; ".join(skipped))

    def start(self, done: int, record: dict) -> None:
        from .backend import best_reward, history_upto

        h = history_upto(record.get("evaluations") or {}, upto=done)
        self.history_ = h
        self._best = best_reward(record)
        if done and h["timesteps"]:
            write_evaluations(self.outp, h)

    # ------------------------------------------------------------------ learn
    @property
    def steps(self) -> int:
        return int(self._steps)

    def history(self) -> dict:
        return getattr(self, "history_", None) or {"timesteps": [], "results": [], "ep_lengths": [], "successes": []}

    def best(self) -> float:
        return float(self._best)

    def state(self) -> dict:
        from .envs import field_mix_state

        from .curriculum import curriculum_state

        return {
            "curriculum": curriculum_state(self.plan_["curriculum"], self.curriculum_history),
            "field_mix": field_mix_state(self.mix, self.plan_["env_kwargs"].get("field_mix")),
        }

    def curriculum_meta(self) -> Optional[dict]:
        from .curriculum import curriculum_meta

        return curriculum_meta(self.plan_["curriculum"], self.curriculum_history)

    def _policies(self) -> dict:
        """agent -> the predict-style policy of the module that flies it (several vehicles)."""
        from radar_avoid_gym.multi.rllib import SHARED_POLICY

        meta = self._policy_meta()
        agents = [f"uav_{k}" for k in range(self.spec.vehicles)]
        if self.spec.independent:
            return {a: RLlibPolicy(self.algorithm.get_module(a), meta) for a in agents}
        p = RLlibPolicy(self.algorithm.get_module(SHARED_POLICY), meta)
        return {a: p for a in agents}

    def _policy_meta(self) -> dict:
        info = self.plan_["env_info"]
        return {
            "env_id": self.spec.env_id,
            "frame_stack": self.plan_["frame_stack"],
            "shield": self.spec.shield,
            "memory_shield": self.spec.memory_shield,
            "dim": info["dim"],
            "bins": info["bins"],
            "shield_params": info["params"].as_dict(),
        }

    def _module_id(self) -> Optional[str]:
        if self.spec.vehicles < 2:
            return None
        from radar_avoid_gym.multi.rllib import SHARED_POLICY

        return "uav_0" if self.spec.independent else SHARED_POLICY

    def _module_ids(self) -> list[str]:
        """Every vehicle's module with one policy per vehicle (saved apart in :data:`MODULES_DIR`); else none."""
        return [f"uav_{k}" for k in range(self.spec.vehicles)] if self.spec.independent else []

    def _evaluate(self) -> dict:
        plan, spec = self.plan_, self.spec
        if spec.vehicles > 1:
            multi = {k: v for k, v in plan["multi"].items() if k != "independent"}
            return evaluate_multi(
                self._policies(), plan["env_kwargs"], multi, plan["env_info"]["dim"], spec.seed, plan["eval_episodes"]
            )
        policy = RLlibPolicy(self.algorithm.get_module(), self._policy_meta(), self._obs_stats())
        cur = plan["curriculum"]
        env_kwargs = dict(plan["env_kwargs"], **cur.options) if cur is not None else plan["env_kwargs"]
        return evaluate_policy(policy, spec.env_id, env_kwargs, spec.seed, plan["eval_episodes"])

    def _obs_stats(self) -> Optional[dict]:
        st = obs_filter_stats(self.algorithm) if self.plan_["normalize"] else None
        if st is None:
            return None
        return {
            "mean": np.asarray(st["mean"], np.float32),
            "std": np.asarray(st["std"], np.float32),
            "clip": st["clip"],
            "demean": st["demean"],
            "destd": st["destd"],
        }

    def learn(
        self, done: int, total: int, checkpoint: Callable[[], None], stop: dict, heartbeat: Callable[[], None]
    ) -> None:
        plan, outp = self.plan_, self.outp
        eval_freq, freq = plan["eval_freq"], plan["checkpoint_freq"]
        next_eval = (done // eval_freq + 1) * eval_freq
        next_ckpt = (done // freq + 1) * freq
        evals = [
            e
            for e in (
                json.loads((outp / "eval" / "history.json").read_text())
                if done and (outp / "eval" / "history.json").exists()
                else []
            )
            if e["timesteps"] <= done
        ]
        while self._steps < total and stop["signal"] is None:
            t0 = time.perf_counter()
            result = self.algorithm.train()
            self.timing["train_iterations_s"] += time.perf_counter() - t0
            n = _sampled(result)  # this iteration's env steps (a restored algorithm's counters may restart)
            if n <= 0:
                raise TrainingStopped(
                    "an RLlib training iteration sampled no env steps (its env runners are gone?); "
                    "the newest checkpoint stays for --resume"
                )
            self.sampled += n
            self._steps += n
            if self.verbose:
                print(f"  iteration {result.get('training_iteration')}: {self._steps} / {total} env steps", flush=True)
            if self._steps >= next_eval or self._steps >= total:
                t_ev = time.perf_counter()
                ev = self._evaluate()
                self.timing["eval_s"] += time.perf_counter() - t_ev
                h = self.history_
                h["timesteps"].append(self._steps)
                h["results"].append(ev["returns"])
                h["ep_lengths"].append(ev["lengths"])
                h["successes"].append(ev["successes"])
                write_evaluations(outp, h)
                evals.append({"timesteps": self._steps, **ev})
                _write_evals(outp, evals)
                mean = float(np.mean(ev["returns"]))
                cur = plan["curriculum"]
                if cur is not None:  # as SB3's CurriculumCallback: after each evaluation, on its success rate
                    from .curriculum import curriculum_entry

                    entry = curriculum_entry(cur, self._steps, float(ev["success_rate"]))
                    self.curriculum_history.append(entry)
                    if entry["advanced"]:
                        self._apply_stage()
                        if self.verbose:
                            print(f"  curriculum: stage {cur.stage} {cur.options}", flush=True)
                if self.verbose:
                    print(
                        f"  eval at {self._steps}: success {ev['success_rate']:.2f}, collision "
                        f"{ev['collision_rate']:.2f}",
                        flush=True,
                    )
                if mean > self._best:
                    self._best = mean
                    _save(self.algorithm, outp / BEST_CHECKPOINT, self._module_id(), self._module_ids())
                if self.on_eval is not None:
                    self.on_eval(
                        {
                            "timesteps": self._steps,
                            "success_rate": ev["success_rate"],
                            "collision_rate": ev["collision_rate"],
                            "mean_reward": mean,
                        }
                    )
                next_eval = (self._steps // eval_freq + 1) * eval_freq
            if self._steps >= next_ckpt and self._steps < total:  # (the final checkpoint: execute's)
                checkpoint()
                next_ckpt = (self._steps // freq + 1) * freq
            heartbeat()

    # ------------------------------------------------------------------ write, read
    def save_checkpoint(self, outp: Path, steps: int, record: dict) -> None:
        from radar_avoid_gym.atomic import atomic_write_json

        folder = _save(self.algorithm, outp / "checkpoints" / f"step_{steps}", self._module_id(), self._module_ids())
        files = {
            n: {"name": n, "sha256": _sha256(folder / n), "size": (folder / n).stat().st_size}
            for n in (MODULE_STATE, MODULE_RECORD)
        }
        atomic_write_json(
            folder / RECORD_NAME, {"format": RECORD_FORMAT, "steps": int(steps), "files": files, **record}, indent=1
        )

    def save(self, outp: Path) -> None:
        _save(self.algorithm, outp / FINAL_CHECKPOINT, self._module_id(), self._module_ids())
        if not (outp / BEST_CHECKPOINT).exists():
            _save(self.algorithm, outp / BEST_CHECKPOINT, self._module_id(), self._module_ids())

    def meta(self) -> dict:
        s = self.timing["train_iterations_s"]
        return {
            "num_env_runners": int(self.num_env_runners),
            "env_vectorization": "vector_entry_point" if self.plan_["vector"] else "sync",
            "ray_version": self.ray.__version__,
            "checkpoint": FINAL_CHECKPOINT,
            "normalize_actions": True,
            "independent": self.spec.independent,
            **self.timing,
            "checkpoint_s": _SAVE_S[0],
            "train_steps_per_s": self.sampled / s if s > 0 else None,
        }

    def close(self) -> None:
        try:
            if self.algorithm is not None:
                self.algorithm.stop()
        finally:
            self.algorithm = None
            _FIELD_MIXES.pop(getattr(self, "token", None), None)
            if self.started and self.ray.is_initialized():
                self.ray.shutdown()

    @classmethod
    def load(cls, outp: Path, best: bool = False, trust_pickle: bool = False) -> Any:
        return load_rllib_run(outp, best, trust_pickle=trust_pickle)

    def predict(self, observation: Any, deterministic: bool = True) -> Any:
        if self.spec.vehicles > 1:
            p = next(iter(self._policies().values()))
        else:
            p = RLlibPolicy(self.algorithm.get_module(), self._policy_meta(), self._obs_stats())
        return p.predict(observation, deterministic=deterministic)[0]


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
    shield: bool = False,
    memory_shield: bool = False,
    frame_stack: int = 0,
    curriculum: Optional[bool] = None,
    vehicles: int = 1,
    independent: bool = False,
    handle_signals: bool = True,
    log: Any = print,
) -> dict:
    """Train RLlib's PPO and save; returns the metadata written to ``out/train_meta.json``.

    A thin wrapper: the arguments become a :class:`~.spec.RunSpec` (``backend="rllib"``), trained by
    :class:`RLlibBackend` through :func:`.backend.execute`, the one path of every backend.

    :param algo: ``"ppo"`` (:data:`ALGOS`).
    :param timesteps: total env steps (default: the YAML's ``n_timesteps``); training stops at the
        first iteration that reaches it (an iteration samples ``train_batch_size_per_learner`` steps).
    :param seed: RLlib's seed (``debugging(seed=)``: env runners, module init); evaluation seeds
        ``EVAL_SEED_OFFSET + seed + i`` as in :func:`.train.train`.
    :param num_env_runners: remote env runners (Ray actors, one CPU each); 0 samples in this process.
    :param vector: the native vector env per env runner (else RLlib's sync vector over single envs).
    :param resume: continue from the newest complete ``checkpoints/step_<N>`` up to ``timesteps``.
    :param force: start over in an ``out`` that holds a run (its files are removed); without it
        (or ``resume``) such a folder is refused.
    :param checkpoint_freq: env steps between checkpoints (default: 10% of ``timesteps``, as SB3's).
    :param shield, memory_shield, frame_stack: the training wrappers of the SB3 path (:func:`make_env`).
    :param curriculum: the density curriculum of ``radar_avoid.yml``, stepped after each evaluation
        whose success rate reaches its threshold, as on SB3 (None: on when the extras define one and
        ``env_kwargs`` sets no field, field mix or staged option).
    :param vehicles: 2 or more: the multi-vehicle env, one policy shared by every vehicle
        (``independent``: one per vehicle).
    :param ray_address: where to run (:func:`.raysupport.init_ray`); an initialised Ray is reused.
    :param on_eval: called with each evaluation's record (``timesteps``, ``success_rate``, ...).
    :param trust_pickle: with ``resume``, restore a folder that is not marked as this user's
        (:mod:`radar_avoid_gym.provenance`): RLlib's ``restore_from_path`` unpickles its state.
    :raises UntrustedFolderError: ``resume`` in a folder not marked as this user's, without ``trust_pickle``.
    """
    if algo not in ALGOS:
        raise ValueError(f"unknown algo {algo!r} for the rllib backend; allowed: {', '.join(ALGOS)}")
    spec = RunSpec(
        algo=algo,
        env_id=env_id,
        backend="rllib",
        env_kwargs=env_kwargs,
        shield=shield,
        memory_shield=memory_shield,
        frame_stack=frame_stack,
        curriculum=curriculum,
        timesteps=timesteps,
        seed=seed,
        n_envs=n_envs,
        checkpoint_freq=checkpoint_freq,
        eval_freq=eval_freq,
        eval_episodes=eval_episodes,
        vehicles=vehicles,
        independent=independent,
        hyperparams=hyperparams,
        hyperparams_file=hyperparams_file,
    )
    backend = RLlibBackend(
        num_env_runners=num_env_runners,
        vector=vector,
        ray_address=ray_address,
        on_eval=on_eval,
        verbose=verbose,
        trust_pickle=trust_pickle,
    )
    return execute(
        backend,
        spec,
        out=out,
        resume=resume,
        force=force,
        command=command,
        handle_signals=handle_signals,
        log=log if verbose else (lambda *a, **k: None),
    )


def unsupported_options(a: argparse.Namespace) -> list[str]:
    """The options of parsed ``radar-avoid train`` arguments this backend does not train with (:data:`.spec.SUPPORT`)."""
    return [flag for flag, on in (("--dummy", a.dummy), ("--residual", a.residual is not None)) if on]


def main_from_args(a: argparse.Namespace, argv: list) -> int:
    """``radar-avoid train --backend rllib ...``: the parsed ``train`` arguments (see :func:`.train.build_parser`)."""
    import shlex
    import sys

    from .raysupport import RayMissing

    unsupported = unsupported_options(a)
    if unsupported:
        print(f"radar-avoid train: error: {', '.join(unsupported)} not supported with --backend rllib", file=sys.stderr)
        return 2
    try:
        meta = train_rllib(
            a.algo,
            a.env,
            out=a.out,
            timesteps=a.timesteps,
            seed=a.seed,
            env_kwargs=parse_env_kwargs(a.env_kwargs) if a.env_kwargs is not None else None,
            n_envs=a.n_envs,
            num_env_runners=a.num_env_runners,
            vector=not a.rllib_sync,
            resume=a.resume,
            force=getattr(a, "force", False),
            trust_pickle=getattr(a, "trust_pickle", False),
            eval_freq=a.eval_freq,
            eval_episodes=a.eval_episodes,
            checkpoint_freq=a.checkpoint_freq,
            hyperparams=parse_env_kwargs(a.hyperparams) if a.hyperparams else None,
            hyperparams_file=a.conf_file,
            ray_address=a.ray or "local",
            verbose=a.verbose,
            shield=a.shield,
            memory_shield=getattr(a, "memory_shield", False),
            frame_stack=a.frame_stack,
            curriculum=a.curriculum,
            vehicles=getattr(a, "vehicles", 1),
            independent=getattr(a, "independent", False),
            command="radar-avoid train " + " ".join(shlex.quote(x) for x in argv),
        )
    except RayMissing as e:
        print(f"radar-avoid train: error: {e}", file=sys.stderr)
        return 2
    except (ValueError, ConnectionError) as e:
        print(f"radar-avoid train: error: {e}", file=sys.stderr)
        return 2
    print(
        json.dumps(
            {
                k: meta[k]
                for k in ("algo", "env_id", "timesteps", "train_wall_s", "backend", "build_s", "train_steps_per_s")
            }
        )
    )
    return 0
