"""Independent references for the geometry tests: pymunk spaces, dense surface samples, brute force.

A plain module (not a conftest) with a name that cannot clash with other test folders.
Nothing here calls the code under test.
"""

from __future__ import annotations

import math

import numpy as np
import pymunk

from radar_avoid_gym.geometry import Box, Capsule, Circle, Cylinder, Polygon, Segment, Sphere

FILTER = pymunk.ShapeFilter()


# ------------------------------------------------------------------ 2D
def pymunk_shape(body: pymunk.Body, s) -> pymunk.Shape:
    """The pymunk shape equal to a 2D primitive (body at the origin, unrotated)."""
    if isinstance(s, Circle):
        return pymunk.Circle(body, s.radius, s.center)
    if isinstance(s, Segment):
        return pymunk.Segment(body, s.a, s.b, s.radius)
    if isinstance(s, Polygon):
        return pymunk.Poly(body, list(s.vertices), radius=0.0)
    raise TypeError(type(s))


def pymunk_space(shapes) -> tuple[pymunk.Space, list]:
    space = pymunk.Space()
    made = [pymunk_shape(space.static_body, s) for s in shapes]
    space.add(*made)
    return space, made


def random_field_2d(rng: np.random.Generator, n: int = 25, size: float = 30.0, thin_walls: bool = True) -> list:
    """Circles, segments (some of zero thickness) and convex polygons in [0, size]^2."""
    shapes = []
    for _ in range(n):
        kind = rng.integers(3)
        c = rng.uniform(0.0, size, 2)
        if kind == 0:
            shapes.append(Circle(tuple(c), float(rng.uniform(0.1, 2.0))))
        elif kind == 1:
            d = rng.normal(size=2)
            d *= rng.uniform(0.5, 8.0) / np.linalg.norm(d)
            r = 0.0 if (thin_walls and rng.random() < 0.4) else float(rng.uniform(0.02, 0.6))
            shapes.append(Segment(tuple(c - d / 2), tuple(c + d / 2), r))
        else:
            m = int(rng.integers(3, 9))
            ang = np.sort(rng.uniform(0.0, 2 * np.pi, m))
            rad = rng.uniform(0.5, 3.0, m)
            pts = c + np.stack([rad * np.cos(ang), rad * np.sin(ang)], axis=1)
            try:
                shapes.append(Polygon(tuple(map(tuple, pts))))
            except ValueError:  # degenerate hull
                shapes.append(Circle(tuple(c), 1.0))
    return shapes


def point_segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    ab = b - a
    den = float(ab @ ab)
    t = 0.0 if den == 0.0 else min(1.0, max(0.0, float((p - a) @ ab) / den))
    return float(np.linalg.norm(p - (a + t * ab)))


def _orient(a, b, c) -> float:
    return (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])


def segment_segment_distance_2d(p0, p1, q0, q1) -> float:
    p0, p1, q0, q1 = map(lambda v: np.asarray(v, dtype=float), (p0, p1, q0, q1))
    d1, d2 = _orient(q0, q1, p0), _orient(q0, q1, p1)
    d3, d4 = _orient(p0, p1, q0), _orient(p0, p1, q1)
    if d1 * d2 < 0 and d3 * d4 < 0:
        return 0.0
    return min(
        point_segment_distance(p0, q0, q1),
        point_segment_distance(p1, q0, q1),
        point_segment_distance(q0, p0, p1),
        point_segment_distance(q1, p0, p1),
    )


def polygon_contains(poly: Polygon, p) -> bool:
    v = np.asarray(poly.vertices)
    w = np.roll(v, -1, axis=0)
    cross = (w[:, 0] - v[:, 0]) * (p[1] - v[:, 1]) - (w[:, 1] - v[:, 1]) * (p[0] - v[:, 0])
    return bool(np.all(cross >= 0.0))  # counter-clockwise hull


def signed_segment_segment_2d(p0, p1, q0, q1) -> float:
    """Distance between two segments; when they cross properly, minus the smallest shift that undoes it."""
    p0, p1, q0, q1 = map(lambda v: np.asarray(v, dtype=float), (p0, p1, q0, q1))
    d = min(
        point_segment_distance(p0, q0, q1),
        point_segment_distance(p1, q0, q1),
        point_segment_distance(q0, p0, p1),
        point_segment_distance(q1, p0, p1),
    )
    crossing = _orient(q0, q1, p0) * _orient(q0, q1, p1) < 0 and _orient(p0, p1, q0) * _orient(p0, p1, q1) < 0
    return -d if crossing else d


