"""Compiled moving geometry: moving obstacles, vehicle bodies, their per-step grid, swept contact.

Everything that moves lives in one *dynamic table* beside the static slot table of
:mod:`radar_avoid_gym.geometry.packed` (metres, seconds, world frame):

``obs`` float64 (M + B, 13)
    packed rows in the static layout (kind, parameters, x-y bounding box) at the pose of the
    current sensing time: rows ``[0, M)`` moving obstacles, row ``M + i`` the body of vehicle
    ``i`` (used only while it shares its field with other vehicles).
``src``, ``disp`` float64 (M + B, 3)
    the reference point of each row at the start of the last step and its displacement over
    it: the row moved from ``src`` to ``src + disp`` (a circle's or sphere's centre, a
    segment's or capsule's midpoint). The bounding box of a row after a step holds both poses,
    so a grid lookup finds everything the swept test needs.
``slots``, ``cells``, ``items``
    one grid per *group* (the obstacles and vehicles of one field), in the static slot layout
    (``obs_base`` 0, items are row ids), rebuilt after every motion: at most
    :data:`GRID_SIDE` cells per axis over the bounding box of the group's rows, each cell at
    least as wide as the widest row, so a row is filed in at most four cells; a group of at
    most :data:`GRID_MIN_ROWS` rows is one cell.

Moving obstacles are kinematic: a shape (a circle or segment in 2D, a sphere or capsule in 3D)
that translates without rotating, its reference point driven by a motion model
(:data:`CONSTANT_BOUNCE`, :data:`CONSTANT_WRAP`, :data:`PATROL`, :data:`WANDER`) inside its
group's bounds. Their columns (``mv_prm``) are named by the ``MV_*`` constants.

Swept contact (:func:`swept_dynamic_row`) works in relative motion: over a step the body moves
from ``p0`` to ``p1`` and an obstacle by ``disp``, both linearly in time; in the obstacle's
frame the body moves from ``p0 + disp`` to ``p1`` against the obstacle at its final pose. For a
circle or sphere (moving obstacles and vehicle bodies) the first contact is the closed-form root
of a quadratic; for segments and capsules it is the static swept test of
:mod:`radar_avoid_gym.geometry.compiled` on the relative path. An obstacle that bounces or turns
within a step is taken along the chord of its step (its path deviates from the chord by less
than a step's travel); a wrap across the bounds is a jump, not a motion: such a row's
``disp`` is its velocity times dt. A wrap takes the obstacle back along its line of motion to
where that line enters the bounds, so it keeps to its line whatever its direction.

Vehicle bodies in a shared group: the bodies of the other vehicles are written at the ends of
their (statically checked) steps before the moving test, so two vehicles test each other with
the same two segments, and the root is the same bit for bit either way round; a vehicle that a
static obstacle stopped within the step counts as moving along its shortened step for the
whole step. After a contact with a moving obstacle the obstacle has gone on to its pose at the
end of the step, so the clearance then read can be negative.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from .compiled import CONTACT_TOLERANCE, PackedArrays, box_candidates, swept_pair
from .kinds import CIRCLE, SEGMENT, SPHERE
from .jit import borrowing, c_view

#: Motion models (column :data:`MV_MODEL`): constant velocity reflected at the bounds, constant
#: velocity wrapped around them, a waypoint patrol at constant speed, a seeded random walk.
CONSTANT_BOUNCE = 0
CONSTANT_WRAP = 1
PATROL = 2
WANDER = 3

#: Columns of ``mv_prm`` (one row per moving obstacle).
MV_MODEL = 0  # motion model code
MV_SPEED_LO = 1  # WANDER: speed range (m/s)
MV_SPEED_HI = 2
MV_TURN = 3  # WANDER: largest heading (and pitch) rate, rad/s
MV_WP_BASE = 4  # PATROL: first row of the waypoint table, count, index of the next one
MV_WP_COUNT = 5
MV_WP_NEXT = 6
MV_STEP = 7  # steps taken (the random walk's counter)
MV_SPEED = 8  # PATROL and WANDER: current speed (m/s)
MV_YAW = 9  # WANDER: heading (rad from +x) and pitch (rad above the x-y plane, 3D)
MV_PITCH = 10
MV_COS_YAW = 11  # WANDER: cos and sin of the heading and of the pitch, kept with the angles
MV_SIN_YAW = 12
MV_COS_PITCH = 13
MV_SIN_PITCH = 14
MV_COLS = 15

#: Columns of ``groups`` (one row per group).
G_MV_BASE = 0  # first moving-obstacle row of the group, and how many
G_MV_COUNT = 1
G_ITEM_BASE = 2  # where the group's grid items start, and how many it may hold
G_ITEM_CAP = 3
G_LO = 4  # bounds of the motion, x, y, z (4, 5, 6) and upper (7, 8, 9)
G_HI = 7
#: The farthest any row of the group (moving obstacle or vehicle body) has moved since its
#: vehicles were last sensed (m; inf after a placement): the step kernel skips the swept test
#: of a vehicle whose last clearance exceeds its own step plus this reach.
G_REACH = 10
G_COLS = 11

#: A random walk's heading (and pitch) turns by rotating its cosine and sine when the turn of
#: a step is at most this (rad; a series exact to double precision there), and takes ``cos``
#: and ``sin`` of the angle itself on a larger turn and every :data:`WANDER_RESYNC` steps.
SMALL_TURN = 0.1
WANDER_RESYNC = 64

#: Most cells per axis of a group's grid.
GRID_SIDE = 16
#: A group of at most this many rows is one cell: a query then checks every row's box, which
#: costs less than filing them (measured: 32 rows filed in 0.9 us, their boxes checked in 0.1 us).
GRID_MIN_ROWS = 48
#: Cells (plus one CSR end) reserved per group in ``cells``.
CELLS_PER_GROUP = GRID_SIDE * GRID_SIDE + 1
#: Grid items reserved per row of a group (a row spans at most 2 x 2 cells).
ITEMS_PER_ROW = 4
#: Largest pitch of a 3D random walk (rad): it stays within 30 degrees of level flight.
MAX_PITCH = math.pi / 6.0


class DynamicArrays(NamedTuple):
    """The dynamic table and the moving obstacles' state, handed to the step kernel as one value."""

    obs: np.ndarray  #: (M + B, 13) rows at the sensing pose
    poly: np.ndarray  #: (0, 8, 5): moving shapes are never polygons
    slots: np.ndarray  #: (G, 9) one grid per group
    cells: np.ndarray  #: (G * CELLS_PER_GROUP,)
    items: np.ndarray  #: grid items (row ids)
    src: np.ndarray  #: (M + B, 3) reference point at the start of the last step
    disp: np.ndarray  #: (M + B, 3) displacement over the last step
    local: np.ndarray  #: (M, 13) each moving shape's row about its reference point (box included)
    ref: np.ndarray  #: (M, 3) reference point now
    vel: np.ndarray  #: (M, 3) velocity now (m/s)
    prm: np.ndarray  #: (M, MV_COLS)
    key: np.ndarray  #: (M,) uint64 random-walk keys
    waypoints: np.ndarray  #: (W, 3)
    groups: np.ndarray  #: (G, G_COLS)
    group_of: np.ndarray  #: (B,) int64 group of each vehicle
    members: np.ndarray  #: (B,) int64 vehicles sorted by group
    member_start: np.ndarray  #: (G + 1,) int64 CSR starts into ``members``
    shared: np.ndarray  #: (G,) int64 1: several vehicles fly in the group (their bodies count)


