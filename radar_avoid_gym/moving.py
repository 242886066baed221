"""Moving obstacles: a shape plus a motion model, in metres, seconds and radians, world frame.

A moving obstacle is kinematic: it does not react to the vehicle and does not collide with the
static obstacles (it passes through them); it translates without rotating, and moves once per
control period ``dt``, before the vehicles. Shapes: :class:`~radar_avoid_gym.geometry.primitives.Circle`
and :class:`~radar_avoid_gym.geometry.primitives.Segment` in 2D,
:class:`~radar_avoid_gym.geometry.primitives.Sphere` and
:class:`~radar_avoid_gym.geometry.primitives.Capsule` in 3D, given at their pose at the start of
an episode. The motion moves the shape's *reference point* (a circle's or sphere's centre, a
segment's or capsule's midpoint):

* :class:`Linear` -- constant velocity; at the set's ``bounds`` it bounces (the velocity
  component across the bound flips) or wraps (it reappears where its line of motion enters
  the bounds: on the same line, at the opposite side);
* :class:`Patrol` -- constant speed along a closed loop: from its start to the first waypoint,
  then through the others in order and back to the first, forever;
* :class:`RandomWalk` -- heading (and in 3D a pitch within 30 degrees of level) that turns by at
  most ``turn_rate * dt`` per step and a speed that changes by at most ``(hi - lo) * dt`` per
  step within ``speed = (lo, hi)``, reflected at the bounds. Its randomness comes from one
  64-bit key per obstacle drawn from the environment's ``np_random`` at each reset.

A :class:`MovingSet` holds the obstacles of one field and the box ``bounds`` their motions
respect. Give one to an environment with ``field=MovingField(base, obstacles)``, where ``base``
is a generator name, a World or a pymunk Space, or ask any generator for ``moving=K`` random
walkers (see :mod:`radar_avoid_gym.fields`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Optional, Sequence, Union

import numpy as np

from .config import check_range
from .geometry import kinds as K
from .geometry import moving as MV
from .geometry.packed import MAX_EXTENT, check_rows, finish_rows
from .geometry.primitives import Capsule, Circle, Segment, Sphere
from .geometry.world import World, pack_shapes

__all__ = [
    "Linear",
    "Patrol",
    "RandomWalk",
    "MovingObstacle",
    "MovingSet",
    "MovingField",
    "reference_point",
    "MAX_MOVING",
    "MAX_SPEED",
    "MAX_WAYPOINTS",
    "MAX_TURN_RATE",
]

#: Most moving obstacles in one field.
MAX_MOVING = 1024
#: Fastest motion a model may ask for, m/s.
MAX_SPEED = 100.0
#: Most waypoints of one patrol.
MAX_WAYPOINTS = 64
#: Largest random-walk turn rate, rad/s.
MAX_TURN_RATE = 100.0

Motion = Union["Linear", "Patrol", "RandomWalk"]
MovingShape = Union[Circle, Segment, Sphere, Capsule]


def _vector(value: Any, dim: int, name: str, bound: float, unit: str) -> tuple[float, ...]:
    msg = f"{name} must be {dim} finite numbers, each in [{-bound:g}, {bound:g}] {unit}, got {value!r:.120}"
    try:
        arr = np.asarray(value)
    except Exception:
        raise ValueError(msg) from None
    if arr.dtype.kind not in "iuf" or arr.shape != (dim,):
        raise ValueError(msg)
    arr = arr.astype(float)
    if not (np.all(np.isfinite(arr)) and np.all(np.abs(arr) <= bound)):
        raise ValueError(msg)
    return tuple(float(v) for v in arr)


@dataclass(frozen=True)
class Linear:
    """Constant velocity (m/s, 2 or 3 components); ``edge`` "bounce" or "wrap" at the set's bounds."""

    velocity: tuple[float, ...]
    edge: str = "bounce"

    def __post_init__(self) -> None:
        v = np.asarray(self.velocity) if not isinstance(self.velocity, np.ndarray) else self.velocity
        if v.shape not in ((2,), (3,)):
            raise ValueError(f"Linear.velocity must have 2 or 3 components (m/s), got {self.velocity!r:.120}")
        object.__setattr__(self, "velocity", _vector(v, v.shape[0], "Linear.velocity", MAX_SPEED, "m/s"))
        if float(np.linalg.norm(self.velocity)) > MAX_SPEED:
            raise ValueError(f"Linear.velocity: speed must be <= {MAX_SPEED:g} m/s, got {self.velocity!r}")
        if self.edge not in ("bounce", "wrap"):
            raise ValueError(f"Linear.edge must be 'bounce' or 'wrap', got {self.edge!r:.80}")


