"""The obstacle world: primitives packed into one table, a bounded grid, compiled batched queries.

A :class:`World` holds the obstacles of one field, or of many fields at once
(``World.stack``): each field is a slot of the packed table, and every query names the
field it is asked in (``world_index``). Units: metres, world frame (z up; the ground is the
plane z = 0 when ``ground`` is set). The layout is public: :attr:`World.packed`
(:class:`~radar_avoid_gym.geometry.packed.PackedWorld`).

Queries (batched over a leading axis; each is one compiled call):

* :meth:`World.clearance` -- signed distance from points to the nearest obstacle surface
  (negative inside), exact.
* :meth:`World.swept_collision` -- continuous collision of a disc / sphere of radius
  ``radius`` moving along straight segments; exact up to 1e-9 of the segment (golden-section
  search on the convex signed distance of each candidate obstacle, then bisection for the
  first contact), so nothing tunnels through a thin wall or wire.
* :meth:`World.radar_scan` -- the radar: per angular bin, the range of the nearest obstacle
  point inside the sector (2D, exact) or cone (3D, :mod:`radar_avoid_gym.geometry.scan3d`).

Point obstacles: a Circle / Sphere / Cylinder of radius 0 is a point (a vertical line for
the cylinder); its clearance is the distance to it, a swept body of radius ``r`` collides
when its path comes within ``r`` (plus :data:`CONTACT_TOLERANCE`) of it, and the radar sees
it when it lies inside the sector / cone.

Arguments. Points (``points``, ``start``, ``end``, ``positions``, ``axes``) are real arrays of
shape (M, dim), one row per query (a single point is ``[[x, y]]`` / ``[[x, y, z]]``; a 1-D
array is refused, so that one point and a batch never read alike), finite, with every
coordinate in [-MAX_EXTENT, MAX_EXTENT] m (:data:`~radar_avoid_gym.geometry.packed.MAX_EXTENT`,
1e7 m: within it float64 keeps every query exact to far below a millimetre; the obstacles,
sizes included, must lie within it too). Anything else raises ``ValueError`` naming the
argument and the allowed range, before any kernel runs. The compiled env step calls the
kernels directly and validates nothing per step; its inputs are checked where they enter
(configs, endpoints, Worlds).
"""

from __future__ import annotations

from typing import Any, Optional, Sequence

import numpy as np
from numpy.typing import ArrayLike

import math

from . import compiled as C
from . import kinds as K
from . import packed as _packed
from .packed import PackedWorld, build_grid, check_rows, empty_poly, extent_interval, finish_rows
from .primitives import MAX_POLYGON_VERTICES, Box, Capsule, Circle, Cylinder, Polygon, Segment, Shape2D, Shape3D, Sphere
from .primitives import _holds_bool
from .scan3d import scan_batch_3d

#: Grid cell edge, metres. About a third of the default radar range: a scan visits a few cells.
DEFAULT_CELL_SIZE = 10.0

#: Distances within this many metres of ``radius`` count as contact in the swept test (it makes a
#: zero-thickness wall solid despite the finite precision of the line search).
CONTACT_TOLERANCE = C.CONTACT_TOLERANCE

#: Most radar bins one scan may ask for.
MAX_BINS = 4096


def _number(
    value, name: str, lo: float, hi: float, *, lo_open: bool = False, hi_open: bool = False, unit: str = "m"
) -> float:
    """``value`` as a float in the interval, else ``ValueError`` naming ``name`` and the interval
    (bools, strings, None, NaN and inf are refused; ``hi`` may be inf for an open top)."""
    interval = f"{'(' if lo_open else '['}{lo:g}, {hi:g}{')' if hi_open else ']'} {unit}"
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ValueError(f"{name} must be a real number in {interval}, got {value!r:.80}")
    v = float(value)
    if math.isnan(v) or not ((lo < v) if lo_open else (lo <= v)) or not ((v < hi) if hi_open else (v <= hi)):
        raise ValueError(f"{name} must be in {interval}, got {value!r:.80}")
    return v


