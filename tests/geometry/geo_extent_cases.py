"""Accuracy of the compiled geometry against the 100-digit reference as the coordinates grow.

For an extent E (m), each primitive is placed so that its coordinates or its size reach E: far
from the origin (``far``), as big as the field (``long`` walls and wires from -E to E, ``big``
discs, balls, cylinders and boxes whose surface passes near the origin) or slanted across it.
Around one surface point of each case, with seeded random offsets:

* clearance: points from 0.3 m inside to 3 m outside; error = |kernel - reference| (m);
* swept collision (radius 0 and 0.25 m): paths that cross the surface (a zero-thickness wall from
  one side to the other) and paths that pass it at radius +- 5 mm; error = the reference's
  distance at the kernel's contact point minus the contact distance (both hit), or how far the
  reference's closest approach is from contact (the two disagree); ``inf`` when a crossing path
  is missed (it tunnels);
* radar (2D sector / 3D cone, one bin, 20 deg half-angle, 15 m): the vehicle 1-10 m out, its axis
  within 0.7 half-angles of the nearest point (the range is the distance), and, for flat faces,
  beyond the half-angle (the range is the edge ray's hit); error = |kernel - reference| (m).

``python tests/geometry/geo_extent_cases.py`` prints the tables for E = 1e3 .. 1e16 (the extent
cap is lifted for the measurement); ``test_extent.py`` checks the cap itself.
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass, field
from typing import Callable, Optional

import numpy as np

import hiprec_reference as H
from radar_avoid_gym.geometry import Box, Capsule, Circle, Cylinder, Polygon, Segment, Sphere, World
from radar_avoid_gym.geometry.world import CONTACT_TOLERANCE

PRIMITIVES = ("circle", "segment", "polygon", "sphere", "capsule", "cylinder", "box")
HALF_ANGLE = math.radians(20.0)
RANGE = 15.0
RADII = (0.0, 0.25)


@dataclass
class Case:
    """One obstacle and the surface point (``base``, outward unit ``normal``) probed around it."""

    name: str
    primitive: str
    dim: int
    ref: tuple
    shape: object
    base: np.ndarray
    normal: np.ndarray
    tangents: list
    #: 2D sign of a point's side of a zero-thickness obstacle (crossing it must hit), else None
    side: Optional[Callable] = None
    #: two Decimal points of a flat face (x-y; in 3D in the plane z = base z), for edge-ray scans
    face: Optional[tuple] = None
    extra: dict = field(default_factory=dict)


def _u(*v) -> np.ndarray:
    a = np.asarray(v, dtype=float)
    return a / np.linalg.norm(a)


def _line_side(a, b) -> Callable:
    a2, b2 = H._vec(a[:2]), H._vec(b[:2])

    def side(p) -> int:
        q = H._vec(p[:2])
        cr = (b2[0] - a2[0]) * (q[1] - a2[1]) - (b2[1] - a2[1]) * (q[0] - a2[0])
        return (cr > 0) - (cr < 0)

    return side


def cases(E: float) -> list[Case]:
    """The probe cases at extent ``E`` m: every obstacle, sizes included, and every probe point within
    +-E (walls and wires end 1 m short of E, so that their radius fits)."""
    E = float(E)
    L = E - 1.0
    out: list[Case] = []
    Dd = H.D
    # ------------------------------------------------------------------ 2D
    c, r = (0.9 * E, -0.6 * E), 1.5
    n = _u(1.0, 2.0)
    out.append(
        Case("circle far", "circle", 2, ("circle", c, r), Circle(c, r), np.add(c, r * n), n, [np.array([-n[1], n[0]])])
    )
    c, r = (0.0, -E / 2), E / 2 - 30.0
    out.append(
        Case(
            "circle big",
            "circle",
            2,
            ("circle", c, r),
            Circle(c, r),
            np.array([0.0, c[1] + r]),
            np.array([0.0, 1.0]),
            [np.array([1.0, 0.0])],
        )
    )
    for rad in (0.0, 0.5):
        a, b = (-L, 30.0), (L, 30.0)
        face = ((Dd(-L), Dd(30.0) - Dd(rad)), (Dd(L), Dd(30.0) - Dd(rad)))
        out.append(
            Case(
                f"segment long r={rad:g}",
                "segment",
                2,
                ("segment", a, b, rad),
                Segment(a, b, rad),
                np.array([3.0, 30.0 - rad]),
                np.array([0.0, -1.0]),
                [np.array([1.0, 0.0])],
                side=_line_side(a, b) if rad == 0 else None,
                face=face,
            )
        )
    a, b = (-E, -E / 2 + 30.0), (E, E / 2 + 30.0)
    n = _u(1.0, -2.0)
    out.append(
        Case(
            "segment slanted r=0",
            "segment",
            2,
            ("segment", a, b, 0.0),
            Segment(a, b, 0.0),
            np.array([4.0, 32.0]),
            n,
            [_u(2.0, 1.0)],
            side=_line_side(a, b),
            face=(H._vec(a), H._vec(b)),
        )
    )
    a, b = (0.9 * E, E / 2), (0.9 * E - 8.0, E / 2 + 5.0)
    n = _u(5.0, 8.0)
    out.append(
        Case(
            "segment far r=0.2",
            "segment",
            2,
            ("segment", a, b, 0.2),
            Segment(a, b, 0.2),
            np.add(np.add(a, b) / 2, 0.2 * n),
            n,
            [_u(-8.0, 5.0)],
        )
    )
    vs = ((-E, 30.0), (E, 30.0), (E, E), (-E, E))
    face = (H._vec(vs[0]), H._vec(vs[1]))
    out.append(
        Case(
            "polygon long",
            "polygon",
            2,
            ("polygon", vs),
            Polygon(vs),
            np.array([2.0, 30.0]),
            np.array([0.0, -1.0]),
            [np.array([1.0, 0.0])],
            face=face,
        )
    )
    vs = ((-E, -E / 2 + 30.0), (E, E / 2 + 30.0), (-E, E))
    out.append(
        Case(
            "polygon slanted",
            "polygon",
            2,
            ("polygon", vs),
            Polygon(vs),
            np.array([4.0, 32.0]),
            _u(1.0, -2.0),
            [_u(2.0, 1.0)],
            face=(H._vec(vs[0]), H._vec(vs[1])),
        )
    )
    cx, cy = -0.8 * E, 0.7 * E
    ang = np.arange(6) * (np.pi / 3)
    vs = tuple((cx + 3.0 * math.cos(t), cy + 3.0 * math.sin(t)) for t in ang)
    poly = Polygon(vs)
    hv = poly.vertices  # the hull the package stores (ccw)
    mid = np.add(hv[0], hv[1]) / 2
    e = np.subtract(hv[1], hv[0])
    n = _u(e[1], -e[0])
    out.append(Case("polygon far", "polygon", 2, ("polygon", hv), poly, mid, n, [_u(*e)]))
    # ------------------------------------------------------------------ 3D
    c, r = (0.7 * E, -0.5 * E, 0.3 * E), 2.0
    n = _u(1.0, 1.0, 1.0)
    out.append(
        Case(
            "sphere far",
            "sphere",
            3,
            ("sphere", c, r),
            Sphere(c, r),
            np.add(c, r * n),
            n,
            [_u(1.0, -1.0, 0.0), _u(1.0, 1.0, -2.0)],
        )
    )
    c, r = (0.0, 0.0, -E / 2), E / 2 - 30.0
    out.append(
        Case(
            "sphere big",
            "sphere",
            3,
            ("sphere", c, r),
            Sphere(c, r),
            np.array([0.0, 0.0, c[2] + r]),
            np.array([0.0, 0.0, 1.0]),
            [np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0])],
        )
    )
    for rad in (0.0, 0.05):
        a, b = (-L, 30.0, 5.0), (L, 30.0, 5.0)
        face = ((Dd(-L), Dd(30.0) - Dd(rad)), (Dd(L), Dd(30.0) - Dd(rad)))
        out.append(
            Case(
                f"capsule long r={rad:g}",
                "capsule",
                3,
                ("capsule", a, b, rad),
                Capsule(a, b, rad),
                np.array([3.0, 30.0 - rad, 5.0]),
                np.array([0.0, -1.0, 0.0]),
                [np.array([1.0, 0.0, 0.0])],
                side=_line_side(a, b) if rad == 0 else None,
                face=face if rad == 0 else None,
            )
        )
    a, b = (-L, -L / 2, -L / 3), (L, L / 2, L / 3)
    d = _u(6.0, 3.0, 2.0)
    n = _u(1.0, -2.0, 0.0)
    out.append(
        Case("capsule slanted r=0.05", "capsule", 3, ("capsule", a, b, 0.05), Capsule(a, b, 0.05), 0.05 * n, n, [d])
    )
    a = (0.9 * E, -E / 2, E / 4)
    b = (a[0] - 5.0, a[1] + 3.0, a[2] - 2.0)
    dd = _u(-5.0, 3.0, -2.0)
    n = _u(3.0, 5.0, 0.0)
    out.append(
        Case(
            "capsule far r=0.1",
            "capsule",
            3,
            ("capsule", a, b, 0.1),
            Capsule(a, b, 0.1),
            np.add(a, b) / 2 + 0.1 * n,
            n,
            [dd],
        )
    )
    c, r = (0.0, -E / 2), E / 2 - 30.0
    out.append(
        Case(
            "cylinder big",
            "cylinder",
            3,
            ("cylinder", c, r, -E, E),
            Cylinder(c, r, -E, E),
            np.array([0.0, c[1] + r, 3.0]),
            np.array([0.0, 1.0, 0.0]),
            [np.array([1.0, 0.0, 0.0]), np.array([0.0, 0.0, 1.0])],
        )
    )
    c, r = (0.6 * E, -0.6 * E), 0.5
    n = _u(1.0, 1.0, 0.0)
    out.append(
        Case(
            "cylinder far tall",
            "cylinder",
            3,
            ("cylinder", c, r, 0.0, E),
            Cylinder(c, r, 0.0, E),
            np.array([c[0] + r * n[0], c[1] + r * n[1], 7.0]),
            n,
            [_u(-1.0, 1.0, 0.0), np.array([0.0, 0.0, 1.0])],
        )
    )
    c, h = (0.0, -E / 2, 0.0), (E / 2, E / 2 - 30.0, E / 2)
    face = ((Dd(-E / 2), H.D(c[1]) + H.D(h[1])), (Dd(E / 2), H.D(c[1]) + H.D(h[1])))
    out.append(
        Case(
            "box big",
            "box",
            3,
            ("box", c, h, 0.0),
            Box(c, h, 0.0),
            np.array([1.0, c[1] + h[1], 2.0]),
            np.array([0.0, 1.0, 0.0]),
            [np.array([1.0, 0.0, 0.0]), np.array([0.0, 0.0, 1.0])],
            face=face,
        )
    )
    yaw = 0.3
    c, h = (0.0, -E / 2, 0.0), (E / 4, E / 4, E / 2)
    co, si = math.cos(yaw), math.sin(yaw)
    lx = si * h[1] / co
    base = np.array([c[0] + co * lx - si * h[1], c[1] + si * lx + co * h[1], 1.0])
    out.append(
        Case(
            "box big yawed",
            "box",
            3,
            ("box", c, h, yaw),
            Box(c, h, yaw),
            base,
            np.array([-si, co, 0.0]),
            [np.array([co, si, 0.0]), np.array([0.0, 0.0, 1.0])],
        )
    )
    c, h, yaw = (-0.7 * E, 0.5 * E, 0.2 * E), (2.0, 3.0, 1.5), 0.7
    co, si = math.cos(yaw), math.sin(yaw)
    base = np.array([c[0] - si * h[1], c[1] + co * h[1], c[2]])
    out.append(
        Case(
            "box far",
            "box",
            3,
            ("box", c, h, yaw),
            Box(c, h, yaw),
            base,
            np.array([-si, co, 0.0]),
            [np.array([co, si, 0.0]), np.array([0.0, 0.0, 1.0])],
        )
    )
    return out


def _jitter(case: Case, rng: np.random.Generator, scale: float) -> np.ndarray:
    return sum((t * rng.uniform(-scale, scale) for t in case.tangents), np.zeros(case.dim))


def clearance_errors(case: Case, world: World, rng: np.random.Generator, n: int = 24) -> list[float]:
    pts = np.array([case.base + case.normal * rng.uniform(-0.3, 3.0) + _jitter(case, rng, 2.0) for _ in range(n)])
    got = world.clearance(pts)
    return [abs(float(got[k]) - float(H.sdf(case.ref, pts[k]))) for k in range(n)]


def swept_errors(case: Case, world: World, rng: np.random.Generator, n: int = 8) -> list[float]:
    """Errors (m) of the swept test over ``n`` crossing and ``n`` passing paths per radius."""
    out = []
    for radius in RADII:
        touch = radius + CONTACT_TOLERANCE
        p0s, p1s = [], []
        for k in range(2 * n):
            if k < n:  # crossing
                t0 = case.tangents[0]
                p0 = case.base + case.normal * (radius + rng.uniform(0.3, 3.0)) + t0 * rng.uniform(-1.0, 1.0)
                p1 = case.base - case.normal * rng.uniform(0.1, 0.5) + t0 * rng.uniform(-1.0, 1.0)
            else:  # passing near contact
                t = _jitter(case, rng, 1.0)
                t /= np.linalg.norm(t)
                mid = case.base + case.normal * (touch + rng.uniform(-5e-3, 5e-3))
                half = rng.uniform(0.5, 5.0)
                p0, p1 = mid - t * half, mid + t * half
            p0s.append(p0)
            p1s.append(p1)
        hit, frac = world.swept_collision(np.array(p0s), np.array(p1s), radius)
        for k in range(2 * n):
            p0, p1 = p0s[k], p1s[k]
            h_ref, s_ref, f_min = H.swept(case.ref, p0, p1, touch)
            crossing = case.side is not None and case.side(p0) * case.side(p1) < 0 and f_min <= touch
            must_hit = h_ref and (f_min < H.D(touch) - H.D(1e-3) or crossing)
            hk, sk = bool(hit[k]), float(frac[k])
            if must_hit and not hk:
                out.append(math.inf)
            elif hk and h_ref:
                if s_ref == 0:
                    out.append(0.0 if sk == 0.0 else float(H.D(touch) - H.sdf(case.ref, p0)))
                else:
                    out.append(abs(float(H.sdf(case.ref, H.point_on(p0, p1, sk)) - H.D(touch))))
            elif hk != h_ref:
                out.append(abs(float(f_min - H.D(touch))))
            else:
                out.append(0.0)
    return out


def _rotate_towards(axis: np.ndarray, t: np.ndarray, gamma: float) -> np.ndarray:
    t = t - axis * float(np.dot(t, axis))
    t /= np.linalg.norm(t)
    return math.cos(gamma) * axis + math.sin(gamma) * t


def scan_errors(case: Case, world: World, rng: np.random.Generator, n: int = 6) -> list[float]:
    ps, axes, refs = [], [], []
    for _ in range(n):  # the nearest point inside the sector / cone: the range is the distance
        p = case.base + case.normal * rng.uniform(1.0, 10.0) + _jitter(case, rng, 0.5)
        q = np.array([float(v) for v in H.nearest_point(case.ref, p)])
        ax = _u(*(q - p))
        ax = _rotate_towards(ax, case.tangents[0], rng.uniform(-0.7, 0.7) * HALF_ANGLE)
        ps.append(p)
        axes.append(ax)
        refs.append(H.sdf(case.ref, p))
    if case.face is not None:  # beyond the half-angle: the edge ray nearer the face's normal hits it
        for k in range(n):
            p = case.base + case.normal * rng.uniform(2.0, 8.0)
            sign = 1.0 if k % 2 else -1.0
            gamma = sign * rng.uniform(1.3, 2.0) * HALF_ANGLE
            t0 = case.tangents[0]
            ax = _rotate_towards(-case.normal, t0, gamma)
            # the edge ray toward the normal, in the plane of the axis and t0 (horizontal in 3D)
            ax2 = (float(np.dot(ax, t0)), float(np.dot(ax, -case.normal)))  # axis in the (t0, -n) frame
            e2 = H.rotate_2d(ax2, math.copysign(HALF_ANGLE, gamma))
            # back to x-y: x-y of t0 and -n (horizontal in every face case)
            ex = e2[0] * H.D(t0[0]) + e2[1] * H.D(-case.normal[0])
            ey = e2[0] * H.D(t0[1]) + e2[1] * H.D(-case.normal[1])
            refs.append(H.ray_line_2d(p[:2], (ex, ey), case.face[0], case.face[1]))
            ps.append(p)
            axes.append(ax)
    got = world.radar_scan(np.array(ps), np.array(axes), RANGE, HALF_ANGLE, 1)
    return [abs(float(got[k, 0]) - float(refs[k])) for k in range(len(ps))]


def measure(E: float, seed: int = 0) -> dict:
    """{primitive: {"clearance": max error, "swept": ..., "scan": ...}} (m) at extent ``E``."""
    res: dict = {p: {"clearance": 0.0, "swept": 0.0, "scan": 0.0} for p in PRIMITIVES}
    for i, case in enumerate(cases(E)):
        rng = np.random.default_rng([seed, i])
        world = World(case.dim, [case.shape], ground=False if case.dim == 3 else None)
        row = res[case.primitive]
        row["clearance"] = max(row["clearance"], max(clearance_errors(case, world, rng)))
        row["swept"] = max(row["swept"], max(swept_errors(case, world, rng)))
        row["scan"] = max(row["scan"], max(scan_errors(case, world, rng)))
    return res


def _fmt(v: float) -> str:
    if v == math.inf:
        return "MISS"
    if v == 0.0:
        return "0"
    return f"{v:.0e}"


def main(argv: list[str]) -> None:
    import radar_avoid_gym.geometry.packed as packed

    lo, hi = (int(argv[0]), int(argv[1])) if len(argv) >= 2 else (3, 16)
    packed.MAX_EXTENT = 1e300  # lift the cap to measure beyond it
    extents = [10.0**k for k in range(lo, hi + 1)]
    table = {E: measure(E) for E in extents}
    for what in ("clearance", "swept", "scan"):
        print(f"\n{what}: max error (m) against the 100-digit reference, by extent E (m)\n")
        print("| primitive | " + " | ".join(f"1e{int(math.log10(E))}" for E in extents) + " |")
        print("|---|" + "---|" * len(extents))
        for p in PRIMITIVES:
            print(f"| {p} | " + " | ".join(_fmt(table[E][p][what]) for E in extents) + " |")


if __name__ == "__main__":
    main(sys.argv[1:])
