"""Scripted baselines: every avoidance law of the paper as an SB3-compatible policy.

>>> import gymnasium as gym, radar_avoid_gym
>>> from radar_avoid_gym.baselines import LAWS, make_policy
>>> env = gym.make("RadarAvoid2D-v0")
>>> policy = make_policy("turn", env, gamma_deg=90, direction="right", seed=0)
>>> obs, _ = env.reset(seed=0)
>>> action, state = policy.predict(obs)

Laws (``LAWS[name].classes[dim]``):

=================  ====  ===================================================================
name               dims  law
=================  ====  ===================================================================
``nominal``        2, 3  eq. 5 tracking, no avoidance (the reference)
``basic``          2, 3  eqs. 6-8 only, no augmentation (stalls; for comparison)
``random``         2, 3  eqs. 6-8 + random kick below v_min (eq. 10; 3D: on the sphere)
``turn``           2     eqs. 6-8 + systematic turn, eqs. 11-12 (gamma 90 deg, right)
``safe``           2     eqs. 6-8 + stop within the critical range, sidestep at full authority
``turn``           3     eqs. 6-8 + the eq. 13 cone direction of largest z (gamma 90 deg)
``perpendicular``  3     eqs. 6-8 + eqs. 14-15 built on eq. 13 (gamma 40 deg, ccw)
``climb``          3     eqs. 6-8 + decelerate to hover, climb, continue
``combined``       3     turn (eqs. 14-15) beyond r_cr + r_avoid, hover-climb inside it
``turn_follow``    2     NOT the paper's: ``turn`` whose magnitude beats eq. 6's leftover (no rest point)
``random_cycle``   2, 3  NOT the paper's: ``random`` kicking below the sampled loop's cycle speed (no creep)
``wall_follow``    2     NOT the paper's: follow a seen wall at a set clearance, leave when the goal is clear
=================  ====  ===================================================================

``LAWS[name].paper`` is False for the variants; :data:`PAPER_LAWS` lists the paper's laws.

See :mod:`.laws` for the choices the paper leaves open and :mod:`.policy` for the
``predict`` contract (batching, seeding, recurrent state).
"""

from __future__ import annotations

from dataclasses import dataclass
from types import MappingProxyType
from typing import Any, Mapping, Optional

from radar_avoid_gym.envs.setup import EnvConfig

from . import avoidance
from .laws import (
    BasicLaw,
    Climb3DLaw,
    Combined3DLaw,
    ConeTurn3DLaw,
    NominalLaw,
    Perpendicular3DLaw,
    RandomCycleLaw,
    RandomLaw,
    Safe2DLaw,
    Turn2DLaw,
    TurnFollow2DLaw,
)
from .policy import Perception, ReactivePolicy
from .wall_follow import WallFollow2DLaw

__all__ = [
    "LAWS",
    "LawInfo",
    "make_policy",
    "laws_for",
    "env_config",
    "ReactivePolicy",
    "Perception",
    "avoidance",
    "NominalLaw",
    "BasicLaw",
    "RandomLaw",
    "Turn2DLaw",
    "Safe2DLaw",
    "ConeTurn3DLaw",
    "Perpendicular3DLaw",
    "Climb3DLaw",
    "Combined3DLaw",
    "TurnFollow2DLaw",
    "RandomCycleLaw",
    "WallFollow2DLaw",
    "PAPER_LAWS",
    "VARIANTS",
]


@dataclass(frozen=True)
class LawInfo:
    """A registry entry: the law's name, its class per dimension and a one-line summary."""

    name: str
    classes: Mapping[int, type]
    summary: str
    #: one of the paper's laws (False: a variant of this project, see :mod:`.laws`)
    paper: bool = True

    @property
    def dims(self) -> tuple[int, ...]:
        return tuple(sorted(self.classes))


def _info(name: str, summary: str, paper: bool = True, **classes: type) -> LawInfo:
    return LawInfo(name, MappingProxyType({int(k[1:]): v for k, v in classes.items()}), summary, paper)


