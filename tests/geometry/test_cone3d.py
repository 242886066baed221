"""The exact 3D radar (radar_avoid_gym.geometry.cone3d) against independent references.

Reference for one bin (numpy, nothing from the module under test). The true range d is the
nearest point x* of O n bin; it is either the obstacle's nearest point (when that lies in the
bin) or lies on the bin's boundary, which is a union of rays from the apex (cone generators,
the fans in the planes between bins), and then x* is the first hit along its ray. So
``upper = min(nearest point if in the bin, first hits along a dense set of boundary rays)``
is made of true points of O in the bin: upper >= d. Each hit is an exact ray cast; the best
boundary samples are refined by a golden-section search along the boundary curve, so upper
comes within a few micrometres of d wherever the minimum is not at a tangency. A wire (capsule
of radius 0) is exact instead: its points in the bin form a sub-segment whose ends are crossings
of the cone and the planes (solved in closed form), so the candidates are those crossings, the
in-bin end points and the segment's nearest point.

The checks, for every bin: ``reported <= min(upper, R) + EPS`` (never beyond a true point,
never misses a point within range) and ``reported >= min(upper, R) - RANGE_TOL - EPS``
(within the bound of a true range, and no return where the dense boundary finds nothing
within range). Since upper >= d, the second is stronger than the bound itself.
"""

from __future__ import annotations

import math

import numba
import numpy as np
import pytest
from numba import njit

from radar_avoid_gym.geometry import cone3d as C

R = 15.0
TOL = C.RANGE_TOL
#: Rounding allowance (m): boundary rays are on the bin's boundary only to rounding, and a ray
#: grazing an obstacle turns a 1e-16 rad direction error into ~1e-9 m of range.
EPS = 1e-7
N_RIM = 1440
N_FAN = 240
#: Fewer random states when the kernels run as plain Python (NUMBA_DISABLE_JIT=1, for coverage).
SCALE = 0.05 if numba.config.DISABLE_JIT else 1.0


def states(n: int) -> int:
    return max(8, int(n * SCALE))


# ------------------------------------------------------------------ reference geometry
def frame(e):
    n = math.hypot(e[0], e[1])
    h = np.array([0.0, 1.0, 0.0]) if n < 1e-9 else np.array([-e[1] / n, e[0] / n, 0.0])
    return h, np.cross(e, h)


def in_bin(x, e, h, alpha, bins, b, slack=1e-9):
    """Closed-bin membership of points x (N, 3) by angles (with a relative slack for rounding)."""
    x = np.atleast_2d(x)
    n = np.linalg.norm(x, axis=1)
    along = x @ e
    cos_ok = along >= n * math.cos(alpha) - slack * (1.0 + n)
    psi = np.arctan2(x @ h, along)
    w = 2 * alpha / bins
    lo, hi = -alpha + b * w, -alpha + (b + 1) * w
    psi_ok = (psi >= lo - slack) & (psi <= hi + slack)
    if bins == 1:
        psi_ok = np.ones_like(cos_ok)
    return cos_ok & (psi_ok | (n <= slack))


def ray_sphere(u, c, r):
    b = u @ c
    cc = c @ c - r * r
    disc = b * b - cc
    t = b - np.sqrt(np.maximum(disc, 0.0))
    return np.where((disc >= 0.0) & (t >= 0.0), t, np.inf)


def ray_capsule(u, a, b, r):
    t = np.minimum(ray_sphere(u, a, r), ray_sphere(u, b, r))
    d = b - a
    L = np.linalg.norm(d)
    if L == 0.0 or r == 0.0:
        return t
    c = d / L
    oc = -a - (-a @ c) * c
    uc = u - (u @ c)[:, None] * c
    A = np.einsum("ij,ij->i", uc, uc)
    B = uc @ oc
    Cc = oc @ oc - r * r
    disc = B * B - A * Cc
    with np.errstate(divide="ignore", invalid="ignore"):
        tb = (-B - np.sqrt(np.maximum(disc, 0.0))) / A
    s = (-a @ c) + tb * (u @ c)
    ok = (Cc > 0) & (A > 0) & (disc >= 0) & (tb >= 0) & (s >= 0) & (s <= L)
    return np.minimum(t, np.where(ok, tb, np.inf))


def _slabs(o, u, lo, hi):
    """Entry range of rays o + t u (o (3,), u (N, 3)) into the box lo <= x <= hi; inf if none."""
    with np.errstate(divide="ignore", invalid="ignore"):
        t0 = (lo - o) / u
        t1 = (hi - o) / u
    par = u == 0.0
    inside = (o >= lo) & (o <= hi)
    tmin = np.where(par, np.where(inside, -np.inf, np.inf), np.minimum(t0, t1))
    tmax = np.where(par, np.where(inside, np.inf, -np.inf), np.maximum(t0, t1))
    enter = np.maximum(tmin.max(axis=1), 0.0)
    leave = tmax.min(axis=1)
    return np.where(enter <= leave, enter, np.inf)


