"""The :class:`Field` value and the helpers shared by every obstacle-field generator.

Units are metres, the frame is the world frame (x east, y north, z up; the
ground is the plane z = 0 in 3D). A generator turns options and a
:class:`numpy.random.Generator` into a :class:`Field`: obstacle primitives plus
a start and a goal that are clear of every obstacle (and of the ground) by at
least :data:`CLEARANCE_MARGIN`.

Helpers here:

* option checking: :func:`parse_options`, :func:`check_real`, :func:`check_int`,
  :func:`check_dim` -- every error is a :class:`ValueError` that names the
  generator, the parameter and what is allowed;
* endpoints: :func:`resolve_point`, :func:`region_around`;
* sampling: :func:`sample_away` (uniform positions kept away from given points);
* clearance: :func:`make_world`, :func:`drop_near`, :func:`place_clear`,
  :func:`finish_field` (the last step of every generator: drop obstacles that
  crowd the endpoints, check the endpoints with a :class:`World`, build the
  :class:`Field`).
"""

from __future__ import annotations

import contextlib
import contextvars
import functools
import math
from dataclasses import dataclass
from types import MappingProxyType
from numbers import Integral, Real
from typing import Any, Callable, Collection, Mapping, Optional, Sequence

import numpy as np

from radar_avoid_gym.geometry.primitives import Box, Capsule, Circle, Cylinder, Polygon, Segment, Sphere
from radar_avoid_gym.geometry.compiled import crowded, pair_sdf
from radar_avoid_gym.geometry.packed import MAX_EXTENT, empty_poly
from radar_avoid_gym.geometry.packed import finish_rows as finish_row_boxes
from radar_avoid_gym.geometry.world import DEFAULT_CELL_SIZE, World, pack_shapes

__all__ = [
    "CLEARANCE_MARGIN",
    "DEFAULT_PADDING",
    "MAX_OBSTACLES",
    "Field",
    "PlacementError",
    "Option",
    "parse_options",
    "real",
    "integer",
    "padding_option",
    "altitude_option",
    "jitter_option",
    "check_real",
    "check_int",
    "check_dim",
    "check_count",
    "resolve_point",
    "resolve_endpoints",
    "jitter_endpoints",
    "region_around",
    "field_bounds",
    "sample_away",
    "make_world",
    "shape_bounds",
    "drop_near",
    "place_clear",
    "finish_field",
    "finish_rows",
    "rows_world",
]

#: Least distance (m) from the start and the goal to any obstacle surface (and to the ground in 3D).
CLEARANCE_MARGIN = 1.5

#: (vehicle radius m, start given by the user, goal given by the user) of the generator call in
#: progress; set by :func:`endpoint_context` (``generate_field`` does), read by :func:`finish_field`.
_ENDPOINTS: contextvars.ContextVar = contextvars.ContextVar("endpoints", default=(0.0, False, False))


@contextlib.contextmanager
def endpoint_context(vehicle_radius: float, start_given: bool, goal_given: bool):
    """Within it, generators keep endpoints clear of the vehicle hull (``vehicle_radius`` m) plus the
    margin, and a user-given endpoint inside or touching an obstacle raises ``ValueError``."""
    token = _ENDPOINTS.set((float(vehicle_radius), bool(start_given), bool(goal_given)))
    try:
        yield
    finally:
        _ENDPOINTS.reset(token)


#: Default padding (m) of the populated region around the axis-aligned box of start and goal.
DEFAULT_PADDING = 20.0

#: Most obstacles one generator call may produce (guards against huge regions by mistake).
MAX_OBSTACLES = 1_000_000

#: Candidate points tried by :func:`place_clear` before it gives up.
PLACEMENT_TRIES = 512


class PlacementError(RuntimeError, ValueError):
    """No start or goal clear of the obstacles could be found (raised instead of looping forever).

    Subclasses both :class:`RuntimeError` and :class:`ValueError`, so either may be caught.
    """