#: The float fields of :class:`DynamicArrays` in the float buffer, in order, with their widths;
#: their rows: ``obs``, ``src``, ``disp`` R = M + B; ``local``, ``ref``, ``vel``, ``prm`` M;
#: ``waypoints`` W; ``groups``, ``slots`` G.
FLOAT_FIELDS = (
    ("obs", 13),
    ("src", 3),
    ("disp", 3),
    ("local", 13),
    ("ref", 3),
    ("vel", 3),
    ("prm", MV_COLS),
    ("waypoints", 3),
    ("groups", G_COLS),
    ("slots", 9),
)
#: The int64 fields in the int buffer, in order: ``cells`` C, ``items`` I, ``group_of`` and
#: ``members`` B, ``member_start`` G + 1, ``key`` M (uint64 bits), ``shared`` G.
INT_FIELDS = ("cells", "items", "group_of", "members", "member_start", "key", "shared")
#: ``sizes`` (int64): R, M, W, G, C, I, B.
SIZE_NAMES = ("R", "M", "W", "G", "C", "I", "B")


@njit(cache=True, inline="always")
def unpack(fb, ib, sizes):
    """:class:`DynamicArrays` as views of the float buffer ``fb``, the int buffer ``ib`` and the
    ``sizes`` (see :data:`FLOAT_FIELDS`, :data:`INT_FIELDS`): three arrays cross into compiled
    code instead of eighteen (a call costs about 0.1 us per array)."""
    R, M, W, G, C, I, B = sizes[0], sizes[1], sizes[2], sizes[3], sizes[4], sizes[5], sizes[6]
    o = 0
    obs = c_view(fb[o : o + R * 13], (R, 13))
    o += R * 13
    src = c_view(fb[o : o + R * 3], (R, 3))
    o += R * 3
    disp = c_view(fb[o : o + R * 3], (R, 3))
    o += R * 3
    local = c_view(fb[o : o + M * 13], (M, 13))
    o += M * 13
    ref = c_view(fb[o : o + M * 3], (M, 3))
    o += M * 3
    vel = c_view(fb[o : o + M * 3], (M, 3))
    o += M * 3
    prm = c_view(fb[o : o + M * MV_COLS], (M, MV_COLS))
    o += M * MV_COLS
    waypoints = c_view(fb[o : o + W * 3], (W, 3))
    o += W * 3
    groups = c_view(fb[o : o + G * G_COLS], (G, G_COLS))
    o += G * G_COLS
    slots = c_view(fb[o : o + G * 9], (G, 9))
    j = 0
    cells = ib[j : j + C]
    j += C
    items = ib[j : j + I]
    j += I
    group_of = ib[j : j + B]
    j += B
    members = ib[j : j + B]
    j += B
    member_start = ib[j : j + G + 1]
    j += G + 1
    key = ib[j : j + M].view(np.uint64)
    j += M
    shared = ib[j : j + G]
    poly = c_view(fb[:0], (0, 8, 5))  # a view, not an allocation
    return DynamicArrays(
        obs,
        poly,
        slots,
        cells,
        items,
        src,
        disp,
        local,
        ref,
        vel,
        prm,
        key,
        waypoints,
        groups,
        group_of,
        members,
        member_start,
        shared,
    )


