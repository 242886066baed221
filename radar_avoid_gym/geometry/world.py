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
"""

from __future__ import annotations

from typing import Optional, Sequence

import numpy as np

from . import compiled as C
from .packed import PackedWorld, build_grid, empty_poly, finish_rows
from .primitives import MAX_POLYGON_VERTICES, Box, Capsule, Circle, Cylinder, Polygon, Segment, Sphere
from . import scan3d
from .scan3d import scan_batch_3d

#: Grid cell edge, metres. About a third of the default radar range: a scan visits a few cells.
DEFAULT_CELL_SIZE = 5.0

#: Distances within this many metres of ``radius`` count as contact in the swept test (it makes a
#: zero-thickness wall solid despite the finite precision of the line search).
CONTACT_TOLERANCE = C.CONTACT_TOLERANCE


def pack_shapes(dim: int, shapes: Sequence) -> tuple[np.ndarray, np.ndarray]:
    """Packed rows (N, 13) and polygon table (P, 8, 5) of primitives of dimension ``dim``."""
    allowed = (Circle, Segment, Polygon) if dim == 2 else (Sphere, Capsule, Cylinder, Box)
    obs = np.zeros((len(shapes), C.OBS_COLS))
    polys = []
    for i, s in enumerate(shapes):
        if not isinstance(s, allowed):
            names = ", ".join(t.__name__ for t in allowed)
            raise ValueError(f"shapes[{i}] is a {type(s).__name__}; a {dim}D world accepts {names}")
        row = obs[i]
        if isinstance(s, Circle):
            row[0] = C.CIRCLE
            row[1:4] = (*s.center, s.radius)
        elif isinstance(s, Segment):
            row[0] = C.SEGMENT
            row[1:6] = (*s.a, *s.b, s.radius)
        elif isinstance(s, Polygon):
            row[0] = C.POLYGON
            row[1:3] = (len(polys), len(s.vertices))
            polys.append(s.vertices)
        elif isinstance(s, Sphere):
            row[0] = C.SPHERE
            row[1:5] = (*s.center, s.radius)
        elif isinstance(s, Capsule):
            row[0] = C.CAPSULE
            row[1:8] = (*s.a, *s.b, s.radius)
        elif isinstance(s, Cylinder):
            row[0] = C.CYLINDER
            row[1:6] = (*s.center, s.radius, s.z_min, s.z_max)
        else:
            row[0] = C.BOX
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
    out = []
    for row in obs:
        k, p = int(row[0]), row[1:9]
        if k == C.CIRCLE:
            out.append(Circle((p[0], p[1]), p[2]))
        elif k == C.SEGMENT:
            out.append(Segment((p[0], p[1]), (p[2], p[3]), p[4]))
        elif k == C.POLYGON:
            v = poly[int(p[0]), : int(p[1]), :2]
            out.append(Polygon(tuple(map(tuple, v.tolist()))))
        elif k == C.SPHERE:
            out.append(Sphere((p[0], p[1], p[2]), p[3]))
        elif k == C.CAPSULE:
            out.append(Capsule((p[0], p[1], p[2]), (p[3], p[4], p[5]), p[6]))
        elif k == C.CYLINDER:
            out.append(Cylinder((p[0], p[1]), p[2], p[3], p[4]))
        else:
            yaw = float(np.arctan2(p[7], p[6]))
            out.append(Box((p[0], p[1], p[2]), (p[3], p[4], p[5]), yaw))
    return tuple(out)


class World:
    """Obstacles of one or several fields, with batched compiled geometric queries.

    :param dim: 2 or 3.
    :param shapes: primitives of that dimension (see :mod:`radar_avoid_gym.geometry.primitives`).
    :param ground: 3D only: the half-space z < 0 is solid (collision, radar echo).
    :param region: optional ``(lo, hi)`` corners (m) of the area the field covers; the
        spatial index spans it together with the obstacles' bounding boxes.
    :param cell_size: smallest spatial index cell edge in metres (the grid keeps at most
        512 cells per axis, so a huge field gets larger cells).
    """

    def __init__(
        self,
        dim: int,
        shapes: Sequence = (),
        ground: Optional[bool] = None,
        region: Optional[tuple[Sequence[float], Sequence[float]]] = None,
        cell_size: float = DEFAULT_CELL_SIZE,
    ) -> None:
        shapes = tuple(shapes)
        obs, poly = pack_shapes(dim if dim in (2, 3) else 2, shapes) if dim in (2, 3) else (None, None)
        self._init(dim, obs, poly, ground, region, cell_size, shapes)

    @classmethod
    def from_rows(
        cls,
        dim: int,
        obs: np.ndarray,
        poly: Optional[np.ndarray] = None,
        ground: Optional[bool] = None,
        region: Optional[tuple[Sequence[float], Sequence[float]]] = None,
        cell_size: float = DEFAULT_CELL_SIZE,
        boxes: Optional[bool] = None,
    ) -> "World":
        """A World straight from packed rows (the generators' fast path; ``shapes`` is built on
        first access). ``obs`` (N, 13) needs only the kind and parameter columns filled (``boxes=True``:
        the bounding-box columns are filled too). The rows are used as they are (not copied)."""
        out = object.__new__(cls)
        obs = np.ascontiguousarray(obs, dtype=float).reshape(-1, C.OBS_COLS)
        poly = empty_poly() if poly is None else np.ascontiguousarray(poly, dtype=float).reshape(-1, 8, 5)
        if boxes is None:
            finish_rows(obs, poly)
        out._init(dim, obs, poly, ground, region, cell_size, None)
        return out

    def _init(self, dim, obs, poly, ground, region, cell_size, shapes) -> None:
        if dim not in (2, 3):
            raise ValueError(f"dim must be 2 or 3, got {dim!r}")
        if ground is None:
            ground = dim == 3
        if ground and dim == 2:
            raise ValueError("ground=True is only meaningful for a 3D world (dim=3)")
        if isinstance(cell_size, bool) or not isinstance(cell_size, (int, float, np.integer, np.floating)) or not (
            np.isfinite(cell_size) and cell_size > 0
        ):
            raise ValueError(f"cell_size must be > 0 m, got {cell_size!r}")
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
        lo_list, hi_list = [], []
        if len(obs):
            lo_list.append(obs[:, 9:11].min(axis=0))
            hi_list.append(obs[:, 11:13].max(axis=0))
        if region is not None:
            try:
                rlo = np.asarray(region[0], dtype=float)[:2]
                rhi = np.asarray(region[1], dtype=float)[:2]
            except (TypeError, ValueError, IndexError):
                raise ValueError(f"region must be (lo, hi) corners with lo <= hi, got {region!r}") from None
            if rlo.shape != (2,) or rhi.shape != (2,) or np.any(rhi < rlo) or not np.all(np.isfinite([rlo, rhi])):
                raise ValueError(f"region must be (lo, hi) corners with lo <= hi, got {region!r}")
            lo_list.append(rlo)
            hi_list.append(rhi)
        if not lo_list:
            return np.zeros(2), np.full(2, self.cell_size)
        return np.min(lo_list, axis=0), np.max(hi_list, axis=0)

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
        if not worlds:
            raise ValueError("World.stack needs at least one world")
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
            o[o[:, 0] == C.POLYGON, 1] += pb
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
        out.packed = PackedWorld(first.dim, first.ground, np.concatenate(obs), np.concatenate(poly),
                                 np.concatenate(slots), np.concatenate(cells), np.concatenate(items))
        return out

    # ------------------------------------------------------------------ argument checks
    def _world_index(self, world_index, n: int) -> np.ndarray:
        if world_index is None:
            if self.n_worlds != 1:
                raise ValueError("world_index is required for a stacked World")
            return np.zeros(n, dtype=np.int64)
        w = np.asarray(world_index, dtype=np.int64).reshape(-1)
        if w.shape != (n,):
            w = np.broadcast_to(w, (n,)).copy()
        if n and (w.min() < 0 or w.max() >= self.n_worlds):
            raise ValueError(f"world_index must be in [0, {self.n_worlds - 1}]")
        return np.ascontiguousarray(w)

    def _points(self, points, name: str = "points") -> np.ndarray:
        p = np.asarray(points, dtype=float)
        if p.ndim == 1:
            p = p[None, :]
        if p.ndim != 2 or p.shape[1] != self.dim:
            raise ValueError(f"{name} must have shape (M, {self.dim}), got {np.shape(points)}")
        return np.ascontiguousarray(p)

    # ------------------------------------------------------------------ queries
    def candidates(self, world: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(query, obstacle id) pairs whose x-y bounding boxes overlap the query boxes [lo, hi] (M, 2)."""
        p = self.packed
        scratch = np.empty(max(len(p.items), 1), np.int64)
        qs, ids = [], []
        for k in range(len(world)):
            m = C.box_candidates(p.slots, p.cells, p.items, p.obs, int(world[k]), float(lo[k, 0]), float(lo[k, 1]),
                                 float(hi[k, 0]), float(hi[k, 1]), scratch)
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
        """
        p = self._points(points)
        w = self._world_index(world_index, len(p))
        cap = np.inf if max_distance is None else float(max_distance)
        if not cap >= 0.0:  # NaN or negative
            raise ValueError(f"max_distance must be >= 0 m or None, got {max_distance!r}")
        out = np.empty(len(p))
        pk = self.packed
        C.clearance_batch(pk.obs, pk.poly, pk.slots, pk.cells, pk.items, self.ground, self.dim, w, p, cap, out)
        return out

    def swept_collision(self, start, end, radius: float, world_index=None) -> tuple[np.ndarray, np.ndarray]:
        """Continuous collision of a disc / sphere of ``radius`` m moving from ``start`` to ``end``.

        :return: ``(hit, fraction)``: ``hit[k]`` is True when the moving body touches an
            obstacle (distance <= radius) anywhere on the segment, and ``fraction[k]`` in
            [0, 1] is where along the segment the first contact happens (1.0 when none).
        """
        p0 = self._points(start, "start")
        p1 = self._points(end, "end")
        if p0.shape != p1.shape:
            raise ValueError("start and end must have the same shape")
        w = self._world_index(world_index, len(p0))
        hit = np.zeros(len(p0), dtype=bool)
        frac = np.ones(len(p0))
        pk = self.packed
        C.swept_batch(pk.obs, pk.poly, pk.slots, pk.cells, pk.items, self.ground, self.dim, w, p0, p1,
                      float(radius), hit, frac)
        return hit, frac

    def radar_scan(self, positions, axes, max_range: float, half_angle: float, bins: int, world_index=None) -> np.ndarray:
        """Range (m) of the nearest obstacle point in each radar bin, ``max_range`` when none.

        2D: bins are equal angular slices of the sector of half angle ``half_angle`` (rad)
        about the unit axis; bin 0 is the rightmost (most clockwise seen from above). The range
        is the distance to the nearest obstacle point inside the slice (exact). 3D: see
        :mod:`radar_avoid_gym.geometry.scan3d`. Inside an obstacle every bin reads 0.
        """
        p = self._points(positions, "positions")
        u = self._points(axes, "axes")
        w = self._world_index(world_index, len(p))
        out = np.empty((len(p), int(bins)))
        pk = self.packed
        if self.dim == 2:
            C.scan_batch_2d(pk.obs, pk.poly, pk.slots, pk.cells, pk.items, w, p, u, float(max_range),
                            float(half_angle), int(bins), out)
        else:
            scan_batch_3d(pk.obs, pk.slots, pk.cells, pk.items, self.ground, w, p, u, float(max_range),
                          float(half_angle), int(bins), out)
        return out

    # ------------------------------------------------------------------ interop
    @staticmethod
    def from_pymunk(space, cell_size: float = DEFAULT_CELL_SIZE) -> "World":
        """A 2D World from the static Circle / Segment / Poly shapes of a ``pymunk.Space``.

        World coordinates are taken as pymunk's (x, y) in metres. Shapes on
        non-static bodies, rounded polygons (radius > 0) and sensors are rejected.
        """
        import pymunk

        shapes = []
        for s in space.shapes:
            if s.body.body_type != pymunk.Body.STATIC:
                raise ValueError("from_pymunk accepts only shapes on static bodies")
            if s.sensor:
                continue
            tf = s.body.local_to_world
            if isinstance(s, pymunk.Circle):
                shapes.append(Circle(tuple(tf(s.offset)), s.radius))
            elif isinstance(s, pymunk.Segment):
                shapes.append(Segment(tuple(tf(s.a)), tuple(tf(s.b)), s.radius))
            elif isinstance(s, pymunk.Poly):
                if s.radius > 0:
                    raise ValueError("from_pymunk does not accept rounded polygons (Poly.radius > 0)")
                # get_vertices() is in body coordinates: move them to the world like the others
                shapes.append(Polygon(tuple(tuple(tf(v)) for v in s.get_vertices())))
            else:
                raise ValueError(f"unsupported pymunk shape {type(s).__name__}")
        return World(2, shapes, cell_size=cell_size)