class Field:
    """An obstacle field: primitives plus a start and a goal, in metres, world frame.

    :param shapes: obstacle primitives; 2D: Circle/Segment/Polygon, 3D: Sphere/Capsule/Cylinder/Box.
        May be None when ``_world`` is given: the primitives are then built from the World's
        packed rows on first access (generators make rows directly; objects only for rendering).
    :param start: start position, shape ``(dim,)`` (read-only array).
    :param goal: goal position, shape ``(dim,)`` (read-only array).
    :param dim: 2 or 3.
    :param ground: whether z < 0 is solid; False in 2D, True for every 3D generator here.
    :param bounds: optional ``(2, dim)`` array ``[lo, hi]``: the region the generator populated
        (x-y: the padded box around start and goal; z in 3D: from 0 to above the tallest
        obstacle and the endpoints). Advisory, for rendering and out-of-bounds checks.
    :param moving: optional :class:`~radar_avoid_gym.moving.MovingSet`: the field's moving
        obstacles at their start poses (None: everything stands still).

    Immutable: attributes cannot be set after construction. Pickles and copies (``copy.deepcopy``)
    to an equal Field.
    """

    __slots__ = ("_shapes", "start", "goal", "dim", "ground", "bounds", "_world", "moving")
    _shapes: Optional[tuple]
    start: np.ndarray
    goal: np.ndarray
    dim: int
    ground: bool
    bounds: Optional[np.ndarray]
    _world: Optional[World]
    moving: Any

    def __init__(
        self,
        shapes: Optional[Sequence] = None,
        start: Any = None,
        goal: Any = None,
        dim: int = 2,
        ground: bool = False,
        bounds: Optional[np.ndarray] = None,
        _world: Optional[World] = None,
        moving: Any = None,
    ) -> None:
        if dim not in (2, 3):
            raise ValueError(f"Field dim must be 2 or 3, got {dim!r}")
        if ground and dim == 2:
            raise ValueError("Field ground must be False in 2D")
        if shapes is None and _world is None:
            raise ValueError("Field needs shapes (or a World)")
        set_ = object.__setattr__
        set_(self, "_shapes", None if shapes is None else tuple(shapes))
        set_(self, "dim", dim)
        for name, value in (("start", start), ("goal", goal)):
            arr = np.array(value, dtype=float)
            if arr.shape != (dim,) or not np.all(np.isfinite(arr)):
                raise ValueError(f"Field {name} must be {dim} finite coordinates, got {arr!r}")
            arr.setflags(write=False)
            set_(self, name, arr)
        if bounds is not None:
            b = np.array(bounds, dtype=float)
            if b.shape != (2, dim):
                raise ValueError(f"Field bounds must have shape (2, {dim}), got {b.shape}")
            b.setflags(write=False)
            bounds = b
        set_(self, "bounds", bounds)
        set_(self, "ground", bool(ground))
        set_(self, "_world", _world)
        if moving is not None:
            from ..moving import MovingSet

            if not isinstance(moving, MovingSet) or moving.dim != dim:
                raise ValueError(f"Field moving must be a {dim}D MovingSet or None, got {moving!r:.80}")
            if len(moving) == 0:
                moving = None
        set_(self, "moving", moving)

    @classmethod
    def _generated(
        cls, dim: int, start: np.ndarray, goal: np.ndarray, bounds: Optional[np.ndarray], world: World
    ) -> "Field":
        """A Field of a generator's checked output (finite float endpoints of ``dim`` coordinates,
        ``(2, dim)`` bounds or None, a World built from its rows), without the checks again."""
        f = object.__new__(cls)
        set_ = object.__setattr__
        for name, value in (("start", start), ("goal", goal), ("bounds", bounds)):
            if value is not None:
                value = np.array(value, dtype=float)
                value.setflags(write=False)
            set_(f, name, value)
        set_(f, "_shapes", None)
        set_(f, "dim", dim)
        set_(f, "ground", dim == 3)
        set_(f, "_world", world)
        set_(f, "moving", None)
        return f

    def with_moving(self, moving: Any) -> "Field":
        """This field with the moving obstacles ``moving`` (a MovingSet, or None) instead of its own."""
        return Field(self._shapes, self.start, self.goal, self.dim, self.ground, self.bounds, self._world, moving)

    def __setattr__(self, name: str, value: Any) -> None:
        raise AttributeError(f"Field is immutable (cannot set {name!r})")

    def __getstate__(self) -> dict[str, Any]:
        """The slots, for ``pickle`` and ``copy`` (a Field has no ``__dict__``)."""
        return {name: getattr(self, name) for name in self.__slots__}

    def __setstate__(self, state: Mapping[str, Any]) -> None:
        """Restore the slots (bypassing the immutability guard); the arrays become read-only again."""
        for name in self.__slots__:
            value = state.get(name)
            if isinstance(value, np.ndarray):
                value.setflags(write=False)
            object.__setattr__(self, name, value)

    @property
    def shapes(self) -> tuple:
        if self._shapes is None:
            object.__setattr__(self, "_shapes", tuple(self._world.shapes))  # type: ignore[union-attr]
        return self._shapes  # type: ignore[return-value]

    def __repr__(self) -> str:
        n = len(self._shapes) if self._shapes is not None else self._world.n_obstacles  # type: ignore[union-attr]
        mv = f", {len(self.moving)} moving" if self.moving is not None else ""
        return f"Field(dim={self.dim}, {n} obstacles{mv}, start={self.start.tolist()}, goal={self.goal.tolist()})"

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Field):
            return NotImplemented
        same_bounds = (self.bounds is None and other.bounds is None) or (
            self.bounds is not None and other.bounds is not None and np.array_equal(self.bounds, other.bounds)
        )
        return (
            self.dim == other.dim
            and self.ground == other.ground
            and np.array_equal(self.start, other.start)
            and np.array_equal(self.goal, other.goal)
            and same_bounds
            and self.moving == other.moving
            and self.shapes == other.shapes
        )

    __hash__ = None  # type: ignore[assignment]

    def world(self) -> World:
        """A :class:`World` of this field's shapes (with the ground in 3D when ``ground``), built once."""
        if self._world is None:
            object.__setattr__(self, "_world", make_world(self.dim, self.shapes, self.ground, self.bounds))
        return self._world  # type: ignore[return-value]


