"""The paper's avoidance laws as scripted policies (see :mod:`.policy` for the interface).

Every law except ``nominal`` starts from the basic velocity-command
modification, eqs. 6-8 (with the errata listed in ``docs/paper.md``: the dot
product in eq. 6 uses ``e0``, not ``r0``; eq. 9 reads ``v_cmd = v_mod + v_c``),
and adds a command augmentation ``v_c``. The command is finally saturated to
v_max.

Choices the paper leaves open, made here (each is a parameter; the success
rates quoted were measured with :mod:`radar_avoid_gym.evaluation` on the
default fields, 10 or 16 seeds, and can be rerun with it):

* ``v_mag`` of the turn augmentations (the paper only asks ``v_mag < v_max``):
  ``0.95 v_max``. At rest in front of an obstacle (the radar axis frozen on it)
  eq. 6 leaves the nominal command's component across ``e0``, of size
  ``|v_nom| sin(phi)`` (phi: angle between the goal and the obstacle direction);
  a turn of size ``v_mag`` cancels it when ``sin(phi) = v_mag / v_max`` and the
  vehicle stalls for good. The larger ``v_mag``, the narrower that band: over 16
  seeds of the default forest the 2D turn reached the goal in 56 % of the runs at
  0.8 v_max and in 94 % at 0.95 v_max (19 % at 0.5 v_max applied on every detection).
* ``v_mag`` of the random kick: ``0.5 v_max`` (it acts for one step: the speed is
  above v_min after it, so the magnitude hardly matters).
* when the turn augmentations apply (``apply``), per dimension:

  - 2D ``turn``: ``"k_avoid"``, on every step where eq. 6 acts, scaled by eq. 6's own
    gain ``k_avoid``. The default forest puts about 0.8 trees in the 15 m, 40 deg
    sector at any time; at full size on every detection ("modification", the
    literal reading of eq. 11) distant trees keep deflecting the heading to the
    stall angle above (16 seeds: 19 % success at 0.5 v_max, 0 % at 0.95 v_max,
    against 94 % with "k_avoid" at 0.95 v_max). The paper's combined law uses the
    turn "when farther than r_cr + r_avoid", so the turn does act before the
    critical range, as "k_avoid" does.
  - 3D ``turn`` and ``perpendicular``: ``"modification"`` (literal). At cruise
    altitude few obstacles are in the cone and they are large (buildings,
    spheres); a full-size sidestep as soon as one is seen clears them, a
    k-scaled one starts too late and stalls against the face (10 seeds of the
    fig. 8 field: perpendicular 90 % against 70 %; the cone turn 100 % / 90 % at
    densities 0.5 / 2 against 80 % / 50 %).
  - ``combined``: ``"k_avoid"`` for its turn part (see its docstring).

  ``"critical"`` (only inside r_cr + r_avoid) and ``"slow"`` (below v_min, like
  the random kick) are the other choices.
* when the random kick applies: below ``v_min`` *and* with an obstacle in
  range (``require_detection``), so the vehicle at rest at its start is not kicked.
* the radar at hover: the env keeps the last axis when |v| < 0.05 m/s, so a law
  that has braked to a stop still looks at the obstacle it braked for (the laws
  take ``e0`` = that axis); but once the vehicle climbs the axis points up and the
  obstacle leaves the FOV at once. ``climb`` therefore climbs a fixed step
  (``climb_step``) per stop and then continues; if the obstacle is still ahead it
  is seen again within the critical range, and the law stops and climbs again.
* "decelerate to a stop" brakes with full authority (|a| = a_max, deadbeat, see
  :func:`.avoidance.brake_command`) once the obstacle is within the critical
  range ``r_cr + r_avoid``, so the vehicle stops about ``r_avoid`` short of it.

Every law here is compiled (:mod:`.kernels`: one command per law, looping over rows, for a
batch and for a single observation alike); the classes validate and hold the parameters.

Known limits of the laws as the paper states them (not bugs): with one radar bin
the obstacle is reported along the velocity, so near an obstacle the reported
direction swings with the velocity and eq. 6 (which only removes the command's
component along it, leaving the approach speed to decay with tau_v) lets the
vehicle creep closer in small steps -- the random law can touch a tree this way
(the paper's 0.4 m miss distance is the benign end of it); and the turn laws can
stall against long obstacles (walls, buildings) as explained above.
"""