@dataclass(frozen=True)
class Patrol:
    """Constant ``speed`` (m/s, > 0) along a closed loop of ``waypoints`` (1 to MAX_WAYPOINTS points, m)."""

    waypoints: tuple[tuple[float, ...], ...]
    speed: float

    def __post_init__(self) -> None:
        try:
            pts = [np.asarray(p) for p in self.waypoints]
        except TypeError:
            raise ValueError(f"Patrol.waypoints must be a sequence of points, got {self.waypoints!r:.120}") from None
        if not 1 <= len(pts) <= MAX_WAYPOINTS:
            raise ValueError(f"Patrol.waypoints must hold 1 to {MAX_WAYPOINTS} points, got {len(pts)}")
        dim = pts[0].shape[0] if pts[0].ndim == 1 else -1
        if dim not in (2, 3):
            raise ValueError(f"Patrol.waypoints must be points of 2 or 3 coordinates (m), got {self.waypoints!r:.120}")
        wps = tuple(_vector(p, dim, f"Patrol.waypoints[{i}]", MAX_EXTENT, "m") for i, p in enumerate(pts))
        object.__setattr__(self, "waypoints", wps)
        object.__setattr__(
            self, "speed", check_range("Patrol.speed", self.speed, 0.0, MAX_SPEED, lo_open=True, unit="m/s")
        )


@dataclass(frozen=True)
class RandomWalk:
    """Seeded random walk: ``speed`` range (lo, hi) m/s, ``turn_rate`` rad/s, initial ``heading``
    (rad from +x) and, in 3D, ``pitch`` (rad, within 30 degrees of level); the walk starts at
    the middle of the speed range."""

    speed: tuple[float, float] = (0.5, 2.0)
    turn_rate: float = 1.0
    heading: float = 0.0
    pitch: float = 0.0

    def __post_init__(self) -> None:
        lo, hi = _speed_range("RandomWalk.speed", self.speed)
        object.__setattr__(self, "speed", (lo, hi))
        object.__setattr__(
            self, "turn_rate", check_range("RandomWalk.turn_rate", self.turn_rate, 0.0, MAX_TURN_RATE, unit="rad/s")
        )
        object.__setattr__(self, "heading", check_range("RandomWalk.heading", self.heading, -1e6, 1e6, unit="rad"))
        object.__setattr__(
            self, "pitch", check_range("RandomWalk.pitch", self.pitch, -MV.MAX_PITCH, MV.MAX_PITCH, unit="rad")
        )


def _speed_range(name: str, value: Any) -> tuple[float, float]:
    """``value`` as a speed range (lo, hi) with 0 <= lo <= hi <= MAX_SPEED m/s."""
    try:
        lo, hi = value
    except (TypeError, ValueError):
        raise ValueError(
            f"{name} must be a pair (lo, hi) of speeds in [0, {MAX_SPEED:g}] m/s, got {value!r:.120}"
        ) from None
    lo = check_range(f"{name}[0]", lo, 0.0, MAX_SPEED, unit="m/s")
    hi = check_range(f"{name}[1]", hi, 0.0, MAX_SPEED, unit="m/s")
    if lo > hi:
        raise ValueError(f"{name} must have lo <= hi, got {value!r}")
    return lo, hi


def speed_range(name: str, value: Any) -> tuple[float, float]:
    """Public form of the speed-range check, for generator options."""
    return _speed_range(name, value)


def _shape_dim(shape: Any) -> int:
    if isinstance(shape, (Circle, Segment)):
        return 2
    if isinstance(shape, (Sphere, Capsule)):
        return 3
    raise ValueError(
        f"a moving obstacle's shape must be a Circle or Segment (2D) or a Sphere or Capsule (3D), "
        f"got {type(shape).__name__}"
    )


def reference_point(shape: MovingShape) -> np.ndarray:
    """The reference point a motion moves (m): a circle's or sphere's centre, a segment's or
    capsule's midpoint."""
    if isinstance(shape, (Circle, Sphere)):
        return np.array(shape.center, float)
    return (np.array(shape.a, float) + np.array(shape.b, float)) / 2.0