# ---------------------------------------------------------------------------- option checking
@dataclass(frozen=True)
class Option:
    """One generator option: its default and a checker ``(generator, name, value) -> value``."""

    default: Any
    check: Callable[[str, str, Any], Any]


def option_spec(build: Callable[..., Mapping[str, Any]]) -> Callable[..., Mapping[str, Option]]:
    """Decorator of a generator's option-spec builder: one read-only spec per argument tuple.

    A spec built once and kept lets :func:`parse_options` remember the checked values of the
    options a field is drawn with at every reset (the checks run once per distinct set of values).
    """

    @functools.wraps(build)
    def cached(*args: Any) -> Mapping[str, Option]:
        spec = _SPECS.get((build, args))
        if spec is None:
            spec = _SPECS[(build, args)] = MappingProxyType(dict(build(*args)))
        return spec

    return cached


_SPECS: dict[tuple, Mapping[str, Option]] = {}
#: (generator, id(spec), given options with their types) -> (spec, checked values)
_PARSED: dict[tuple, tuple[Mapping[str, Option], dict[str, Any]]] = {}
_PARSED_MAX = 1024
_IMMUTABLE = (bool, int, float, str, tuple, type(None), np.floating, np.integer)


def parse_options(generator: str, given: Mapping[str, Any], spec: Mapping[str, Option]) -> dict[str, Any]:
    """Checked option values: ``spec`` defaults overridden by ``given``.

    The checked values of a read-only spec (see :func:`option_spec`) are remembered per distinct
    set of given values and types (values that are not hashable are checked at every call).

    :raises ValueError: on an unknown option name (listing the allowed ones) or a bad value.
    """
    key = None
    if isinstance(spec, MappingProxyType):
        try:
            key = (generator, id(spec), tuple((k, type(v), v) for k, v in given.items()))
            hit = _PARSED.get(key)
        except TypeError:  # an unhashable value: check it every time
            key, hit = None, None
        if hit is not None and hit[0] is spec:
            return dict(hit[1])
    unknown = sorted(set(given) - set(spec))
    if unknown:
        allowed = ", ".join(sorted(spec)) or "(none)"
        names = ", ".join(repr(u) for u in unknown)
        raise ValueError(f"unknown option(s) {names} for field '{generator}'; allowed options: {allowed}")
    out = {}
    for name, opt in spec.items():
        value = given.get(name, opt.default)
        out[name] = opt.check(generator, name, value)
    if key is not None and len(_PARSED) < _PARSED_MAX and all(isinstance(v, _IMMUTABLE) for v in out.values()):
        _PARSED[key] = (spec, out)  # the spec is kept alive with it, so its id is never reused
        return dict(out)
    return out


