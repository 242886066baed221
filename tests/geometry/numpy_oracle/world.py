"""The obstacle world: primitives packed into arrays, a spatial index, batched queries.

A :class:`World` holds the obstacles of one field, or of many fields at once
(``OracleWorld.stack``): every obstacle belongs to a world index, and every query
names the world it is asked in. The single environment is the batch of one;
the vector environment stacks one world per sub-environment. Units: metres,
world frame (z up, the ground is the plane z = 0 when ``ground`` is set).

Queries (all batched over a leading axis):

* :meth:`World.clearance` -- signed distance from points to the nearest
  obstacle surface (negative inside), exact.
* :meth:`World.swept_collision` -- continuous collision of a disc / sphere of
  radius ``radius`` moving along straight segments; exact up to 1e-9 of the
  segment (golden-section search on the convex signed distance of each
  candidate obstacle), so nothing tunnels through a thin wall or wire.
* :meth:`World.radar_scan` -- the radar geometry; see :mod:`radar_avoid_gym.geometry.scan`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Optional, Sequence

import numpy as np

from . import kernels as K
from .grid import UniformGrid
from radar_avoid_gym.geometry.primitives import (
    MAX_POLYGON_VERTICES,
    Box,
    Capsule,
    Circle,
    Cylinder,
    Polygon,
    Segment,
    Sphere,
)

#: Grid cell edge, metres. About a third of the default radar range: a scan visits a few cells.
DEFAULT_CELL_SIZE = 5.0

#: Distances within this many metres of ``radius`` count as contact in the swept test (it makes a
#: zero-thickness wall solid despite the finite precision of the line search).
CONTACT_TOLERANCE = 1e-7

_KINDS = {2: ("capsule", "polygon"), 3: ("capsule", "cylinder", "box")}


@dataclass(frozen=True)
class _Kind:
    name: str
    start: int  # first global obstacle id of this kind
    stop: int
    sdf: Callable[..., np.ndarray]  # kernel (points, *params) -> signed distance
    projection: Callable[..., np.ndarray]  # kernel (points, *params) -> nearest points
    params: tuple  # per-obstacle parameter arrays of this kind, indexed by local id

    def gather(self, local: np.ndarray) -> tuple:
        return tuple(a[local] for a in self.params)


class OracleWorld:
    """Obstacles of one or several fields, with batched geometric queries.

    :param dim: 2 or 3.
    :param shapes: primitives of that dimension (see :mod:`radar_avoid_gym.geometry.primitives`).
    :param ground: 3D only: the half-space z < 0 is solid (collision, radar echo).
    :param region: optional ``(lo, hi)`` corners (m) of the area the field covers; the
        spatial index spans it together with the obstacles' bounding boxes.
    :param cell_size: spatial index cell edge in metres.
    """

    def __init__(
        self,
        dim: int,
        shapes: Sequence = (),
        ground: Optional[bool] = None,
        region: Optional[tuple[Sequence[float], Sequence[float]]] = None,
        cell_size: float = DEFAULT_CELL_SIZE,
    ) -> None:
        if dim not in (2, 3):
            raise ValueError(f"dim must be 2 or 3, got {dim!r}")
        if ground is None:
            ground = dim == 3
        if ground and dim == 2:
            raise ValueError("ground=True is only meaningful for a 3D world (dim=3)")
        if not (np.isfinite(cell_size) and cell_size > 0):
            raise ValueError(f"cell_size must be > 0 m, got {cell_size!r}")
        self.dim = dim
        self.ground = bool(ground)
        self.shapes = tuple(shapes)
        self.cell_size = float(cell_size)
        self._pack(dim, self.shapes)
        self.n_worlds = 1
        self.owner = np.zeros(self._n_kind_total(), dtype=np.int64)
        lo, hi = self._region_bounds(region)
        self.region_lo = lo[None, :]
        self.region_hi = hi[None, :]
        self._finish()

    # ------------------------------------------------------------------ building
    def _pack(self, dim: int, shapes: Sequence) -> None:
        caps_a, caps_b, caps_r = [], [], []
        polys, cyls, boxes = [], [], []
        allowed = (Circle, Segment, Polygon) if dim == 2 else (Sphere, Capsule, Cylinder, Box)
        for i, s in enumerate(shapes):
            if not isinstance(s, allowed):
                names = ", ".join(t.__name__ for t in allowed)
                raise ValueError(f"shapes[{i}] is a {type(s).__name__}; a {dim}D world accepts {names}")
            if isinstance(s, (Circle, Sphere)):
                caps_a.append(s.center)
                caps_b.append(s.center)
                caps_r.append(s.radius)
            elif isinstance(s, (Segment, Capsule)):
                caps_a.append(s.a)
                caps_b.append(s.b)
                caps_r.append(s.radius)
            elif isinstance(s, Polygon):
                polys.append(s.vertices)
            elif isinstance(s, Cylinder):
                cyls.append((*s.center, s.radius, s.z_min, s.z_max))
            else:
                boxes.append((*s.center, *s.half_extents, s.yaw))
        self.caps_a = np.asarray(caps_a, dtype=float).reshape(-1, dim)
        self.caps_b = np.asarray(caps_b, dtype=float).reshape(-1, dim)
        self.caps_r = np.asarray(caps_r, dtype=float).reshape(-1)
        if dim == 2:
            self.poly_v, self.poly_n, self.poly_d = _pack_polygons(polys)
        else:
            cyl = np.asarray(cyls, dtype=float).reshape(-1, 5)
            self.cyl_c, self.cyl_r, self.cyl_z0, self.cyl_z1 = cyl[:, :2], cyl[:, 2], cyl[:, 3], cyl[:, 4]
            box = np.asarray(boxes, dtype=float).reshape(-1, 7)
            self.box_c, self.box_h = box[:, :3], box[:, 3:6]
            self.box_cos, self.box_sin = np.cos(box[:, 6]), np.sin(box[:, 6])

    def _region_bounds(self, region) -> tuple[np.ndarray, np.ndarray]:
        lo_list, hi_list = [], []
        if self._n_kind_total() > 0:
            lo, hi = self._obstacle_boxes()
            lo_list.append(lo.min(axis=0))
            hi_list.append(hi.max(axis=0))
        if region is not None:
            rlo = np.asarray(region[0], dtype=float)[:2]
            rhi = np.asarray(region[1], dtype=float)[:2]
            if rlo.shape != (2,) or rhi.shape != (2,) or np.any(rhi < rlo) or not np.all(np.isfinite([rlo, rhi])):
                raise ValueError(f"region must be (lo, hi) corners with lo <= hi, got {region!r}")
            lo_list.append(rlo)
            hi_list.append(rhi)
        if not lo_list:
            return np.zeros(2), np.full(2, self.cell_size)
        return np.min(lo_list, axis=0), np.max(hi_list, axis=0)

    def _n_kind_total(self) -> int:
        n = len(self.caps_r)
        if self.dim == 2:
            return n + len(self.poly_v)
        return n + len(self.cyl_r) + len(self.box_c)

    def _obstacle_boxes(self) -> tuple[np.ndarray, np.ndarray]:
        """Axis-aligned x-y bounding boxes (N, 2) of all obstacles, in global id order."""
        r = self.caps_r[:, None]
        lo = [np.minimum(self.caps_a[:, :2], self.caps_b[:, :2]) - r]
        hi = [np.maximum(self.caps_a[:, :2], self.caps_b[:, :2]) + r]
        if self.dim == 2:
            if len(self.poly_v):
                lo.append(self.poly_v.min(axis=1))
                hi.append(self.poly_v.max(axis=1))
        else:
            r = self.cyl_r[:, None]
            lo.append(self.cyl_c - r)
            hi.append(self.cyl_c + r)
            ext_x = np.abs(self.box_cos) * self.box_h[:, 0] + np.abs(self.box_sin) * self.box_h[:, 1]
            ext_y = np.abs(self.box_sin) * self.box_h[:, 0] + np.abs(self.box_cos) * self.box_h[:, 1]
            ext = np.stack([ext_x, ext_y], axis=1)
            lo.append(self.box_c[:, :2] - ext)
            hi.append(self.box_c[:, :2] + ext)
        return np.concatenate(lo).reshape(-1, 2), np.concatenate(hi).reshape(-1, 2)

    def _finish(self) -> None:
        """Derive the kind table, per-obstacle vertical extents and the grid."""
        n_caps = len(self.caps_r)
        kinds = [
            _Kind("capsule", 0, n_caps, K.capsule_sdf, K.capsule_projection, (self.caps_a, self.caps_b, self.caps_r))
        ]
        if self.dim == 2:
            n_poly = len(self.poly_v)
            kinds.append(
                _Kind(
                    "polygon",
                    n_caps,
                    n_caps + n_poly,
                    K.polygon_sdf,
                    K.polygon_projection,
                    (self.poly_v, self.poly_n, self.poly_d),
                )
            )
        else:
            n_cyl, n_box = len(self.cyl_r), len(self.box_c)
            kinds.append(
                _Kind(
                    "cylinder",
                    n_caps,
                    n_caps + n_cyl,
                    K.cylinder_sdf,
                    K.cylinder_projection,
                    (self.cyl_c, self.cyl_r, self.cyl_z0, self.cyl_z1),
                )
            )
            kinds.append(
                _Kind(
                    "box",
                    n_caps + n_cyl,
                    n_caps + n_cyl + n_box,
                    K.box_sdf,
                    K.box_projection,
                    (self.box_c, self.box_h, self.box_cos, self.box_sin),
                )
            )
        self._kinds = tuple(kinds)
        self.n_obstacles = kinds[-1].stop
        if self.dim == 3:
            # exact spheres: capsules whose two ends coincide
            self.is_sphere = np.zeros(self.n_obstacles, dtype=bool)
            self.is_sphere[:n_caps] = np.all(self.caps_a == self.caps_b, axis=1)
        self.box_lo, self.box_hi = self._obstacle_boxes()
        self.grid = UniformGrid.build(
            self.owner, self.box_lo, self.box_hi, self.n_worlds, self.cell_size, self.region_lo, self.region_hi
        )

    @staticmethod
    def stack(worlds: Sequence["OracleWorld"]) -> "OracleWorld":
        """One World answering queries for each of ``worlds`` (query with ``world_index``)."""
        if not worlds:
            raise ValueError("OracleWorld.stack needs at least one world")
        first = worlds[0]
        for w in worlds:
            if w.dim != first.dim or w.ground != first.ground:
                raise ValueError("OracleWorld.stack needs worlds of one dimension and one ground setting")
            if w.cell_size != first.cell_size:
                raise ValueError("OracleWorld.stack needs worlds with one cell_size")
        out = object.__new__(OracleWorld)
        out.dim, out.ground, out.cell_size = first.dim, first.ground, first.cell_size
        out.shapes = tuple(s for w in worlds for s in w.shapes)
        fields = ["caps_a", "caps_b", "caps_r"]
        fields += (
            ["poly_v", "poly_n", "poly_d"]
            if first.dim == 2
            else ["cyl_c", "cyl_r", "cyl_z0", "cyl_z1", "box_c", "box_h", "box_cos", "box_sin"]
        )
        for name in fields:
            setattr(out, name, np.concatenate([getattr(w, name) for w in worlds]))
        # global ids are grouped by kind, then by world within a kind
        owner_parts = []
        for kind_index in range(len(_KINDS[first.dim])):
            for wi, w in enumerate(worlds):
                k = w._kinds[kind_index]
                owner_parts.append(np.full(k.stop - k.start, wi, dtype=np.int64))
        out.owner = np.concatenate(owner_parts)
        out.n_worlds = sum(w.n_worlds for w in worlds)
        if any(w.n_worlds != 1 for w in worlds):
            raise ValueError("OracleWorld.stack takes single-field worlds")
        out.region_lo = np.concatenate([w.region_lo for w in worlds])
        out.region_hi = np.concatenate([w.region_hi for w in worlds])
        out._finish()
        return out

    # ------------------------------------------------------------------ per-kind kernels
    def _split(self, ids: np.ndarray) -> list:
        """``[(rows, kind, local ids)]`` for the kinds present in ``ids``; ``rows`` is None when one kind has them all."""
        if len(ids) == 0:
            return []
        lo, hi = int(ids.min()), int(ids.max())
        for k in self._kinds:
            if k.start <= lo and hi < k.stop:
                return [(None, k, ids - k.start)]
        parts = []
        for k in self._kinds:
            m = (ids >= k.start) & (ids < k.stop)
            if m.any():
                parts.append((m, k, ids[m] - k.start))
        return parts

    def _pair_function(self, ids: np.ndarray, projection: bool = False) -> Callable[[np.ndarray], np.ndarray]:
        """``f(points)``: :meth:`pair_sdf` (or :meth:`pair_projection`) for fixed ``ids``, gathered once.

        For repeated evaluation on the same pairs (line searches, ray marching).
        """
        dim = self.dim
        parts = [(rows, k.projection if projection else k.sdf, k.gather(local)) for rows, k, local in self._split(ids)]
        n = len(ids)
        shape = (n, dim) if projection else (n,)
        if len(parts) == 1 and parts[0][0] is None:
            _, kernel, params = parts[0]
            return lambda points: kernel(points, *params)

        def f(points: np.ndarray) -> np.ndarray:
            out = np.empty(shape)
            for rows, kernel, params in parts:
                out[rows] = kernel(points[rows], *params)
            return out

        return f

    def kind_of(self, ids: np.ndarray) -> np.ndarray:
        """Index into :attr:`kind_names` of each global obstacle id."""
        bounds = np.array([k.stop for k in self._kinds])
        return np.searchsorted(bounds, ids, side="right")

    @property
    def kind_names(self) -> tuple[str, ...]:
        return tuple(k.name for k in self._kinds)

    def pair_sdf(self, points: np.ndarray, ids: np.ndarray) -> np.ndarray:
        """Signed distance from ``points[k]`` to obstacle ``ids[k]`` (ground excluded)."""
        out = np.empty(len(ids))
        for rows, k, local in self._split(ids):
            if rows is None:
                return k.sdf(points, *k.gather(local))
            out[rows] = k.sdf(points[rows], *k.gather(local))
        return out

    def pair_projection(self, points: np.ndarray, ids: np.ndarray) -> np.ndarray:
        """Nearest point of obstacle ``ids[k]`` to ``points[k]`` (the point itself when inside)."""
        out = np.empty((len(ids), self.dim))
        for rows, k, local in self._split(ids):
            if rows is None:
                return k.projection(points, *k.gather(local))
            out[rows] = k.projection(points[rows], *k.gather(local))
        return out

    # ------------------------------------------------------------------ queries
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
        return w

    def _points(self, points, name: str = "points") -> np.ndarray:
        p = np.asarray(points, dtype=float)
        if p.ndim == 1:
            p = p[None, :]
        if p.ndim != 2 or p.shape[1] != self.dim:
            raise ValueError(f"{name} must have shape (M, {self.dim}), got {np.shape(points)}")
        return p

    def candidates(self, world: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(query, obstacle id) pairs whose x-y bounding boxes overlap the query boxes [lo, hi] (M, 2)."""
        q, ids = self.grid.candidates(world, lo, hi)
        keep = np.all((self.box_lo[ids] <= hi[q]) & (self.box_hi[ids] >= lo[q]), axis=1)
        return q[keep], ids[keep]

    def clearance(self, points, world_index=None, max_distance: Optional[float] = None) -> np.ndarray:
        """Signed distance (m) from each point (M, dim) to the nearest obstacle surface.

        Negative inside an obstacle (or below ground). With ``max_distance`` (>= 0) the
        answer is capped at that value and only nearby cells are visited;
        without it (or with ``inf``) the search widens until it is exact. A world without
        obstacles answers ``inf`` (2D) or the altitude (3D with ground).
        """
        p = self._points(points)
        w = self._world_index(world_index, len(p))
        cap = np.inf if max_distance is None else float(max_distance)
        if not cap >= 0.0:  # NaN or negative
            raise ValueError(f"max_distance must be >= 0 m or None, got {max_distance!r}")
        if cap == np.inf:
            max_distance = None  # no cap: the exact widening search (an infinite box has no cells)
        out = np.full(len(p), np.inf)
        if self.ground:
            out = p[:, 2].copy()
        if self.n_obstacles:
            radius = self.cell_size if max_distance is None else cap
            todo = np.arange(len(p))
            span = float(np.max(self.region_hi - self.region_lo)) + 1.0
            while len(todo):
                pts = p[todo]
                d = np.full(len(todo), np.inf)
                q, ids = self.candidates(w[todo], pts[:, :2] - radius, pts[:, :2] + radius)
                if len(q):
                    np.minimum.at(d, q, self.pair_sdf(pts[q], ids))
                out[todo] = np.minimum(out[todo], d)
                # a result beyond the searched radius may be beaten by an obstacle outside it
                unresolved = (out[todo] > radius) & (max_distance is None)
                far_outside = radius > span + np.max(np.abs(pts[:, :2] - self.region_lo[w[todo]]), axis=1)
                todo = todo[unresolved & ~far_outside]
                radius *= 2.0
        return np.minimum(out, cap)

    def swept_collision(self, start, end, radius: float, world_index=None) -> tuple[np.ndarray, np.ndarray]:
        """Continuous collision of a disc / sphere of ``radius`` m moving from ``start`` to ``end``.

        :return: ``(hit, fraction)``: ``hit[k]`` is True when the moving body
            touches an obstacle (distance <= radius) anywhere on the segment, and
            ``fraction[k]`` in [0, 1] is where along the segment the first
            contact happens (1.0 when there is none).
        """
        p0 = self._points(start, "start")
        p1 = self._points(end, "end")
        if p0.shape != p1.shape:
            raise ValueError("start and end must have the same shape")
        w = self._world_index(world_index, len(p0))
        hit = np.zeros(len(p0), dtype=bool)
        frac = np.ones(len(p0))
        if self.ground:
            z0, z1 = p0[:, 2], p1[:, 2]
            g_hit = np.minimum(z0, z1) <= radius
            dz = z0 - z1
            g_frac = np.where(z0 <= radius, 0.0, (z0 - radius) / np.where(dz > 0, dz, 1.0))
            hit |= g_hit
            frac = np.where(g_hit, np.clip(g_frac, 0.0, 1.0), frac)
        if self.n_obstacles:
            lo = np.minimum(p0, p1)[:, :2] - radius
            hi = np.maximum(p0, p1)[:, :2] + radius
            q, ids = self.candidates(w, lo, hi)
            if len(q):
                a, d = p0[q], p1[q] - p0[q]
                sdf = self._pair_function(ids)
                f0, f1 = sdf(a), sdf(a + d)
                # The signed distance is 1-Lipschitz: along the segment it stays above
                # (f0 + f1 - |d|) / 2. Pairs that cannot come within the contact distance skip the
                # line search (with a margin for rounding, so the answer is the same as without).
                length = np.sqrt(np.einsum("ij,ij->i", d, d))
                bound = 0.5 * (f0 + f1 - length)
                near = bound <= radius + CONTACT_TOLERANCE + 1e-9 * (1.0 + np.abs(f0) + np.abs(f1) + length)
                # a pair already in contact at the start needs no search: first contact at 0
                start_in = f0 <= radius + CONTACT_TOLERANCE
                if start_in.any():
                    hit[q[start_in]] = True
                    frac[q[start_in]] = 0.0
                    near &= ~start_in
                if not near.all():
                    q, ids, a, d, f0, f1 = q[near], ids[near], a[near], d[near], f0[near], f1[near]
                    sdf = self._pair_function(ids)
            if len(q):

                def along(s: np.ndarray) -> np.ndarray:
                    return sdf(a + s[:, None] * d)

                s_min, f_min = K.minimise_convex_on_unit_interval(along, len(q), ends=(f0, f1))
                touch = f_min <= radius + CONTACT_TOLERANCE
                if touch.any():
                    qs, s_t = q[touch], s_min[touch]
                    at, dt = a[touch], d[touch]
                    sdf_t = self._pair_function(ids[touch])
                    # first contact: bisection on [0, s_min], where the convex distance decreases
                    # (the pair starts clear of contact: those in contact at 0 are done above)
                    lo_s, hi_s = np.zeros(len(qs)), s_t.copy()
                    for _ in range(40):
                        mid = (lo_s + hi_s) / 2.0
                        inside = sdf_t(at + mid[:, None] * dt) <= radius + CONTACT_TOLERANCE
                        hi_s = np.where(inside, mid, hi_s)
                        lo_s = np.where(inside, lo_s, mid)
                    hit[qs] = True
                    np.minimum.at(frac, qs, hi_s)
        return hit, frac

    def radar_scan(
        self, positions, axes, max_range: float, half_angle: float, bins: int, world_index=None
    ) -> np.ndarray:
        """Range (m) of the nearest obstacle point in each radar bin, ``max_range`` when none.

        See :func:`radar_avoid_gym.geometry.scan.radar_scan` for the geometry.
        """
        from .scan import radar_scan

        p = self._points(positions, "positions")
        u = self._points(axes, "axes")
        w = self._world_index(world_index, len(p))
        return radar_scan(self, w, p, u, float(max_range), float(half_angle), int(bins))

    # ------------------------------------------------------------------ interop
    @staticmethod
    def from_pymunk(space, cell_size: float = DEFAULT_CELL_SIZE) -> "OracleWorld":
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
        return OracleWorld(2, shapes, cell_size=cell_size)


def _pack_polygons(polys: list) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Padded vertices (N, P, 2) and edge half-planes n.x <= d (padding n = 0, d = 1)."""
    n = len(polys)
    p = MAX_POLYGON_VERTICES
    verts = np.zeros((n, p, 2))
    normals = np.zeros((n, p, 2))
    offsets = np.ones((n, p))
    for i, vs in enumerate(polys):
        v = np.asarray(vs, dtype=float)
        m = len(v)
        verts[i, :m] = v
        # padding repeats v[0], so edge m-1 closes the polygon and later edges have zero length
        verts[i, m:] = v[0]
        edge = np.roll(v, -1, axis=0) - v
        # the hull is counter-clockwise: the outward normal of edge (dx, dy) is (dy, -dx)
        nrm = np.stack([edge[:, 1], -edge[:, 0]], axis=1)
        nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
        normals[i, :m] = nrm
        offsets[i, :m] = np.einsum("ij,ij->i", nrm, v)
    return verts, normals, offsets