from __future__ import annotations

import math
from typing import Any, Optional

import numpy as np

from . import kernels
from .avoidance import cone_direction_max_z, cycle_speed, perpendicular_direction, rotate_2d
from .kernels import BRAKE, CRUISE, MANOEUVRE  # noqa: F401 (the phases, state column 0)
from .policy import Perception, ReactivePolicy

#: Default magnitude of the random kick and of the climb rate, as a fraction of v_max.
V_MAG_FRACTION = 0.5
#: Default magnitude of the turn augmentations, as a fraction of v_max (the paper: v_mag < v_max).
TURN_V_MAG_FRACTION = 0.95
#: The paper's speed below which the random augmentation acts (Section V), m/s.
V_MIN = 0.1

#: When a turn augmentation acts: with eq. 6 ("modification"), with eq. 6 scaled by k_avoid,
#: only inside the critical range, or only below v_min ("slow"). The order is that of the
#: kernel's ``apply`` codes.
APPLY_MODES = ("modification", "k_avoid", "critical", "slow")


def _positive(name: str, value: Any, hi: float = math.inf, unit: str = "") -> float:
    v = float(value)
    if not (0.0 < v <= hi) or not math.isfinite(v):
        raise ValueError(f"{name} must be in (0, {hi:g}] {unit}, got {value!r}".rstrip())
    return v


def _gamma(value: Any) -> float:
    g = float(value)
    if not 0.0 < g <= 180.0:
        raise ValueError(f"gamma_deg must be in (0, 180] deg, got {value!r}")
    return g


def _choice(name: str, value: Any, allowed: tuple[str, ...]) -> str:
    if value not in allowed:
        raise ValueError(f"{name} must be one of {allowed}, got {value!r}")
    return value


