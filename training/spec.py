"""What a training run is: :class:`RunSpec`, one frozen, validated description for every backend.

``radar-avoid train``, :func:`.train.train` (Stable-Baselines3) and :func:`.rllib_backend.train_rllib`
(RLlib) all build a RunSpec first; an unknown or out-of-range value is a one-line ``ValueError``
naming the field and its allowed values before anything is read, built or written. The values a
spec leaves open (``None``: the run's total, ``n_envs``, the env kwargs, the cadences) are filled
in by the backend's plan from the hyperparameter files, by the same rules for both backends
(:func:`default_checkpoint_freq`, :func:`.settings.default_eval_freq`).

What each backend supports is :data:`SUPPORT`; :meth:`RunSpec.check_backend` refuses the rest.
"""

from __future__ import annotations

import copy
import dataclasses
import math
from dataclasses import dataclass
from typing import Any, Mapping, Optional

from radar_avoid_gym import ENV_IDS
from radar_avoid_gym.argtypes import count_text
from radar_avoid_gym.envs.vector import MAX_NUM_ENVS

from .fieldmix import FIELD_MIXES
from .hyperparams_parser import MAX_FRAME_STACK
from .residual import MAX_SCALE
from .seeds import MAX_TRAIN_SEED
from .settings import ALGOS

#: the backends a spec can name
BACKENDS = ("sb3", "rllib")
#: the algorithms of the RLlib backend
RLLIB_ALGOS = ("ppo",)
#: bounds of the size fields: a run's total env steps (also the cadences), episodes per evaluation
MAX_TIMESTEPS = 10**10
MAX_EVAL_EPISODES = 10_000
#: the most vehicles of one multi-vehicle field (:data:`radar_avoid_gym.multi.fields.MAX_VEHICLES`)
MAX_VEHICLES = 256
#: the most envs (single-vehicle) or fields (several vehicles) stepped together
MAX_N_ENVS = MAX_NUM_ENVS

#: feature -> the backends that train with it (:meth:`RunSpec.check_backend`; docs/training.md's table)
SUPPORT: dict[str, tuple[str, ...]] = {
    "algorithms other than ppo": ("sb3",),
    "shield": ("sb3", "rllib"),
    "memory_shield": ("sb3", "rllib"),
    "frame_stack": ("sb3", "rllib"),
    "field_mix": ("sb3", "rllib"),
    "curriculum": ("sb3", "rllib"),
    "residual": ("sb3",),
    "normalize": ("sb3", "rllib"),
    "vehicles": ("sb3", "rllib"),
    "independent": ("rllib",),
}


def _count(name: str, v: Any, lo: int, hi: int, optional: bool = False) -> Optional[int]:
    """``v`` as an int if it is an integer in ``[lo, hi]`` (or None when ``optional``); else a ``ValueError``."""
    import numpy as np

    if v is None and optional:
        return None
    if isinstance(v, (bool, np.bool_)) or not isinstance(v, (int, np.integer)) or not lo <= v <= hi:
        raise ValueError(f"{name} must be an integer in [{lo}, {count_text(hi)}], got {v!r:.80}")
    return int(v)


def _flag(name: str, v: Any, optional: bool = False) -> Optional[bool]:
    if v is None and optional:
        return None
    if not isinstance(v, bool):
        raise ValueError(f"{name} must be {'True, False or None' if optional else 'True or False'}, got {v!r:.80}")
    return v


def _mapping(name: str, v: Any) -> Optional[dict]:
    if v is None:
        return None
    if not isinstance(v, Mapping) or not all(isinstance(k, str) for k in v):
        raise ValueError(f"{name} must be None or a dict with string keys, got {v!r:.80}")
    return copy.deepcopy(dict(v))


