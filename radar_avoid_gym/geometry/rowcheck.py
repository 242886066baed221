"""The compiled check of packed obstacle rows (numba, ``cache=True``): one pass, no allocation.

:func:`first_bad_row` returns the index of the first row that :func:`~.packed.check_rows`
refuses, or -1; ``check_rows`` then names the row and its parameter with numpy (the slow path
runs only when something is wrong). Units: metres, world frame; the layout is that of
:mod:`radar_avoid_gym.geometry.packed`. A row is accepted when

* its kind belongs to ``dim`` (2D: circle, segment, polygon; 3D: sphere, capsule, cylinder, box);
* every coordinate is finite with |v| <= ``m``, every size (radius, half extent) finite in
  [0, ``m``] (a box's half extents > 0), a box's (cos, sin) of yaw a unit pair to 1e-9, a
  cylinder's z_min < z_max, the unused parameter columns finite;
* the obstacle lies wholly within [-m, m] on every axis (its x-y bounding box, as
  ``compiled.fill_boxes`` computes it, and its z extent);
* with ``given_boxes``, the row's bounding-box columns hold that box (to 1e-9 relative);
* a polygon row points at an edge table of ``poly`` with 3 to 8 vertices that is what
  ``world.pack_polygons`` writes for a convex counter-clockwise polygon: all 8 vertices finite
  within [-m, m] (the kernels read the padding too), each used edge's outward unit normal and
  offset d = n.v (to 1e-9), the padding repeating vertex 0 with a zero normal and d = 1.
"""

from __future__ import annotations

import math

from numba import njit

from . import kinds as K

#: Relative tolerance of the derived quantities (normals, offsets, boxes, unit pairs).
TOL = 1e-9


@njit(cache=True)
def _c(v, m):
    return abs(v) <= m  # False for NaN


@njit(cache=True)
def _s(v, m):
    return v >= 0.0 and v <= m


@njit(cache=True)
def polygon_table_ok(poly, p, cnt, m):
    """Whether ``poly[p]`` is the edge table of a convex counter-clockwise polygon of ``cnt`` vertices."""
    for j in range(poly.shape[1]):
        if not (_c(poly[p, j, 0], m) and _c(poly[p, j, 1], m)):
            return False
        if j >= cnt:
            if not (
                poly[p, j, 0] == poly[p, 0, 0]
                and poly[p, j, 1] == poly[p, 0, 1]
                and poly[p, j, 2] == 0.0
                and poly[p, j, 3] == 0.0
                and poly[p, j, 4] == 1.0
            ):
                return False
            continue
        j1, j2 = (j + 1) % cnt, (j + 2) % cnt
        ex, ey = poly[p, j1, 0] - poly[p, j, 0], poly[p, j1, 1] - poly[p, j, 1]
        fx, fy = poly[p, j2, 0] - poly[p, j1, 0], poly[p, j2, 1] - poly[p, j1, 1]
        length = math.hypot(ex, ey)
        if not length > 0.0:
            return False
        nx, ny = ey / length, -ex / length
        d = nx * poly[p, j, 0] + ny * poly[p, j, 1]
        if not (
            abs(poly[p, j, 2] - nx) <= TOL
            and abs(poly[p, j, 3] - ny) <= TOL
            and abs(poly[p, j, 4] - d) <= TOL * (1.0 + abs(d))
        ):
            return False
        if not ex * fy - ey * fx >= -TOL * length * math.hypot(fx, fy):
            return False
    return True