@dataclass(frozen=True)
class MovingObstacle:
    """A shape (at its pose at the start of an episode) and its motion."""

    shape: MovingShape
    motion: Motion

    def __post_init__(self) -> None:
        dim = _shape_dim(self.shape)
        if not isinstance(self.motion, (Linear, Patrol, RandomWalk)):
            raise ValueError(
                f"MovingObstacle.motion must be Linear, Patrol or RandomWalk, got {type(self.motion).__name__}"
            )
        mdim = (
            len(self.motion.velocity)
            if isinstance(self.motion, Linear)
            else len(self.motion.waypoints[0])
            if isinstance(self.motion, Patrol)
            else dim
        )
        if mdim != dim:
            raise ValueError(
                f"MovingObstacle: a {dim}D shape ({type(self.shape).__name__}) takes a {dim}D motion, "
                f"got a {mdim}D {type(self.motion).__name__}"
            )

    @property
    def dim(self) -> int:
        return _shape_dim(self.shape)


@dataclass(frozen=True)
class MovingSet:
    """The moving obstacles of one field and the box their motions respect.

    :param obstacles: at most :data:`MAX_MOVING` :class:`MovingObstacle` of one dimension.
    :param bounds: ``(2, dim)`` ``[lo, hi]`` (m), lo < hi on every axis: where Linear motions
        bounce or wrap and random walks reflect. Patrols ignore it.
    """

    obstacles: tuple[MovingObstacle, ...]
    bounds: Any
    #: the compiled form, built once when the set is made (read-only arrays)
    _packed: Any = field(default=None, init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        try:
            obs = tuple(self.obstacles)
        except TypeError:
            raise ValueError(
                f"MovingSet.obstacles must be a sequence of MovingObstacle, got {self.obstacles!r:.80}"
            ) from None
        if len(obs) > MAX_MOVING:
            raise ValueError(f"MovingSet holds at most {MAX_MOVING} obstacles, got {len(obs)}")
        for i, o in enumerate(obs):
            if not isinstance(o, MovingObstacle):
                raise ValueError(f"MovingSet.obstacles[{i}] must be a MovingObstacle, got {type(o).__name__}")
        dims = {o.dim for o in obs}
        b = np.asarray(self.bounds, dtype=float) if _real_array(self.bounds) else None
        if b is None or b.ndim != 2 or b.shape[0] != 2 or b.shape[1] not in (2, 3):
            raise ValueError(
                f"MovingSet.bounds must be a (2, dim) array [lo, hi] of finite m, got {self.bounds!r:.120}"
            )
        if len(dims) > 1 or (dims and dims != {b.shape[1]}):
            raise ValueError(
                f"MovingSet: every obstacle and the bounds must share one dimension, got obstacles "
                f"{sorted(dims)}D and {b.shape[1]}D bounds"
            )
        if not (np.all(np.isfinite(b)) and np.all(np.abs(b) <= MAX_EXTENT) and np.all(b[0] < b[1])):
            raise ValueError(
                f"MovingSet.bounds must be finite, within {MAX_EXTENT:g} m, with lo < hi on every axis; "
                f"got {b.tolist()}"
            )
        b = b.copy()
        b.setflags(write=False)
        object.__setattr__(self, "obstacles", obs)
        object.__setattr__(self, "bounds", b)
        packed = self._pack()  # every shape and waypoint within the geometry's extent, checked now
        for a in (packed.local, packed.ref, packed.vel, packed.prm, packed.waypoints, packed.bounds):
            a.setflags(write=False)
        object.__setattr__(self, "_packed", packed)
        refs = packed.ref[:, : b.shape[1]]
        outside = ~(np.all(refs >= b[0], axis=1) & np.all(refs <= b[1], axis=1))
        for i in np.flatnonzero(outside).tolist():
            o = obs[i]
            if isinstance(o.motion, Patrol):
                continue
            raise ValueError(
                f"MovingSet.obstacles[{i}]: its reference point {refs[i].tolist()} lies outside the "
                f"bounds {b.tolist()} its {type(o.motion).__name__} motion keeps to"
            )

    def __setstate__(self, state: dict) -> None:
        """Restore a pickled or copied set; its bounds become read-only again."""
        for k, v in state.items():
            object.__setattr__(self, k, v)
        self.bounds.setflags(write=False)
        packed = state.get("_packed")
        if packed is not None:
            for a in (packed.local, packed.ref, packed.vel, packed.prm, packed.waypoints, packed.bounds):
                a.setflags(write=False)

    @property
    def dim(self) -> int:
        return int(self.bounds.shape[1])

    def __len__(self) -> int:
        return len(self.obstacles)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, MovingSet):
            return NotImplemented
        return self.obstacles == other.obstacles and np.array_equal(self.bounds, other.bounds)

    __hash__ = None  # type: ignore[assignment]

    @property
    def shapes(self) -> tuple:
        """The shapes at their start poses."""
        return tuple(o.shape for o in self.obstacles)

    def pack(self) -> "PackedMoving":
        """The compiled form (rows about the reference point, state, parameters, waypoints);
        its arrays are read-only (the same object at every call)."""
        packed = self._packed
        if packed is None:  # a set unpickled from an older version
            packed = self._pack()
            object.__setattr__(self, "_packed", packed)
        return packed

    def _pack(self) -> "PackedMoving":
        n, dim = len(self.obstacles), self.dim
        local = np.zeros((n, 13))
        ref = np.zeros((n, 3))
        vel = np.zeros((n, 3))
        prm = np.zeros((n, MV.MV_COLS))
        wps: list[np.ndarray] = []
        if n:
            rows, poly = pack_shapes(dim, [o.shape for o in self.obstacles])
            check_rows(dim, rows, poly, "moving shapes")  # wholly within the geometry's extent
            for i, o in enumerate(self.obstacles):
                r = reference_point(o.shape)
                ref[i, :dim] = r
                row = rows[i].copy()
                coords = _COORDS[int(row[0])]
                for j, k in coords:
                    row[j] -= r[k]
                local[i] = row
                m = o.motion
                if isinstance(m, Linear):
                    prm[i, MV.MV_MODEL] = MV.CONSTANT_BOUNCE if m.edge == "bounce" else MV.CONSTANT_WRAP
                    vel[i, :dim] = m.velocity
                elif isinstance(m, Patrol):
                    prm[i, MV.MV_MODEL] = MV.PATROL
                    prm[i, MV.MV_WP_BASE] = sum(len(w) for w in wps)
                    prm[i, MV.MV_WP_COUNT] = len(m.waypoints)
                    prm[i, MV.MV_SPEED] = m.speed
                    w = np.zeros((len(m.waypoints), 3))
                    w[:, :dim] = m.waypoints
                    wps.append(w)
                else:
                    prm[i, MV.MV_MODEL] = MV.WANDER
                    prm[i, MV.MV_SPEED_LO], prm[i, MV.MV_SPEED_HI] = m.speed
                    prm[i, MV.MV_TURN] = m.turn_rate
                    prm[i, MV.MV_SPEED] = 0.5 * (m.speed[0] + m.speed[1])
                    prm[i, MV.MV_YAW] = m.heading
                    prm[i, MV.MV_PITCH] = m.pitch if dim == 3 else 0.0
                    prm[i, MV.MV_COS_YAW], prm[i, MV.MV_SIN_YAW] = math.cos(m.heading), math.sin(m.heading)
                    prm[i, MV.MV_COS_PITCH] = math.cos(prm[i, MV.MV_PITCH])
                    prm[i, MV.MV_SIN_PITCH] = math.sin(prm[i, MV.MV_PITCH])
                    cp = math.cos(prm[i, MV.MV_PITCH])
                    vel[i, 0] = prm[i, MV.MV_SPEED] * cp * math.cos(m.heading)
                    vel[i, 1] = prm[i, MV.MV_SPEED] * cp * math.sin(m.heading)
                    if dim == 3:
                        vel[i, 2] = prm[i, MV.MV_SPEED] * math.sin(prm[i, MV.MV_PITCH])
            finish_rows(local, np.zeros((0, 8, 5)), "moving shapes")
        waypoints = np.concatenate(wps) if wps else np.zeros((0, 3))
        if len(waypoints) and not np.all(np.abs(waypoints) <= MAX_EXTENT):
            raise ValueError(f"patrol waypoints must lie within {MAX_EXTENT:g} m")
        return PackedMoving(dim, local, ref, vel, prm, waypoints, np.array(self.bounds, float))


