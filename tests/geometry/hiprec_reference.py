"""High-precision brute-force references (Python's ``decimal``, 100 digits) for the geometry kernels.

Every input float is taken exactly (``Decimal(float)`` is exact), so these answer the question the
user asked with the numbers the user gave, free of float64 rounding; only the final answer is
rounded to float. Used to measure how the compiled kernels' accuracy depends on the coordinates'
magnitude (``extent_table.py``, ``test_extent.py``). Nothing here calls the code under test.

Shapes are plain tuples (kind, params) in the primitives' own terms (metres, world frame):

* ``("circle", c, r)``, ``("segment", a, b, r)``, ``("polygon", vertices_ccw)`` (2D);
* ``("sphere", c, r)``, ``("capsule", a, b, r)``, ``("cylinder", c_xy, r, z_min, z_max)``,
  ``("box", c, half_extents, yaw)`` (3D; the yaw's cosine and sine are taken to 100 digits).
"""

from __future__ import annotations

import decimal
from decimal import Decimal
from typing import Sequence

PREC = 100
_CTX = decimal.Context(prec=PREC)


def D(v) -> Decimal:
    """The exact value of a float (or int) as a Decimal."""
    return Decimal(float(v)) if not isinstance(v, Decimal) else v


def _vec(p) -> tuple[Decimal, ...]:
    return tuple(D(v) for v in p)


def _sqrt(x: Decimal) -> Decimal:
    return x.sqrt(_CTX) if x > 0 else Decimal(0)


def cos_sin(x) -> tuple[Decimal, Decimal]:
    """cos and sin of the float ``x`` (|x| < 10) to about 90 digits (Taylor series)."""
    with decimal.localcontext(_CTX):
        x = D(x)
        term, c, s, n = Decimal(1), Decimal(0), Decimal(0), 0
        while True:
            if n % 4 == 0:
                c += term
            elif n % 4 == 1:
                s += term
            elif n % 4 == 2:
                c -= term
            else:
                s -= term
            n += 1
            term = term * x / n
            if abs(term) < Decimal(10) ** (-PREC + 5) and n > 4:
                return +c, +s


def _dot(u, v) -> Decimal:
    return sum((a * b for a, b in zip(u, v)), Decimal(0))


def _sub(u, v) -> tuple:
    return tuple(a - b for a, b in zip(u, v))


def _seg_dist(p, a, b) -> Decimal:
    ab = _sub(b, a)
    den = _dot(ab, ab)
    t = _dot(_sub(p, a), ab) / den if den > 0 else Decimal(0)
    t = min(max(t, Decimal(0)), Decimal(1))
    q = tuple(ai + t * ci for ai, ci in zip(a, ab))
    d = _sub(p, q)
    return _sqrt(_dot(d, d))


def _line_dist_2d(p, a, b) -> Decimal:
    """Signed distance from p to the line a -> b, positive on its right (outside a ccw polygon)."""
    ex, ey = b[0] - a[0], b[1] - a[1]
    cross = ex * (p[1] - a[1]) - ey * (p[0] - a[0])  # > 0: p left of the edge (inside)
    return -cross / _sqrt(ex * ex + ey * ey)


def sdf(shape, p) -> Decimal:
    """Signed distance (m, Decimal) from the point ``p`` (floats or Decimals) to ``shape``."""
    with decimal.localcontext(_CTX):
        kind = shape[0]
        p = _vec(p)
        if kind in ("circle", "sphere"):
            c, r = _vec(shape[1]), D(shape[2])
            d = _sub(p, c)
            return _sqrt(_dot(d, d)) - r
        if kind in ("segment", "capsule"):
            return _seg_dist(p, _vec(shape[1]), _vec(shape[2])) - D(shape[3])
        if kind == "polygon":
            vs = [_vec(v) for v in shape[1]]
            n = len(vs)
            depth = max(_line_dist_2d(p, vs[k], vs[(k + 1) % n]) for k in range(n))
            if depth <= 0:
                return depth
            return min(_seg_dist(p, vs[k], vs[(k + 1) % n]) for k in range(n))
        if kind == "cylinder":
            c, r, z0, z1 = _vec(shape[1]), D(shape[2]), D(shape[3]), D(shape[4])
            dx, dy = p[0] - c[0], p[1] - c[1]
            dr = _sqrt(dx * dx + dy * dy) - r
            dz = max(z0 - p[2], p[2] - z1)
            a, b = max(dr, Decimal(0)), max(dz, Decimal(0))
            return _sqrt(a * a + b * b) + min(max(dr, dz), Decimal(0))
        if kind == "box":
            c, h = _vec(shape[1]), _vec(shape[2])
            co, si = cos_sin(shape[3])
            dx, dy, dz = _sub(p, c)
            lx, ly = co * dx + si * dy, -si * dx + co * dy
            q = (abs(lx) - h[0], abs(ly) - h[1], abs(dz) - h[2])
            pos = [max(v, Decimal(0)) for v in q]
            return _sqrt(_dot(pos, pos)) + min(max(q), Decimal(0))
        raise ValueError(f"unknown reference shape {kind!r}")


