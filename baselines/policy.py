"""The base class of the scripted laws: an SB3-style ``predict`` on top of the radar observation.

A law sees only the observation (decoded with
:class:`~radar_avoid_gym.observation.ObservationLayout`) and constants of the
env's :class:`~radar_avoid_gym.envs.setup.EnvConfig` (v_max, a_max, tau_v,
tau_x, dt, r_avoid, the radar's range, FOV and bins). It never reads the env's
state or world.

``predict(observation, state=None, episode_start=None, deterministic=False)``
follows Stable-Baselines3: one observation (size,) gives one action (d,), a
batch (N, size) gives (N, d), in one call, so SB3's
``evaluate_policy`` runs a law unchanged. The action is ``v_cmd / v_max``
(the env's action), norm-saturated below 1, so a law never commands a speed
above v_max; a non-finite command entry (a garbage observation) becomes 0.

Compiled laws. The package's laws name a compiled command (``law_kernel``, a code
of :mod:`.kernels`): ``predict`` prepares the state and the random draws and makes
one compiled call that decodes the observations, computes eqs. 5-8 and the law's
command row by row, and saturates the actions -- the same code for a batch and for
a single observation (a few microseconds for one decision). A law written in numpy
subclasses :class:`ReactivePolicy` and overrides :meth:`ReactivePolicy._command`
(``p``, a :class:`Perception` from the compiled :meth:`ReactivePolicy.perceive`);
a subclass of a compiled law that overrides ``_command`` takes that path too and
can call ``super()._command(p, state, draws)``, which runs the compiled command on ``p``.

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

from radar_avoid_gym.envs.setup import EnvConfig
from radar_avoid_gym.observation import ObservationLayout

from . import kernels
from .avoidance import bin_centre_angles
from .kernels import ACTION_NORM_LIMIT  # noqa: F401 (re-exported: the actions' norm bound)

#: An empty state or draw table, for the compiled laws without one.
_NO_COLUMNS = np.zeros((0, 0))
#: How a law reads a radar of several bins (see :class:`Perception`; not the paper's).
#: The order is that of the kernel's ``bin_reading`` codes; each reading is a branch of
#: :func:`.kernels.perceive`.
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
    #: The law's compiled command (a law code of :mod:`.kernels`); None: a numpy law that
    #: implements :meth:`_command`.
    law_kernel: ClassVar[Optional[int]] = None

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
        self._obs_size = self.layout.size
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
        self.random_draws = 0  # uniforms per row per call; set by laws that draw
        self._seed = seed
        self._rng = np.random.default_rng(seed)

    # ------------------------------------------------------------------ parameters
    @property
    def params(self) -> dict[str, Any]:
        """The law's parameters (for reports): common ones plus those of the subclass."""
        return {
            "r_avoid": self.r_avoid,
            "conservative_r_cr": self.conservative_r_cr,
            "bin_reading": self.bin_reading,
            **self._params(),
        }

    def _params(self) -> dict[str, Any]:
        return {}

    def _kernel_params(self) -> dict[str, float]:
        """The law's entries of the kernel's parameter vector (:class:`.kernels.Params` names)."""
        return {}

    def __setattr__(self, name: str, value: Any) -> None:
        # a changed parameter rebuilds the compiled call's arguments at the next decision
        object.__setattr__(self, name, value)
        if not name.startswith("_"):
            object.__setattr__(self, "_kernel_cache", None)

    def _kernel_args(self) -> tuple[bool, np.ndarray, np.ndarray, np.ndarray]:
        """``(compiled, prm, cols, bin_cs)``: whether ``predict`` runs the compiled law, and the
        kernels' parameter vector, observation columns and bin table (built once, see
        :mod:`.kernels`)."""
        args = self.__dict__.get("_kernel_cache")
        if args is None:
            cfg = self.config
            veh, radar = cfg.vehicle, cfg.radar
            prm = kernels.param_vector(
                v_max=veh.v_max,
                a_max=veh.a_max,
                tau_v=veh.tau_v,
                tau_x=veh.tau_x,
                dt=veh.dt,
                radar_range=radar.range,
                r_avoid=self.r_avoid,
                conservative_r_cr=self.conservative_r_cr,
                bin_reading=BIN_READINGS.index(self.bin_reading),
                **self._kernel_params(),
            )
            psi = bin_centre_angles(radar.bins, radar.half_angle)
            bin_cs = np.ascontiguousarray(np.stack([np.cos(psi), np.sin(psi)], axis=1))
            compiled = self.law_kernel is not None and type(self)._command is ReactivePolicy._command
            args = (compiled, prm, kernels.column_vector(self.layout), bin_cs)
            object.__setattr__(self, "_kernel_cache", args)
        return args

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
        """Decode a batch of observations (B, size) and compute eqs. 5-8 for every row (compiled)."""
        _, prm, cols, bin_cs = self._kernel_args()
        pc = kernels.perceive(self._rows(observations), cols, prm, bin_cs)
        fields = pc._asdict()
        if self.dim == 2:
            fields["altitude"] = None
        return Perception(**fields)

    def _rows(self, observations: Any) -> np.ndarray:
        """Observations as a C-contiguous float64 array (B, size)."""
        return np.ascontiguousarray(observations, dtype=np.float64).reshape(-1, self._obs_size)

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
        if episode_start is not None and np.count_nonzero(episode_start):
            starts = np.asarray(episode_start, dtype=bool).reshape(-1)
            if starts.size == 1 and n > 1:
                starts = np.repeat(starts, n)
            st[starts] = self.initial_state(int(np.count_nonzero(starts)))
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
        rows = np.ascontiguousarray(observation, dtype=np.float64)
        single = rows.ndim == 1
        rows = rows.reshape(-1, self._obs_size)
        n = len(rows)
        compiled, prm, cols, bin_cs = self._kernel_args()
        # the compiled laws never read the state or draws they do not have: no (n, 0) arrays for them
        st = self._prepare_state(state, episode_start, n) if self.state_size or not compiled else _NO_COLUMNS
        if self.random_draws:
            draws = self._rng.random((n, self.random_draws))
        else:
            draws = _NO_COLUMNS if compiled else np.zeros((n, 0))
        if compiled:
            actions, st = kernels.decide(self.law_kernel, rows, st, draws, cols, prm, bin_cs)
        else:
            v_cmd, st = self._command(self.perceive(rows), st, draws)
            v_cmd = np.ascontiguousarray(v_cmd, dtype=np.float64).reshape(n, self.dim)
            actions = kernels.actions(v_cmd, prm[kernels.P.v_max])
        return (actions[0] if single else actions), (st if self.state_size else None)

    def __call__(self, observation: np.ndarray) -> np.ndarray:
        """The action for an observation (stateless use; stateful laws start from the initial state)."""
        return self.predict(observation)[0]

    def _command(self, p: Perception, state: np.ndarray, draws: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Velocity commands (B, d) in m/s (world frame) and the new state (B, state_size).

        A numpy law overrides this. For a compiled law (``law_kernel`` set) this runs the
        compiled command on ``p``; ``state`` is not modified (the new state is a copy).
        """
        if self.law_kernel is None:
            raise NotImplementedError(f"{type(self).__name__} implements neither _command nor law_kernel")
        _, prm, _, _ = self._kernel_args()
        b = len(p.r0)
        pc = kernels.Percept(
            *(
                np.zeros(b)
                if name == "altitude" and p.altitude is None
                else np.ascontiguousarray(
                    getattr(p, name), dtype=bool if name in ("detected", "active", "critical") else np.float64
                )
                for name in kernels.Percept._fields
            )
        )
        st = np.array(state, dtype=np.float64).reshape(b, self.state_size)
        dr = np.ascontiguousarray(draws, dtype=np.float64)
        dr = dr if dr.ndim == 2 else dr.reshape(b, -1)
        return kernels.commands(self.law_kernel, pc, st, dr, prm), st