@njit(cache=True, inline="always")
def world_of(d):
    """The moving rows as a packed world (:class:`~.compiled.PackedArrays`, no ground): what the
    grid queries of the static field take, so the same scan and clearance serve both."""
    return PackedArrays(d.obs, d.poly, d.slots, d.cells, d.items, False)


# ---------------------------------------------------------------------- rows
@njit(cache=True, inline="always")
def translate_row(local, m, out, g, x, y, z):
    """Write into ``out[g]`` the row ``local[m]`` moved by (x, y, z), bounding box included."""
    for j in range(13):
        out[g, j] = local[m, j]
    k = int(local[m, 0])
    if k == CIRCLE:
        out[g, 1] += x
        out[g, 2] += y
    elif k == SEGMENT:
        out[g, 1] += x
        out[g, 2] += y
        out[g, 3] += x
        out[g, 4] += y
    elif k == SPHERE:
        out[g, 1] += x
        out[g, 2] += y
        out[g, 3] += z
    else:  # CAPSULE
        out[g, 1] += x
        out[g, 2] += y
        out[g, 3] += z
        out[g, 4] += x
        out[g, 5] += y
        out[g, 6] += z
    out[g, 9] += x
    out[g, 10] += y
    out[g, 11] += x
    out[g, 12] += y


@njit(cache=True, inline="always")
def widen_box(obs, g, dx, dy):
    """Grow the x-y box of row ``g`` to also hold the row moved back by (dx, dy) (its earlier pose)."""
    obs[g, 9] = min(obs[g, 9], obs[g, 9] - dx)
    obs[g, 10] = min(obs[g, 10], obs[g, 10] - dy)
    obs[g, 11] = max(obs[g, 11], obs[g, 11] - dx)
    obs[g, 12] = max(obs[g, 12], obs[g, 12] - dy)