def polygon_depth(poly: Polygon, pts: np.ndarray) -> np.ndarray:
    """Distance inside the polygon (to the nearest edge line), negative outside-ish (plane excess)."""
    v = np.asarray(poly.vertices)
    e = np.roll(v, -1, axis=0) - v
    n = np.stack([e[:, 1], -e[:, 0]], axis=1) / np.linalg.norm(e, axis=1)[:, None]  # outward (CCW hull)
    return np.min(np.einsum("ki,ki->k", n, v)[None, :] - pts @ n.T, axis=1)


def path_margin_2d(shape, p0, p1, radius: float) -> float:
    """Signed robustness of "a disc of ``radius`` moving p0 -> p1 touches ``shape``".

    Positive: the path misses by that distance. Negative: it hits, and still would after any
    perturbation smaller than the magnitude (up to the sampling of polygon depths).
    """
    p0, p1 = np.asarray(p0, float), np.asarray(p1, float)
    if isinstance(shape, Circle):
        return point_segment_distance(np.asarray(shape.center), p0, p1) - shape.radius - radius
    if isinstance(shape, Segment):
        return signed_segment_segment_2d(p0, p1, shape.a, shape.b) - shape.radius - radius
    dist = path_distance_2d(shape, p0, p1)
    if dist > 0.0:
        return dist - radius
    s = np.linspace(0.0, 1.0, 2001)[:, None]
    return -radius - float(polygon_depth(shape, p0 + s * (p1 - p0)).max())


def _first_circle_hit(p0, d, c, r) -> float:
    """First s in [0, 1] with |p0 + s d - c| <= r, for p0 outside; inf if none."""
    m = p0 - c
    a, b, cc = float(d @ d), float(m @ d), float(m @ m) - r * r
    disc = b * b - a * cc
    if a == 0.0 or disc < 0.0:
        return np.inf
    s = (-b - math.sqrt(disc)) / a
    return s if 0.0 <= s <= 1.0 else np.inf


def _first_band_hit(p0, d, a, b, r) -> float:
    """First s where the path reaches the two faces of the band of half-width r about segment a-b."""
    e = b - a
    L = float(np.linalg.norm(e))
    if L == 0.0:
        return np.inf
    t, n = e / L, np.array([-e[1], e[0]]) / L
    best = np.inf
    for side in (1.0, -1.0):
        off = side * r  # face: (x - a).n = off, entered from the side where side * (x - a).n > r
        h0 = float((p0 - a) @ n) - off
        dh = float(d @ n)
        if dh == 0.0 or side * h0 < 0.0:
            continue
        s = -h0 / dh
        if 0.0 <= s <= 1.0:
            x = p0 + s * d
            if 0.0 <= float((x - a) @ t) <= L:
                best = min(best, s)
    return best


def first_contact_2d(shape, p0, p1, radius: float) -> float:
    """Exact first contact fraction of a disc moving p0 -> p1 (p0 clear of the shape); inf if none.

    The disc touches the shape when its centre enters the shape grown by ``radius``; the grown
    shape's boundary is covered by the grown features (vertex/end circles, offset edges).
    """
    p0, p1 = np.asarray(p0, float), np.asarray(p1, float)
    d = p1 - p0
    if isinstance(shape, Circle):
        return _first_circle_hit(p0, d, np.asarray(shape.center), shape.radius + radius)
    if isinstance(shape, Segment):
        a, b, r = np.asarray(shape.a), np.asarray(shape.b), shape.radius + radius
        hits = [_first_circle_hit(p0, d, a, r), _first_circle_hit(p0, d, b, r), _first_band_hit(p0, d, a, b, r)]
        if r == 0.0:  # a bare segment: the crossing point of the two lines
            den = d[0] * (b - a)[1] - d[1] * (b - a)[0]
            if den != 0.0:
                w = a - p0
                s = (w[0] * (b - a)[1] - w[1] * (b - a)[0]) / den
                u = (w[0] * d[1] - w[1] * d[0]) / den
                if 0.0 <= s <= 1.0 and 0.0 <= u <= 1.0:
                    hits.append(s)
        return min(hits)
    v = np.asarray(shape.vertices)
    hits = []
    for i in range(len(v)):
        a, b = v[i], v[(i + 1) % len(v)]
        e = b - a
        n = np.array([e[1], -e[0]]) / np.linalg.norm(e)  # outward for a counter-clockwise hull
        h0 = float((p0 - a) @ n) - radius
        dh = float(d @ n)
        if dh < 0.0 and h0 >= 0.0:
            s = -h0 / dh
            x = p0 + s * d - radius * n
            if s <= 1.0 and 0.0 <= float((x - a) @ e) <= float(e @ e):
                hits.append(s)
        if radius > 0.0:
            hits.append(_first_circle_hit(p0, d, a, radius))
    return min(hits, default=np.inf)


