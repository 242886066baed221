"""VecEnvs for training and evaluation.

:func:`make_vec` builds ``n_envs`` environments of a registered id as an SB3 ``VecEnv``:

* by default the native batched vector env (:mod:`radar_avoid_gym.envs.vector`) through the
  SB3 adapter :func:`radar_avoid_gym.sb3.make_sb3_vec_env`: one batched core for all envs,
  same-step resets, ``terminal_observation`` and ``TimeLimit.truncated`` as SB3 expects. The
  curriculum changes the field options of later episodes with
  :meth:`~radar_avoid_gym.envs.vector.RadarAvoidVectorEnv.set_field_options`;
* with ``native=False`` (``radar-avoid train --dummy``, a fallback for comparisons) SB3's
  ``DummyVecEnv`` over ``gymnasium.make`` -- rl-zoo3's path -- with :class:`CurriculumWrapper`.

Then, in order: ``VecMonitor`` (logging ``is_success``), the shield (:mod:`.shield`), the residual
law (:mod:`.residual`: the policy's action corrects a reactive law's), ``VecFrameStack`` (memory),
``VecNormalize`` -- the same stack at training, evaluation and deployment.
"""

from __future__ import annotations

from typing import Any, Optional

import gymnasium as gym
import numpy as np

import radar_avoid_gym  # noqa: F401  (registers the ids)
from radar_avoid_gym.envs.setup import FieldSource

from .fieldmix import FieldMix


class CurriculumWrapper(gym.Wrapper):
    """Lets the field generator's options change between episodes: ``set_field_options(**opts)``.

    The new options take effect at the next reset. Only generator options (``density``, ...)
    change; start, goal and the env config stay as built.
    """

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        src = env.unwrapped.field_source
        self._base = dict(src.options)

    def set_field_options(self, **options: Any) -> None:
        u = self.env.unwrapped
        if u.field_source.name is None:
            return
        u.field_source = u.field_source.with_options(**dict(self._base, **options))

    def get_field_options(self) -> dict:
        return dict(self.env.unwrapped.field_source.options)


class FieldMixWrapper(gym.Wrapper):
    """Draws each episode's field from a :class:`~.curriculum.FieldMix` (the env's seeded generator).

    At every reset the field source becomes the drawn spec's generator and options (start and goal
    as the env was built: from the generator unless given); the finished episode's ``is_success``
    is recorded in the mix, which advances its stage on the success rate. The draw uses a generator
    seeded from the reset seed (deterministic with the env's seeds).
    """

    def __init__(self, env: gym.Env, mix: Any) -> None:
        super().__init__(env)
        self.mix = mix
        self._src = env.unwrapped.field_source
        self._counted = True
        self._rng: Optional[np.random.Generator] = None

    def reset(self, **kwargs):
        u = self.env.unwrapped
        if kwargs.get("seed") is not None or self._rng is None:  # the draw's generator follows the reset seed
            self._rng = np.random.default_rng([int(kwargs.get("seed") or 0), 0x6D6978])
        spec = self.mix.sample(self._rng)
        name = spec.pop("field")
        s = self._src
        u.field_source = FieldSource(s.dim, name, s.start, s.goal, spec, s.vehicle_radius, s.goal_radius)
        self._counted = False
        return self.env.reset(**kwargs)

    def step(self, action):
        obs, r, te, tr, info = self.env.step(action)
        if (te or tr) and not self._counted:
            self.mix.record(bool(info.get("is_success", False)))
            self._counted = True
        return obs, r, te, tr, info


def new_field_mix(env_kwargs: Optional[dict]) -> Any:
    """A fresh :class:`~.fieldmix.FieldMix` for ``env_kwargs["field_mix"]`` (None without one).

    A run makes one and passes it to :func:`make_vec` for its training and evaluation envs, which
    then share the stage; two runs in one process never share one.
    """
    name = (env_kwargs or {}).get("field_mix")
    return None if name is None else FieldMix.named(str(name))