def ray_box(u, c, hext, yaw):
    cs, sn = math.cos(yaw), math.sin(yaw)
    rot = np.array([[cs, sn, 0.0], [-sn, cs, 0.0], [0.0, 0.0, 1.0]])  # world -> local
    o = rot @ (-c)
    return _slabs(o, u @ rot.T, -hext, hext)


def ray_cylinder(u, cxy, r, z0, z1):
    o = -np.array([cxy[0], cxy[1], 0.0])
    A = u[:, 0] ** 2 + u[:, 1] ** 2
    B = o[0] * u[:, 0] + o[1] * u[:, 1]
    Cc = o[0] ** 2 + o[1] ** 2 - r * r
    disc = B * B - A * Cc
    sq = np.sqrt(np.maximum(disc, 0.0))
    with np.errstate(divide="ignore", invalid="ignore"):
        ta = np.where(A > 0, (-B - sq) / A, np.where(Cc <= 0, -np.inf, np.inf))
        tb = np.where(A > 0, (-B + sq) / A, np.where(Cc <= 0, np.inf, -np.inf))
        ta = np.where((A > 0) & (disc < 0), np.inf, ta)
        tb = np.where((A > 0) & (disc < 0), -np.inf, tb)
        za = (z0 - 0.0) / u[:, 2]
        zb = (z1 - 0.0) / u[:, 2]
    oz = 0.0
    inz = (oz >= z0) & (oz <= z1)
    zmin = np.where(u[:, 2] == 0, -np.inf if inz else np.inf, np.minimum(za, zb))
    zmax = np.where(u[:, 2] == 0, np.inf if inz else -np.inf, np.maximum(za, zb))
    enter = np.maximum(np.maximum(ta, zmin), 0.0)
    leave = np.minimum(tb, zmax)
    return np.where(enter <= leave, enter, np.inf)


class Obstacle:
    """One obstacle relative to the radar (apex at the origin), with an independent reference."""

    def __init__(self, kind, params, p):
        self.kind, self.params, self.p = kind, np.asarray(params, float), np.asarray(p, float)
        q, p = self.params, self.p
        if kind == C.SPHERE:
            self.c, self.r = q[:3] - p, q[3]
        elif kind == C.CAPSULE:
            self.a, self.b, self.r = q[:3] - p, q[3:6] - p, q[6]
        elif kind == C.CYLINDER:
            self.cxy, self.r, self.z0, self.z1 = q[:2] - p[:2], q[2], q[3] - p[2], q[4] - p[2]
        else:
            self.c, self.h, self.yaw = q[:3] - p, q[3:6], math.atan2(q[7], q[6])

    def hits(self, u):
        if self.kind == C.SPHERE:
            return ray_sphere(u, self.c, self.r)
        if self.kind == C.CAPSULE:
            return ray_capsule(u, self.a, self.b, self.r)
        if self.kind == C.CYLINDER:
            return ray_cylinder(u, self.cxy, self.r, self.z0, self.z1)
        return ray_box(u, self.c, self.h, self.yaw)

    def nearest(self):
        """Nearest point to the apex (relative) and whether the apex is inside or on the obstacle."""
        if self.kind in (C.SPHERE, C.CAPSULE):
            if self.kind == C.SPHERE:
                s = self.c
            else:
                d = self.b - self.a
                den = d @ d
                t = 0.0 if den == 0 else float(np.clip((-self.a) @ d / den, 0.0, 1.0))
                s = self.a + t * d
            n = np.linalg.norm(s)
            if n <= self.r:
                return np.zeros(3), True
            return s * (1 - self.r / n), False
        if self.kind == C.CYLINDER:
            n = np.linalg.norm(self.cxy)
            xy = self.cxy * (1 - self.r / n) if n > self.r else np.zeros(2)
            z = min(max(0.0, self.z0), self.z1)
            x = np.array([xy[0], xy[1], z])
            return x, bool(np.all(x == 0))
        cs, sn = math.cos(self.yaw), math.sin(self.yaw)
        rot = np.array([[cs, sn, 0.0], [-sn, cs, 0.0], [0.0, 0.0, 1.0]])
        loc = rot @ (-self.c)
        cl = np.clip(loc, -self.h, self.h)
        x = rot.T @ cl + self.c
        return x, bool(np.all(cl == loc))