def _check_dim(dim) -> None:
    if isinstance(dim, (bool, np.bool_)) or not isinstance(dim, (int, np.integer)) or dim not in (2, 3):
        raise ValueError(f"dim must be the integer 2 or 3, got {dim!r:.80}")


def _real_table(value, name: str, row_shape: tuple) -> np.ndarray:
    """``value`` as a C-contiguous float64 array (the same array when it already is one) of rows of
    ``row_shape``, else ValueError naming ``name``."""
    try:
        raw = np.asarray(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a real array of rows {row_shape}, got {value!r:.80}") from None
    if raw.dtype.kind not in "iuf" or raw.ndim < 1 or (raw.size and raw.size % math.prod(row_shape)):
        raise ValueError(f"{name} must be a real array of rows {row_shape}, got shape {raw.shape}, dtype {raw.dtype}")
    return np.ascontiguousarray(raw, dtype=np.float64)


def pack_shapes(dim: int, shapes: Sequence) -> tuple[np.ndarray, np.ndarray]:
    """Packed rows (N, 13) and polygon table (P, 8, 5) of primitives of dimension ``dim``."""
    _check_dim(dim)
    allowed = (Circle, Segment, Polygon) if dim == 2 else (Sphere, Capsule, Cylinder, Box)
    obs = np.zeros((len(shapes), C.OBS_COLS))
    polys: list[tuple] = []
    for i, s in enumerate(shapes):
        if not isinstance(s, allowed):
            names = ", ".join(t.__name__ for t in allowed)
            raise ValueError(f"shapes[{i}] is a {type(s).__name__}; a {dim}D world accepts {names}")
        row = obs[i]
        if isinstance(s, Circle):
            row[0] = K.CIRCLE
            row[1:4] = (*s.center, s.radius)
        elif isinstance(s, Segment):
            row[0] = K.SEGMENT
            row[1:6] = (*s.a, *s.b, s.radius)
        elif isinstance(s, Polygon):
            row[0] = K.POLYGON
            row[1:3] = (len(polys), len(s.vertices))
            polys.append(s.vertices)
        elif isinstance(s, Sphere):
            row[0] = K.SPHERE
            row[1:5] = (*s.center, s.radius)
        elif isinstance(s, Capsule):
            row[0] = K.CAPSULE
            row[1:8] = (*s.a, *s.b, s.radius)
        elif isinstance(s, Cylinder):
            row[0] = K.CYLINDER
            row[1:6] = (*s.center, s.radius, s.z_min, s.z_max)
        else:
            row[0] = K.BOX
            row[1:9] = (*s.center, *s.half_extents, np.cos(s.yaw), np.sin(s.yaw))
    poly = pack_polygons(polys)
    finish_rows(obs, poly)
    return obs, poly


def pack_polygons(polys: list) -> np.ndarray:
    """(P, 8, 5) edges ``[vx, vy, nx, ny, d]`` of counter-clockwise convex polygons; padding
    repeats the first vertex, with a zero normal and d = 1."""
    out = np.zeros((len(polys), MAX_POLYGON_VERTICES, 5))
    out[:, :, 4] = 1.0
    for i, vs in enumerate(polys):
        v = np.asarray(vs, dtype=float)
        m = len(v)
        out[i, :m, :2] = v
        out[i, m:, :2] = v[0]
        edge = np.roll(v, -1, axis=0) - v
        nrm = np.stack([edge[:, 1], -edge[:, 0]], axis=1)
        nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
        out[i, :m, 2:4] = nrm
        out[i, :m, 4] = np.einsum("ij,ij->i", nrm, v)
    return out


def unpack_shapes(dim: int, obs: np.ndarray, poly: np.ndarray) -> tuple:
    """The primitives of packed rows (the inverse of :func:`pack_shapes`, for rendering)."""
    out: list[Shape2D | Shape3D] = []
    for row in obs:
        k, p = int(row[0]), row[1:9]
        if k == K.CIRCLE:
            out.append(Circle((p[0], p[1]), p[2]))
        elif k == K.SEGMENT:
            out.append(Segment((p[0], p[1]), (p[2], p[3]), p[4]))
        elif k == K.POLYGON:
            v = poly[int(p[0]), : int(p[1]), :2]
            out.append(Polygon(tuple(map(tuple, v.tolist()))))
        elif k == K.SPHERE:
            out.append(Sphere((p[0], p[1], p[2]), p[3]))
        elif k == K.CAPSULE:
            out.append(Capsule((p[0], p[1], p[2]), (p[3], p[4], p[5]), p[6]))
        elif k == K.CYLINDER:
            out.append(Cylinder((p[0], p[1]), p[2], p[3], p[4]))
        else:
            yaw = float(np.arctan2(p[7], p[6]))
            out.append(Box((p[0], p[1], p[2]), (p[3], p[4], p[5]), yaw))
    return tuple(out)


def _as_points(points, d: int, name: str) -> np.ndarray:
    """``points`` as a C-contiguous float64 (M, d) array, or ValueError (see the module docstring)."""
    want = (
        f"{name} must be a real array of shape (M, {d}), one row per point (a single point is "
        f"[[{', '.join('xyz'[:d])}]])"
    )
    try:
        raw = np.asarray(points)
    except (TypeError, ValueError):  # ragged
        raise ValueError(f"{want}, got {points!r:.80}") from None
    if raw.dtype.kind not in "iuf" or (not isinstance(points, np.ndarray) and _holds_bool(points)):
        raise ValueError(f"{want}, got {points!r:.80} (dtype {raw.dtype})")
    if raw.ndim != 2 or raw.shape[1] != d:
        raise ValueError(f"{want}, got shape {raw.shape}")
    p = np.ascontiguousarray(raw, dtype=np.float64)
    inside = np.abs(p) <= _packed.MAX_EXTENT
    if not inside.all():
        k = int(np.flatnonzero(~inside.all(axis=1))[0])
        rule = "finite" if not np.all(np.isfinite(p[k])) else f"in {extent_interval()} (MAX_EXTENT)"
        raise ValueError(
            f"{name} must be finite with every coordinate in {extent_interval()} (MAX_EXTENT); "
            f"row {k} is {p[k].tolist()}, not {rule}"
        )
    return p


class World:
    """Obstacles of one or several fields, with batched compiled geometric queries.

    :param dim: the integer 2 or 3.
    :param shapes: primitives of that dimension (see :mod:`radar_avoid_gym.geometry.primitives`),
        each lying wholly (sizes included) within [-MAX_EXTENT, MAX_EXTENT] m on every axis; an
        obstacle that reaches beyond raises ``ValueError`` naming ``shapes[i]``.
    :param ground: a bool or None (None: True in 3D); 3D only: the half-space z < 0 is solid
        (collision, radar echo).
    :param region: optional ``(lo, hi)`` x-y corners (m, lo <= hi, within MAX_EXTENT) of the area
        the field covers; the spatial index spans it together with the obstacles' bounding boxes.
    :param cell_size: smallest spatial index cell edge, in (0, MAX_EXTENT] m (the grid keeps at
        most 512 cells per axis, so a huge field gets larger cells).
    """

    def __init__(
        self,
        dim: int,
        shapes: Sequence = (),
        ground: Optional[bool] = None,
        region: Optional[tuple[ArrayLike, ArrayLike]] = None,
        cell_size: float = DEFAULT_CELL_SIZE,
    ) -> None:
        _check_dim(dim)
        if isinstance(shapes, (str, bytes)) or not hasattr(shapes, "__iter__"):
            raise ValueError(f"shapes must be a sequence of obstacle primitives, got {shapes!r:.80}")
        shapes = tuple(shapes)
        obs, poly = pack_shapes(dim, shapes)
        check_rows(dim, obs, poly, "shapes")
        self._init(dim, obs, poly, ground, region, cell_size, shapes)

    @classmethod
    def from_rows(
        cls,
        dim: int,
        obs: np.ndarray,
        poly: Optional[np.ndarray] = None,
        ground: Optional[bool] = None,
        region: Optional[tuple[ArrayLike, ArrayLike]] = None,
        cell_size: float = DEFAULT_CELL_SIZE,
        boxes: Optional[bool] = None,
    ) -> "World":
        """A World straight from packed rows (the generators' fast path; ``shapes`` is built on
        first access). ``obs`` (N, 13) needs only the kind and parameter columns filled (``boxes=True``:
        the bounding-box columns are filled too, and are checked to hold each obstacle). The rows
        are used as they are (not copied).

        The rows are checked like primitives (:func:`~radar_avoid_gym.geometry.packed.check_rows`:
        kinds of ``dim``, finite parameters, everything within MAX_EXTENT): a bad row raises
        ``ValueError`` naming ``rows[i]`` and its parameter."""
        _check_dim(dim)
        out = object.__new__(cls)
        obs = _real_table(obs, "obs", (C.OBS_COLS,)).reshape(-1, C.OBS_COLS)
        poly = (
            empty_poly()
            if poly is None
            else _real_table(poly, "poly", (MAX_POLYGON_VERTICES, 5)).reshape(-1, MAX_POLYGON_VERTICES, 5)
        )
        check_rows(dim, obs, poly, "rows", given_boxes=bool(boxes))
        if not boxes:
            C.fill_boxes(obs, poly)  # (the rows are valid: the compiled fill reads only what they name)
        out._init(dim, obs, poly, ground, region, cell_size, None)
        return out

    def _init(self, dim, obs, poly, ground, region, cell_size, shapes) -> None:
        _check_dim(dim)
        if ground is not None and not isinstance(ground, (bool, np.bool_)):
            raise ValueError(f"ground must be True, False or None (3D: True), got {ground!r:.80}")
        if ground is None:
            ground = dim == 3
        if ground and dim == 2:
            raise ValueError("ground=True is only meaningful for a 3D world (dim=3)")
        _number(cell_size, "cell_size", 0.0, _packed.MAX_EXTENT, lo_open=True)
        self.dim = dim
        self.ground = bool(ground)
        self.cell_size = float(cell_size)
        self._shapes = shapes
        self.n_worlds = 1
        lo, hi = self._region_bounds(obs, region)
        self.region_lo = lo[None, :]
        self.region_hi = hi[None, :]
        slot, cells, items = build_grid(obs, lo, hi, self.cell_size)
        self.packed = PackedWorld(dim, self.ground, obs, poly, slot[None, :], cells, items)
        self._shape_counts = (len(obs),)

    def _region_bounds(self, obs: np.ndarray, region) -> tuple[np.ndarray, np.ndarray]:
        """x-y corners of the grid: the obstacles' boxes joined with ``region`` (checked)."""
        box = C.rows_extent(obs) if len(obs) else None
        if region is None:
            if box is None:
                return np.zeros(2), np.full(2, self.cell_size)
            return np.array(box[:2]), np.array(box[2:])

        def bad() -> ValueError:
            return ValueError(f"region must be (lo, hi) corners with lo <= hi, got {region!r}")

        try:
            arrays = type(region) is tuple and all(type(r) is np.ndarray and r.dtype.kind == "f" for r in region)
            if not arrays and (_holds_bool(region) or isinstance(region, (str, bytes))) or len(region) != 2:
                raise ValueError
            rlo = np.asarray(region[0], dtype=float)[:2]
            rhi = np.asarray(region[1], dtype=float)[:2]
        except (TypeError, ValueError, IndexError):
            raise bad() from None
        if rlo.shape != (2,) or rhi.shape != (2,):
            raise bad()
        x0, y0, x1, y1 = float(rlo[0]), float(rlo[1]), float(rhi[0]), float(rhi[1])
        if not (x0 <= x1 and y0 <= y1 and math.isfinite(x0 + y0 + x1 + y1)):
            raise bad()
        if not max(abs(x0), abs(y0), abs(x1), abs(y1)) <= _packed.MAX_EXTENT:
            raise ValueError(f"region corners must lie in {extent_interval()} (MAX_EXTENT), got {region!r}")
        if box is None:
            return np.array([x0, y0]), np.array([x1, y1])
        return np.array([min(x0, box[0]), min(y0, box[1])]), np.array([max(x1, box[2]), max(y1, box[3])])

    # ------------------------------------------------------------------ views
    @property
    def shapes(self) -> tuple:
        """The primitives of every field, in order (built from the rows on first use when the
        World was made from rows)."""
        if self._shapes is None:
            self._shapes = unpack_shapes(self.dim, self.packed.obs, self.packed.poly)
        return self._shapes

    @property
    def n_obstacles(self) -> int:
        return len(self.packed.obs)

    @property
    def box_lo(self) -> np.ndarray:
        """x-y lower corners (N, 2) of the obstacles' bounding boxes."""
        return self.packed.obs[:, 9:11]

    @property
    def box_hi(self) -> np.ndarray:
        return self.packed.obs[:, 11:13]

    @staticmethod
    def stack(worlds: Sequence["World"]) -> "World":
        """One World answering queries for each of ``worlds`` (query with ``world_index``)."""
        worlds = list(worlds)
        if not worlds:
            raise ValueError("World.stack needs at least one world")
        for i, w in enumerate(worlds):
            if not isinstance(w, World):
                raise ValueError(f"World.stack takes Worlds; worlds[{i}] is a {type(w).__name__}")
        first = worlds[0]
        for w in worlds:
            if w.dim != first.dim or w.ground != first.ground:
                raise ValueError("World.stack needs worlds of one dimension and one ground setting")
            if w.cell_size != first.cell_size:
                raise ValueError("World.stack needs worlds with one cell_size")
        obs, poly, slots, cells, items = [], [], [], [], []
        nb = pb = cb = ib = 0
        for w in worlds:
            p = w.packed
            o = p.obs.copy()
            o[o[:, 0] == K.POLYGON, 1] += pb
            obs.append(o)
            poly.append(p.poly)
            s = p.slots.copy()
            s[:, 0] += nb
            s[:, 2] += cb
            s[:, 3] += ib
            slots.append(s)
            cells.append(p.cells)
            items.append(p.items)
            nb, pb, cb, ib = nb + len(o), pb + len(p.poly), cb + len(p.cells), ib + len(p.items)
        out = object.__new__(World)
        out.dim, out.ground, out.cell_size = first.dim, first.ground, first.cell_size
        out._shapes = tuple(s for w in worlds for s in w.shapes)
        out.n_worlds = sum(w.n_worlds for w in worlds)
        out.region_lo = np.concatenate([w.region_lo for w in worlds])
        out.region_hi = np.concatenate([w.region_hi for w in worlds])
        out.packed = PackedWorld(
            first.dim,
            first.ground,
            np.concatenate(obs),
            np.concatenate(poly),
            np.concatenate(slots),
            np.concatenate(cells),
            np.concatenate(items),
        )
        return out

    # ------------------------------------------------------------------ argument checks
    def _world_index(self, world_index, n: int) -> np.ndarray:
        if world_index is None:
            if self.n_worlds != 1:
                raise ValueError("world_index is required for a stacked World")
            return np.zeros(n, dtype=np.int64)
        want = f"world_index must be integers in [0, {self.n_worlds - 1}], one for all points or one per point ({n})"
        try:
            raw = np.asarray(world_index)
        except (TypeError, ValueError):
            raise ValueError(f"{want}, got {world_index!r:.80}") from None
        if raw.dtype.kind not in "iu" or (not isinstance(world_index, np.ndarray) and _holds_bool(world_index)):
            raise ValueError(f"{want}, got {world_index!r:.80}")
        if raw.ndim > 1 or (raw.ndim == 1 and raw.shape[0] not in (1, n)):
            raise ValueError(f"{want}, got shape {raw.shape}")
        w = np.broadcast_to(raw, (n,))
        if n and (w.min() < 0 or w.max() >= self.n_worlds):
            raise ValueError(f"{want}, got values from {w.min()} to {w.max()}")
        return np.ascontiguousarray(w, dtype=np.int64)

    def _points(self, points, name: str = "points") -> np.ndarray:
        return _as_points(points, self.dim, name)

    # ------------------------------------------------------------------ queries
    def candidates(self, world: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(query, obstacle id) pairs whose x-y bounding boxes overlap the query boxes [lo, hi] (M, 2) m;
        ``world`` (M,) gives each query's field (integers in [0, n_worlds - 1])."""
        lo = _as_points(lo, 2, "lo")
        hi = _as_points(hi, 2, "hi")
        if lo.shape != hi.shape or np.any(hi < lo):
            raise ValueError(
                f"lo and hi must be boxes of one shape (M, 2) with lo <= hi, got shapes {lo.shape}, {hi.shape}"
            )
        world = self._world_index(world, len(lo))
        p = self.packed
        scratch = np.empty(max(len(p.items), 1), np.int64)
        qs, ids = [], []
        for k in range(len(world)):
            m = C.box_candidates_of(
                p.obs,
                p.slots,
                p.cells,
                p.items,
                int(world[k]),
                float(lo[k, 0]),
                float(lo[k, 1]),
                float(hi[k, 0]),
                float(hi[k, 1]),
                scratch,
            )
            got = np.unique(scratch[:m])
            qs.append(np.full(len(got), k, np.int64))
            ids.append(got)
        if not qs:
            return np.zeros(0, np.int64), np.zeros(0, np.int64)
        return np.concatenate(qs), np.concatenate(ids)

    def clearance(self, points, world_index=None, max_distance: Optional[float] = None) -> np.ndarray:
        """Signed distance (m) from each point (M, dim) to the nearest obstacle surface.

        Negative inside an obstacle (or below ground). With ``max_distance`` (>= 0) the
        answer is capped at that value and only nearby cells are visited; without it (or with
        ``inf``) the search widens until it is exact. A world without obstacles answers
        ``inf`` (2D) or the altitude (3D with ground).

        :param points: (M, dim) m, world frame, finite, within MAX_EXTENT (see the module docstring).
        :param world_index: the field of each point (stacked Worlds): an integer or (M,) integers.
        :param max_distance: None, or a number in [0, inf] m.
        :return: (M,) float64, m.
        """
        p = self._points(points)
        w = self._world_index(world_index, len(p))
        cap = np.inf if max_distance is None else _number(max_distance, "max_distance", 0.0, math.inf)
        out = np.empty(len(p))
        pk = self.packed
        C.clearance_batch(pk.obs, pk.poly, pk.slots, pk.cells, pk.items, self.ground, self.dim, w, p, cap, out)
        return out

    def swept_collision(self, start, end, radius: float, world_index=None) -> tuple[np.ndarray, np.ndarray]:
        """Continuous collision of a disc / sphere of ``radius`` m moving from ``start`` to ``end``.

        :return: ``(hit, fraction)``: ``hit[k]`` is True when the moving body touches an
            obstacle (distance <= radius) anywhere on the segment, and ``fraction[k]`` in
            [0, 1] is where along the segment the first contact happens (1.0 when none).

        ``start``, ``end``: (M, dim) m, one segment per row (see the module docstring); ``radius``
        in [0, MAX_EXTENT] m; ``world_index`` as for :meth:`clearance`.
        """
        p0 = self._points(start, "start")
        p1 = self._points(end, "end")
        if p0.shape != p1.shape:
            raise ValueError(f"start and end must have the same shape (M, {self.dim}), got {p0.shape} and {p1.shape}")
        radius = _number(radius, "radius", 0.0, _packed.MAX_EXTENT)
        w = self._world_index(world_index, len(p0))
        hit = np.zeros(len(p0), dtype=bool)
        frac = np.ones(len(p0))
        pk = self.packed
        C.swept_batch(
            pk.obs, pk.poly, pk.slots, pk.cells, pk.items, self.ground, self.dim, w, p0, p1, float(radius), hit, frac
        )
        return hit, frac

    def radar_scan(
        self, positions, axes, max_range: float, half_angle: float, bins: int, world_index=None
    ) -> np.ndarray:
        """Range (m) of the nearest obstacle point in each radar bin, ``max_range`` when none.

        2D: bins are equal angular slices of the sector of half angle ``half_angle`` (rad)
        about the unit axis; bin 0 is the rightmost (most clockwise seen from above). The range
        is the distance to the nearest obstacle point inside the slice (exact). 3D: see
        :mod:`radar_avoid_gym.geometry.scan3d`. Inside an obstacle every bin reads 0.

        :param positions: (M, dim) m, the radar apexes (see the module docstring).
        :param axes: (M, dim) unit axes (norm within 1e-6 of 1).
        :param max_range: in (0, MAX_EXTENT] m.
        :param half_angle: in (0, pi/2) rad (half the field of view).
        :param bins: an integer in [1, :data:`MAX_BINS`].
        :return: (M, bins) float64, m.
        """
        p = self._points(positions, "positions")
        u = self._points(axes, "axes")
        if u.shape != p.shape:
            raise ValueError(f"axes must have the shape of positions, (M, {self.dim}) = {p.shape}, got {u.shape}")
        norm = np.sqrt(np.einsum("ij,ij->i", u, u))
        if not np.all(np.abs(norm - 1.0) <= 1e-6):
            k = int(np.flatnonzero(~(np.abs(norm - 1.0) <= 1e-6))[0])
            raise ValueError(f"axes must be unit vectors (norm within 1e-6 of 1); row {k} has norm {norm[k]:g}")
        max_range = _number(max_range, "max_range", 0.0, _packed.MAX_EXTENT, lo_open=True)
        half_angle = _number(half_angle, "half_angle", 0.0, math.pi / 2, lo_open=True, hi_open=True, unit="rad")
        if isinstance(bins, (bool, np.bool_)) or not isinstance(bins, (int, np.integer)) or not 1 <= bins <= MAX_BINS:
            raise ValueError(f"bins must be an integer in [1, {MAX_BINS}], got {bins!r:.80}")
        w = self._world_index(world_index, len(p))
        out = np.empty((len(p), int(bins)))
        pk = self.packed
        if self.dim == 2:
            C.scan_batch_2d(
                pk.obs,
                pk.poly,
                pk.slots,
                pk.cells,
                pk.items,
                w,
                p,
                u,
                float(max_range),
                float(half_angle),
                int(bins),
                out,
            )
        else:
            scan_batch_3d(
                pk.obs,
                pk.slots,
                pk.cells,
                pk.items,
                self.ground,
                w,
                p,
                u,
                float(max_range),
                float(half_angle),
                int(bins),
                out,
            )
        return out

    # ------------------------------------------------------------------ interop
    @staticmethod
    def from_pymunk(space, cell_size: float = DEFAULT_CELL_SIZE) -> "World":
        """A 2D World from the static Circle / Segment / Poly shapes of a ``pymunk.Space``.

        World coordinates are taken as pymunk's (x, y) in metres. Shapes on
        non-static bodies, rounded polygons (radius > 0) and sensors are rejected.
        """
        import pymunk

        if not isinstance(space, pymunk.Space):
            raise ValueError(f"from_pymunk takes a pymunk.Space, got {type(space).__name__}")
        shapes: list[Any] = []
        for s in space.shapes:
            if s.body is None or s.body.body_type != pymunk.Body.STATIC:
                raise ValueError("from_pymunk accepts only shapes on static bodies")
            if s.sensor:
                continue
            tf = s.body.local_to_world
            if isinstance(s, pymunk.Circle):
                shapes.append(Circle((*tf(s.offset),), s.radius))
            elif isinstance(s, pymunk.Segment):
                shapes.append(Segment((*tf(s.a),), (*tf(s.b),), s.radius))
            elif isinstance(s, pymunk.Poly):
                if s.radius > 0:
                    raise ValueError("from_pymunk does not accept rounded polygons (Poly.radius > 0)")
                # get_vertices() is in body coordinates: move them to the world like the others
                shapes.append(Polygon(tuple((*tf(v),) for v in s.get_vertices())))
            else:
                raise ValueError(f"unsupported pymunk shape {type(s).__name__}")
        return World(2, shapes, cell_size=cell_size)