@njit(cache=True)
def first_bad_row(obs, poly, dim, m, given_boxes):
    """Index of the first row of ``obs`` (N, 13) that is refused (see the module docstring), or -1."""
    npoly = poly.shape[0]
    for i in range(obs.shape[0]):
        k = obs[i, 0]
        p = obs[i, 1:9]
        zlo = zhi = 0.0
        used = 8
        ok = False
        if dim == 2 and k == K.CIRCLE:
            used = 3
            ok = _c(p[0], m) and _c(p[1], m) and _s(p[2], m)
            xlo, ylo, xhi, yhi = p[0] - p[2], p[1] - p[2], p[0] + p[2], p[1] + p[2]
        elif dim == 2 and k == K.SEGMENT:
            used = 5
            ok = _c(p[0], m) and _c(p[1], m) and _c(p[2], m) and _c(p[3], m) and _s(p[4], m)
            xlo, xhi = min(p[0], p[2]) - p[4], max(p[0], p[2]) + p[4]
            ylo, yhi = min(p[1], p[3]) - p[4], max(p[1], p[3]) + p[4]
        elif dim == 2 and k == K.POLYGON:
            used = 2
            idx, cnt = p[0], p[1]
            ok = (
                idx >= 0.0
                and idx < npoly
                and idx == math.floor(idx)
                and cnt >= 3.0
                and cnt <= poly.shape[1]
                and cnt == math.floor(cnt)
            )
            xlo, ylo, xhi, yhi = math.inf, math.inf, -math.inf, -math.inf
            if ok:
                q = int(idx)
                ok = polygon_table_ok(poly, q, int(cnt), m)
                for j in range(poly.shape[1]):
                    xlo, xhi = min(xlo, poly[q, j, 0]), max(xhi, poly[q, j, 0])
                    ylo, yhi = min(ylo, poly[q, j, 1]), max(yhi, poly[q, j, 1])
        elif dim == 3 and k == K.SPHERE:
            used = 4
            ok = _c(p[0], m) and _c(p[1], m) and _c(p[2], m) and _s(p[3], m)
            xlo, ylo, xhi, yhi = p[0] - p[3], p[1] - p[3], p[0] + p[3], p[1] + p[3]
            zlo, zhi = p[2] - p[3], p[2] + p[3]
        elif dim == 3 and k == K.CAPSULE:
            used = 7
            ok = (
                _c(p[0], m)
                and _c(p[1], m)
                and _c(p[2], m)
                and _c(p[3], m)
                and _c(p[4], m)
                and _c(p[5], m)
                and _s(p[6], m)
            )
            xlo, xhi = min(p[0], p[3]) - p[6], max(p[0], p[3]) + p[6]
            ylo, yhi = min(p[1], p[4]) - p[6], max(p[1], p[4]) + p[6]
            zlo, zhi = min(p[2], p[5]) - p[6], max(p[2], p[5]) + p[6]
        elif dim == 3 and k == K.CYLINDER:
            used = 5
            ok = _c(p[0], m) and _c(p[1], m) and _s(p[2], m) and _c(p[3], m) and _c(p[4], m) and p[3] < p[4]
            xlo, ylo, xhi, yhi = p[0] - p[2], p[1] - p[2], p[0] + p[2], p[1] + p[2]
            zlo, zhi = p[3], p[4]
        elif dim == 3 and k == K.BOX:
            ok = (
                _c(p[0], m)
                and _c(p[1], m)
                and _c(p[2], m)
                and p[3] > 0.0
                and p[4] > 0.0
                and p[5] > 0.0
                and p[3] <= m
                and p[4] <= m
                and p[5] <= m
                and abs(p[6] * p[6] + p[7] * p[7] - 1.0) <= TOL
            )
            c, sn = abs(p[6]), abs(p[7])
            ex, ey = c * p[3] + sn * p[4], sn * p[3] + c * p[4]
            xlo, ylo, xhi, yhi = p[0] - ex, p[1] - ey, p[0] + ex, p[1] + ey
            zlo, zhi = p[2] - p[5], p[2] + p[5]
        else:
            return i
        if not ok:
            return i
        for j in range(used, 8):
            if not math.isfinite(p[j]):
                return i
        if not (_c(xlo, m) and _c(xhi, m) and _c(ylo, m) and _c(yhi, m) and _c(zlo, m) and _c(zhi, m)):
            return i
        if given_boxes and not (
            obs[i, 9] <= xlo + TOL * (1.0 + abs(xlo))
            and obs[i, 10] <= ylo + TOL * (1.0 + abs(ylo))
            and obs[i, 11] >= xhi - TOL * (1.0 + abs(xhi))
            and obs[i, 12] >= yhi - TOL * (1.0 + abs(yhi))
        ):
            return i
    return -1