def _fmt(x: float) -> str:
    return f"{x:g}"


def check_real(
    generator: str,
    name: str,
    value: Any,
    lo: float,
    hi: float,
    unit: str = "m",
    lo_open: bool = False,
    hi_open: bool = False,
) -> float:
    """``value`` as a float in the interval from ``lo`` to ``hi`` (closed unless ``*_open``).

    :raises ValueError: e.g. ``"forest density must be in [0, 0.2] trees/m^2, got 0.5"``.
    """
    interval = f"{'(' if lo_open else '['}{_fmt(lo)}, {_fmt(hi)}{')' if hi_open else ']'}"
    unit_txt = f" {unit}" if unit else ""
    msg = f"{generator} {name} must be in {interval}{unit_txt}, got {value!r}"
    if isinstance(value, bool) or not isinstance(value, (Real, np.floating, np.integer)):
        raise ValueError(msg)
    v = float(value)
    if not math.isfinite(v):
        raise ValueError(msg)
    if (v <= lo if lo_open else v < lo) or (v >= hi if hi_open else v > hi):
        raise ValueError(msg)
    return v


def check_int(generator: str, name: str, value: Any, lo: int, hi: int) -> int:
    """``value`` as an int in ``[lo, hi]``; floats are refused (no silent rounding)."""
    msg = f"{generator} {name} must be an integer in [{lo}, {hi}], got {value!r}"
    if isinstance(value, bool) or not isinstance(value, (Integral, np.integer)):
        raise ValueError(msg)
    v = int(value)
    if not lo <= v <= hi:
        raise ValueError(msg)
    return v


def real(lo: float, hi: float, unit: str = "m", lo_open: bool = False, hi_open: bool = False) -> Callable:
    """A checker for :class:`Option`: a real number in an interval."""

    def check(generator: str, name: str, value: Any) -> float:
        return check_real(generator, name, value, lo, hi, unit, lo_open, hi_open)

    return check


def integer(lo: int, hi: int) -> Callable:
    """A checker for :class:`Option`: an integer in ``[lo, hi]``."""

    def check(generator: str, name: str, value: Any) -> int:
        return check_int(generator, name, value, lo, hi)

    return check


def padding_option() -> Option:
    """The ``padding`` option (m) every generator with a populated region takes."""
    return Option(DEFAULT_PADDING, real(0.0, 500.0))


def altitude_option(default: float) -> Option:
    """The 3D ``altitude`` option: z (m) of the default start and goal."""
    return Option(default, real(CLEARANCE_MARGIN, 500.0))


def jitter_option(default: float) -> Option:
    """The ``jitter`` option: default endpoints are drawn within this horizontal radius (m) of nominal."""
    return Option(default, real(0.0, 50.0))


def check_dim(generator: str, dim: Any, dims: Collection[int]) -> int:
    """``dim`` as an int, if the generator supports it."""
    if isinstance(dim, bool) or not isinstance(dim, (Integral, np.integer)) or int(dim) not in dims:
        allowed = ", ".join(str(d) for d in sorted(dims))
        raise ValueError(f"field '{generator}' supports dim in {{{allowed}}}, got dim={dim!r}")
    return int(dim)