def boundary_rays(e, h, u, alpha, bins):
    """Boundary ray families: the rim (phi) and one fan (eta) per plane between bins."""
    phi = np.linspace(0.0, 2 * np.pi, N_RIM, endpoint=False)
    w = 2 * alpha / bins

    def rim(ph):
        ph = np.atleast_1d(ph)
        return math.cos(alpha) * e + math.sin(alpha) * (np.cos(ph)[:, None] * h + np.sin(ph)[:, None] * u)

    fans = []
    for k in range(1, bins):
        psi = -alpha + k * w
        m = math.cos(psi) * e + math.sin(psi) * h
        eta_max = math.acos(min(1.0, math.cos(alpha) / math.cos(psi)))

        def fan(et, m=m):
            et = np.atleast_1d(et)
            return np.cos(et)[:, None] * m + np.sin(et)[:, None] * u

        fans.append((k, eta_max, fan))
    return phi, rim, fans


def golden(f, lo, hi, it=60):
    g = (math.sqrt(5) - 1) / 2
    a, b = lo, hi
    c, d = b - g * (b - a), a + g * (b - a)
    fc, fd = f(c), f(d)
    for _ in range(it):
        if fc <= fd:
            b, d, fd = d, c, fc
            c = b - g * (b - a)
            fc = f(c)
        else:
            a, c, fc = c, d, fd
            d = a + g * (b - a)
            fd = f(d)
    return min(fc, fd)


def wire_reference(a, b, e, h, alpha, bins, bidx):
    """Exact range of a zero-radius segment a-b (relative) in a bin: crossings, ends, nearest point."""
    d = b - a
    ts = [0.0, 1.0]
    den = d @ d
    if den > 0:
        ts.append(float(np.clip(-(a @ d) / den, 0, 1)))
    # cone crossings: (x.e)^2 = cos^2 |x|^2
    ca2 = math.cos(alpha) ** 2
    A = (d @ e) ** 2 - ca2 * den
    B = 2 * ((a @ e) * (d @ e) - ca2 * (a @ d))
    Cc = (a @ e) ** 2 - ca2 * (a @ a)
    if abs(A) > 1e-300:
        disc = B * B - 4 * A * Cc
        if disc >= 0:
            sq = math.sqrt(disc)
            ts += [(-B - sq) / (2 * A), (-B + sq) / (2 * A)]
    elif B != 0:
        ts.append(-Cc / B)
    w = 2 * alpha / bins
    for k in range(1, bins):
        psi = -alpha + k * w
        n = -math.sin(psi) * e + math.cos(psi) * h
        if d @ n != 0:
            ts.append(-(a @ n) / (d @ n))
    best = np.inf
    for t in ts:
        if 0.0 <= t <= 1.0:
            x = a + t * d
            if in_bin(x, e, h, alpha, bins, bidx, slack=1e-7)[0]:
                best = min(best, float(np.linalg.norm(x)))
    return best


def _windows(x, r, e, h, u, alpha, bins):
    """Ray windows on the rim and on each plane's fan around the direction of the point x."""
    out = []
    n = np.linalg.norm(x)
    if n == 0:
        return out
    out.append(("rim", 0, math.atan2(x @ u, x @ h), 4 * r / (n * math.sin(alpha)) + 1e-3))
    w = 2 * alpha / bins
    for k in range(1, bins):
        psi = -alpha + k * w
        m = math.cos(psi) * e + math.sin(psi) * h
        out.append(("fan", k, math.atan2(x @ u, x @ m), 4 * r / n + 1e-3))
    return out


def capsule_crossings(ob, e, h, u, alpha, bins):
    """(family, plane, parameter, half window) around each crossing of the axis with the boundary
    and around the ends (a sphere: its centre)."""
    if ob.kind == C.SPHERE:
        return _windows(ob.c, ob.r, e, h, u, alpha, bins)
    a, d, r = ob.a, ob.b - ob.a, ob.r
    out = _windows(ob.a, r, e, h, u, alpha, bins) + _windows(ob.b, r, e, h, u, alpha, bins)
    ca2 = math.cos(alpha) ** 2
    A = (d @ e) ** 2 - ca2 * (d @ d)
    B = 2 * ((a @ e) * (d @ e) - ca2 * (a @ d))
    Cc = (a @ e) ** 2 - ca2 * (a @ a)
    ts = []
    if abs(A) > 1e-300 and B * B - 4 * A * Cc >= 0:
        sq = math.sqrt(B * B - 4 * A * Cc)
        ts = [(-B - sq) / (2 * A), (-B + sq) / (2 * A)]
    for t in ts:
        x = a + min(max(t, 0.0), 1.0) * d
        n = np.linalg.norm(x)
        if n > 0 and x @ e > 0:
            out.append(("rim", 0, math.atan2(x @ u, x @ h), 4 * r / (n * math.sin(alpha)) + 1e-3))
    w = 2 * alpha / bins
    for k in range(1, bins):
        psi = -alpha + k * w
        nrm = -math.sin(psi) * e + math.cos(psi) * h
        m = math.cos(psi) * e + math.sin(psi) * h
        if d @ nrm != 0:
            x = a + min(max(-(a @ nrm) / (d @ nrm), 0.0), 1.0) * d
            n = np.linalg.norm(x)
            if n > 0:
                out.append(("fan", k, math.atan2(x @ u, x @ m), 4 * r / n + 1e-3))
    return out


