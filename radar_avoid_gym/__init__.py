"""radar-avoid-gym: Gymnasium environments for reactive UAV obstacle avoidance with a crude radar.

Importing the package registers the environments (string entry points keep it light):

* ``RadarAvoid2D-v0`` -- 2D point mass, default field ``forest``.
* ``RadarAvoid3D-v0`` -- 3D point mass, default field ``mixed``.
"""

from gymnasium.envs.registration import register, registry

__version__ = "0.1.0"

#: Steps before truncation at the default 0.05 s control period (100 s of flight). The envs
#: truncate themselves after ``max_flight_time`` seconds (``round(max_flight_time / dt)`` steps),
#: so the registered specs carry no ``max_episode_steps`` (a registered one would not follow
#: ``dt``); an explicit ``max_episode_steps`` of ``gymnasium.make`` / ``make_vec`` replaces it.
MAX_EPISODE_STEPS = 2000

_ENVS = {
    "RadarAvoid2D-v0": "RadarAvoid2DEnv",
    "RadarAvoid3D-v0": "RadarAvoid3DEnv",
}

for _id, _cls in _ENVS.items():
    if _id not in registry:
        register(
            id=_id,
            entry_point=f"radar_avoid_gym.envs.radar_avoid:{_cls}",
            vector_entry_point=f"radar_avoid_gym.envs.vector:{_cls.replace('Env', 'VectorEnv')}",
        )

ENV_IDS = tuple(_ENVS)

__all__ = ["ENV_IDS", "MAX_EPISODE_STEPS", "__version__"]