def field_mix_state(mix: Any, name: Optional[str]) -> Optional[dict]:
    """The stage and stage history of a run's :class:`~.fieldmix.FieldMix` (None without one)."""
    if mix is None:
        return None
    return {
        "name": str(name),
        "stage": mix.stage,
        "episodes": mix.episodes,
        "threshold": mix.threshold,
        "window": mix.window,
        "history": list(mix.history),
    }


def gym_kwargs(env_kwargs: Optional[dict]) -> dict:
    """The kwargs of ``gymnasium.make`` among a run's env kwargs (all but ``field_mix``, a training option)."""
    return {k: v for k, v in (env_kwargs or {}).items() if k != "field_mix"}


def env_info(env_id: str, env_kwargs: Optional[dict] = None) -> dict:
    """dim, bins and the shield constants of an env id with kwargs."""
    from .shield import ShieldParams

    e = gym.make(env_id, **gym_kwargs(env_kwargs))
    u = e.unwrapped
    out = {"dim": u.dim, "bins": u.config.radar.bins, "params": ShieldParams.from_env(u), "obs_size": u.layout.size}
    e.close()
    return out


def make_vec(
    env_id: str,
    n_envs: int = 4,
    seed: int = 0,
    env_kwargs: Optional[dict] = None,
    *,
    shield: bool = False,
    frame_stack: int = 0,
    curriculum: bool = False,
    native: bool = True,
    residual: Any = None,
    field_mix: Any = None,
    memory_shield: bool = False,
    vehicles: int = 1,
    multi_kwargs: Optional[dict] = None,
):
    """An SB3 VecEnv of ``n_envs`` envs of ``env_id`` seeded ``seed, seed+1, ...`` (see module doc).

    Returns ``(venv, backend)`` where ``backend`` is ``"native"`` or ``"dummy"``. ``curriculum``
    only matters for the DummyVecEnv fallback (its wrapper); the native env always takes new
    field options. ``residual``: a :class:`~.residual.ResidualSpec` (the policy's action is added to
    that law's). ``field_mix``: the :class:`~.curriculum.FieldMix` to draw from when ``env_kwargs``
    names one (default: a new one, :func:`new_field_mix`). ``memory_shield``: the
    :class:`~.shield.MemoryShield` (eqs. 6-8 and remembered returns) instead of eqs. 6-8 alone.
    ``vehicles`` >= 2: ``n_envs`` fields of that many vehicles each, one
    :class:`~radar_avoid_gym.multi.sb3.MultiVehicleVecEnv` (``backend`` ``"native"``; every vehicle a
    slot, so the shields, the frame stack and the statistics act per vehicle), field ``f`` seeded
    ``seed + f``; ``multi_kwargs``: its ``layout``, ``spacing``, ``max_episode_steps``.
    VecNormalize is not applied here (see :func:`wrap_normalize`).

    :raises ValueError: ``n_envs`` outside ``[1, MAX_NUM_ENVS]`` or ``frame_stack`` outside ``[0, 64]``
        (before any env is built), or env kwargs the env refuses.
    """
    from stable_baselines3.common.vec_env import DummyVecEnv, VecFrameStack, VecMonitor

    from radar_avoid_gym.envs.vector import MAX_NUM_ENVS

    from .hyperparams_parser import MAX_FRAME_STACK

    for name, v, lo, hi in (("n_envs", n_envs, 1, MAX_NUM_ENVS), ("frame_stack", frame_stack, 0, MAX_FRAME_STACK)):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or not lo <= v <= hi:
            raise ValueError(f"make_vec: {name} must be an integer in [{lo}, {hi}], got {v!r:.80}")
    if isinstance(vehicles, bool) or not isinstance(vehicles, (int, np.integer)) or not 1 <= vehicles <= MAX_NUM_ENVS:
        raise ValueError(f"make_vec: vehicles must be an integer in [1, {MAX_NUM_ENVS}], got {vehicles!r:.80}")
    env_kwargs = dict(env_kwargs or {})
    info = env_info(env_id, env_kwargs)
    mix_name = env_kwargs.pop("field_mix", None)
    if vehicles > 1:
        if mix_name is not None or residual is not None:
            raise ValueError("make_vec: vehicles >= 2 takes no field mix and no residual law")
        from radar_avoid_gym.multi.sb3 import MultiVehicleVecEnv

        multi = {k: v for k, v in (multi_kwargs or {}).items() if k != "num_vehicles"}
        venv = MultiVehicleVecEnv(int(info["dim"]), n_envs, int(vehicles), **{**env_kwargs, **multi})
        venv.seed(seed)
        backend = "native"
    elif mix_name is not None:  # a distribution of fields (``FIELD_MIXES``): gymnasium envs, one wrapper each
        native = False
        mix = field_mix if field_mix is not None else new_field_mix({"field_mix": mix_name})
    if vehicles > 1:
        pass
    elif native:
        from radar_avoid_gym.sb3 import make_sb3_vec_env

        venv = make_sb3_vec_env(env_id, n_envs, seed, monitor=False, **env_kwargs)
        backend = "native"
    else:

        def factory(i: int):
            def _make():
                e = gym.make(env_id, **env_kwargs)
                if mix_name is not None:
                    e = FieldMixWrapper(e, mix)
                elif curriculum:
                    e = CurriculumWrapper(e)
                e.reset(seed=seed + i)
                e.action_space.seed(seed + i)
                return e

            return _make

        venv = DummyVecEnv([factory(i) for i in range(n_envs)])
        venv.seed(seed)
        backend = "dummy"
    venv = VecMonitor(venv, info_keywords=("is_success",))
    if shield or memory_shield:
        from .shield import make_vec_shield

        venv = make_vec_shield(venv, info["dim"], info["bins"], info["params"], memory=bool(memory_shield))
    if residual is not None:
        from .residual import make_vec_residual

        venv = make_vec_residual(venv, residual, seed=seed)
    if frame_stack and frame_stack > 1:
        venv = VecFrameStack(venv, n_stack=int(frame_stack))
    return venv, backend