@borrowing
def body_row(obs, g, dim, x, y, z, radius, dx, dy):
    """Row ``g`` := the vehicle body (circle or sphere of ``radius``) at (x, y, z) whose box also
    holds its pose (x - dx, y - dy) at the start of the step."""
    for j in range(13):
        obs[g, j] = 0.0
    if dim == 2:
        obs[g, 0] = CIRCLE
        obs[g, 1], obs[g, 2], obs[g, 3] = x, y, radius
    else:
        obs[g, 0] = SPHERE
        obs[g, 1], obs[g, 2], obs[g, 3], obs[g, 4] = x, y, z, radius
    obs[g, 9], obs[g, 10], obs[g, 11], obs[g, 12] = x - radius, y - radius, x + radius, y + radius
    widen_box(obs, g, dx, dy)


# ---------------------------------------------------------------------- motion
@njit(cache=True, inline="always")
def uniform(key, counter):
    """A uniform number in [0, 1) from a 64-bit key and a counter (splitmix64: a pure function,
    so a random walk is reproduced from its key alone)."""
    z = key + np.uint64(counter) * np.uint64(0x9E3779B97F4A7C15)
    z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    z = z ^ (z >> np.uint64(31))
    # (z >> 11 < 2**53: through int64 the conversion is exact and cheaper than from uint64)
    return float(np.int64(z >> np.uint64(11))) * (1.0 / 9007199254740992.0)


@njit(cache=True, inline="always")
def _reflect(x, v, lo, hi):
    """Fold x back into [lo, hi] by reflection; v's sign points back inside after a fold."""
    if not hi > lo:
        return x, v
    for _ in range(64):
        if x > hi:
            x = 2.0 * hi - x
            v = -abs(v)
        elif x < lo:
            x = 2.0 * lo - x
            v = abs(v)
        else:
            break
    return min(max(x, lo), hi), v


@njit(cache=True, inline="always")
def _wrap_line(ref, vel, m, dim, lo, hi):
    """Wrap a point that left the box [lo, hi] back along its line of motion: it reappears where
    that line enters the box, as far in as it had gone out (for a motion along an axis this is
    the coordinate modulo the box). Returns whether it wrapped."""
    speed = 0.0
    for k in range(dim):
        speed += vel[m, k] * vel[m, k]
    speed = math.sqrt(speed)
    wrapped = False
    for _ in range(64):
        out = False
        for k in range(dim):
            if hi[k] > lo[k] and (ref[m, k] > hi[k] or ref[m, k] < lo[k]):
                out = True
        if not out or speed == 0.0:
            break
        # the backward ray ref - s u (u = vel / speed) runs through the box for s in [s_in, s_out]
        s_in, s_out = -np.inf, np.inf
        for k in range(dim):
            u = vel[m, k] / speed
            if hi[k] > lo[k] and u != 0.0:
                a, b = (ref[m, k] - lo[k]) / u, (ref[m, k] - hi[k]) / u
                s_in, s_out = max(s_in, min(a, b)), min(s_out, max(a, b))
        if not (s_out > s_in and s_in >= 0.0):
            for k in range(dim):  # the line misses the box: fold each coordinate instead
                if hi[k] > lo[k]:
                    ref[m, k] = min(max(lo[k] + (ref[m, k] - lo[k]) % (hi[k] - lo[k]), lo[k]), hi[k])
            return True
        chord = s_out - s_in
        for k in range(dim):
            ref[m, k] -= chord * vel[m, k] / speed
        wrapped = True
    return wrapped