#: packed-row parameter columns that are coordinates, per kind: (column, axis)
_COORDS = {
    K.CIRCLE: ((1, 0), (2, 1)),
    K.SEGMENT: ((1, 0), (2, 1), (3, 0), (4, 1)),
    K.SPHERE: ((1, 0), (2, 1), (3, 2)),
    K.CAPSULE: ((1, 0), (2, 1), (3, 2), (4, 0), (5, 1), (6, 2)),
}


def _real_array(value: Any) -> bool:
    try:
        return np.asarray(value).dtype.kind in "iuf"
    except Exception:
        return False


@dataclass(frozen=True)
class PackedMoving:
    """A :class:`MovingSet` in the compiled layout of :mod:`radar_avoid_gym.geometry.moving`
    (``local`` rows about the reference point, 3 coordinates per point, z 0 in 2D)."""

    dim: int
    local: np.ndarray
    ref: np.ndarray
    vel: np.ndarray
    prm: np.ndarray
    waypoints: np.ndarray
    bounds: np.ndarray

    def __len__(self) -> int:
        return len(self.local)

    def poses(self, ref: np.ndarray) -> np.ndarray:
        """Packed rows (n, 13) of the shapes with reference points ``ref`` (n, 3)."""
        out = np.zeros_like(self.local)
        for i in range(len(self.local)):
            MV.translate_row(self.local, i, out, i, float(ref[i, 0]), float(ref[i, 1]), float(ref[i, 2]))
        return out