class _Augmented(ReactivePolicy):
    """Shared parameters of the laws with a magnitude ``v_mag`` and a minimum speed ``v_min``."""

    #: default ``v_mag`` as a fraction of v_max
    v_mag_fraction: float = V_MAG_FRACTION

    def __init__(self, *args: Any, v_mag: Optional[float] = None, v_min: float = V_MIN, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        v_max = self.config.vehicle.v_max
        self.v_mag = _positive("v_mag", self.v_mag_fraction * v_max if v_mag is None else v_mag, v_max, "m/s")
        if self.v_mag >= v_max:
            raise ValueError(
                f"v_mag must be below v_max = {v_max:g} m/s (the paper: v_mag < v_max), got {self.v_mag:g}"
            )
        self.v_min = _positive("v_min", v_min, v_max, "m/s")

    def _params(self) -> dict[str, Any]:
        return {"v_mag": self.v_mag, "v_min": self.v_min}

    def _kernel_params(self) -> dict[str, float]:
        return {"v_mag": self.v_mag, "v_min": self.v_min}


# ---------------------------------------------------------------------------- both dimensions
class NominalLaw(ReactivePolicy):
    """``nominal``: the tracking law of eq. 5 with no avoidance at all (the reference).

    ``v_cmd = sat((x_f - x) / tau_x, v_max)``; the env adds ``a = sat((v_cmd - v) / tau_v, a_max)``.
    Errata followed: eq. 4 (the velocity loop) is missing from the print; ``docs/paper.md`` gives it
    as above, and the env implements it.
    """

    name = "nominal"
    law_kernel = kernels.NOMINAL


class BasicLaw(ReactivePolicy):
    """``basic``: the basic velocity-command modification alone, eqs. 6-8, ``v_c = 0``.

    Not one of the paper's laws (eq. 9 says ``v_c`` keeps the command from staying
    zero): it stalls in front of any obstacle straight on its way. Kept as the
    common part of every law, to measure what the augmentations add.
    Errata followed: eq. 6 with ``e0`` in the dot product; eq. 8 with ``v . e0``
    clipped at 0.
    """

    name = "basic"
    law_kernel = kernels.BASIC


class RandomLaw(_Augmented):
    """``random``: eqs. 6-8 plus the random augmentation of eq. 10 (2D) or its 3D analogue.

    ``v_cmd = v_mod + v_c``; ``v_c = v_mag n`` with ``n`` a uniformly random unit vector
    (in the plane in 2D, on the sphere in 3D), drawn afresh on every step where
    ``|v| < v_min`` (the paper's 0.1 m/s) -- and, by default, an obstacle is in range
    (``require_detection=True``: the augmentation exists to break a stall at an
    obstacle; without the condition the vehicle would be kicked at its start, at rest).
    Errata followed: eq. 6 with ``e0``; eq. 9 as ``v_mod + v_c``.

    :param v_mag: magnitude (m/s), default ``0.5 v_max``.
    :param v_min: speed below which the kick acts (m/s), default 0.1.
    :param require_detection: kick only with an obstacle in range (default True).
    """

    name = "random"
    law_kernel = kernels.RANDOM

    def __init__(self, *args: Any, require_detection: bool = True, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.require_detection = bool(require_detection)
        self.random_draws = 1 if self.dim == 2 else 2

    def _params(self) -> dict[str, Any]:
        return {**super()._params(), "require_detection": self.require_detection}

    def _kernel_params(self) -> dict[str, float]:
        return {**super()._kernel_params(), "require_detection": self.require_detection}


class _TurnBase(_Augmented):
    """A turn augmentation ``v_c = v_mag * direction(e0)`` applied per ``apply``."""

    v_mag_fraction = TURN_V_MAG_FRACTION
    #: default of ``apply`` (see the module docstring for the reason per dimension)
    default_apply = "k_avoid"

    def __init__(self, *args: Any, apply: Optional[str] = None, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.apply = _choice("apply", self.default_apply if apply is None else apply, APPLY_MODES)

    def _params(self) -> dict[str, Any]:
        return {**super()._params(), "apply": self.apply}

    def _kernel_params(self) -> dict[str, float]:
        return {**super()._kernel_params(), "apply": APPLY_MODES.index(self.apply)}

    def direction(self, p: Perception) -> np.ndarray:
        """Unit direction (B, d) of the augmentation for the perception ``p`` (numpy, for
        inspection: the compiled command computes the same)."""
        raise NotImplementedError


# ---------------------------------------------------------------------------- 2D
class Turn2DLaw(_TurnBase):
    """``turn`` (2D): eqs. 6-8 plus the systematic turn of eqs. 11-12.

    ``v_c = v_mag R(gamma) e0`` with the paper's ``R = [[cos g, sin g], [-sin g, cos g]]``.
    Convention (``docs/paper.md``: the printed text contradicts itself): a *right* turn is
    clockwise seen from above (x east, y north, z up) and is the paper's matrix with
    ``g = +gamma``; ``direction="left"`` uses ``g = -gamma``. Default: ``gamma = 90``
    deg to the right, as in figs. 6 and 7 (the paper asks ``gamma > theta``, the FOV).

    Errata followed: eq. 6 with ``e0``; eq. 9 as ``v_mod + v_c``; the rotation sign as above.

    :param gamma_deg: turn angle (deg), in (0, 180], default 90.
    :param direction: ``"right"`` (default, clockwise) or ``"left"``.
    :param v_mag: magnitude (m/s), default ``0.95 v_max`` (see the module docstring).
    :param apply: when ``v_c`` acts: ``"k_avoid"`` (default: with eq. 6, scaled by its gain),
        ``"modification"`` (at full size whenever eq. 6 acts), ``"critical"`` (only inside
        ``r_cr + r_avoid``) or ``"slow"`` (only below ``v_min``, like the random kick).
    """

    name = "turn"
    dims = (2,)
    law_kernel = kernels.TURN_2D

    def __init__(self, *args: Any, gamma_deg: float = 90.0, direction: str = "right", **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.gamma_deg = _gamma(gamma_deg)
        self.turn_direction = _choice("direction", direction, ("right", "left"))
        self._g = math.radians(self.gamma_deg) * (1.0 if self.turn_direction == "right" else -1.0)

    def _params(self) -> dict[str, Any]:
        return {**super()._params(), "gamma_deg": self.gamma_deg, "direction": self.turn_direction}

    def _kernel_params(self) -> dict[str, float]:
        return {**super()._kernel_params(), "cos_gamma": np.cos(self._g), "sin_gamma": np.sin(self._g)}

    def direction(self, p: Perception) -> np.ndarray:
        return rotate_2d(p.e0, self._g)


class Safe2DLaw(ReactivePolicy):
    """``safe`` (2D): eqs. 6-8, then decelerate to a stop within the critical range and move
    perpendicular with full authority (Section III, method 3).

    Phases (kept in the recurrent state ``[phase, dx, dy, travelled]``):

    1. cruise: ``v_cmd = v_mod`` (eq. 6). When the obstacle is in sight (eq. 6 active) and
       within the critical range ``|r0| <= r_cr + r_avoid`` -> brake.
    2. brake: decelerate at ``a_max`` to rest (:func:`.avoidance.brake_command`); stopping
       from inside ``r_cr + r_avoid`` leaves about ``r_avoid`` to the obstacle. Once
       ``|v| < v_min`` -> sidestep, direction ``d = R(gamma) e0`` (eq. 12's matrix, right =
       clockwise as in ``turn``; the radar axis is still on the obstacle at rest).
    3. sidestep: ``v_cmd = v_max d`` (full authority) until the vehicle has moved
       ``evade_distance`` (summed ``|v| dt``); then cruise again. An obstacle straight
       ahead on the sidestep (within its critical range) starts a new brake.

    The paper gives no sidestep length: ``evade_distance`` defaults to 4 m, so that a tree
    met head on about 1 m ahead is some 75 deg off the heading when the vehicle turns back
    to the goal, well outside the 40 deg FOV (over 8 forest seeds 2 m gave a median
    least clearance of 0.78 m and 4 m 0.89 m, both always reaching the goal).
    Errata followed: eq. 6 with ``e0``; eq. 8 with ``v . e0`` clipped at 0; the rotation
    sign of ``turn``.

    :param gamma_deg: sidestep angle (deg), default 90 (the paper's perpendicular).
    :param direction: ``"right"`` (default) or ``"left"``.
    :param evade_distance: sidestep length (m), default 4.
    :param v_min: speed (m/s) taken as stopped, default 0.1.
    """

    name = "safe"
    dims = (2,)
    state_size = 4
    law_kernel = kernels.SAFE_2D

    def __init__(
        self,
        *args: Any,
        gamma_deg: float = 90.0,
        direction: str = "right",
        evade_distance: Optional[float] = None,
        v_min: float = V_MIN,
        **kwargs: Any,
    ) -> None:
        super().__init__(*args, **kwargs)
        self.gamma_deg = _gamma(gamma_deg)
        self.turn_direction = _choice("direction", direction, ("right", "left"))
        self._g = math.radians(self.gamma_deg) * (1.0 if self.turn_direction == "right" else -1.0)
        self.evade_distance = _positive("evade_distance", 4.0 if evade_distance is None else evade_distance, 1e3, "m")
        self.v_min = _positive("v_min", v_min, self.config.vehicle.v_max, "m/s")

    def _params(self) -> dict[str, Any]:
        return {
            "gamma_deg": self.gamma_deg,
            "direction": self.turn_direction,
            "evade_distance": self.evade_distance,
            "v_min": self.v_min,
        }

    def _kernel_params(self) -> dict[str, float]:
        return {
            "cos_gamma": np.cos(self._g),
            "sin_gamma": np.sin(self._g),
            "evade_distance": self.evade_distance,
            "v_min": self.v_min,
        }


# ---------------------------------------------------------------------------- 3D
class ConeTurn3DLaw(_TurnBase):
    """``turn`` (3D): eqs. 6-8 plus ``v_c = v_mag e0_gamma`` with ``e0_gamma`` from eq. 13:
    the direction at angle ``gamma`` from the obstacle direction ``e0`` with the largest z.

    Eq. 13 is garbled in print; the form of ``docs/paper.md`` is used:
    ``e0_gamma = cos(gamma) e0 + sin(gamma) (z - e0z e0) / sqrt(1 - e0z^2)``. Where ``e0``
    is vertical (no maximisation possible) the horizontal goal direction takes the place
    of ``(z - e0z e0) / sqrt(1 - e0z^2)``.

    The paper gives no gamma for this law: the default 90 deg makes ``e0_gamma``
    perpendicular to the obstacle line and as steep as possible -- a pull-up over the
    obstacle (for a horizontal ``e0`` it is straight up); any gamma > theta (40 deg) keeps
    the augmentation from pushing toward the obstacle.

    Errata followed: eq. 13 as in ``docs/paper.md``; eq. 6 with ``e0``; eq. 9 as ``v_mod + v_c``.

    :param gamma_deg: cone half-angle (deg), in (0, 180], default 90.
    :param v_mag: magnitude (m/s), default ``0.95 v_max``.
    :param apply: as for the 2D ``turn``; default ``"modification"`` (the literal eq. 11 in 3D,
        see the module docstring).
    """

    name = "turn"
    dims = (3,)
    default_apply = "modification"
    law_kernel = kernels.CONE_3D

    def __init__(self, *args: Any, gamma_deg: float = 90.0, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.gamma_deg = _gamma(gamma_deg)

    def _params(self) -> dict[str, Any]:
        return {**super()._params(), "gamma_deg": self.gamma_deg}

    def _kernel_params(self) -> dict[str, float]:
        g = math.radians(self.gamma_deg)
        return {**super()._kernel_params(), "cos_gamma": np.cos(g), "sin_gamma": np.sin(g)}

    def direction(self, p: Perception) -> np.ndarray:
        return cone_direction_max_z(p.e0, math.radians(self.gamma_deg), p.goal_vector)


class Perpendicular3DLaw(_TurnBase):
    """``perpendicular`` (3D): eqs. 6-8 plus eqs. 14-15, ``v_c = v_mag (e0_gamma x e0) / |e0_gamma x e0|``
    with ``e0_gamma`` from eq. 13 (the paper's fig. 8, gamma = 40 deg).

    The direction is horizontal and perpendicular to ``e0``; with the cross product in
    eq. 15's order it is on the left of ``e0`` (counter-clockwise seen from above: fig. 8's
    "systematic ccw turn"), and it does not depend on gamma in (0, 180) deg, which only
    sets the sign (see :mod:`.avoidance`). ``direction="cw"`` flips it.

    Errata followed: eq. 13 as in ``docs/paper.md``; eq. 6 with ``e0``; eq. 9 as ``v_mod + v_c``.

    :param gamma_deg: eq. 13's angle (deg), default 40 (fig. 8).
    :param direction: ``"ccw"`` (default, the paper's) or ``"cw"``.
    :param v_mag: magnitude (m/s), default ``0.95 v_max``.
    :param apply: as for the 2D ``turn``; default ``"modification"``: ``v_c`` at full size
        whenever eq. 6 acts (the literal eq. 14, see the module docstring).
    """

    name = "perpendicular"
    dims = (3,)
    default_apply = "modification"
    law_kernel = kernels.PERPENDICULAR_3D

    def __init__(self, *args: Any, gamma_deg: float = 40.0, direction: str = "ccw", **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        g = _gamma(gamma_deg)
        if g >= 180.0:
            raise ValueError("gamma_deg must be below 180 deg for eq. 15 (the cross product vanishes)")
        self.gamma_deg = g
        self.turn_direction = _choice("direction", direction, ("ccw", "cw"))

    def _params(self) -> dict[str, Any]:
        return {**super()._params(), "gamma_deg": self.gamma_deg, "direction": self.turn_direction}

    def _kernel_params(self) -> dict[str, float]:
        g = math.radians(self.gamma_deg)
        return {
            **super()._kernel_params(),
            "cos_gamma": np.cos(g),
            "sin_gamma": np.sin(g),
            "ccw": self.turn_direction == "ccw",
        }

    def direction(self, p: Perception) -> np.ndarray:
        return perpendicular_direction(p.e0, math.radians(self.gamma_deg), self.turn_direction == "ccw", p.goal_vector)


class Climb3DLaw(ReactivePolicy):
    """``climb`` (3D): eqs. 6-8, then decelerate to hover, climb, continue (Section IV).

    Phases (recurrent state ``[phase, z_start]``):

    1. cruise: ``v_cmd = v_mod`` (eq. 6). Obstacle in sight (eq. 6 active) within the
       critical range ``|r0| <= r_cr + r_avoid`` -> brake.
    2. brake: decelerate at ``a_max`` to hover (:func:`.avoidance.brake_command`); at
       ``|v| < v_min`` -> climb, remembering the altitude.
    3. climb: ``v_cmd = v_climb z`` until the altitude has grown by ``climb_step``, then
       cruise toward the goal again. An obstacle above within its critical range ends
       the climb early.

    "Climb until the obstacle leaves the FOV": the radar follows the velocity, so it looks
    up as soon as the climb starts and cannot watch the obstacle. The law climbs a fixed
    ``climb_step`` instead and looks again by continuing: if the obstacle is still in the
    way it is seen within the critical range and the law stops and climbs again, so the
    vehicle climbs in steps until the obstacle is below the FOV.
    Errata followed: eq. 6 with ``e0``; eq. 8 with ``v . e0`` clipped at 0.

    :param v_climb: climb rate (m/s), default ``0.5 v_max``.
    :param climb_step: altitude gained per stop (m), default ``2 r_avoid`` (2 m, at least 0.5 m).
    :param v_min: speed (m/s) taken as hover, default 0.1.
    """

    name = "climb"
    dims = (3,)
    state_size = 2
    law_kernel = kernels.CLIMB_3D

    def __init__(
        self,
        *args: Any,
        v_climb: Optional[float] = None,
        climb_step: Optional[float] = None,
        v_min: float = V_MIN,
        **kwargs: Any,
    ) -> None:
        super().__init__(*args, **kwargs)
        v_max = self.config.vehicle.v_max
        self.v_climb = _positive("v_climb", V_MAG_FRACTION * v_max if v_climb is None else v_climb, v_max, "m/s")
        default = max(2.0 * self.r_avoid, 0.5)
        self.climb_step = _positive("climb_step", default if climb_step is None else climb_step, 100.0, "m")
        self.v_min = _positive("v_min", v_min, v_max, "m/s")

    def _params(self) -> dict[str, Any]:
        return {"v_climb": self.v_climb, "climb_step": self.climb_step, "v_min": self.v_min}

    def _kernel_params(self) -> dict[str, float]:
        return {"v_climb": self.v_climb, "climb_step": self.climb_step, "v_min": self.v_min}


class Combined3DLaw(Climb3DLaw):
    """``combined`` (3D): the turn augmentation beyond the critical range, decelerate-hover-climb
    inside it (Section IV, last paragraph: "a control law that guarantees safety").

    Cruise: ``v_cmd = v_mod + k_avoid v_mag dir(e0)`` (see ``apply``) while the obstacle is in sight (eq. 6 active)
    and farther than ``r_cr + r_avoid``; closer, the phases of ``climb`` (brake to hover,
    climb ``climb_step``, continue). ``augmentation`` picks the turn: ``"perpendicular"``
    (eqs. 14-15, the paper's 3D example, default -- a horizontal sidestep that suits
    tall obstacles, while the climb handles what is met head on) or ``"cone"`` (eq. 13).

    :param augmentation: ``"perpendicular"`` (default) or ``"cone"``.
    :param gamma_deg: eq. 13's angle (deg), default 40 (perpendicular) or 90 (cone).
    :param direction: ``"ccw"`` (default) or ``"cw"`` (perpendicular only).
    :param v_mag: turn magnitude (m/s), default ``0.95 v_max``.
    :param apply: ``"k_avoid"`` (default: the turn scaled by eq. 7's gain) or ``"modification"``
        (full size while in sight beyond the critical range). Over 10 seeds of the mixed field
        (0, 35, 20) -> (100, 100, 20): 90 % / 90 % success at densities 0.5 / 2 with
        ``"k_avoid"``, 100 % / 10 % with ``"modification"``.
    :param v_climb, climb_step, v_min: as for ``climb``.

    Errata followed: those of ``climb`` and of ``perpendicular`` / ``turn``.
    """

    name = "combined"
    law_kernel = kernels.COMBINED_3D

    def __init__(
        self,
        *args: Any,
        augmentation: str = "perpendicular",
        gamma_deg: Optional[float] = None,
        direction: str = "ccw",
        v_mag: Optional[float] = None,
        apply: str = "k_avoid",
        **kwargs: Any,
    ) -> None:
        super().__init__(*args, **kwargs)
        self.augmentation = _choice("augmentation", augmentation, ("perpendicular", "cone"))
        self.apply = _choice("apply", apply, ("modification", "k_avoid"))
        default = 40.0 if self.augmentation == "perpendicular" else 90.0
        self.gamma_deg = _gamma(default if gamma_deg is None else gamma_deg)
        self.turn_direction = _choice("direction", direction, ("ccw", "cw"))
        v_max = self.config.vehicle.v_max
        self.v_mag = _positive("v_mag", TURN_V_MAG_FRACTION * v_max if v_mag is None else v_mag, v_max, "m/s")
        if self.v_mag >= v_max:
            raise ValueError(f"v_mag must be below v_max = {v_max:g} m/s, got {self.v_mag:g}")

    def _params(self) -> dict[str, Any]:
        return {
            **super()._params(),
            "augmentation": self.augmentation,
            "gamma_deg": self.gamma_deg,
            "direction": self.turn_direction,
            "v_mag": self.v_mag,
            "apply": self.apply,
        }

    def _kernel_params(self) -> dict[str, float]:
        g = math.radians(self.gamma_deg)
        return {
            **super()._kernel_params(),
            "cone": self.augmentation == "cone",
            "cos_gamma": np.cos(g),
            "sin_gamma": np.sin(g),
            "ccw": self.turn_direction == "ccw",
            "v_mag": self.v_mag,
            "apply": APPLY_MODES.index(self.apply),
        }

    def direction(self, p: Perception) -> np.ndarray:
        """Unit direction (B, 3) of the turn for the perception ``p`` (numpy, for inspection)."""
        g = math.radians(self.gamma_deg)
        if self.augmentation == "perpendicular":
            return perpendicular_direction(p.e0, g, self.turn_direction == "ccw", p.goal_vector)
        return cone_direction_max_z(p.e0, g, p.goal_vector)


# ---------------------------------------------------------------------------- variants (not the paper's)
class TurnFollow2DLaw(Turn2DLaw):
    """``turn_follow`` (2D) -- NOT one of the paper's laws: the systematic turn with a magnitude
    that escapes the turn law's rest point.

    The paper's ``turn`` comes to rest wherever eq. 6's leftover, the part of the nominal
    command across ``e0`` (size ``v_max sin(phi)``, phi the angle between the goal direction
    and ``e0``), points against the turn direction ``d = R(gamma) e0`` and equals its size:
    ``sin(phi*) = v_mag / v_max``. This variant adds to the turn exactly the opposing part of
    that leftover: ``v_c = gain (v_mag + max(0, -(v_mod . d))) d``, so
    ``v_cmd . d >= gain v_mag > 0`` wherever eq. 6 acts -- the command can no longer cancel.
    Every other choice is the paper's ``turn`` (same parameters and defaults).
    Errata followed: those of ``turn`` (eq. 6 with ``e0``, eq. 9 as ``v_mod + v_c``, the rotation sign).
    """

    name = "turn_follow"
    paper = False
    law_kernel = kernels.TURN_FOLLOW_2D


class RandomCycleLaw(RandomLaw):
    """``random_cycle`` (2D, 3D) -- NOT one of the paper's laws: the random augmentation made to
    fire in the sampled loop's cycle, which removes the creep.

    Sampled every ``dt``, eqs. 6-8 settle near an obstacle ahead into a period-2 zig-zag: the
    velocity alternates between ``+-theta`` about the nominal command with speed
    ``s = v_max h sin(theta) / sqrt(2h - h^2)`` (``h = dt / tau_v``, ``tan(2 theta) =
    sqrt(2h - h^2) / (1 - h)``, :func:`.avoidance.cycle_speed`): 0.154 m/s at dt = 0.05 s,
    above the paper's v_min = 0.1 m/s, so the paper's kick never fires while the cycle's mean
    velocity ``s cos(theta)`` carries the vehicle into the obstacle (the creep). Three changes,
    each needed at dt = 0.05 s:

    * the kick fires below ``v_trigger = max(v_min, cycle_margin * s)`` (default margin 1.25);
    * its direction is drawn away from the obstacle (``n . e0 <= 0``, else ``n`` is mirrored);
    * it is held for ``hold`` seconds (default ``tau_v``), so that it changes the velocity by
      about ``v_mag`` and not by ``h v_mag``; the kick and its remaining time are the state.

    Every other choice is the paper's ``random``. At dt <= 0.03 s (``s < v_min``) the
    trigger is the paper's.
    Errata followed: those of ``random`` (eq. 6 with ``e0``, eq. 9 as ``v_mod + v_c``).

    :param cycle_margin: factor (> 1) on the cycle speed, default 1.25.
    :param hold: kick duration (s), default ``tau_v``.
    """

    name = "random_cycle"
    paper = False
    law_kernel = kernels.RANDOM_CYCLE

    def __init__(self, *args: Any, cycle_margin: float = 1.25, hold: Optional[float] = None, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.cycle_margin = float(cycle_margin)
        if not (self.cycle_margin > 1.0 and math.isfinite(self.cycle_margin)):
            raise ValueError(f"cycle_margin must be a finite number > 1, got {cycle_margin!r}")
        veh = self.config.vehicle
        self.hold = _positive("hold", veh.tau_v if hold is None else hold, 100.0, "s")
        self.v_trigger = max(self.v_min, self.cycle_margin * cycle_speed(veh.dt, veh.tau_v, veh.v_max))
        self.state_size = self.dim + 1  # remaining kick time (s), kick direction

    def _params(self) -> dict[str, Any]:
        return {**super()._params(), "cycle_margin": self.cycle_margin, "hold": self.hold, "v_trigger": self.v_trigger}

    def _kernel_params(self) -> dict[str, float]:
        return {**super()._kernel_params(), "v_trigger": self.v_trigger, "hold": self.hold}