@njit(cache=True, inline="always")
def _patrol(ref, vel, p, waypoints, m, dim, dt):
    """Advance a patrol by ``speed * dt`` of arc length along its waypoint loop (any number of
    laps: whole laps of the loop are taken off first)."""
    base, count = int(p[m, MV_WP_BASE]), int(p[m, MV_WP_COUNT])
    speed = p[m, MV_SPEED]
    left = speed * dt
    for leg in range(2 * count + 2):
        w = base + int(p[m, MV_WP_NEXT])
        s = 0.0
        for k in range(dim):
            t = waypoints[w, k] - ref[m, k]
            s += t * t
        dist = math.sqrt(s)
        if dist > left:
            f = left / dist
            for k in range(dim):
                t = waypoints[w, k] - ref[m, k]
                ref[m, k] += t * f
                vel[m, k] = t / dist * speed
            return
        for k in range(dim):
            if dist > 0.0:
                vel[m, k] = (waypoints[w, k] - ref[m, k]) / dist * speed
            ref[m, k] = waypoints[w, k]
        left -= dist
        p[m, MV_WP_NEXT] = (int(p[m, MV_WP_NEXT]) + 1) % count
        if leg == count:  # on the loop now: drop the whole laps still to go
            lap = 0.0
            for j in range(count):
                a, b = base + j, base + (j + 1) % count
                s = 0.0
                for k in range(dim):
                    t = waypoints[b, k] - waypoints[a, k]
                    s += t * t
                lap += math.sqrt(s)
            if lap <= 0.0:
                return
            left = left % lap


@njit(cache=True, inline="always")
def _turn(c, s, a, delta, exact):
    """cos and sin of ``a`` = (the angle whose cos and sin are ``c``, ``s``) + ``delta``: a rotation
    by the Taylor series of ``delta`` (|delta| <= :data:`SMALL_TURN`: the terms left out are
    below 3e-19 of the result) unless ``exact`` or a larger turn asks for ``cos a``, ``sin a``."""
    if exact or not abs(delta) <= SMALL_TURN:
        return math.cos(a), math.sin(a)
    x2 = delta * delta
    sd = delta * (1.0 - x2 / 6.0 * (1.0 - x2 / 20.0 * (1.0 - x2 / 42.0 * (1.0 - x2 / 72.0))))
    cd = 1.0 - x2 / 2.0 * (1.0 - x2 / 12.0 * (1.0 - x2 / 30.0 * (1.0 - x2 / 56.0 * (1.0 - x2 / 90.0))))
    return c * cd - s * sd, s * cd + c * sd


@njit(cache=True, inline="always")
def _wander(ref, vel, p, key, m, dim, dt, lo, hi):
    """One step of the random walk: heading (and pitch) change by at most ``turn * dt``, speed by
    at most ``(hi - lo) * dt`` per second of range, within [speed_lo, speed_hi]; reflected at the
    bounds. The heading's cosine and sine turn with it (:func:`_turn`)."""
    n = int(p[m, MV_STEP])
    exact = n % WANDER_RESYNC == 0
    turn = p[m, MV_TURN] * dt
    dyaw = turn * (2.0 * uniform(key, 3 * n) - 1.0)
    yaw = p[m, MV_YAW] + dyaw
    p[m, MV_YAW] = yaw
    cy, sy = _turn(p[m, MV_COS_YAW], p[m, MV_SIN_YAW], yaw, dyaw, exact)
    p[m, MV_COS_YAW], p[m, MV_SIN_YAW] = cy, sy
    s_lo, s_hi = p[m, MV_SPEED_LO], p[m, MV_SPEED_HI]
    sp = p[m, MV_SPEED] + (s_hi - s_lo) * dt * (2.0 * uniform(key, 3 * n + 1) - 1.0)
    sp = min(max(sp, s_lo), s_hi)
    p[m, MV_SPEED] = sp
    if dim == 3:
        was = p[m, MV_PITCH]
        pitch = min(max(was + turn * (2.0 * uniform(key, 3 * n + 2) - 1.0), -MAX_PITCH), MAX_PITCH)
        p[m, MV_PITCH] = pitch
        cp, spt = _turn(p[m, MV_COS_PITCH], p[m, MV_SIN_PITCH], pitch, pitch - was, exact)
        p[m, MV_COS_PITCH], p[m, MV_SIN_PITCH] = cp, spt
        vel[m, 2] = sp * spt
    else:
        cp = 1.0
    vel[m, 0] = sp * cp * cy
    vel[m, 1] = sp * cp * sy
    bounced = False
    for k in range(dim):
        v = vel[m, k]
        x, v2 = _reflect(ref[m, k] + v * dt, v, lo[k], hi[k])
        if v2 != v:
            bounced = True
        ref[m, k] = x
        vel[m, k] = v2
    if bounced:
        yaw = math.atan2(vel[m, 1], vel[m, 0])
        p[m, MV_YAW] = yaw
        p[m, MV_COS_YAW], p[m, MV_SIN_YAW] = math.cos(yaw), math.sin(yaw)
        if dim == 3:
            h = math.hypot(vel[m, 0], vel[m, 1])
            pitch = min(max(math.atan2(vel[m, 2], h), -MAX_PITCH), MAX_PITCH)
            p[m, MV_PITCH] = pitch
            p[m, MV_COS_PITCH], p[m, MV_SIN_PITCH] = math.cos(pitch), math.sin(pitch)


