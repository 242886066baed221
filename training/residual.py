"""Residual agents: a learned correction on top of a reactive law (residual policy learning).

The command sent to the env is ::

    a_t = sat( law(o_t) + scale * r_t )

where ``law(o_t)`` is the scripted law's action (``v_cmd / v_max``, norm below 1) computed from the
raw observation ``o_t`` alone (:mod:`radar_avoid_gym.baselines`), ``r_t`` in ``[-1, 1]^d`` is the
learned policy's action, ``scale`` (in ``(0, 2]``) its authority in action units (1 = ``v_max``),
and ``sat`` scales the sum down to norm 1 when it is longer (the env's own action limit, so the
env sees the same command). This is residual policy learning (Silver et al. 2018; Johannink et
al. 2019): SB3 initialises the action head with gain 0.01, so a fresh policy outputs ``r ~ 0``
and training starts from the law's behaviour instead of from random flight; the learned part only
has to find where the law is wrong. A residual action outside ``[-1, 1]`` is clipped to it, a NaN
entry counts as 0 (so a broken policy output leaves the law's command).

The law keeps its recurrent state (``safe``, ``climb``, ``combined``) per row and restarts it with
each episode; its random generator (``random``) is seeded. The combination happens below the
shield, so a shielded residual agent shields the summed command.

Where it sits: :func:`make_vec_residual` (training and evaluation, under the frame stack, on raw
observations) and :class:`~.agents.AgentPolicy` (deployment; the metadata's ``residual`` entry).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any, Optional

import numpy as np

from radar_avoid_gym.dynamics import saturate_norm

#: the largest residual authority (action units; 2 lets the residual reverse any law command)
MAX_SCALE = 2.0


@dataclass(frozen=True)
class ResidualSpec:
    """Which law the residual corrects and how much authority it has.

    :param law: a law of :data:`radar_avoid_gym.baselines.LAWS` available in the env's dimension,
        at its default (the paper's) parameters.
    :param scale: residual authority in action units (fractions of ``v_max``), in ``(0, 2]``.
    :raises ValueError: an unknown law or a scale outside ``(0, 2]``.
    """

    law: str
    scale: float = 0.5

    def __post_init__(self) -> None:
        from radar_avoid_gym.baselines import LAWS

        if not isinstance(self.law, str) or self.law not in LAWS:
            raise ValueError(f"residual law {self.law!r:.80} is unknown; allowed: {', '.join(LAWS)}")
        s = self.scale
        # (0 < s <= MAX_SCALE is False for NaN and infinities, and compares huge integers exactly)
        if isinstance(s, bool) or not isinstance(s, (int, float)) or not 0.0 < s <= MAX_SCALE:
            raise ValueError(f"residual scale must be a number in (0, {MAX_SCALE:g}], got {s!r}")
        object.__setattr__(self, "scale", float(s))

    def check_dim(self, dim: int) -> "ResidualSpec":
        """``self`` if its law exists in ``dim`` D; otherwise a ``ValueError`` naming the laws that do."""
        from radar_avoid_gym.baselines import LAWS, laws_for

        if dim not in LAWS[self.law].classes:
            raise ValueError(
                f"residual law {self.law!r} exists in {'/'.join(map(str, LAWS[self.law].dims))}D, not {dim}D; "
                f"{dim}D laws: {', '.join(laws_for(dim, include_variants=True))}"
            )
        return self

    def as_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_meta(cls, entry: Any) -> Optional["ResidualSpec"]:
        """The spec of a metadata ``residual`` entry (``{"law", "scale"}``), or None for none."""
        if not entry:
            return None
        if not isinstance(entry, dict) or set(entry) - {"law", "scale"} or not isinstance(entry.get("law"), str):
            raise ValueError(f"residual entry must be {{'law': NAME, 'scale': S}}, got {entry!r:.120}")
        return cls(entry["law"], entry.get("scale", 0.5))


def saturate_rows(a: np.ndarray, limit: float = 1.0) -> np.ndarray:
    """Rows of ``a`` (B, d) scaled down to norm ``limit`` where longer (direction kept, also for entries up to
    DBL_MAX); NaN and infinite entries become 0 first. The saturation is :func:`~radar_avoid_gym.dynamics.saturate_norm`."""
    a = np.nan_to_num(np.asarray(a, dtype=np.float64), nan=0.0, posinf=0.0, neginf=0.0)
    return saturate_norm(a, limit)


class ResidualCombiner:
    """``law(obs) + scale * residual``, saturated, for a batch of rows with one law state per row.

    :param spec: the law and the authority.
    :param law: the law as a policy (:func:`radar_avoid_gym.baselines.make_policy`) for the env's config.
    """

    def __init__(self, spec: ResidualSpec, law: Any) -> None:
        self.spec = spec
        self.law = law
        self.dim = int(law.config.dim)
        self._state: Optional[np.ndarray] = None

    @classmethod
    def for_env(cls, spec: ResidualSpec, env: Any, seed: Optional[int] = 0) -> "ResidualCombiner":
        """A combiner for the config and spaces of ``env`` (single, vector or SB3 VecEnv)."""
        from radar_avoid_gym.baselines import make_policy

        return cls(spec, make_policy(spec.law, env, seed=seed))

    def reset(self) -> None:
        """Forget the law's states (the next call starts new episodes)."""
        self._state = None

    def __call__(self, obs: np.ndarray, residual: np.ndarray, episode_start: Optional[np.ndarray] = None) -> np.ndarray:
        """Commands (N, d) float32 from raw observations (N, size) and residual actions (N, d) in [-1, 1].

        ``episode_start`` (N,) marks rows whose episode began with this observation (their law
        state restarts); None restarts none (the first call starts every row).
        """
        obs = np.atleast_2d(np.asarray(obs, dtype=np.float32))
        r = np.clip(np.nan_to_num(np.asarray(residual, dtype=np.float64).reshape(len(obs), self.dim)), -1.0, 1.0)
        if self._state is not None and len(self._state) != len(obs):
            self._state = None
        starts = None if episode_start is None else np.asarray(episode_start, dtype=bool).reshape(len(obs))
        base, self._state = self.law.predict(obs, state=self._state, episode_start=starts)
        out = saturate_rows(np.asarray(base, dtype=np.float64).reshape(len(obs), self.dim) + self.spec.scale * r)
        return out.astype(np.float32)


def make_vec_residual(venv, spec: ResidualSpec, seed: int = 0):
    """An SB3 ``VecEnvWrapper``: the policy's actions become ``sat(law(obs) + scale * action)``.

    ``venv`` must yield raw (un-normalised, un-stacked) observations; the action space is unchanged.
    """
    from .vecwrap import observed_action_wrapper

    combiner = ResidualCombiner.for_env(spec, venv, seed=seed)
    return observed_action_wrapper(venv, combiner, on_reset=combiner.reset)