def box_edges(ob):
    cs, sn = math.cos(ob.yaw), math.sin(ob.yaw)
    rot = np.array([[cs, -sn, 0.0], [sn, cs, 0.0], [0.0, 0.0, 1.0]])  # local -> world
    corner = lambda s: ob.c + rot @ (np.asarray(s, float) * ob.h)
    edges = []
    for axis in range(3):
        for s1 in (-1, 1):
            for s2 in (-1, 1):
                s = [0.0, 0.0, 0.0]
                o = [i for i in range(3) if i != axis]
                s[o[0]], s[o[1]] = s1, s2
                s[axis] = -1
                a = corner(s)
                s[axis] = 1
                edges.append((a, corner(s)))
    return edges


def reference(ob: Obstacle, e, alpha, bins, refine=True):
    """Upper reference per bin (true points of the obstacle in the bin), or zeros if the apex is inside."""
    h, u = frame(e)
    x0, inside = ob.nearest()
    if inside:
        return np.zeros(bins)
    up = np.full(bins, np.inf)
    for b in range(bins):
        if in_bin(x0, e, h, alpha, bins, b, slack=0.0)[0]:
            up[b] = np.linalg.norm(x0)
    if ob.kind == C.CAPSULE and ob.r == 0.0:
        return np.minimum(up, [wire_reference(ob.a, ob.b, e, h, alpha, bins, b) for b in range(bins)])
    if ob.kind == C.CYLINDER and ob.r == 0.0:  # a vertical segment
        a, b_ = np.array([*ob.cxy, ob.z0]), np.array([*ob.cxy, ob.z1])
        return np.minimum(up, [wire_reference(a, b_, e, h, alpha, bins, b) for b in range(bins)])
    if ob.kind == C.BOX and refine:
        # a sliver of a box near an edge crossing the boundary can slip between the rays: the
        # edges' crossings (exact, as for a wire) are points of the box in the bin too
        for a, b_ in box_edges(ob):
            up = np.minimum(up, [wire_reference(a, b_, e, h, alpha, bins, b) for b in range(bins)])
    phi, rim, fans = boundary_rays(e, h, u, alpha, bins)
    dirs = rim(phi)
    t = ob.hits(dirs)
    w = 2 * alpha / bins
    psi = np.arctan2(dirs @ h, dirs @ e)
    bin_of = np.clip(np.floor((psi + alpha) / w).astype(int), 0, bins - 1)
    dphi = 2 * np.pi / N_RIM

    def rim_f(ph, b):
        v = rim(ph)
        ps = math.atan2(v[0] @ h, v[0] @ e)
        if not (-alpha + b * w - 1e-12 <= ps <= -alpha + (b + 1) * w + 1e-12):
            return np.inf
        return float(ob.hits(v)[0])

    for b in range(bins):
        m = bin_of == b
        if np.any(m & np.isfinite(t)):
            i = np.flatnonzero(m)[np.argmin(t[m])]
            up[b] = min(up[b], t[i])
            if refine:
                up[b] = min(up[b], golden(lambda ph: rim_f(ph, b), phi[i] - dphi, phi[i] + dphi))
    if ob.kind in (C.SPHERE, C.CAPSULE):
        # a thin capsule or a small sphere can slip between the boundary rays: add windows of
        # rays around the crossings of its axis with the cone and the planes, and its ends
        for fam, k, centre, half in capsule_crossings(ob, e, h, u, alpha, bins):
            if fam == "rim":
                ph = np.linspace(centre - half, centre + half, 201)
                v = rim(ph)
                tw = ob.hits(v)
                bw = np.clip(np.floor((np.arctan2(v @ h, v @ e) + alpha) / w).astype(int), 0, bins - 1)
                for b in range(bins):
                    tb = np.where(bw == b, tw, np.inf)
                    if np.isfinite(tb).any():
                        j = int(np.argmin(tb))
                        up[b] = min(up[b], tb[j])
                        if refine:
                            up[b] = min(up[b], golden(lambda x: rim_f(x, b), ph[max(j - 1, 0)], ph[min(j + 1, 200)]))
            else:
                _, eta_max, fan = fans[k - 1]
                et = np.clip(np.linspace(centre - half, centre + half, 201), -eta_max, eta_max)
                tf = ob.hits(fan(et))
                if np.isfinite(tf).any():
                    j = int(np.argmin(tf))
                    best = tf[j]
                    if refine:
                        f = lambda x: float(ob.hits(fan(np.clip(x, -eta_max, eta_max)))[0])
                        best = min(best, golden(f, et[max(j - 1, 0)], et[min(j + 1, 200)]))
                    up[k - 1] = min(up[k - 1], best)
                    up[k] = min(up[k], best)
    for k, eta_max, fan in fans:
        eta = np.linspace(-eta_max, eta_max, N_FAN)
        tf = ob.hits(fan(eta))
        if np.any(np.isfinite(tf)):
            i = int(np.argmin(tf))
            best = tf[i]
            if refine:
                de = eta[1] - eta[0]
                best = min(
                    best,
                    golden(lambda et: float(ob.hits(fan(np.clip(et, -eta_max, eta_max)))[0]), eta[i] - de, eta[i] + de),
                )
            up[k - 1] = min(up[k - 1], best)
            up[k] = min(up[k], best)
    return up