@borrowing
def advance_group(d: DynamicArrays, g, dim, dt):
    """Move the obstacles of group ``g`` by one step of ``dt`` s and write their rows (pose now,
    box holding the pose before), ``src`` and ``disp``."""
    gr = d.groups
    lo = gr[g, G_LO : G_LO + 3]  # views of the bounds, not copies
    hi = gr[g, G_HI : G_HI + 3]
    ref, vel, prm, obs, src, disp = d.ref, d.vel, d.prm, d.obs, d.src, d.disp
    b0 = int(gr[g, G_MV_BASE])
    reach = gr[g, G_REACH]
    for m in range(b0, b0 + int(gr[g, G_MV_COUNT])):
        x0, y0, z0 = ref[m, 0], ref[m, 1], ref[m, 2]
        model = int(prm[m, MV_MODEL])
        jump = False
        if model == CONSTANT_BOUNCE:
            for k in range(dim):
                ref[m, k], vel[m, k] = _reflect(ref[m, k] + vel[m, k] * dt, vel[m, k], lo[k], hi[k])
        elif model == CONSTANT_WRAP:
            for k in range(dim):
                ref[m, k] += vel[m, k] * dt
            jump = _wrap_line(ref, vel, m, dim, lo, hi)
        elif model == PATROL:
            _patrol(ref, vel, prm, d.waypoints, m, dim, dt)
        else:
            _wander(ref, vel, prm, d.key[m], m, dim, dt, lo, hi)
        prm[m, MV_STEP] += 1.0
        if jump:  # a wrap: the motion is the velocity's, ending at the new pose
            for k in range(3):
                disp[m, k] = vel[m, k] * dt if k < dim else 0.0
            reach = np.inf  # (the row left its old pose without passing in between)
        else:
            disp[m, 0], disp[m, 1], disp[m, 2] = ref[m, 0] - x0, ref[m, 1] - y0, ref[m, 2] - z0
            reach = max(reach, math.sqrt(disp[m, 0] ** 2 + disp[m, 1] ** 2 + disp[m, 2] ** 2))
        for k in range(3):
            src[m, k] = ref[m, k] - disp[m, k]
        translate_row(d.local, m, obs, m, ref[m, 0], ref[m, 1], ref[m, 2])
        widen_box(obs, m, disp[m, 0], disp[m, 1])
    gr[g, G_REACH] = reach


@borrowing
def place_group(d: DynamicArrays, g):
    """Write the rows of group ``g``'s obstacles at their current pose, at rest (``disp`` 0); the
    group's reach becomes inf until its vehicles are sensed."""
    b0 = int(d.groups[g, G_MV_BASE])
    d.groups[g, G_REACH] = np.inf
    for m in range(b0, b0 + int(d.groups[g, G_MV_COUNT])):
        translate_row(d.local, m, d.obs, m, d.ref[m, 0], d.ref[m, 1], d.ref[m, 2])
        for k in range(3):
            d.src[m, k] = d.ref[m, k]
            d.disp[m, k] = 0.0


# ---------------------------------------------------------------------- the per-group grid
@njit(cache=True, inline="always")
def _file(obs, g, ox, oy, cs, nx, ny):
    i0x = int(min(max(math.floor((obs[g, 9] - ox) / cs), 0.0), nx - 1.0))
    i1x = int(min(max(math.floor((obs[g, 11] - ox) / cs), 0.0), nx - 1.0))
    i0y = int(min(max(math.floor((obs[g, 10] - oy) / cs), 0.0), ny - 1.0))
    i1y = int(min(max(math.floor((obs[g, 12] - oy) / cs), 0.0), ny - 1.0))
    return i0x, i1x, i0y, i1y


