"""Several vehicles in one field, following PettingZoo's module convention.

``parallel_env(dim=2, num_vehicles=4, field="forest", ...)`` is a PettingZoo ``ParallelEnv``
(:class:`~.parallel.RadarAvoidParallelEnv`); ``env(...)`` its AEC form; ``raw_env`` the AEC env
without PettingZoo's order-enforcing wrapper. For training:
:class:`~.sb3.MultiVehicleVecEnv` (an SB3 ``VecEnv`` of many fields, every vehicle one slot:
parameter sharing) and :func:`~.rllib.rllib_env` (RLlib's multi-agent API).
"""

from __future__ import annotations

from typing import Any

from pettingzoo.utils import parallel_to_aec, wrappers

from .fields import DEFAULT_VEHICLE_RADIUS, MAX_VEHICLES, VehicleFields
from .layouts import LAYOUTS
from .parallel import RadarAvoidParallelEnv

__all__ = [
    "parallel_env",
    "env",
    "raw_env",
    "RadarAvoidParallelEnv",
    "VehicleFields",
    "LAYOUTS",
    "MAX_VEHICLES",
    "DEFAULT_VEHICLE_RADIUS",
]


def parallel_env(**kwargs: Any) -> RadarAvoidParallelEnv:
    """The ParallelEnv (arguments: :class:`~.parallel.RadarAvoidParallelEnv`)."""
    return RadarAvoidParallelEnv(**kwargs)


def raw_env(**kwargs: Any):
    """The AEC form of :func:`parallel_env`, unwrapped."""
    return parallel_to_aec(parallel_env(**kwargs))


def env(**kwargs: Any):
    """The AEC form of :func:`parallel_env`, with PettingZoo's order-enforcing wrapper."""
    return wrappers.OrderEnforcingWrapper(raw_env(**kwargs))