# ------------------------------------------------------------------ random states
def random_unit(rng):
    v = rng.normal(size=3)
    return v / np.linalg.norm(v)


def random_axis(rng):
    r = rng.random()
    if r < 0.05:
        return np.array([0.0, 0.0, 1.0 if rng.random() < 0.5 else -1.0])
    if r < 0.1:
        e = np.array([rng.normal() * 1e-10, rng.normal() * 1e-10, 1.0])
        return e / np.linalg.norm(e)
    if r < 0.4:  # near level, as when flying
        e = np.array([rng.normal(), rng.normal(), 0.2 * rng.normal()])
        return e / np.linalg.norm(e)
    return random_unit(rng)


def random_obstacle(rng, kind, p, e, alpha):
    """An obstacle near the cone: centre along a direction up to 1.6 alpha off the axis."""
    for _ in range(100):
        v = random_unit(rng)
        if v @ e >= math.cos(min(1.6 * alpha, math.pi / 2)):
            break
    c = p + v * rng.uniform(0.0, 19.0)
    q = np.zeros(C.PARAM_LEN)
    if kind == C.SPHERE:
        r = 0.0 if rng.random() < 0.1 else rng.choice([rng.uniform(0.01, 0.3), rng.uniform(0.3, 4.0)])
        q[:4] = [*c, r]
    elif kind == C.CAPSULE:
        half = rng.uniform(0.0, 8.0) if rng.random() > 0.05 else 0.0
        d = random_unit(rng) if rng.random() < 0.7 else np.array([*random_unit(rng)[:2], 0.0])
        d /= np.linalg.norm(d)
        r = rng.choice([0.0, 0.02, rng.uniform(0.0, 1.5)])
        q[:7] = [*(c - half * d), *(c + half * d), r]
    elif kind == C.CYLINDER:
        r = rng.choice([rng.uniform(0.05, 0.5), rng.uniform(0.5, 3.0)]) if rng.random() > 0.05 else 0.0
        z0 = c[2] - rng.uniform(0.0, 12.0)
        z1 = c[2] + rng.uniform(0.01, 12.0)
        q[:5] = [c[0], c[1], r, z0, z1]
    else:
        hext = rng.uniform(0.02, 5.0, size=3)
        if rng.random() < 0.2:
            hext[rng.integers(3)] = rng.uniform(0.001, 0.05)  # thin slab
        elif rng.random() < 0.06:
            hext[rng.choice(3, size=int(rng.integers(1, 3)), replace=False)] = 0.0  # a rectangle or a segment
        yaw = rng.uniform(-np.pi, np.pi)
        q[:8] = [*c, *hext, math.cos(yaw), math.sin(yaw)]
    return q


def scan(kind, q, p, e, alpha, bins, init=R):
    out = np.full(bins, init)
    C.obstacle_range_3d(kind, q, p, e, alpha, R, bins, out)
    return out


def check_state(kind, q, p, e, alpha, bins):
    got = scan(kind, q, p, e, alpha, bins)
    ob = Obstacle(kind, q, p)
    ref = np.minimum(reference(ob, e, alpha, bins, refine=False), R)
    bad = (got > ref + EPS) | (got < ref - TOL - EPS)
    if np.any(bad):  # refine the reference before judging
        ref = np.minimum(reference(ob, e, alpha, bins, refine=True), R)
        bad = (got > ref + EPS) | (got < ref - TOL - EPS)
    return got, ref, bad