def check_count(
    generator: str, what: str, n: float, hint: str = "lower density or padding, or bring start and goal closer"
) -> int:
    """``round(n)`` as an obstacle count, refused above :data:`MAX_OBSTACLES` (before anything is
    allocated for them); ``hint`` names the arguments that set the count."""
    if not n <= MAX_OBSTACLES:
        raise ValueError(
            f"{generator}: the field would hold about {n:.3g} {what} (at most {MAX_OBSTACLES} allowed); {hint}"
        )
    return int(round(n))


# ---------------------------------------------------------------------------- endpoints and region
def resolve_point(generator: str, name: str, value: Any, dim: int, default: Sequence[float]) -> np.ndarray:
    """The endpoint ``name`` (``"start"``/``"goal"``): ``value`` checked, or ``default`` when None.

    :raises ValueError: when ``value`` is not ``dim`` finite real numbers (bools are refused),
        has a coordinate beyond :data:`~radar_avoid_gym.geometry.packed.MAX_EXTENT`, or in 3D
        lies less than :data:`CLEARANCE_MARGIN` above the ground.
    """
    if value is None:
        return np.array(default, dtype=float)
    msg = f"{generator} {name} must be {dim} finite real coordinates (m), got {value!r}"
    try:
        raw = np.asarray(value)
    except Exception:  # ragged sequences and the like
        raise ValueError(msg) from None
    if raw.dtype.kind not in "iuf":  # strings, bools, complex, objects
        raise ValueError(msg)
    if raw.shape != (dim,):
        raise ValueError(f"{generator} {name} must be {dim} finite coordinates (m), got shape {raw.shape}")
    if not isinstance(value, np.ndarray) and any(isinstance(v, (bool, np.bool_)) for v in value):
        raise ValueError(msg)  # numpy reads [True, False, 10.0] as floats
    arr = raw.astype(float)
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{generator} {name} must be finite, got {arr.tolist()}")
    if not np.all(np.abs(arr) <= MAX_EXTENT):
        raise ValueError(
            f"{generator} {name} coordinates must lie in [{-MAX_EXTENT:g}, {MAX_EXTENT:g}] m (the geometry's "
            f"extent cap), got {arr.tolist()}"
        )
    if dim == 3 and arr[2] < CLEARANCE_MARGIN:
        raise ValueError(
            f"{generator} {name} z must be >= {CLEARANCE_MARGIN:g} m (clear of the ground), got {arr[2]:g}"
        )
    return arr


def resolve_endpoints(
    generator: str,
    dim: int,
    start: Any,
    goal: Any,
    default_start_xy: Sequence[float],
    default_goal_xy: Sequence[float],
    altitude: float = 0.0,
) -> tuple[np.ndarray, np.ndarray, bool, bool]:
    """Checked ``(start, goal, start_is_default, goal_is_default)``.

    A missing endpoint takes its default x-y (m) and, in 3D, z = ``altitude`` (m).
    """
    d_start = tuple(default_start_xy) + ((altitude,) if dim == 3 else ())
    d_goal = tuple(default_goal_xy) + ((altitude,) if dim == 3 else ())
    s = resolve_point(generator, "start", start, dim, d_start)
    g = resolve_point(generator, "goal", goal, dim, d_goal)
    return s, g, start is None, goal is None


def region_around(start: np.ndarray, goal: np.ndarray, padding: float) -> tuple[np.ndarray, np.ndarray]:
    """x-y corners ``(lo, hi)`` of the box around start and goal, padded by ``padding`` metres."""
    a, b = start[:2], goal[:2]
    return np.minimum(a, b) - padding, np.maximum(a, b) + padding


def field_bounds(
    lo: np.ndarray, hi: np.ndarray, dim: int, start: np.ndarray, goal: np.ndarray, top: float, padding: float
) -> np.ndarray:
    """``(2, dim)`` bounds: x-y region ``lo``/``hi``; in 3D z from 0 to ``max(top, endpoint z) + padding``."""
    if dim == 2:
        return np.stack([lo, hi])
    z_hi = max(top, float(start[2]), float(goal[2])) + padding
    return np.stack([np.append(lo, 0.0), np.append(hi, z_hi)])