@dataclass(frozen=True)
class MovingField:
    """A ``field`` argument with moving obstacles: ``base`` (a generator name, a World or a
    pymunk Space) plus ``obstacles``, the same in every episode (random walks draw new keys at
    each reset).

    :param bounds: ``(2, dim)`` box of their motions (m); None: the generated field's region,
        or for a World its obstacles' box grown to hold the start, the goal and the moving
        shapes, padded by 10 m.
    """

    base: Any
    obstacles: tuple[MovingObstacle, ...]
    bounds: Any = None

    def __post_init__(self) -> None:
        obs = tuple(self.obstacles)
        for i, o in enumerate(obs):
            if not isinstance(o, MovingObstacle):
                raise ValueError(f"MovingField.obstacles[{i}] must be a MovingObstacle, got {type(o).__name__}")
        if len(obs) > MAX_MOVING:
            raise ValueError(f"MovingField holds at most {MAX_MOVING} obstacles, got {len(obs)}")
        object.__setattr__(self, "obstacles", obs)
        if self.bounds is not None:
            MovingSet(obs, self.bounds)  # validates now

    def moving_set(self, dim: int, region: Optional[np.ndarray]) -> MovingSet:
        """The set for a field of ``dim`` dimensions whose generator populated ``region`` ((2, dim) or None)."""
        for i, o in enumerate(self.obstacles):
            if o.dim != dim:
                raise ValueError(f"MovingField.obstacles[{i}] is {o.dim}D; this environment is {dim}D")
        if self.bounds is not None:
            return MovingSet(self.obstacles, self.bounds)
        lo = np.full(dim, np.inf) if region is None else np.array(region[0], float)
        hi = np.full(dim, -np.inf) if region is None else np.array(region[1], float)
        for o in self.obstacles:
            r = reference_point(o.shape)
            lo, hi = np.minimum(lo, r - 10.0), np.maximum(hi, r + 10.0)
            if isinstance(o.motion, Patrol):
                w = np.array(o.motion.waypoints)
                lo, hi = np.minimum(lo, w.min(0)), np.maximum(hi, w.max(0))
        if not np.all(np.isfinite(lo)):
            lo, hi = np.full(dim, -50.0), np.full(dim, 50.0)
        if dim == 3:
            lo[2] = max(lo[2], 0.0)
            hi[2] = max(hi[2], lo[2] + 1.0)
        return MovingSet(self.obstacles, np.stack([lo, hi]))


def world_region(world: World, points: Sequence[np.ndarray], pad: float = 10.0) -> np.ndarray:
    """A (2, dim) box around a World's obstacles and ``points``, padded by ``pad`` m."""
    dim = world.dim
    pts = np.array(points, float).reshape(-1, dim)
    lo, hi = pts.min(0), pts.max(0)
    if world.n_obstacles:
        lo[:2] = np.minimum(lo[:2], world.box_lo.min(axis=0))
        hi[:2] = np.maximum(hi[:2], world.box_hi.max(axis=0))
    return np.stack([lo - pad, hi + pad])