#: Every law by name. ``LAWS[name].classes`` maps a dimension (2, 3) to the law's class.
LAWS: Mapping[str, LawInfo] = MappingProxyType(
    {
        "nominal": _info("nominal", "eq. 5 tracking, no avoidance", d2=NominalLaw, d3=NominalLaw),
        "basic": _info("basic", "eqs. 6-8 only (no augmentation)", d2=BasicLaw, d3=BasicLaw),
        "random": _info("random", "eqs. 6-8 + random augmentation below v_min (eq. 10)", d2=RandomLaw, d3=RandomLaw),
        "turn": _info(
            "turn", "eqs. 6-8 + systematic turn (2D: eqs. 11-12; 3D: eq. 13)", d2=Turn2DLaw, d3=ConeTurn3DLaw
        ),
        "safe": _info("safe", "eqs. 6-8 + stop in critical range, sidestep at full authority", d2=Safe2DLaw),
        "perpendicular": _info("perpendicular", "eqs. 6-8 + eqs. 14-15 on eq. 13", d3=Perpendicular3DLaw),
        "climb": _info("climb", "eqs. 6-8 + decelerate to hover, climb, continue", d3=Climb3DLaw),
        "combined": _info("combined", "turn beyond r_cr + r_avoid, hover-climb inside", d3=Combined3DLaw),
        "turn_follow": _info(
            "turn_follow",
            "NOT the paper's: turn whose magnitude beats eq. 6's leftover",
            paper=False,
            d2=TurnFollow2DLaw,
        ),
        "random_cycle": _info(
            "random_cycle",
            "NOT the paper's: random kick below the sampled loop's cycle speed",
            paper=False,
            d2=RandomCycleLaw,
            d3=RandomCycleLaw,
        ),
        "wall_follow": _info(
            "wall_follow",
            "NOT the paper's: follow a seen wall at a set clearance, leave when the goal is clear",
            paper=False,
            d2=WallFollow2DLaw,
        ),
    }
)

#: Names of the paper's laws (and the two references ``nominal``, ``basic``).
PAPER_LAWS: tuple[str, ...] = tuple(n for n, i in LAWS.items() if i.paper)
#: Names of this project's variants, each removing one failure mode of a paper law (see :mod:`.laws`).
VARIANTS: tuple[str, ...] = tuple(n for n, i in LAWS.items() if not i.paper)


def laws_for(dim: int, include_reference: bool = True, include_variants: bool = False) -> tuple[str, ...]:
    """Names of the laws available in ``dim`` D (``nominal`` and ``basic`` only if ``include_reference``,
    the project's non-paper variants only if ``include_variants``)."""
    names = tuple(n for n, info in LAWS.items() if dim in info.classes and (info.paper or include_variants))
    if not include_reference:
        names = tuple(n for n in names if n not in ("nominal", "basic"))
    return names


def env_config(env: Any) -> EnvConfig:
    """The :class:`EnvConfig` of a gymnasium env, a gymnasium vector env or an SB3 VecEnv."""
    for candidate in (env, getattr(env, "unwrapped", None)):
        cfg = getattr(candidate, "config", None)
        if isinstance(cfg, EnvConfig):
            return cfg
    envs = getattr(env, "envs", None)  # SyncVectorEnv, DummyVecEnv
    if envs:
        return env_config(envs[0])
    get_attr = getattr(env, "get_attr", None)
    if callable(get_attr):
        try:
            got = get_attr("config")
        except Exception:  # noqa: BLE001 - any failure means "not available this way"
            got = None
        if got is not None:
            cfg = got[0] if isinstance(got, (list, tuple)) else got
            if isinstance(cfg, EnvConfig):
                return cfg
    raise ValueError(f"cannot find the EnvConfig of {env!r}: pass config= explicitly")


def _spaces(env: Any) -> tuple[Any, Any]:
    obs = getattr(env, "single_observation_space", None) or getattr(env, "observation_space", None)
    act = getattr(env, "single_action_space", None) or getattr(env, "action_space", None)
    return obs, act


def make_policy(
    name: str,
    env: Any = None,
    *,
    observation_space: Any = None,
    action_space: Any = None,
    config: Optional[EnvConfig] = None,
    seed: Optional[int] = None,
    **params: Any,
) -> ReactivePolicy:
    """Build the law ``name`` for an env (single or vector), or for its spaces and config.

    :param name: a key of :data:`LAWS`.
    :param env: a gymnasium env / vector env / SB3 VecEnv of this package; or None and the
        three following arguments.
    :param observation_space, action_space: the single-env spaces (override ``env``'s).
    :param config: the env's :class:`EnvConfig` (overrides ``env``'s).
    :param seed: seed of the law's generator.
    :param params: the law's parameters (see its docstring); defaults are the paper's values.
    :raises ValueError: unknown law, a law not available in the env's dimension, a bad parameter.
    :raises TypeError: an unknown parameter name.
    """
    if name not in LAWS:
        raise ValueError(f"unknown law {name!r}; allowed: {', '.join(LAWS)}")
    if env is not None:
        o, a = _spaces(env)
        observation_space = observation_space if observation_space is not None else o
        action_space = action_space if action_space is not None else a
        config = config if config is not None else env_config(env)
    if observation_space is None or action_space is None or config is None:
        raise ValueError("make_policy needs an env, or observation_space, action_space and config")
    info = LAWS[name]
    if config.dim not in info.classes:
        raise ValueError(
            f"law {name!r} exists in {info.dims}D, not {config.dim}D; {config.dim}D laws: {', '.join(laws_for(config.dim))}"
        )
    return info.classes[config.dim](observation_space, action_space, config, seed=seed, **params)
