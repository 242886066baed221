"""RLlib's multi-agent API on several vehicles: :class:`RadarAvoidMultiAgentEnv` and a PPO config.

``rllib_env(env_config)`` is a ``ray.rllib.env.MultiAgentEnv`` over
:class:`~.parallel.RadarAvoidParallelEnv` (``env_config``: its arguments); it is registered as
:data:`RLLIB_ENV_NAME` by :func:`register`. :func:`ppo_config` trains one policy shared by every
vehicle (``policy_mapping_fn``: every agent to ``"shared"``).

Episode ends: an agent's ``terminateds``/``truncateds`` are the ParallelEnv's; ``"__all__"`` is
True in ``truncateds`` when the time limit ended the episode, else in ``terminateds`` once no
agent is left in flight (so an episode whose last agents finish in different ways still ends).
"""

from __future__ import annotations

from typing import Any, Optional

from ray.rllib.env.multi_agent_env import MultiAgentEnv

from .parallel import RadarAvoidParallelEnv

#: The name :func:`register` gives the env in Ray's registry.
RLLIB_ENV_NAME = "radar_avoid_multi"
#: The policy every vehicle shares in :func:`ppo_config`.
SHARED_POLICY = "shared"


class RadarAvoidMultiAgentEnv(MultiAgentEnv):
    """The multi-vehicle ParallelEnv as an RLlib ``MultiAgentEnv`` (module docstring)."""

    def __init__(self, env_config: Optional[dict] = None) -> None:
        super().__init__()
        self.par_env = RadarAvoidParallelEnv(**dict(env_config or {}))
        self.possible_agents = list(self.par_env.possible_agents)
        self.agents = list(self.possible_agents)
        self.observation_spaces = {a: self.par_env.observation_space(a) for a in self.possible_agents}
        self.action_spaces = {a: self.par_env.action_space(a) for a in self.possible_agents}

    def reset(self, *, seed: Optional[int] = None, options: Optional[dict] = None):
        obs, infos = self.par_env.reset(seed=seed, options=options)
        self.agents = list(self.par_env.agents)
        return obs, infos

    def step(self, action_dict: dict):
        obs, rewards, terms, truncs, infos = self.par_env.step(action_dict)
        self.agents = list(self.par_env.agents)
        over = not self.par_env.agents
        limited = over and any(truncs.values())
        terms["__all__"] = over and not limited
        truncs["__all__"] = limited
        return obs, rewards, terms, truncs, infos

    def close(self) -> None:
        self.par_env.close()


def rllib_env(env_config: Optional[dict] = None) -> RadarAvoidMultiAgentEnv:
    """The env creator Ray's registry takes."""
    return RadarAvoidMultiAgentEnv(env_config)


def register() -> str:
    """Register :func:`rllib_env` with Ray's env registry as :data:`RLLIB_ENV_NAME`; returns the name."""
    from ray.tune.registry import register_env

    register_env(RLLIB_ENV_NAME, rllib_env)
    return RLLIB_ENV_NAME


def ppo_config(
    env_config: Optional[dict] = None,
    *,
    seed: int = 0,
    train_batch_size: int = 1000,
    minibatch_size: int = 250,
    num_epochs: int = 2,
) -> Any:
    """A PPO config (new API stack, torch, one local learner) with one policy shared by every vehicle."""
    from ray.rllib.algorithms.ppo import PPOConfig

    register()
    cfg = (
        PPOConfig()
        .framework("torch")
        .environment(RLLIB_ENV_NAME, env_config=dict(env_config or {}))
        .env_runners(num_env_runners=0)
        .learners(num_learners=0)
        .multi_agent(policies={SHARED_POLICY}, policy_mapping_fn=_shared)
        .training(train_batch_size_per_learner=train_batch_size, minibatch_size=minibatch_size, num_epochs=num_epochs)
        .debugging(seed=int(seed), log_level="ERROR")
    )
    return cfg


def _shared(agent_id: Any, episode: Any = None, **kwargs: Any) -> str:
    return SHARED_POLICY


def _own(agent_id: Any, episode: Any = None, **kwargs: Any) -> str:
    return str(agent_id)


def multi_policies(num_vehicles: int, independent: bool = False) -> tuple[set, Any]:
    """``(policies, policy_mapping_fn)`` for ``multi_agent()``: one policy shared by every vehicle
    (:data:`SHARED_POLICY`), or with ``independent`` one per vehicle, named as its agent (``uav_k``)."""
    if independent:
        return {f"uav_{k}" for k in range(int(num_vehicles))}, _own
    return {SHARED_POLICY}, _shared