# ---------------------------------------------------------------------------- sampling
def sample_away(
    rng: np.random.Generator,
    n: int,
    lo: np.ndarray,
    hi: np.ndarray,
    avoid: np.ndarray,
    keep_out: np.ndarray | float,
    rounds: int = 64,
) -> tuple[np.ndarray, np.ndarray]:
    """``n`` points uniform in the box ``[lo, hi]`` (any dimension k), each meant to lie at least
    ``keep_out`` (scalar or one per point, m) from every point of ``avoid`` (A, k).

    Points that fall too close are redrawn (vectorised, at most ``rounds``
    times). Returns ``(points, ok)``: the ``(n, k)`` points and a boolean mask,
    False for the (rare) points still too close after the last round, which the
    caller drops.
    """
    lo = np.asarray(lo, dtype=float)
    hi = np.asarray(hi, dtype=float)
    k = lo.shape[0]
    keep = np.asarray(keep_out, dtype=float)
    keep = np.full(n, float(keep)) if keep.ndim == 0 else np.ascontiguousarray(np.broadcast_to(keep, (n,)))
    span = hi - lo
    # lo + (hi - lo) * U is what Generator.uniform(lo, hi) computes, draw for draw: the same
    # numbers, without its argument broadcasting
    pts = lo + span * rng.random((n, k))
    ok = np.ones(n, dtype=bool)
    avoid = np.ascontiguousarray(avoid, dtype=float).reshape(-1, k)
    if n == 0 or len(avoid) == 0:
        return pts, ok
    bad = crowded(pts, avoid, keep, np.arange(n))
    for _ in range(rounds):
        if len(bad) == 0:
            break
        pts[bad] = lo + span * rng.random((len(bad), k))
        bad = crowded(pts, avoid, keep, bad)
    ok[bad] = False
    return pts, ok


# ---------------------------------------------------------------------------- clearance
def make_world(dim: int, shapes: Sequence, ground: bool, bounds: Optional[np.ndarray] = None) -> World:
    """A :class:`World` of ``shapes`` (``ground`` only in 3D), its index spanning ``bounds`` if given."""
    region = None
    if bounds is not None:
        region = (np.asarray(bounds[0])[:dim], np.asarray(bounds[1])[:dim])
    if dim == 2:
        return World(dim=2, shapes=list(shapes), ground=False, region=region)
    return World(dim=3, shapes=list(shapes), ground=ground, region=region)


def shape_bounds(shape: Any) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """Axis-aligned bounding box ``(lo, hi)`` of one primitive (m)."""
    if isinstance(shape, (Circle, Sphere)):
        c, r = shape.center, shape.radius
        return tuple(v - r for v in c), tuple(v + r for v in c)
    if isinstance(shape, (Segment, Capsule)):
        r = shape.radius
        return (
            tuple(min(a, b) - r for a, b in zip(shape.a, shape.b)),
            tuple(max(a, b) + r for a, b in zip(shape.a, shape.b)),
        )
    if isinstance(shape, Polygon):
        xs = [v[0] for v in shape.vertices]
        ys = [v[1] for v in shape.vertices]
        return (min(xs), min(ys)), (max(xs), max(ys))
    if isinstance(shape, Cylinder):
        (x, y), r = shape.center, shape.radius
        return (x - r, y - r, shape.z_min), (x + r, y + r, shape.z_max)
    if isinstance(shape, Box):
        (x, y, z), (hx, hy, hz) = shape.center, shape.half_extents
        cos_yaw, sin_yaw = abs(math.cos(shape.yaw)), abs(math.sin(shape.yaw))
        ex, ey = cos_yaw * hx + sin_yaw * hy, sin_yaw * hx + cos_yaw * hy
        return (x - ex, y - ey, z - hz), (x + ex, y + ey, z + hz)
    raise TypeError(f"not an obstacle primitive: {type(shape).__name__}")