def nearest_point(shape, p, h: float = 1e-6) -> tuple[Decimal, ...]:
    """The nearest point of ``shape`` to the outside point ``p``: p minus sdf times the unit gradient
    (a central difference of :func:`sdf` in 100-digit arithmetic, so exact to far below a micrometre)."""
    with decimal.localcontext(_CTX):
        pv = _vec(p)
        hd = D(h)
        g = []
        for k in range(len(pv)):
            up = list(pv)
            dn = list(pv)
            up[k] += hd
            dn[k] -= hd
            g.append((sdf(shape, up) - sdf(shape, dn)) / (2 * hd))
        n = _sqrt(_dot(g, g))
        f = sdf(shape, pv)
        return tuple(pi - f * gi / n for pi, gi in zip(pv, g))


def swept(shape, p0, p1, touch: float) -> tuple[bool, Decimal, Decimal]:
    """(hit, first-contact fraction, smallest distance along the path) of the point moving from p0 to
    p1 against ``shape``, contact meaning sdf <= ``touch`` (m): a ternary search for the minimum of
    the convex distance along the path, then bisection for the first contact, in 100 digits."""
    with decimal.localcontext(_CTX):
        a, b = _vec(p0), _vec(p1)
        d = _sub(b, a)
        t = D(touch)

        def f(s: Decimal) -> Decimal:
            return sdf(shape, tuple(ai + s * di for ai, di in zip(a, d)))

        lo, hi = Decimal(0), Decimal(1)
        for _ in range(90):  # (2/3)^90 ~ 1e-16 of the path
            m1, m2 = lo + (hi - lo) / 3, hi - (hi - lo) / 3
            if f(m1) <= f(m2):
                hi = m2
            else:
                lo = m1
        s_min = (lo + hi) / 2
        cands = [(f(Decimal(0)), Decimal(0)), (f(s_min), s_min), (f(Decimal(1)), Decimal(1))]
        f_min, s_min = min(cands)
        if f(Decimal(0)) <= t:
            return True, Decimal(0), f_min
        if f_min > t:
            return False, Decimal(1), f_min
        lo, hi = Decimal(0), s_min
        for _ in range(70):  # 2^-70 ~ 1e-21 of the path
            mid = (lo + hi) / 2
            if f(mid) <= t:
                hi = mid
            else:
                lo = mid
        return True, hi, f_min


def point_on(p0, p1, s) -> tuple[Decimal, ...]:
    with decimal.localcontext(_CTX):
        a, b = _vec(p0), _vec(p1)
        return tuple(ai + D(s) * (bi - ai) for ai, bi in zip(a, b))


def ray_line_2d(p, u, a, b) -> Decimal:
    """Distance t >= 0 along the ray p + t u (u given to 100 digits, any length: normalised here) to
    the line through a and b (inf when parallel or behind)."""
    with decimal.localcontext(_CTX):
        p, a, b = _vec(p), _vec(a), _vec(b)
        n = _sqrt(u[0] * u[0] + u[1] * u[1])
        ux, uy = u[0] / n, u[1] / n
        ex, ey = b[0] - a[0], b[1] - a[1]
        den = ux * ey - uy * ex
        if den == 0:
            return Decimal("Infinity")
        t = ((a[0] - p[0]) * ey - (a[1] - p[1]) * ex) / den
        return t if t >= 0 else Decimal("Infinity")


def rotate_2d(u: Sequence[float], angle: float) -> tuple[Decimal, Decimal]:
    """The float vector u (normalised to 100 digits) rotated by the float ``angle`` (rad, ccw)."""
    with decimal.localcontext(_CTX):
        ux, uy = D(u[0]), D(u[1])
        n = _sqrt(ux * ux + uy * uy)
        ux, uy = ux / n, uy / n
        c, s = cos_sin(angle)
        return c * ux - s * uy, s * ux + c * uy
