"""The base class of the scripted laws: an SB3-style ``predict`` on top of the radar observation.

A law sees only the observation (decoded with
:class:`~radar_avoid_gym.observation.ObservationLayout`) and constants of the
env's :class:`~radar_avoid_gym.envs.setup.EnvConfig` (v_max, a_max, tau_v,
tau_x, dt, r_avoid, the radar's range, FOV and bins). It never reads the env's
state or world.

``predict(observation, state=None, episode_start=None, deterministic=False)``
follows Stable-Baselines3: one observation (size,) gives one action (d,), a
batch (N, size) gives (N, d), in one vectorised call, so SB3's
``evaluate_policy`` runs a law unchanged. The action is ``v_cmd / v_max``
(the env's action), norm-saturated below 1, so a law never commands a speed
above v_max.

Randomness (only the ``random`` law uses it) comes from one seeded
:class:`numpy.random.Generator`: every call draws the same number of uniforms
for every row, used or not, so a batch of N rows consumes the stream exactly
like N single calls in row order, and results do not depend on batching.
``deterministic`` is accepted for SB3 compatibility and ignored: the random
augmentation is part of the paper's law, not exploration noise; reproduce a
run by seeding (``seed=`` or :meth:`ReactivePolicy.reset`).

Memory. The laws whose phases follow one another in time (``safe``: brake,
then move sideways; ``climb`` and ``combined``: brake, hover, climb, continue)
keep their phase in SB3's recurrent ``state``: an array (N, state_size)
returned by ``predict`` that the caller passes back, with ``episode_start``
marking rows whose episode just began (their state is reset). ``state=None``
is the initial state. ``evaluate_policy`` and :mod:`radar_avoid_gym.evaluation`
do this. The state is built only from past observations. Stateless laws
return ``state=None``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar, Optional

import numpy as np

from radar_avoid_gym.dynamics import saturate_norm
from radar_avoid_gym.envs.setup import EnvConfig
from radar_avoid_gym.observation import ObservationLayout

from .avoidance import basic_modification, bin_directions, critical_range, k_avoid, nominal_command

#: Actions are saturated to this norm (a hair below 1 so float32 rounding never exceeds it).
ACTION_NORM_LIMIT = 1.0 - 1e-6
#: How a law reads a radar of several bins (see :class:`Perception`; not the paper's).
BIN_READINGS = ("bearing", "min_range")


@dataclass
class Perception:
    """What a law knows at one step, for a batch of B observations (world frame, SI units).

    ``detected``: an obstacle is in range (range < radar range) in some bin.
    ``r0``: range of the nearest detection (m; the radar range where none), the only
    range the paper's laws use. ``e0``: unit direction of that detection -- the bin's
    centre direction; with the default single bin the radar axis, i.e. the velocity
    direction (the paper's ``r0 = range * v / |v|``). ``r_cr``, ``k``: eqs. 8 and 7.

    Several bins (NOT the paper's: its radar has one bin): with ``bin_reading="bearing"``
    (default) ``r0`` is the nearest bin's range and ``e0`` that bin's centre direction, so the
    bearing feeds eq. 6 and every augmentation built on ``e0`` (the turn ``R(gamma) e0``, eq. 13,
    eqs. 14-15, the sidestep); with ``"min_range"`` ``r0`` is the same and ``e0`` the radar axis,
    which is what a one-bin radar with the same cone reports. With one bin both are the paper's.
    ``v_nom``: eq. 5. ``v_mod``, ``active``: eq. 6 and where it applies; ``critical``: active and
    ``r0 <= r_cr + r_avoid`` (inside the critical range, where ``k = 1``).
    """

    ranges: np.ndarray
    axis: np.ndarray
    velocity: np.ndarray
    speed: np.ndarray
    goal_vector: np.ndarray
    goal_distance: np.ndarray
    altitude: Optional[np.ndarray]
    detected: np.ndarray
    r0: np.ndarray
    e0: np.ndarray
    v_nom: np.ndarray
    r_cr: np.ndarray
    k: np.ndarray
    v_mod: np.ndarray
    active: np.ndarray
    #: rows where the modification is active and the obstacle is within ``r_cr + r_avoid``
    critical: np.ndarray


class ReactivePolicy:
    """Base of every law. Subclasses implement :meth:`_command`.

    :param observation_space: the env's (single) observation space, a Box of the layout's size.
    :param action_space: the env's (single) action space, ``Box(-1, 1, (d,))``.
    :param config: the env's :class:`EnvConfig` (constants only).
    :param seed: seed of the law's generator (``None``: fresh entropy).
    :param r_avoid: preferred minimum distance (m) of eq. 7; default: the env's ``r_avoid``
        (the paper's 1 m).
    :param conservative_r_cr: use the nominal command instead of the velocity in eq. 8
        (the paper's "more conservative estimate"); default False, the printed eq. 8.
    :param bin_reading: how a radar of several bins is read (NOT the paper's, see
        :class:`Perception`): ``"bearing"`` (default, the nearest bin's centre direction is
        ``e0``) or ``"min_range"`` (``e0`` is the radar axis); no effect with one bin.
    """

    #: Registry name of the law.
    name: ClassVar[str] = ""
    #: Dimensions the law supports.
    dims: ClassVar[tuple[int, ...]] = (2, 3)
    #: Columns of the recurrent state (0: stateless).
    state_size: ClassVar[int] = 0

    def __init__(
        self,
        observation_space: Any,
        action_space: Any,
        config: EnvConfig,
        *,
        seed: Optional[int] = None,
        r_avoid: Optional[float] = None,
        conservative_r_cr: bool = False,
        bin_reading: str = "bearing",
    ) -> None:
        if not isinstance(config, EnvConfig):
            raise TypeError(f"config must be an EnvConfig, got {type(config).__name__}")
        self.config = config
        self.dim = config.dim
        if self.dim not in self.dims:
            raise ValueError(f"law {self.name!r} supports dims {self.dims}, not {self.dim}D")
        self.layout = ObservationLayout(config.dim, config.radar.bins, config.radar.range, config.vehicle.v_max)
        obs_shape = tuple(getattr(observation_space, "shape", ()) or ())
        act_shape = tuple(getattr(action_space, "shape", ()) or ())
        if obs_shape != (self.layout.size,):
            raise ValueError(f"observation space shape {obs_shape} does not match the layout size {self.layout.size}")
        if act_shape != (self.dim,):
            raise ValueError(f"action space shape {act_shape} is not ({self.dim},)")
        self.observation_space = observation_space
        self.action_space = action_space
        self.r_avoid = float(config.task.r_avoid if r_avoid is None else r_avoid)
        if not (self.r_avoid >= 0.0 and np.isfinite(self.r_avoid)):
            raise ValueError(f"r_avoid must be a finite number >= 0 m, got {r_avoid!r}")
        self.conservative_r_cr = bool(conservative_r_cr)
        if bin_reading not in BIN_READINGS:
            raise ValueError(f"bin_reading must be one of {BIN_READINGS}, got {bin_reading!r:.80}")
        self.bin_reading = bin_reading
        self._bin_dirs_cache: Optional[np.ndarray] = None
        self.random_draws = 0  # uniforms per row per call; set by laws that draw
        self._seed = seed
        self._rng = np.random.default_rng(seed)

    # ------------------------------------------------------------------ parameters
    @property
    def params(self) -> dict[str, Any]:
        """The law's parameters (for reports): common ones plus those of the subclass."""
        return {"r_avoid": self.r_avoid, "conservative_r_cr": self.conservative_r_cr, "bin_reading": self.bin_reading,
                **self._params()}

    def _params(self) -> dict[str, Any]:
        return {}

    def __repr__(self) -> str:
        args = ", ".join(f"{k}={v!r}" for k, v in self.params.items())
        return f"{type(self).__name__}({self.dim}D, {args})"

    # ------------------------------------------------------------------ randomness
    def reset(self, seed: Optional[int] = None) -> None:
        """Reseed the generator (``seed=None`` keeps the current stream)."""
        if seed is not None:
            self._seed = seed
            self._rng = np.random.default_rng(seed)

    def seed(self, seed: Optional[int] = None) -> None:
        """Alias of :meth:`reset` with a seed."""
        self._seed = seed
        self._rng = np.random.default_rng(seed)

    # ------------------------------------------------------------------ perception
    def perceive(self, observations: np.ndarray) -> Perception:
        """Decode a batch of observations (B, size) and compute eqs. 5-8 for every row."""
        cfg = self.config
        veh, radar = cfg.vehicle, cfg.radar
        o = self.layout.decode(np.asarray(observations, dtype=np.float64).reshape(-1, self.layout.size))
        ranges, axis, vel = o["ranges"], o["radar_axis"], o["velocity"]
        b = len(ranges)
        speed = np.sqrt(np.einsum("ij,ij->i", vel, vel))
        # an obstacle is "detected" in a bin whose range is below the radar range
        seen = ranges < radar.range * (1.0 - 1e-6)
        detected = seen.any(axis=1)
        nearest = np.argmin(np.where(seen, ranges, np.inf), axis=1)
        r0 = np.where(detected, ranges[np.arange(b), nearest], radar.range)
        if radar.bins == 1 or self.bin_reading == "min_range":
            e0 = axis.copy()
        else:
            e0 = bin_directions(axis, radar.bins, radar.half_angle)[np.arange(b), nearest]
        n = np.sqrt(np.einsum("ij,ij->i", e0, e0))
        e0 = e0 / np.where(n > 0, n, 1.0)[:, None]
        v_nom = nominal_command(o["goal_vector"], veh.tau_x, veh.v_max)
        r_cr = critical_range(v_nom if self.conservative_r_cr else vel, e0, veh.a_max)
        k = np.where(detected, k_avoid(r0, r_cr, self.r_avoid), 0.0)
        v_mod, active = basic_modification(v_nom, e0, k, detected)
        p = Perception(
            ranges=ranges,
            axis=axis,
            velocity=vel,
            speed=speed,
            goal_vector=o["goal_vector"],
            goal_distance=o["goal_distance"],
            altitude=o.get("altitude"),
            detected=detected,
            r0=r0,
            e0=e0,
            v_nom=v_nom,
            r_cr=r_cr,
            k=k,
            v_mod=v_mod,
            active=active,
            critical=active & (r0 <= r_cr + self.r_avoid),
        )
        return p

    # ------------------------------------------------------------------ SB3 interface
    def initial_state(self, n: int) -> np.ndarray:
        """The recurrent state (n, state_size) at the start of an episode."""
        return np.zeros((n, self.state_size))

    def _prepare_state(self, state: Any, episode_start: Any, n: int) -> np.ndarray:
        if self.state_size == 0:
            return np.zeros((n, 0))
        if state is None:
            st = self.initial_state(n)
        else:
            st = np.array(state, dtype=np.float64).reshape(n, self.state_size)
        if episode_start is not None:
            starts = np.asarray(episode_start, dtype=bool).reshape(-1)
            if starts.size == 1 and n > 1:
                starts = np.repeat(starts, n)
            if starts.any():
                st[starts] = self.initial_state(int(starts.sum()))
        return st

    def predict(
        self,
        observation: np.ndarray,
        state: Optional[np.ndarray] = None,
        episode_start: Optional[np.ndarray] = None,
        deterministic: bool = False,
    ) -> tuple[np.ndarray, Optional[np.ndarray]]:
        """Actions for one observation (size,) or a batch (N, size), as in SB3.

        :returns: ``(actions, state)``: actions (d,) or (N, d) float32 = v_cmd / v_max with norm < 1;
            the recurrent state (N, state_size) for stateful laws (N = 1 for one observation), else None.
        """
        obs = np.asarray(observation)
        single = obs.ndim == 1
        obs2 = obs.reshape(-1, self.layout.size)
        n = len(obs2)
        st = self._prepare_state(state, episode_start, n)
        draws = self._rng.random((n, self.random_draws)) if self.random_draws else np.zeros((n, 0))
        p = self.perceive(obs2)
        v_cmd, new_state = self._command(p, st, draws)
        v_cmd = np.where(np.isfinite(v_cmd), v_cmd, 0.0)
        actions = saturate_norm(v_cmd / self.config.vehicle.v_max, ACTION_NORM_LIMIT).astype(np.float32)
        out_state = new_state if self.state_size else None
        return (actions[0] if single else actions), out_state

    def __call__(self, observation: np.ndarray) -> np.ndarray:
        """The action for an observation (stateless use; stateful laws start from the initial state)."""
        return self.predict(observation)[0]

    def _command(self, p: Perception, state: np.ndarray, draws: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Velocity commands (B, d) in m/s and the new state (B, state_size)."""
        raise NotImplementedError