@njit(cache=True, inline="always")
def _group_row(d: DynamicArrays, q, nm, b0, v0, live, n_movers):
    """Row id of the ``q``-th candidate row of a group (its ``nm`` moving obstacles from ``b0``,
    then the bodies of its vehicles from ``members[v0]``), or -1 for a vehicle not live."""
    if q < nm:
        return b0 + q
    i = d.members[v0 + q - nm]
    return n_movers + i if live[i] else -1


@borrowing
def rebuild_grid(d: DynamicArrays, g, live, n_movers):
    """File the rows of group ``g`` (its moving obstacles, then, when it is shared, the bodies of
    its live vehicles) in a fresh grid over their joint bounding box."""
    obs, cells, s, items = d.obs, d.cells, d.slots, d.items
    b0, nm = int(d.groups[g, G_MV_BASE]), int(d.groups[g, G_MV_COUNT])
    v0 = d.member_start[g]
    nq = nm + (d.member_start[g + 1] - v0 if d.shared[g] else 0)
    n = 0
    xlo = ylo = np.inf
    xhi = yhi = -np.inf
    wide = 0.0
    for q in range(nq):
        r = _group_row(d, q, nm, b0, v0, live, n_movers)
        if r < 0:
            continue
        n += 1
        xlo, ylo = min(xlo, obs[r, 9]), min(ylo, obs[r, 10])
        xhi, yhi = max(xhi, obs[r, 11]), max(yhi, obs[r, 12])
        wide = max(wide, obs[r, 11] - obs[r, 9], obs[r, 12] - obs[r, 10])
    cb = g * CELLS_PER_GROUP
    ib = int(d.groups[g, G_ITEM_BASE])
    s[g, 0], s[g, 1], s[g, 2], s[g, 3] = 0.0, n, cb, ib
    if n == 0:
        xlo = ylo = 0.0
    ext = max(xhi - xlo, yhi - ylo, 1e-6)
    total = 0
    nx = ny = 1
    cs = ext
    if n > GRID_MIN_ROWS:  # (a small group is one cell: no cell size to find)
        side = min(GRID_SIDE, max(1, int(math.ceil(math.sqrt(n)))))
        cs = max(ext / side, wide * 1.000001, 1e-6)
        nx = min(GRID_SIDE, max(1, int(math.ceil((xhi - xlo) / cs))))
        ny = min(GRID_SIDE, max(1, int(math.ceil((yhi - ylo) / cs))))
        for c in range(nx * ny + 1):
            cells[cb + c] = 0
        for q in range(nq):
            r = _group_row(d, q, nm, b0, v0, live, n_movers)
            if r < 0:
                continue
            i0x, i1x, i0y, i1y = _file(obs, r, xlo, ylo, cs, nx, ny)
            for cx in range(i0x, i1x + 1):
                for cy in range(i0y, i1y + 1):
                    cells[cb + cx * ny + cy + 1] += 1
                    total += 1
    if n <= GRID_MIN_ROWS or total > int(d.groups[g, G_ITEM_CAP]):
        # one cell holds every row (a small group, or rounding filed a row in a third cell)
        s[g, 4], s[g, 5], s[g, 6], s[g, 7], s[g, 8] = 1.0, 1.0, xlo, ylo, ext
        cells[cb] = 0
        cells[cb + 1] = n
        k = 0
        for q in range(nq):
            r = _group_row(d, q, nm, b0, v0, live, n_movers)
            if r >= 0:
                items[ib + k] = r
                k += 1
        return
    s[g, 4], s[g, 5], s[g, 6], s[g, 7], s[g, 8] = nx, ny, xlo, ylo, cs
    nc = nx * ny
    # CSR without a fill array: the counts summed, then moved one cell on, so that
    # cells[cb + c + 1] is the start of cell c and serves as its cursor; once every row is filed
    # it holds the end of cell c, as the CSR wants
    for c in range(1, nc):
        cells[cb + c + 1] += cells[cb + c]
    for c in range(nc, 0, -1):
        cells[cb + c] = cells[cb + c - 1]
    for q in range(nq):
        r = _group_row(d, q, nm, b0, v0, live, n_movers)
        if r < 0:
            continue
        i0x, i1x, i0y, i1y = _file(obs, r, xlo, ylo, cs, nx, ny)
        for cx in range(i0x, i1x + 1):
            for cy in range(i0y, i1y + 1):
                c = cx * ny + cy
                items[ib + cells[cb + c + 1]] = r
                cells[cb + c + 1] += 1