def default_checkpoint_freq(total: int, configured: Optional[int] = None) -> int:
    """The default env steps between checkpoints, for every backend: every 10% of the run (``configured``,
    ``radar_avoid.yml``'s ``checkpoint_freq``, if that is smaller)."""
    tenth = max(1, int(total) // 10)
    return min(int(configured), tenth) if configured else tenth


@dataclass(frozen=True)
class RunSpec:
    """One training run, validated at construction (every field; ``ValueError`` naming it and its range).

    :param algo: :data:`.settings.ALGOS` (``sb3``) or :data:`RLLIB_ALGOS` (``rllib``).
    :param env_id: a registered id, :data:`radar_avoid_gym.ENV_IDS`.
    :param backend: ``"sb3"`` or ``"rllib"``.
    :param env_kwargs: the env's kwargs (None: ``radar_avoid.yml``'s); with ``vehicles`` >= 2 also the
        multi-vehicle env's ``layout``, ``spacing``, ``max_episode_steps``.
    :param field_mix: a name of :data:`.fieldmix.FIELD_MIXES` (each episode's field drawn from it), or None;
        the same as ``env_kwargs["field_mix"]``.
    :param curriculum: the density curriculum (None: on when the extras define one and nothing sets the field).
    :param shield: eqs. 6-8 on every command in training (and in the trained policy).
    :param memory_shield: the :class:`~.shield.MemoryShield` instead (eqs. 6-8 plus remembered returns).
    :param frame_stack: observations stacked (0 or 1: off), at most :data:`MAX_FRAME_STACK`.
    :param residual: a law the policy's action corrects (None: none); ``residual_scale`` in (0, 2].
    :param normalize: observation normalisation (None: the hyperparameter file's ``normalize``).
    :param timesteps: the run's total env steps (None: the hyperparameter file's ``n_timesteps``).
    :param seed: the training seed, 0 .. 2**31-1.
    :param n_envs: envs per vector env (with ``vehicles`` >= 2: fields), None: the file's.
    :param checkpoint_freq: env steps between checkpoints (None: :func:`default_checkpoint_freq`).
    :param eval_freq: env steps between evaluations (None: :func:`.settings.default_eval_freq`).
    :param eval_episodes: episodes per evaluation (None: ``radar_avoid.yml``'s).
    :param vehicles: 1 (the single-vehicle env) or 2 .. :data:`MAX_VEHICLES` per field (one policy shared).
    :param independent: with ``vehicles`` >= 2 on RLlib, one policy per vehicle instead of a shared one.
    :param hyperparams: overrides of the hyperparameter file's entry; ``hyperparams_file`` another file.
    """

    algo: str
    env_id: str
    backend: str = "sb3"
    env_kwargs: Optional[Mapping] = None
    field_mix: Optional[str] = None
    curriculum: Optional[bool] = None
    shield: bool = False
    memory_shield: bool = False
    frame_stack: int = 0
    residual: Optional[str] = None
    residual_scale: float = 0.5
    normalize: Optional[bool] = None
    timesteps: Optional[int] = None
    seed: int = 0
    n_envs: Optional[int] = None
    checkpoint_freq: Optional[int] = None
    eval_freq: Optional[int] = None
    eval_episodes: Optional[int] = None
    vehicles: int = 1
    independent: bool = False
    hyperparams: Optional[Mapping] = None
    hyperparams_file: Optional[str] = None

    def __post_init__(self) -> None:
        set_ = lambda k, v: object.__setattr__(self, k, v)  # noqa: E731 (frozen: normalised values)
        if self.backend not in BACKENDS:
            raise ValueError(f"unknown backend {self.backend!r:.80}; allowed: {', '.join(BACKENDS)}")
        algos = ALGOS if self.backend == "sb3" else RLLIB_ALGOS
        if self.algo not in algos:
            raise ValueError(f"unknown algo {self.algo!r:.80} for backend {self.backend}; allowed: {', '.join(algos)}")
        if self.env_id not in ENV_IDS:
            raise ValueError(f"unknown env id {self.env_id!r:.80}; allowed: {', '.join(ENV_IDS)}")
        kw = _mapping("env_kwargs", self.env_kwargs)
        if self.field_mix is not None:
            if not isinstance(self.field_mix, str) or self.field_mix not in FIELD_MIXES:
                raise ValueError(
                    f"unknown field mix {self.field_mix!r:.80} (field_mix); known: {', '.join(FIELD_MIXES)}"
                )
            if kw is not None and kw.get("field_mix", self.field_mix) != self.field_mix:
                raise ValueError(
                    f"field_mix {self.field_mix!r} contradicts env_kwargs field_mix {kw['field_mix']!r:.80}"
                )
        elif kw is not None and kw.get("field_mix") is not None:
            if not isinstance(kw["field_mix"], str) or kw["field_mix"] not in FIELD_MIXES:
                raise ValueError(
                    f"unknown field mix {kw['field_mix']!r:.80} (env_kwargs field_mix); known: {', '.join(FIELD_MIXES)}"
                )
            set_("field_mix", kw["field_mix"])
        if self.field_mix is not None and kw is not None:
            kw.pop("field_mix", None)
        set_("env_kwargs", kw)
        _flag("curriculum", self.curriculum, optional=True)
        if self.curriculum and self.field_mix is not None:
            raise ValueError(
                "curriculum and field_mix contradict each other (the field mix is a curriculum over field "
                "kinds): give one of them"
            )
        for k in ("shield", "memory_shield", "independent"):
            _flag(k, getattr(self, k))
        _flag("normalize", self.normalize, optional=True)
        set_("frame_stack", _count("frame_stack", self.frame_stack, 0, MAX_FRAME_STACK))
        if self.residual is not None and not isinstance(self.residual, str):
            raise ValueError(f"residual must be None or a law name, got {self.residual!r:.80}")
        s = self.residual_scale
        if isinstance(s, bool) or not isinstance(s, (int, float)) or not (math.isfinite(s) and 0.0 < s <= MAX_SCALE):
            raise ValueError(f"residual_scale must be a number in (0, {MAX_SCALE:g}], got {s!r:.80}")
        set_("residual_scale", float(s))
        if self.residual is not None:
            from .residual import ResidualSpec

            ResidualSpec(self.residual, self.residual_scale)  # an unknown law: ValueError naming the laws
        set_("timesteps", _count("timesteps", self.timesteps, 1, MAX_TIMESTEPS, optional=True))
        set_("seed", _count("seed", self.seed, 0, MAX_TRAIN_SEED))
        set_("n_envs", _count("n_envs", self.n_envs, 1, MAX_N_ENVS, optional=True))
        for k in ("checkpoint_freq", "eval_freq"):
            set_(k, _count(k, getattr(self, k), 1, MAX_TIMESTEPS, optional=True))
        set_("eval_episodes", _count("eval_episodes", self.eval_episodes, 1, MAX_EVAL_EPISODES, optional=True))
        set_("vehicles", _count("vehicles", self.vehicles, 1, MAX_VEHICLES))
        set_("hyperparams", _mapping("hyperparams", self.hyperparams))
        if self.hyperparams_file is not None and (
            not isinstance(self.hyperparams_file, str) or not self.hyperparams_file
        ):
            raise ValueError(f"hyperparams_file must be None or a path, got {self.hyperparams_file!r:.80}")
        if self.independent and self.vehicles < 2:
            raise ValueError("independent (one policy per vehicle) needs vehicles >= 2")
        if self.vehicles >= 2:
            clash = [
                k
                for k, on in (
                    ("curriculum", self.curriculum),
                    ("field_mix", self.field_mix is not None),
                    ("residual", self.residual is not None),
                )
                if on
            ]
            if clash:
                raise ValueError(
                    f"vehicles >= 2 (the multi-vehicle env) trains without {', '.join(clash)}: drop "
                    f"{'it' if len(clash) == 1 else 'them'}, or train one vehicle (vehicles 1)"
                )
        self.check_backend()

    # ------------------------------------------------------------------ what a backend supports
    def features(self) -> list[str]:
        """The features of :data:`SUPPORT` this spec asks for."""
        on = {
            "algorithms other than ppo": self.algo != "ppo",
            "shield": self.shield,
            "memory_shield": self.memory_shield,
            "frame_stack": self.frame_stack > 1,
            "field_mix": self.field_mix is not None,
            "curriculum": bool(self.curriculum),
            "residual": self.residual is not None,
            "normalize": bool(self.normalize),
            "vehicles": self.vehicles > 1,
            "independent": self.independent,
        }
        return [k for k in SUPPORT if on[k]]

    def check_backend(self) -> None:
        """``ValueError`` naming every feature of this spec its backend does not train with (:data:`SUPPORT`)."""
        missing = [k for k in self.features() if self.backend not in SUPPORT[k]]
        if missing:
            raise ValueError(
                f"backend {self.backend} does not support {', '.join(missing)}; supported there: "
                f"{', '.join(k for k, b in SUPPORT.items() if self.backend in b)}"
            )

    # ------------------------------------------------------------------ views
    def gym_env_kwargs(self) -> Optional[dict]:
        """The env kwargs as the training modules take them (``field_mix`` inside), a copy; None: the defaults."""
        if self.env_kwargs is None and self.field_mix is None:
            return None
        kw = copy.deepcopy(dict(self.env_kwargs or {}))
        if self.field_mix is not None:
            kw["field_mix"] = self.field_mix
        return kw

    def as_dict(self) -> dict:
        """The fields as plain JSON data."""
        d = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        d["env_kwargs"] = copy.deepcopy(d["env_kwargs"])
        d["hyperparams"] = copy.deepcopy(d["hyperparams"])
        return d

    def replace(self, **changes: Any) -> "RunSpec":
        """A new spec with ``changes`` (validated again)."""
        return dataclasses.replace(self, **changes)


def split_multi_kwargs(env_kwargs: Optional[dict]) -> tuple[dict, dict]:
    """(single-env kwargs, multi-vehicle-only kwargs) of a multi-vehicle run's env kwargs.

    The multi-vehicle env takes ``layout`` and ``spacing`` besides the single env's kwargs; the single env's part is what the trained policy's metadata records (a shared
    policy flies one vehicle of the single env unchanged).
    """
    kw = dict(env_kwargs or {})
    multi = {k: kw.pop(k) for k in ("layout", "spacing") if k in kw}
    if "max_episode_steps" in kw:  # (both take it: a field's lifetime there)
        multi["max_episode_steps"] = kw["max_episode_steps"]
    return kw, multi
