"""Where a training run's settings come from: the algorithms, the hyperparameter files and the
training extras (``training/hyperparams/``), and rl-zoo3 style ``key:value`` arguments.

Shared by ``radar-avoid train`` (:mod:`.train`), the RLlib backend (:mod:`.rllib_backend`), the
model records (:mod:`.modelio`) and the agents' metadata checks (:mod:`.meta`), so that none of
them imports another's command module.
"""

from __future__ import annotations

import ast
import copy
from importlib import resources
from pathlib import Path
from typing import Any, Optional, Sequence

from .hyperparams_parser import read_yaml

ALGOS = ("ppo", "sac", "td3", "recurrent-ppo")
#: rl-zoo3's algorithm names (hyperparameter file stems).
ZOO_NAMES = {"ppo": "ppo", "sac": "sac", "td3": "td3", "recurrent-ppo": "ppo_lstm"}


def algo_class(algo: str) -> type:
    """The SB3 / sb3-contrib model class of ``algo`` (one of :data:`ALGOS`).

    (stable-baselines3 and torch are imported here, not at the top: they take seconds to import
    and the command lines' argument checks do not need them.)

    :raises ValueError: an unknown ``algo``, naming the allowed ones.
    """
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
    """The rl-zoo3 hyperparameter file of ``algo`` shipped in the package (``hyperparams/<zoo name>.yml``)."""
    return Path(str(resources.files("radar_avoid_gym.training") / "hyperparams" / f"{ZOO_NAMES[algo]}.yml"))


def load_hyperparams(algo: str, env_id: str, path: Optional[str] = None) -> dict:
    """The rl-zoo3 entry for ``env_id`` in ``<algo>.yml`` (or ``path``, ``--conf-file``).

    :raises ValueError: one line naming the file: unreadable, not (safe) YAML, not a mapping of env
        ids, no entry for ``env_id``, or an entry that is not a mapping.
    """
    p = Path(path) if path else hyperparams_path(algo)
    data = read_yaml(p, "--conf-file" if path else "hyperparameter file")
    if not isinstance(data, dict):
        raise ValueError(f"{p}: expected a mapping of env ids to hyperparameters, got {type(data).__name__}")
    if env_id not in data:
        raise ValueError(f"no hyperparameters for {env_id!r} in {p}; keys: {', '.join(map(str, data))[:300]}")
    if not isinstance(data[env_id], dict):
        raise ValueError(
            f"{p}: the entry of {env_id} must be a mapping of hyperparameters, got {type(data[env_id]).__name__}"
        )
    return copy.deepcopy(data[env_id])


def load_extras(env_id: str) -> dict:
    """The training extras of ``env_id`` in ``hyperparams/radar_avoid.yml`` (env kwargs, curriculum, cadences in env steps)."""
    p = Path(str(resources.files("radar_avoid_gym.training") / "hyperparams" / "radar_avoid.yml"))
    data = read_yaml(p, "training extras") or {}
    return copy.deepcopy(data.get(env_id, {}))


def parse_env_kwargs(items: Optional[Sequence[str]], option: str = "--env-kwargs") -> dict:
    """rl-zoo3 style ``key:value`` pairs (values are Python literals, else strings) -> dict.

    :raises ValueError: an item without ``:``, an empty key, or a value nested too deeply to read.
    """
    out: dict[str, Any] = {}
    for item in items or []:
        if ":" not in item:
            raise ValueError(f"{option} expects key:value, got {item!r:.80}")
        k, v = item.split(":", 1)
        if not k.strip():
            raise ValueError(f"{option} expects key:value with a name before the colon, got {item!r:.80}")
        try:
            out[k] = ast.literal_eval(v)
        except (ValueError, SyntaxError, TypeError):
            out[k] = v
        except (RecursionError, MemoryError):
            raise ValueError(f"{option}: the value of {k!r:.40} is nested too deeply") from None
    return out


#: the one meaning of ``--resume`` in ``radar-avoid bench``, ``train`` and ``sweep`` (their help texts)
RESUME_HELP = (
    "continue this {what} from its newest complete {record}, refusing a different {what} (other settings: {settings})"
)


#: evaluations per run at least, by default (:func:`default_eval_freq`)
MIN_EVALUATIONS = 5


def default_eval_freq(total: int, configured: Optional[int]) -> int:
    """The default env steps between evaluations: ``configured`` (``radar_avoid.yml``'s ``eval_freq``) or a
    fifth of the run's ``total`` steps, whichever is smaller, so that every run evaluates at least
    :data:`MIN_EVALUATIONS` times (a best model, an evaluation history, a curriculum that can advance)."""
    share = max(1, int(total) // MIN_EVALUATIONS)
    return min(int(configured), share) if configured else share