def wrap_normalize(venv, normalize: Any, training: bool = True):
    """Apply ``VecNormalize`` (``normalize`` is bool or rl-zoo3's dict of its kwargs).

    Saved statistics are restored from their JSON file (:mod:`.normstats`), never from SB3's pickle.
    """
    from stable_baselines3.common.vec_env import VecNormalize

    if not normalize:
        return venv
    kw = dict(normalize) if isinstance(normalize, dict) else {}
    kw.setdefault("gamma", 0.99)
    v = VecNormalize(venv, **kw)
    v.training = training
    if not training:
        v.norm_reward = False
    return v


def native_vector_env(venv):
    """The native :class:`~radar_avoid_gym.envs.vector.RadarAvoidVectorEnv` under an SB3 VecEnv stack, or None."""
    inner = getattr(venv, "unwrapped", venv)
    return getattr(inner, "vector_env", None)


def set_field_options(venv, **options: Any) -> None:
    """Set generator options (next episodes) on every env under ``venv`` (native, or CurriculumWrapper)."""
    vec = native_vector_env(venv)
    if vec is not None:
        vec.set_field_options(**options)
    else:
        venv.env_method("set_field_options", **options)


def set_env_field_options(env: Any, **options: Any) -> int:
    """Set generator options (the next episodes') on a Gymnasium env or vector env: the native vector
    env, the sub-envs of a ``SyncVectorEnv``, or one env; returns the number of envs it changed.

    :raises ValueError: an env on a fixed world, or an unknown or out-of-range option.
    """
    u = env.unwrapped
    if hasattr(u, "set_field_options"):  # the native vector env
        u.set_field_options(**options)
        return int(u.num_envs)
    subs = getattr(u, "envs", None)
    if subs is not None:
        return sum(set_env_field_options(e, **options) for e in subs)
    u.field_source = u.field_source.with_options(**options)
    return 1


def get_field_options(venv) -> dict:
    """The generator options of the envs under ``venv`` (those of env 0 for a DummyVecEnv)."""
    vec = native_vector_env(venv)
    if vec is not None:
        return dict(vec.field_source.options)
    return venv.env_method("get_field_options", indices=0)[0]