KIND_NAMES = {C.SPHERE: "sphere", C.CAPSULE: "capsule", C.CYLINDER: "cylinder", C.BOX: "box"}


@pytest.mark.slow
@pytest.mark.parametrize("kind", [C.SPHERE, C.CAPSULE, C.CYLINDER, C.BOX], ids=KIND_NAMES.get)
def test_random_states_against_dense_boundary_reference(kind):
    rng = np.random.default_rng(100 + kind)
    n_states, n_returns, n_inside, worst = states(400), 0, 0, 0.0
    failures = []
    for i in range(n_states):
        p = rng.uniform(-5, 5, size=3)
        e = random_axis(rng)
        alpha = math.radians(20.0) if rng.random() < 0.3 else rng.uniform(math.radians(3), math.radians(80))
        bins = int(rng.choice([1, 2, 3, 5]))
        q = random_obstacle(rng, kind, p, e, alpha)
        got, ref, bad = check_state(kind, q, p, e, alpha, bins)
        seen = ref < R
        n_returns += int(seen.sum())
        n_inside += int(np.all(ref == 0.0))
        if np.any(seen):
            worst = max(worst, float(np.max(ref[seen] - got[seen])))
        if np.any(bad):
            failures.append((i, got.tolist(), ref.tolist(), q.tolist(), p.tolist(), e.tolist(), alpha, bins))
    assert not failures, failures[:3]
    assert n_returns > n_states // 3  # the states do exercise returns
    assert n_inside >= (2 if SCALE == 1.0 else 0)  # and radars inside obstacles
    assert worst <= TOL


@pytest.mark.slow
def test_wires_and_points_exact():
    """Zero-radius capsules, cylinders and flat boxes (exact crossing reference) and points."""
    rng = np.random.default_rng(7)
    fails = []
    for i in range(states(400)):
        p = rng.uniform(-5, 5, size=3)
        e = random_axis(rng)
        alpha = rng.uniform(math.radians(3), math.radians(80))
        bins = int(rng.choice([1, 2, 3, 5]))
        q = random_obstacle(rng, C.CAPSULE, p, e, alpha)
        q[6] = 0.0
        got, ref, bad = check_state(C.CAPSULE, q, p, e, alpha, bins)
        if np.any(bad):
            fails.append((i, got, ref))
    assert not fails, fails[:3]
    # vertical segments (cylinders of radius 0) and boxes flattened to a segment, against the
    # exact crossing reference of their segment
    for i in range(states(300)):
        p = rng.uniform(-5, 5, size=3)
        e = random_axis(rng)
        alpha = rng.uniform(math.radians(3), math.radians(80))
        bins = int(rng.choice([1, 2, 3, 5]))
        c = p + random_unit(rng) * rng.uniform(0.5, 15.0)
        z0, z1 = c[2] - rng.uniform(0, 10), c[2] + rng.uniform(0, 10)
        h, _ = frame(e)
        seg = np.array([c[0], c[1], z0]) - p, np.array([c[0], c[1], z1]) - p
        ref = np.minimum([wire_reference(*seg, e, h, alpha, bins, b) for b in range(bins)], R)
        cyl = scan(C.CYLINDER, np.array([c[0], c[1], 0.0, z0, z1, 0, 0, 0]), p, e, alpha, bins)
        yaw = rng.uniform(-np.pi, np.pi)
        box = scan(
            C.BOX,
            np.array([c[0], c[1], 0.5 * (z0 + z1), 0, 0, 0.5 * (z1 - z0), math.cos(yaw), math.sin(yaw)]),
            p,
            e,
            alpha,
            bins,
        )
        for got in (cyl, box):
            assert np.all(got <= ref + EPS) and np.all(got >= ref - TOL - EPS), (i, got, ref)
    # a point obstacle is seen exactly where it lies in a bin, nowhere else
    e = np.array([1.0, 0.0, 0.0])
    alpha = math.radians(20)
    for ang, want in [(19.9, 10.0), (20.1, R)]:
        c = 10 * np.array([math.cos(math.radians(ang)), 0.0, math.sin(math.radians(ang))])
        got = scan(C.SPHERE, np.array([*c, 0, 0, 0, 0, 0]), np.zeros(3), e, alpha, 1)
        assert got[0] == pytest.approx(want, abs=1e-9)