def drop_near(dim: int, shapes: Sequence, points: np.ndarray, margin: float) -> tuple:
    """``shapes`` without those whose surface lies closer than ``margin`` (m) to any of ``points``.

    A bounding-box test picks the candidates; each candidate's exact distance
    comes from a one-shape :class:`World` (ground excluded).
    """
    shapes = tuple(shapes)
    pts = np.asarray(points, dtype=float).reshape(-1, dim)
    if not shapes or len(pts) == 0:
        return shapes
    boxes = np.array([shape_bounds(s) for s in shapes], dtype=float)  # (N, 2, dim)
    lo, hi = boxes[:, 0, :], boxes[:, 1, :]
    gap = np.maximum(lo[:, None, :] - pts[None], 0.0) + np.maximum(pts[None] - hi[:, None, :], 0.0)
    near = np.flatnonzero(np.any(np.sqrt(np.sum(gap * gap, axis=2)) < margin, axis=1))
    if len(near) == 0:
        return shapes
    drop = set()
    for i in near:
        if np.min(make_world(dim, [shapes[i]], ground=False).clearance(pts)) < margin:
            drop.add(int(i))
    return tuple(s for i, s in enumerate(shapes) if i not in drop)


def place_clear(
    generator: str,
    what: str,
    world: World,
    rng: np.random.Generator,
    nominal: np.ndarray,
    radius: float,
    margin: float = CLEARANCE_MARGIN,
    tries: int = PLACEMENT_TRIES,
) -> np.ndarray:
    """A point within horizontal distance ``radius`` (m) of ``nominal`` (same z in 3D) whose
    ``world`` clearance is at least ``margin``; candidates are drawn uniformly in the disc.

    :raises PlacementError: when none of ``tries`` candidates is clear.
    """
    nominal = np.asarray(nominal, dtype=float)
    dim = nominal.shape[0]
    rho = radius * np.sqrt(rng.uniform(0.0, 1.0, tries))
    phi = rng.uniform(0.0, 2.0 * np.pi, tries)
    cand = np.repeat(nominal[None, :], tries, axis=0)
    cand[:, 0] += rho * np.cos(phi)
    cand[:, 1] += rho * np.sin(phi)
    # the first clear candidate, looked for in growing chunks (the draws above are the same
    # whatever the chunking, so the answer is that of one pass over all of them)
    lo = 0
    for hi in (8, 64, tries):
        hi = min(hi, tries)
        if hi <= lo:
            continue
        clear = np.flatnonzero(world.clearance(cand[lo:hi], max_distance=margin) >= margin)
        if len(clear):
            return cand[lo + clear[0]]
        lo = hi
    where = ", ".join(f"{v:g}" for v in nominal[:dim])
    raise PlacementError(
        f"{generator}: could not place {what} clear of obstacles by {margin:g} m within "
        f"{radius:g} m of ({where}) after {tries} tries; lower density"
    )