def path_distance_2d(shape, p0, p1) -> float:
    """Distance from the segment p0-p1 to a 2D primitive (0 when they meet), by elementary geometry."""
    p0, p1 = np.asarray(p0, float), np.asarray(p1, float)
    if isinstance(shape, Circle):
        return max(0.0, point_segment_distance(np.asarray(shape.center), p0, p1) - shape.radius)
    if isinstance(shape, Segment):
        return max(0.0, segment_segment_distance_2d(p0, p1, shape.a, shape.b) - shape.radius)
    if polygon_contains(shape, p0) or polygon_contains(shape, p1):
        return 0.0
    v = np.asarray(shape.vertices)
    return min(segment_segment_distance_2d(p0, p1, v[i], v[(i + 1) % len(v)]) for i in range(len(v)))


def boundary_samples_2d(shape, h: float) -> np.ndarray:
    """Points on the boundary of a 2D primitive, no two neighbours more than ``h`` apart (arc length)."""

    def arc(c, r, a0, a1):
        n = max(2, int(math.ceil(abs(a1 - a0) * r / h)) + 1)
        t = np.linspace(a0, a1, n)
        return np.asarray(c) + r * np.stack([np.cos(t), np.sin(t)], axis=1)

    def line(a, b):
        a, b = np.asarray(a, float), np.asarray(b, float)
        n = max(2, int(math.ceil(np.linalg.norm(b - a) / h)) + 1)
        t = np.linspace(0.0, 1.0, n)[:, None]
        return a + t * (b - a)

    if isinstance(shape, Circle):
        return arc(shape.center, shape.radius, 0.0, 2 * np.pi)
    if isinstance(shape, Segment):
        a, b, r = np.asarray(shape.a), np.asarray(shape.b), shape.radius
        if r == 0.0:
            return line(a, b)
        d = b - a
        L = np.linalg.norm(d)
        th = math.atan2(d[1], d[0]) if L > 0 else 0.0
        n = np.array([-math.sin(th), math.cos(th)])
        return np.concatenate(
            [
                line(a + r * n, b + r * n),
                line(a - r * n, b - r * n),
                arc(b, r, th - np.pi / 2, th + np.pi / 2),
                arc(a, r, th + np.pi / 2, th + 3 * np.pi / 2),
            ]
        )
    v = np.asarray(shape.vertices)
    return np.concatenate([line(v[i], v[(i + 1) % len(v)]) for i in range(len(v))])