def test_closed_forms_equal_generic_solver():
    """Sphere (closed form) = capsule with a == b and box of near-zero size around a point (GJK);
    ground (closed form) = a huge flat box under the radar (GJK)."""
    rng = np.random.default_rng(3)
    for _ in range(states(400)):
        p = rng.uniform(-5, 5, size=3)
        e = random_axis(rng)
        alpha = rng.uniform(math.radians(3), math.radians(80))
        bins = int(rng.choice([1, 2, 3, 5]))
        q = random_obstacle(rng, C.SPHERE, p, e, alpha)
        q[3] = max(q[3], 0.05)
        sph = scan(C.SPHERE, q, p, e, alpha, bins)
        cap = scan(C.CAPSULE, np.array([*q[:3], *q[:3], q[3], 0.0]), p, e, alpha, bins)
        assert np.all(cap <= sph + EPS) and np.all(cap >= sph - TOL - EPS), (sph, cap)
        # ground vs a box [-1e4, 1e4]^2 x [-50, 0]
        p[2] = rng.uniform(0.01, 14.0)
        g = np.full(bins, R)
        C.ground_range_3d(p, e, alpha, R, bins, g)
        box = scan(
            C.BOX, np.array([0, 0, -25.0, 1e4, 1e4, 25.0, 1.0, 0.0]), p, e, alpha, bins
        )  # clipped to the range inside
        assert np.all(box <= g + EPS) and np.all(box >= g - TOL - EPS), (g, box)


def test_ground_against_dense_directions():
    rng = np.random.default_rng(11)
    for _ in range(states(300)):
        e = random_axis(rng)
        alpha = rng.uniform(math.radians(3), math.radians(80))
        bins = int(rng.choice([1, 2, 3, 5]))
        z = rng.uniform(0.01, 16.0)
        p = np.array([1.0, 2.0, z])
        g = np.full(bins, R)
        C.ground_range_3d(p, e, alpha, R, bins, g)
        h, u = frame(e)
        phi, rim, fans = boundary_rays(e, h, u, alpha, bins)
        dirs = [rim(phi)] + [fan(np.linspace(-em, em, N_FAN)) for _, em, fan in fans]
        dirs = np.concatenate(dirs + [e[None, :], np.array([[0.0, 0.0, -1.0]])])  # + straight down
        t = np.where(dirs[:, 2] < 0, z / np.where(dirs[:, 2] < 0, -dirs[:, 2], 1.0), np.inf)
        for b in range(bins):
            m = in_bin(dirs, e, h, alpha, bins, b)
            ref = min(float(np.min(t[m], initial=np.inf)), R)
            # the steepest in-bin ray is sampled to within half a step (a second-order error)
            assert g[b] <= ref + 1e-9
            assert g[b] >= ref * (1.0 - 1e-4) - 1e-9


def test_bins_partition_the_cone():
    """The nearest over all bins equals the one-bin range (the bins cover the cone)."""
    rng = np.random.default_rng(5)
    for _ in range(states(300)):
        kind = int(rng.integers(4))
        p = rng.uniform(-5, 5, size=3)
        e = random_axis(rng)
        alpha = rng.uniform(math.radians(3), math.radians(80))
        q = random_obstacle(rng, kind, p, e, alpha)
        one = scan(kind, q, p, e, alpha, 1)[0]
        for bins in (2, 3, 5):
            many = scan(kind, q, p, e, alpha, bins)
            assert abs(many.min() - one) <= TOL + EPS, (kind, bins, one, many)


@pytest.mark.parametrize("kind", [C.SPHERE, C.CAPSULE, C.CYLINDER, C.BOX], ids=KIND_NAMES.get)
def test_inside_and_on_gives_zero(kind):
    p = np.array([1.0, 2.0, 3.0])
    e = np.array([0.0, 1.0, 0.0])
    q = np.zeros(C.PARAM_LEN)
    if kind == C.SPHERE:
        q[:4] = [1.0, 2.0, 5.0, 2.0]  # p on the surface
    elif kind == C.CAPSULE:
        q[:7] = [0.0, 2.0, 3.0, 5.0, 2.0, 3.0, 0.0]  # p on the wire
    elif kind == C.CYLINDER:
        q[:5] = [1.0, 1.0, 1.5, 0.0, 3.0]  # p inside, on the top face
    else:
        q[:8] = [1.0, 2.0, 3.0, 0.5, 0.5, 0.5, 1.0, 0.0]
    assert np.all(scan(kind, q, p, e, 0.3, 3) == 0.0)
    g = np.full(2, R)
    C.ground_range_3d(np.array([0.0, 0.0, 0.0]), e, 0.3, R, 2, g)
    assert np.all(g == 0.0)