# ---------------------------------------------------------------------- swept contact
@borrowing
def moving_sphere_contact(qx, qy, qz, wx, wy, wz, reach):
    """First fraction s in [0, 1] with |q + s w| <= reach (relative start q, relative
    displacement w), or 2.0 when none: the smaller root of a quadratic, in a form without
    cancellation. Symmetric: (-q, -w) gives the same fraction bit for bit."""
    c = qx * qx + qy * qy + qz * qz - reach * reach
    if c <= 0.0:
        return 0.0
    b = qx * wx + qy * wy + qz * wz
    if b >= 0.0:
        return 2.0
    a = wx * wx + wy * wy + wz * wz
    disc = b * b - a * c
    if disc < 0.0:
        return 2.0
    s = c / (-b + math.sqrt(disc))
    return s if s <= 1.0 else 2.0


@borrowing
def swept_dynamic_row(d: DynamicArrays, s, dim, p0, p1, radius, own, scratch):
    """First contact fraction in [0, 1] of a body of ``radius`` moving from ``p0`` to ``p1`` (over
    the step in which every row of group ``s`` moved by its ``disp``), 2.0 when none, and the row
    it touches (-1). Row ``own`` (the body itself; -1: none) is skipped."""
    ax, ay = p0[0], p0[1]
    az = p0[2] if dim == 3 else 0.0
    bx, by = p1[0], p1[1]
    bz = p1[2] if dim == 3 else 0.0
    frac = 2.0
    hit = -1
    if int(d.slots[s, 1]) == 0:
        return frac, hit
    xlo, xhi = min(ax, bx) - radius, max(ax, bx) + radius
    ylo, yhi = min(ay, by) - radius, max(ay, by) + radius
    obs = d.obs
    m = box_candidates(world_of(d), s, xlo, ylo, xhi, yhi, scratch)
    for k in range(m):
        g = scratch[k]
        if g == own:
            continue
        ux, uy, uz = d.disp[g, 0], d.disp[g, 1], d.disp[g, 2]
        # the row's own box holds both of its poses; the body's swept box must meet it (checked
        # by the grid) and, moving with the row, reach it
        kind = int(obs[g, 0])
        if kind == CIRCLE or kind == SPHERE:
            cz = d.src[g, 2] if dim == 3 else 0.0
            rad = obs[g, 3] if kind == CIRCLE else obs[g, 4]
            f = moving_sphere_contact(
                ax - d.src[g, 0],
                ay - d.src[g, 1],
                az - cz,
                (bx - ax) - ux,
                (by - ay) - uy,
                (bz - az) - uz if dim == 3 else 0.0,
                radius + rad + CONTACT_TOLERANCE,
            )
        else:
            f = swept_pair(
                obs,
                d.poly,
                g,
                dim,
                ax + ux,
                ay + uy,
                az + (uz if dim == 3 else 0.0),
                (bx - ax) - ux,
                (by - ay) - uy,
                ((bz - az) - uz) if dim == 3 else 0.0,
                radius,
            )
        if f < frac:
            frac, hit = f, g
    return frac, hit


@njit(cache=True, inline="always")
def hide_row(obs, g):
    """Take row ``g`` out of every grid query (its box is moved to +inf); returns the old x-low
    bound for :func:`show_row`. The kernels reject a row by its box before anything else."""
    x = obs[g, 9]
    obs[g, 9] = np.inf
    return x


@njit(cache=True, inline="always")
def show_row(obs, g, x):
    obs[g, 9] = x