# ------------------------------------------------------------------ 3D
def _unit_perp(d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    d = d / np.linalg.norm(d)
    helper = np.array([1.0, 0.0, 0.0]) if abs(d[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    n1 = np.cross(d, helper)
    n1 /= np.linalg.norm(n1)
    return n1, np.cross(d, n1)


def _ball_cap(c, r, axis, h, full: bool) -> np.ndarray:
    """Sphere (full) or hemisphere toward ``axis`` points, geodesic grid with steps <= h."""
    n1, n2 = _unit_perp(axis)
    axis = axis / np.linalg.norm(axis)
    top = np.pi if full else np.pi / 2
    n_th = max(2, int(math.ceil(top * r / h)) + 1)
    out = []
    for th in np.linspace(0.0, top, n_th):
        ring_r = r * math.sin(th)
        n_ph = max(1, int(math.ceil(2 * np.pi * ring_r / h)))
        ph = np.linspace(0.0, 2 * np.pi, n_ph, endpoint=False)
        out.append(c + r * math.cos(th) * axis + ring_r * (np.cos(ph)[:, None] * n1 + np.sin(ph)[:, None] * n2))
    return np.concatenate(out)


def _disc(c, r, z, h) -> np.ndarray:
    out = []
    for rr in np.linspace(0.0, r, max(2, int(math.ceil(r / h)) + 1)):
        n = max(1, int(math.ceil(2 * np.pi * rr / h)))
        ph = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
        out.append(np.stack([c[0] + rr * np.cos(ph), c[1] + rr * np.sin(ph), np.full(n, z)], axis=1))
    return np.concatenate(out)


def _grid(n_a: int, n_b: int) -> tuple[np.ndarray, np.ndarray]:
    a, b = np.meshgrid(np.linspace(0.0, 1.0, n_a), np.linspace(0.0, 1.0, n_b), indexing="ij")
    return a.ravel(), b.ravel()


def box_axes(box: Box) -> np.ndarray:
    c, s = math.cos(box.yaw), math.sin(box.yaw)
    return np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])  # rows: local x, y, z in world


def surface_samples_3d(shape, h: float) -> np.ndarray:
    """Points on the surface of a 3D primitive; every surface point is within h of one of them."""
    if isinstance(shape, Sphere):
        return _ball_cap(np.asarray(shape.center), shape.radius, np.array([0.0, 0.0, 1.0]), h, True)
    if isinstance(shape, Capsule):
        a, b, r = np.asarray(shape.a), np.asarray(shape.b), shape.radius
        d = b - a
        L = float(np.linalg.norm(d))
        if L == 0.0:
            return _ball_cap(a, r, np.array([0.0, 0.0, 1.0]), h, True)
        if r == 0.0:
            return a + np.linspace(0.0, 1.0, int(math.ceil(L / h)) + 1)[:, None] * d
        n1, n2 = _unit_perp(d)
        t, ph = _grid(int(math.ceil(L / h)) + 1, int(math.ceil(2 * np.pi * r / h)) + 1)
        ph = ph * 2 * np.pi
        body = a + t[:, None] * d + r * (np.cos(ph)[:, None] * n1 + np.sin(ph)[:, None] * n2)
        return np.concatenate([body, _ball_cap(b, r, d, h, False), _ball_cap(a, r, -d, h, False)])
    if isinstance(shape, Cylinder):
        c, r = np.asarray(shape.center), shape.radius
        H = shape.z_max - shape.z_min
        z, ph = _grid(int(math.ceil(H / h)) + 1, int(math.ceil(2 * np.pi * r / h)) + 1)
        ph = ph * 2 * np.pi
        side = np.stack([c[0] + r * np.cos(ph), c[1] + r * np.sin(ph), shape.z_min + z * H], axis=1)
        return np.concatenate([side, _disc(c, r, shape.z_min, h), _disc(c, r, shape.z_max, h)])
    if isinstance(shape, Box):
        R = box_axes(shape)
        he = np.asarray(shape.half_extents)
        faces = []
        for k in range(3):
            i, j = [m for m in range(3) if m != k]
            u, v = _grid(int(math.ceil(2 * he[i] / h)) + 1, int(math.ceil(2 * he[j] / h)) + 1)
            for sign in (-1.0, 1.0):
                local = np.zeros((len(u), 3))
                local[:, i] = (2 * u - 1) * he[i]
                local[:, j] = (2 * v - 1) * he[j]
                local[:, k] = sign * he[k]
                faces.append(local)
        return np.asarray(shape.center) + np.concatenate(faces) @ R
    raise TypeError(type(shape))


def contains_3d(shape, p: np.ndarray) -> np.ndarray:
    """Closed-set membership of points (N, 3)."""
    if isinstance(shape, Sphere):
        return np.linalg.norm(p - np.asarray(shape.center), axis=1) <= shape.radius
    if isinstance(shape, Capsule):
        a, b = np.asarray(shape.a), np.asarray(shape.b)
        d = b - a
        den = float(d @ d)
        t = np.zeros(len(p)) if den == 0 else np.clip((p - a) @ d / den, 0.0, 1.0)
        return np.linalg.norm(p - (a + t[:, None] * d), axis=1) <= shape.radius
    if isinstance(shape, Cylinder):
        r = np.linalg.norm(p[:, :2] - np.asarray(shape.center), axis=1)
        return (r <= shape.radius) & (p[:, 2] >= shape.z_min) & (p[:, 2] <= shape.z_max)
    if isinstance(shape, Box):
        local = (p - np.asarray(shape.center)) @ box_axes(shape).T
        return np.all(np.abs(local) <= np.asarray(shape.half_extents), axis=1)
    raise TypeError(type(shape))


def volume_samples_3d(shape, h: float) -> np.ndarray:
    """Grid points of spacing ``h`` inside a 3D primitive (may be empty for thin shapes)."""
    s = surface_samples_3d(shape, max(h, 0.05))
    lo, hi = s.min(axis=0), s.max(axis=0)
    axes = [np.arange(lo[k] + h / 2, hi[k], h) for k in range(3)]
    if any(len(a) == 0 for a in axes):
        return np.zeros((0, 3))
    g = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    return g[contains_3d(shape, g)]


def random_field_3d(
    rng: np.random.Generator, n: int = 8, size: float = 20.0, kinds=("sphere", "capsule", "cylinder", "box")
) -> list:
    shapes = []
    for _ in range(n):
        kind = kinds[int(rng.integers(len(kinds)))]
        c = rng.uniform([0.0, 0.0, 0.5], [size, size, 8.0])
        if kind == "sphere":
            shapes.append(Sphere(tuple(c), float(rng.uniform(0.3, 2.0))))
        elif kind == "capsule":
            d = rng.normal(size=3)
            d *= rng.uniform(1.0, 8.0) / np.linalg.norm(d)
            shapes.append(Capsule(tuple(c - d / 2), tuple(c + d / 2), float(rng.uniform(0.0, 0.5))))
        elif kind == "cylinder":
            z0 = float(rng.uniform(0.0, 4.0))
            shapes.append(Cylinder(tuple(c[:2]), float(rng.uniform(0.2, 1.5)), z0, z0 + float(rng.uniform(0.5, 8.0))))
        else:
            shapes.append(Box(tuple(c), tuple(rng.uniform(0.2, 3.0, 3)), float(rng.uniform(-np.pi, np.pi))))
    return shapes