def jitter_endpoints(
    generator: str,
    dim: int,
    shapes: Sequence | World,
    rng: np.random.Generator,
    start: np.ndarray,
    goal: np.ndarray,
    start_radius: float,
    goal_radius: float,
    bounds: Optional[np.ndarray] = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Start and goal drawn clear of ``shapes`` within ``*_radius`` (m, horizontal) of the nominal
    points; an endpoint with radius 0 stays where it is (and draws nothing from ``rng``).

    :raises PlacementError: via :func:`place_clear`.
    """
    if start_radius <= 0.0 and goal_radius <= 0.0:
        return start, goal
    world = shapes if isinstance(shapes, World) else make_world(dim, shapes, dim == 3, bounds)
    if start_radius > 0.0:
        start = place_clear(generator, "start", world, rng, start, start_radius)
    if goal_radius > 0.0:
        goal = place_clear(generator, "goal", world, rng, goal, goal_radius)
    return start, goal


def rows_world(
    dim: int, obs: np.ndarray, poly: Optional[np.ndarray], bounds: Optional[np.ndarray], boxes: bool = False
) -> World:
    """A :class:`World` (ground in 3D) straight from packed rows, its index spanning ``bounds``
    (``boxes``: the rows' bounding-box columns are already filled)."""
    region = None if bounds is None else (np.asarray(bounds[0])[:2], np.asarray(bounds[1])[:2])
    return World.from_rows(dim, obs, poly, ground=dim == 3, region=region, boxes=True if boxes else None)


def spatial_order(obs: np.ndarray, bounds: Optional[np.ndarray]) -> np.ndarray:
    """The packed rows reordered by the grid cell (x column, then y) of their bounding box's
    lower corner, so that obstacles near each other lie near each other in memory: a query
    about one neighbourhood then reads a few cache lines instead of one per obstacle. The
    order of a generated field's obstacles carries no meaning (every query takes a minimum)."""
    if len(obs) < 2:
        return obs
    ox = float(bounds[0][0]) if bounds is not None else float(obs[:, 9].min())
    oy = float(bounds[0][1]) if bounds is not None else float(obs[:, 10].min())
    cx = np.floor((obs[:, 9] - ox) * (1.0 / DEFAULT_CELL_SIZE))
    cy = np.floor((obs[:, 10] - oy) * (1.0 / DEFAULT_CELL_SIZE))
    return obs[np.argsort(cx * 1e7 + cy, kind="stable")]


def finish_field(
    generator: str,
    dim: int,
    shapes: Sequence,
    start: np.ndarray,
    goal: np.ndarray,
    bounds: Optional[np.ndarray],
    margin: float = CLEARANCE_MARGIN,
) -> Field:
    """The last step of every generator that builds primitives: :func:`finish_rows` on their rows."""
    obs, poly = pack_shapes(dim, tuple(shapes))
    return finish_rows(generator, dim, obs, poly, start, goal, bounds, margin)


def finish_rows(
    generator: str,
    dim: int,
    obs: np.ndarray,
    poly: Optional[np.ndarray],
    start: np.ndarray,
    goal: np.ndarray,
    bounds: Optional[np.ndarray],
    margin: float = CLEARANCE_MARGIN,
) -> Field:
    """The last step of every generator, on packed rows (see :mod:`radar_avoid_gym.geometry.packed`).

    A user-given endpoint (see :func:`endpoint_context`) inside or touching an obstacle, i.e.
    with a clearance <= the vehicle radius, raises ``ValueError``. Then obstacles closer than
    ``margin`` plus the vehicle radius to the start or the goal are removed (generated obstacles
    that crowd an endpoint), and both endpoints are checked clear of obstacles and ground by
    that much.

    :raises ValueError: a user-given endpoint inside or touching an obstacle.
    :raises PlacementError: if an endpoint is still not clear.
    """
    hull, start_given, goal_given = _ENDPOINTS.get()
    ends = np.empty((2, dim))
    ends[0], ends[1] = start, goal
    poly = empty_poly() if poly is None else poly
    finish_row_boxes(obs, poly)
    need = margin + hull
    clear = [math.inf, math.inf]  # clearance of start and goal over the rows
    kept = obs
    if len(obs):
        d = np.empty((len(obs), 2))
        pair_sdf(obs, poly, dim, ends, d)  # distance of each obstacle to each endpoint
        clear = d.min(axis=0).tolist()
        for k, (name, given) in enumerate((("start", start_given), ("goal", goal_given))):
            if given and not clear[k] > hull:
                raise ValueError(
                    f"{generator}: the given {name} {ends[k].tolist()} lies inside or touching an obstacle "
                    f"(clearance {clear[k]:.3g} m <= vehicle_radius {hull:g} m)"
                )
        if not min(clear) >= need:  # drop the obstacles that crowd an endpoint
            keep = (d[:, 0] >= need) & (d[:, 1] >= need)
            kept = obs[keep]
            clear = d[keep].min(axis=0).tolist() if len(kept) else [math.inf, math.inf]
    world = rows_world(dim, spatial_order(kept, bounds), poly, bounds, boxes=True)
    for k, name in enumerate(("start", "goal")):
        c = clear[k] if dim == 2 else min(clear[k], float(ends[k, 2]))
        if not c >= need:
            raise PlacementError(
                f"{generator}: could not place {name} clear of obstacles (clearance {c:.3g} m < {need:g} m)"
            )
    return Field._generated(dim, start, goal, bounds, world)