def test_out_untouched_outside_cone_and_beyond_known_ranges():
    e = np.array([1.0, 0.0, 0.0])
    alpha = math.radians(20)
    p = np.zeros(3)
    # a box just outside the cone (21 deg above the axis at 10 m), and one beyond range
    c = 10 * np.array([math.cos(math.radians(22)), 0.0, math.sin(math.radians(22))])
    for q in (
        np.array([*c, 0.05, 0.05, 0.05, 1.0, 0.0]),
        np.array([16.0, 0.0, 0.0, 0.5, 0.5, 0.5, 1.0, 0.0]),
    ):
        out = np.array([R, 7.0, R])
        C.obstacle_range_3d(C.BOX, q, p, e, alpha, R, 3, out)
        assert out.tolist() == [R, 7.0, R]
    # an obstacle at 10 m does not raise a smaller value already there
    out = np.array([3.0])
    C.obstacle_range_3d(C.SPHERE, np.array([10.0, 0, 0, 1.0, 0, 0, 0, 0]), p, e, alpha, R, 1, out)
    assert out[0] == 3.0
    g = np.full(1, R)
    C.ground_range_3d(np.array([0, 0, 3.0]), np.array([0.0, 0.0, 1.0]), alpha, R, 1, g)  # looking up
    assert g[0] == R


@pytest.mark.slow
def test_callable_from_njit():
    @njit
    def two(q1, q2, p, e, a, out):
        C.obstacle_range_3d(C.BOX, q1, p, e, a, 15.0, 3, out)
        C.obstacle_range_3d(C.CAPSULE, q2, p, e, a, 15.0, 3, out)
        C.ground_range_3d(p, e, a, 15.0, 3, out)

    p = np.array([0.0, 0.0, 2.0])
    e = np.array([1.0, 0.0, 0.0])
    q1 = np.array([8.0, 2.0, 2.0, 0.5, 0.5, 0.5, 1.0, 0.0])
    q2 = np.array([9.0, -5.0, 2.5, 9.0, 5.0, 2.5, 0.01, 0.0])
    a = math.radians(20)
    out = np.full(3, R)
    two(q1, q2, p, e, a, out)
    ref = np.full(3, R)
    C.obstacle_range_3d(C.BOX, q1, p, e, a, R, 3, ref)
    C.obstacle_range_3d(C.CAPSULE, q2, p, e, a, R, 3, ref)
    C.ground_range_3d(p, e, a, R, 3, ref)
    assert np.array_equal(out, ref) and np.all(out < R)


@pytest.mark.slow
def test_bin_projection_is_the_nearest_point_of_the_bin():
    """The projection onto a bin (the closed form behind everything) lies in the bin and no
    sampled point of the bin is nearer."""
    rng = np.random.default_rng(13)
    for _ in range(states(200)):
        e = random_axis(rng)
        alpha = rng.uniform(math.radians(1), math.radians(85))
        bins = int(rng.choice([1, 2, 3, 5]))
        b = int(rng.integers(bins))
        h, u = frame(e)
        x = rng.normal(size=3) * rng.choice([1e-3, 1.0, 10.0])
        q = C.bin_projection(np.zeros(3), e, alpha, bins, b, x)
        assert in_bin(q, e, h, alpha, bins, b)[0]  # to rounding (1e-9 rad)
        v = rng.normal(size=(4000, 3))
        v /= np.linalg.norm(v, axis=1)[:, None]
        v = v[in_bin(v, e, h, alpha, bins, b, slack=0.0)]
        t = np.maximum(v @ x, 0.0)
        sampled = min(np.linalg.norm(x - t[:, None] * v, axis=1).min(initial=np.inf), np.linalg.norm(x))
        assert np.linalg.norm(x - q) <= sampled + 1e-12


def test_nothing_returned_just_beyond_the_range():
    """An obstacle whose nearest in-bin point lies just beyond max_range gives no return, and one
    just within it does (the range d is bracketed by the reports at a larger range)."""
    rng = np.random.default_rng(17)
    checked = 0
    for _ in range(states(400)):
        kind = int(rng.integers(4))
        p = rng.uniform(-5, 5, size=3)
        e = random_axis(rng)
        alpha = rng.uniform(math.radians(3), math.radians(80))
        bins = int(rng.choice([1, 2, 3, 5]))
        q = random_obstacle(rng, kind, p, e, alpha)
        far = np.full(bins, 40.0)
        C.obstacle_range_3d(kind, q, p, e, alpha, 40.0, bins, far)
        for b in np.flatnonzero((far > 0.01) & (far < 39.0)):
            # d in [far, far + RANGE_TOL]
            below = far[b] - 2e-4
            out = np.full(bins, below)
            C.obstacle_range_3d(kind, q, p, e, alpha, below, bins, out)
            assert out[b] == below, (kind, b, far, out)
            above = far[b] + TOL + EPS
            out = np.full(bins, above)
            C.obstacle_range_3d(kind, q, p, e, alpha, above, bins, out)
            assert far[b] - TOL - EPS <= out[b] < above, (kind, b, far, out)
            checked += 1
    assert checked > states(400) // 2
