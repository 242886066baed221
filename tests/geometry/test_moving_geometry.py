"""Compiled moving geometry (radar_avoid_gym.geometry.moving): swept contact in relative motion
against a sub-stepped brute force, and the motion models against their closed forms.

The rows are built as the module docstring says and as the step kernel does: moving obstacles
through ``DynamicTable.install`` and ``advance_group`` (row at the END pose, ``src`` the reference
point at the start of the step, ``disp`` its displacement), vehicle bodies through ``body_row``
with ``src`` the old position and ``disp = new - old``. Metres, seconds.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from radar_avoid_gym.envs.dynamic import DynamicTable
from radar_avoid_gym.geometry import moving as MV
from radar_avoid_gym.geometry.kinds import CAPSULE, CIRCLE, SEGMENT, SPHERE
from radar_avoid_gym.geometry.primitives import Capsule, Circle, Segment, Sphere
from radar_avoid_gym.moving import Linear, MovingObstacle, MovingSet, Patrol, RandomWalk

DT = 0.1
#: sub-steps of the brute force over one step
N_SUB = 1000
#: a contact reported where the true minimum distance exceeds the radius sum by more is a false one
TOL = 1e-6
#: half-width of the (never reached) motion bounds of the swept tests: nothing bounces
FAR = 1000.0


# ---------------------------------------------------------------------- random cases
def _unit(rng, n, dim):
    v = rng.normal(size=(n, dim))
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def _perpendicular(rng, e):
    """A random unit vector perpendicular to each row of the unit vectors ``e``."""
    v = rng.normal(size=e.shape)
    v -= np.sum(v * e, axis=1, keepdims=True) * e
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def _cases(rng, n, dim, kind):
    """``n`` random (shape, obstacle displacement, body start, body end, body radius) with many
    hits, misses and near-grazes: the body passes a point at a chosen miss distance from the
    obstacle's core at a chosen time, in the obstacle's frame."""
    c0 = rng.uniform(-3.0, 3.0, (n, dim))
    rad = rng.uniform(0.0, 1.5, n) if kind == "round" else rng.uniform(0.0, 0.8, n)
    rad[rng.random(n) < 0.05] = 0.0
    rb = rng.uniform(0.0, 1.0, n)
    rb[rng.random(n) < 0.1] = 0.0
    u = _unit(rng, n, dim) * rng.uniform(0.0, 4.0, (n, 1))  # obstacle displacement over the step
    if kind == "round":
        core = c0
        e = _unit(rng, n, dim)
        ends = None
    else:
        e = _unit(rng, n, dim)
        half = rng.uniform(0.05, 3.0, (n, 1))
        ends = (c0 - half * e, c0 + half * e)
        tau = rng.uniform(-0.3, 1.3, (n, 1))
        core = ends[0] + tau * (ends[1] - ends[0])
    off_dir = _perpendicular(rng, e)
    reach = rad + rb
    pick = rng.random(n)
    miss = np.where(
        pick < 0.45,
        rng.uniform(0.0, 1.3, n) * reach + rng.uniform(0.0, 0.3, n),
        np.where(pick < 0.75, reach * (1.0 + rng.uniform(-1e-3, 1e-3, n)), rng.uniform(0.0, 6.0, n)),
    )
    target = core + miss[:, None] * off_dir
    w_dir = np.where(rng.random((n, 1)) < 0.5, _unit(rng, n, dim), _perpendicular(rng, off_dir))
    w = w_dir * rng.uniform(0.2, 8.0, (n, 1))  # body displacement relative to the obstacle
    sc = rng.uniform(-0.2, 1.2, (n, 1))  # when the body passes the target
    p0 = target - sc * w
    p1 = target + u + (1.0 - sc) * w
    inside = rng.random(n) < 0.05  # some start in contact
    p0[inside] = core[inside] + 0.5 * reach[inside, None] * _unit(rng, int(inside.sum()), dim)
    shapes = []
    for i in range(n):
        if kind == "round":
            shapes.append(Circle(tuple(c0[i]), rad[i]) if dim == 2 else Sphere(tuple(c0[i]), rad[i]))
        else:
            a, b = tuple(ends[0][i]), tuple(ends[1][i])
            shapes.append(Segment(a, b, rad[i]) if dim == 2 else Capsule(a, b, rad[i]))
    return shapes, u, p0, p1, rb


def _point_segment_distance(p, a, b):
    """Distance from points p (..., 3) to the segments a-b (same leading shape or broadcast)."""
    ab = b - a
    den = np.sum(ab * ab, axis=-1, keepdims=True)
    t = np.clip(np.sum((p - a) * ab, axis=-1, keepdims=True) / np.where(den > 0.0, den, 1.0), 0.0, 1.0)
    return np.linalg.norm(p - a - t * ab, axis=-1)


def _gap(rows, src, disp, p0, p1, rb, s):
    """Distance between the body's surface and the obstacle's at fractions ``s`` of the step:
    the body at p0 + s (p1 - p0), the obstacle's core (rows about its reference, moved to
    ``src + s disp``). ``s``: (n, k). Returns (n, k)."""
    s3 = s[..., None]
    body = p0[:, None, :] + s3 * (p1 - p0)[:, None, :]
    ref = src[:, None, :] + s3 * disp[:, None, :]
    kind = rows[:, 0].astype(int)
    a = np.zeros((len(rows), 3))
    b = np.zeros((len(rows), 3))
    rad = np.zeros(len(rows))
    for k, (ia, ib, ir) in {
        CIRCLE: ((1, 2), (1, 2), 3),
        SPHERE: ((1, 2, 3), (1, 2, 3), 4),
        SEGMENT: ((1, 2), (3, 4), 5),
        CAPSULE: ((1, 2, 3), (4, 5, 6), 7),
    }.items():
        m = kind == k
        a[np.ix_(m, range(len(ia)))] = rows[np.ix_(m, ia)]
        b[np.ix_(m, range(len(ib)))] = rows[np.ix_(m, ib)]
        rad[m] = rows[m, ir]
    dist = _point_segment_distance(body, a[:, None, :] + ref, b[:, None, :] + ref)
    return dist - rad[:, None] - rb[:, None]


def _true_min_gap(rows, src, disp, p0, p1, rb):
    """The minimum over the step of :func:`_gap` (convex in s: golden-section search), (n,)."""
    lo, hi = np.zeros(len(rows)), np.ones(len(rows))
    phi = (math.sqrt(5.0) - 1.0) / 2.0
    for _ in range(90):
        x1, x2 = hi - phi * (hi - lo), lo + phi * (hi - lo)
        g = _gap(rows, src, disp, p0, p1, rb, np.stack([x1, x2], axis=1))
        left = g[:, 0] <= g[:, 1]
        hi = np.where(left, x2, hi)
        lo = np.where(left, lo, x1)
    ends = _gap(rows, src, disp, p0, p1, rb, np.stack([np.zeros(len(rows)), np.ones(len(rows)), 0.5 * (lo + hi)], 1))
    return ends.min(axis=1)


def _check_against_brute_force(rows, src, disp, p0, p1, rb, frac):
    """The swept fractions ``frac`` (2.0: none) agree with the sub-stepped brute force."""
    n = len(rows)
    s = np.broadcast_to(np.linspace(0.0, 1.0, N_SUB + 1), (n, N_SUB + 1))
    first = np.full(n, np.inf)
    before_ok = np.ones(n, bool)
    for c in range(0, n, 200):
        sl = slice(c, c + 200)
        g = _gap(rows[sl], src[sl], disp[sl], p0[sl], p1[sl], rb[sl], s[sl])
        touch = g <= 0.0
        k = np.argmax(touch, axis=1)
        first[sl] = np.where(touch.any(axis=1), k / N_SUB, np.inf)
        # no sub-step before the reported fraction is in contact
        before_ok[sl] = np.all((g >= -TOL) | (s[sl] >= frac[sl, None]), axis=1)
    true_min = _true_min_gap(rows, src, disp, p0, p1, rb)
    hit = frac <= 1.0
    assert np.all((frac == 2.0) | ((frac >= 0.0) & (frac <= 1.0))), frac[~((frac == 2.0) | hit)]
    # no missed contact: reported no later than the brute force's first contact + one sub-step
    missed = np.isfinite(first) & ~(frac <= first + 1.0 / N_SUB)
    assert not missed.any(), [(int(i), first[i], frac[i], true_min[i]) for i in np.flatnonzero(missed)[:5]]
    # no false contact: a reported contact needs the true minimum distance within TOL of the radii
    false = hit & (true_min > TOL)
    assert not false.any(), [(int(i), frac[i], true_min[i]) for i in np.flatnonzero(false)[:5]]
    # the reported fraction is a contact, and nothing touches before it
    at = _gap(rows, src, disp, p0, p1, rb, np.where(hit, frac, 0.0)[:, None])[:, 0]
    assert np.all(~hit | (at <= TOL)), at[hit & (at > TOL)][:5]
    assert before_ok.all(), np.flatnonzero(~before_ok)[:5]
    # the cases are not vacuous: hits, misses, starts in contact, near-grazes
    assert hit.mean() > 0.2 and (~hit).mean() > 0.2, hit.mean()
    assert (frac == 0.0).sum() >= 10
    assert (np.abs(true_min) < 1e-2).sum() >= 20


def _moving_table(shapes, u, dim):
    """A one-group DynamicTable holding ``shapes`` with Linear motions of displacement ``u`` per
    step, advanced by one step (rows at the end pose, src, disp)."""
    vel = [tuple(np.append(ui / DT, [0.0] * (3 - dim))[:dim]) for ui in u]
    bounds = np.array([[-FAR] * dim, [FAR] * dim])
    ms = MovingSet(tuple(MovingObstacle(s, Linear(v)) for s, v in zip(shapes, vel)), bounds)
    t = DynamicTable(1, dim)
    t.install(0, ms, None)
    d = t.arrays()
    MV.advance_group(d, 0, dim, DT)
    return t, d


def _pad3(x):
    out = np.zeros((len(x), 3))
    out[:, : x.shape[1]] = x
    return out


@pytest.mark.slow
@pytest.mark.parametrize("dim,kind", [(2, "round"), (2, "long"), (3, "round"), (3, "long")])
@pytest.mark.parametrize("seed", [0, 1])
def test_swept_dynamic_row_matches_brute_force_against_moving_obstacles(dim, kind, seed):
    """Moving circles / segments (2D) and spheres / capsules (3D) against a moving body."""
    rng = np.random.default_rng(100 * dim + 10 * seed + (kind == "long"))
    n = 1000
    shapes, u, p0, p1, rb = _cases(rng, n, dim, kind)
    t, d = _moving_table(shapes, u, dim)
    # the table as the module docstring says: src + disp is the pose now, the row is there
    np.testing.assert_allclose(d.src[:n] + d.disp[:n], d.ref[:n], rtol=0, atol=1e-12)
    np.testing.assert_allclose(d.disp[:n, :dim], u, rtol=0, atol=1e-12)
    rows_now = t.moving_poses(0)[0]
    np.testing.assert_array_equal(d.obs[:n, :9], rows_now[:, :9])
    rows = np.zeros((n, 13))  # each shape about its reference point (for the brute force)
    rows[:] = d.local[:n]
    live = np.ones(1, np.bool_)
    scratch = np.empty(len(d.items), np.int64)
    P0, P1 = _pad3(p0), _pad3(p1)
    frac = np.empty(n)
    for i in range(n):
        # the group's window on row i alone: its grid holds only that obstacle
        d.groups[0, MV.G_MV_BASE], d.groups[0, MV.G_MV_COUNT] = i, 1
        MV.rebuild_grid(d, 0, live, n)
        f, hit = MV.swept_dynamic_row(d, 0, dim, P0[i], P1[i], rb[i], -1, scratch)
        assert hit == (i if f <= 1.0 else -1)
        frac[i] = f
    _check_against_brute_force(rows, d.src[:n].copy(), d.disp[:n].copy(), P0, P1, rb, frac)


def _body_cases(rng, n, dim):
    shapes, u, p0, p1, rb = _cases(rng, n, dim, "round")
    r = np.array([s.radius for s in shapes]) * 0.5 + 0.05
    c0 = np.array([s.center for s in shapes])
    return (c0, c0 + u), (p0, p1), r


@pytest.mark.slow
@pytest.mark.parametrize("dim", [2, 3])
def test_vehicle_bodies_symmetric_and_match_brute_force(dim):
    """Two vehicles of one shared group: i against j's body equals j against i's bit for bit,
    and both agree with the brute force."""
    rng = np.random.default_rng(7 + dim)
    n = 1500
    (a0, a1), (b0, b1), r = _body_cases(rng, n, dim)
    t = DynamicTable(2, dim)
    t.set_groups(np.array([0, 0]))
    d = t.arrays()
    live = np.ones(2, np.bool_)
    scratch = np.empty(len(d.items), np.int64)
    A0, A1, B0, B1 = _pad3(a0), _pad3(a1), _pad3(b0), _pad3(b1)
    f_ab, f_ba = np.empty(n), np.empty(n)
    for i in range(n):
        for row, (q0, q1) in enumerate(((A0[i], A1[i]), (B0[i], B1[i]))):
            disp = q1 - q0
            d.src[row] = q0
            d.disp[row] = disp
            MV.body_row(d.obs, row, dim, q1[0], q1[1], q1[2], r[i], disp[0], disp[1])
        MV.rebuild_grid(d, 0, live, 0)
        f_ab[i], hit_ab = MV.swept_dynamic_row(d, 0, dim, A0[i], A1[i], r[i], 0, scratch)
        f_ba[i], hit_ba = MV.swept_dynamic_row(d, 0, dim, B0[i], B1[i], r[i], 1, scratch)
        assert hit_ab == (1 if f_ab[i] <= 1.0 else -1) and hit_ba == (0 if f_ba[i] <= 1.0 else -1)
    assert [x.hex() for x in f_ab] == [x.hex() for x in f_ba]
    # brute force of a against b's body: b's row is a sphere of radius r about its centre
    kind = CIRCLE if dim == 2 else SPHERE
    rows = np.zeros((n, 13))
    rows[:, 0] = kind
    rows[:, 3 if dim == 2 else 4] = r
    _check_against_brute_force(rows, B0, B1 - B0, A0, A1, r, f_ab)


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(3))
def test_moving_sphere_contact_symmetric_and_first_root(seed):
    rng = np.random.default_rng(seed)
    for _ in range(2000):
        q = rng.normal(size=3) * rng.uniform(0.1, 5.0)
        w = rng.normal(size=3) * rng.uniform(0.0, 8.0)
        reach = rng.uniform(0.0, 2.0)
        f = MV.moving_sphere_contact(*q, *w, reach)
        assert f.hex() == MV.moving_sphere_contact(*(-q), *(-w), reach).hex()
        s = np.linspace(0.0, 1.0, 2001)
        dist = np.linalg.norm(q[None] + s[:, None] * w[None], axis=1)
        touch = np.flatnonzero(dist <= reach)
        if len(touch):
            assert f <= s[touch[0]] + 1e-12
        if f <= 1.0:
            assert np.linalg.norm(q + f * w) <= reach + 1e-9
            assert np.all(dist[s < f - 1e-12] >= reach - 1e-9)
        else:
            assert f == 2.0
            # the closest approach within the step stays outside
            t = np.clip(-np.dot(q, w) / max(np.dot(w, w), 1e-300), 0.0, 1.0)
            assert np.linalg.norm(q + t * w) > reach - 1e-9


# ---------------------------------------------------------------------- motion models
def _drive(obstacles, bounds, steps, dt, dim, rng=None, key=None):
    """Install ``obstacles`` in a one-group table and advance it ``steps`` times; returns the
    table and the per-step (ref, vel, src, disp, prm) after each step (index 0: the start)."""
    t = DynamicTable(1, dim)
    t.install(0, MovingSet(tuple(obstacles), np.asarray(bounds, float)), rng)
    if key is not None:
        t.key[:] = key
    d = t.arrays()
    n = len(obstacles)
    out = {k: [] for k in ("ref", "vel", "src", "disp", "prm")}

    def snap():
        for k in out:
            out[k].append(getattr(d, k)[:n].copy())

    snap()
    for _ in range(steps):
        MV.advance_group(d, 0, dim, dt)
        snap()
    return t, {k: np.array(v) for k, v in out.items()}


def _triangle(x0, v, t, lo, hi):
    """Position and velocity of a point bouncing between lo and hi (closed form)."""
    span = hi - lo
    u = np.mod(x0 - lo + v * t, 2.0 * span)
    x = np.where(u <= span, lo + u, lo + 2.0 * span - u)
    vel = np.where(u < span, v, -v)
    return x, vel, np.minimum(np.abs(u), np.minimum(np.abs(u - span), np.abs(2.0 * span - u)))


@pytest.mark.parametrize("dim", [2, 3])
def test_linear_bounce_is_a_triangle_wave(dim):
    rng = np.random.default_rng(dim)
    lo = rng.uniform(-20.0, -5.0, dim)
    hi = rng.uniform(5.0, 30.0, dim)
    n, steps, dt = 12, 500, 0.05
    x0 = rng.uniform(lo + 1.0, hi - 1.0, (n, dim))
    v = rng.uniform(-40.0, 40.0, (n, dim)) / math.sqrt(dim)
    mk = Circle if dim == 2 else Sphere
    obs = [MovingObstacle(mk(tuple(x0[i]), 0.5), Linear(tuple(v[i]), edge="bounce")) for i in range(n)]
    _, path = _drive(obs, np.stack([lo, hi]), steps, dt, dim)
    t = np.arange(steps + 1)[:, None, None] * dt
    x, vel, edge_gap = _triangle(x0[None], v[None], t, lo, hi)
    np.testing.assert_allclose(path["ref"][:, :, :dim], x, rtol=0, atol=1e-9)
    away = edge_gap > 1e-6  # the velocity's sign is ambiguous at a bound
    np.testing.assert_array_equal(path["vel"][:, :, :dim][away], vel[away])
    assert (np.abs(np.diff(np.sign(path["vel"][:, :, :dim]), axis=0)) > 0).sum() > 50  # many bounces
    np.testing.assert_allclose(path["src"][1:] + path["disp"][1:], path["ref"][1:], rtol=0, atol=1e-12)
    np.testing.assert_allclose(path["src"][1:], path["ref"][:-1], rtol=0, atol=1e-12)  # a chord
    assert np.all((path["ref"][:, :, :dim] >= lo) & (path["ref"][:, :, :dim] <= hi))


def _line_chord(x0, v, lo, hi):
    """Where the line x0 + s u (u = v / |v|) enters the box [lo, hi] and the chord length inside it."""
    u = v / np.linalg.norm(v)
    with np.errstate(divide="ignore"):
        a, b = (lo - x0) / u, (hi - x0) / u
    s_lo, s_hi = np.max(np.minimum(a, b)), np.min(np.maximum(a, b))
    return x0 + s_lo * u, s_hi - s_lo, u


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("diagonal", [False, True])
def test_linear_wrap_keeps_to_the_line_of_motion(dim, diagonal):
    # closed form: arc length along the chord of the box through the start, modulo the chord
    # (for a velocity along an axis this is the coordinate modulo the box's side)
    rng = np.random.default_rng(10 + dim + 5 * diagonal)
    lo = rng.uniform(-20.0, -5.0, dim)
    hi = rng.uniform(5.0, 30.0, dim)
    n, steps, dt = 12, 500, 0.05
    x0 = rng.uniform(lo, hi, (n, dim))
    if diagonal:
        v = rng.uniform(-40.0, 40.0, (n, dim)) / math.sqrt(dim)
    else:
        v = np.zeros((n, dim))
        v[np.arange(n), rng.integers(0, dim, n)] = rng.uniform(-40.0, 40.0, n)
    mk = Circle if dim == 2 else Sphere
    obs = [MovingObstacle(mk(tuple(x0[i]), 0.5), Linear(tuple(v[i]), edge="wrap")) for i in range(n)]
    _, path = _drive(obs, np.stack([lo, hi]), steps, dt, dim)
    t = np.arange(steps + 1) * dt
    got = path["ref"][:, :, :dim]
    for i in range(n):
        entry, chord, u = _line_chord(x0[i], v[i], lo, hi)
        s0 = float(np.dot(x0[i] - entry, u))
        arc = np.mod(s0 + np.linalg.norm(v[i]) * t, chord)
        expect = entry + arc[:, None] * u
        err = np.linalg.norm(got[:, i] - expect, axis=1)
        err = np.minimum(err, np.abs(chord - err))  # at the box's edge either end is right
        assert err.max() < 1e-8, (i, err.max())
        if not diagonal:
            k = int(np.flatnonzero(v[i])[0])
            np.testing.assert_allclose(
                got[:, i, k], lo[k] + np.mod(x0[i, k] - lo[k] + v[i, k] * t, hi[k] - lo[k]), rtol=0, atol=1e-8
            )
    assert np.all((got >= lo - 1e-9) & (got <= hi + 1e-9))
    np.testing.assert_array_equal(path["vel"][:, :, :dim], np.broadcast_to(v, got.shape))
    # a wrap is a jump: the row's motion over that step is its velocity's
    jumped = np.linalg.norm(np.diff(got, axis=0), axis=2) > 0.25 * float(np.min(hi - lo))
    assert jumped.sum() > 20
    disp = path["disp"][1:, :, :dim]
    np.testing.assert_array_equal(disp[jumped], (v[None] * dt * np.ones_like(disp))[jumped])
    np.testing.assert_allclose(disp, np.broadcast_to(v * dt, disp.shape), rtol=0, atol=1e-9)
    np.testing.assert_allclose(path["src"][1:] + path["disp"][1:], path["ref"][1:], rtol=0, atol=1e-12)


def _loop_point(start, wps, s):
    """The point at arc length ``s`` along start -> wps[0] -> wps[1] -> ... -> wps[0] -> ..."""
    start, wps = np.asarray(start, float), np.asarray(wps, float)
    first = np.linalg.norm(wps[0] - start)
    if s <= first:
        return start + (wps[0] - start) * (s / first if first > 0 else 0.0)
    s -= first
    legs = [(wps[i], wps[(i + 1) % len(wps)]) for i in range(len(wps))]
    lengths = np.array([np.linalg.norm(b - a) for a, b in legs])
    total = lengths.sum()
    if total == 0.0:
        return wps[0].copy()
    s = math.fmod(s, total)
    for (a, b), length in zip(legs, lengths):
        if s <= length and length > 0:
            return a + (b - a) * (s / length)
        s -= length
    return wps[0].copy()


PATROLS = [
    # (start, waypoints, speed): a beat, a triangle, a square loop with a repeated point, one point
    ((0.0, 0.0), ((5.0, 0.0), (-5.0, 0.0)), 2.0),
    ((1.0, 2.0), ((4.0, -3.0), (9.0, 4.0), (-2.0, 6.0)), 7.5),
    ((3.0, 3.0), ((3.0, 3.0), (6.0, 3.0), (6.0, 3.0), (6.0, 8.0), (3.0, 8.0)), 3.3),
    ((0.0, 1.0), ((10.0, 1.0),), 4.0),
    ((0.0, 0.0, 5.0), ((10.0, 0.0, 5.0), (10.0, 10.0, 8.0), (0.0, 10.0, 2.0)), 6.0),
    ((2.0, 2.0, 2.0), ((2.0, 2.0, 9.0), (2.0, 2.0, 2.5)), 1.7),
]


@pytest.mark.parametrize("dim", [2, 3])
def test_patrol_follows_its_loop_at_constant_speed(dim):
    cases = [c for c in PATROLS if len(c[0]) == dim]
    mk = Circle if dim == 2 else Sphere
    obs = [MovingObstacle(mk(start, 0.5), Patrol(wps, speed)) for start, wps, speed in cases]
    steps, dt = 400, 0.1
    bounds = np.array([[-1.0] * dim, [1.0] * dim])  # patrols ignore the bounds
    _, path = _drive(obs, bounds, steps, dt, dim)
    for i, (start, wps, speed) in enumerate(cases):
        expect = np.array([_loop_point(start, wps, k * speed * dt) for k in range(steps + 1)])
        np.testing.assert_allclose(path["ref"][:, i, :dim], expect, rtol=0, atol=1e-9, err_msg=str(i))
        moving = np.linalg.norm(np.diff(expect, axis=0), axis=1) > 0
        sp = np.linalg.norm(path["vel"][1:, i, :dim], axis=1)
        np.testing.assert_allclose(sp[moving], speed, rtol=1e-12)


def test_patrol_step_longer_than_several_laps():
    """A fast patrol on a short loop covers several laps in one step: still speed * dt of arc."""
    start, wps, speed = (0.0, 0.0), ((0.3, 0.0), (0.3, 0.2), (0.0, 0.2)), 60.0  # 1 m loop, 6 m per step
    _, path = _drive([MovingObstacle(Circle(start, 0.1), Patrol(wps, speed))], [[-5, -5], [5, 5]], 20, 0.1, 2)
    expect = np.array([_loop_point(start, wps, k * speed * 0.1) for k in range(21)])
    np.testing.assert_allclose(path["ref"][:, 0, :2], expect, rtol=0, atol=1e-9)


def _wrap_angle(a):
    return (a + np.pi) % (2.0 * np.pi) - np.pi


@pytest.mark.parametrize("dim", [2, 3])
def test_random_walk_limits(dim):
    rng = np.random.default_rng(20 + dim)
    n, steps, dt = 16, 600, 0.1
    lo, hi = np.full(dim, -10.0), np.full(dim, 10.0)
    if dim == 3:
        lo[2], hi[2] = 1.0, 9.0
    x0 = rng.uniform(lo + 1.0, hi - 1.0, (n, dim))
    speeds = [(float(a), float(a + b)) for a, b in zip(rng.uniform(0.2, 3.0, n), rng.uniform(0.0, 4.0, n))]
    turns = rng.uniform(0.0, 3.0, n)
    mk = Circle if dim == 2 else Sphere
    obs = [
        MovingObstacle(
            mk(tuple(x0[i]), 0.3),
            RandomWalk(
                speeds[i],
                float(turns[i]),
                float(rng.uniform(-3, 3)),
                float(rng.uniform(-0.4, 0.4)) if dim == 3 else 0.0,
            ),
        )
        for i in range(n)
    ]
    _, path = _drive(obs, np.stack([lo, hi]), steps, dt, dim, rng=np.random.default_rng(5))
    ref, vel, prm, disp = path["ref"][:, :, :dim], path["vel"][:, :, :dim], path["prm"], path["disp"][:, :, :dim]
    s_lo = np.array([s[0] for s in speeds])
    s_hi = np.array([s[1] for s in speeds])
    assert np.all((ref >= lo) & (ref <= hi))
    speed = prm[:, :, MV.MV_SPEED]
    assert np.all((speed >= s_lo) & (speed <= s_hi))
    vnorm = np.linalg.norm(vel, axis=2)
    assert np.all((vnorm >= s_lo - 1e-12) & (vnorm <= s_hi + 1e-12))
    assert np.all(np.abs(np.diff(speed, axis=0)) <= (s_hi - s_lo) * dt + 1e-12)
    # steps without a bounce moved by exactly their velocity; their heading turned by at most turn * dt
    free = np.all(np.abs(disp[1:] - vel[1:] * dt) <= 1e-12, axis=2)
    assert 0.5 < free.mean() < 1.0, free.mean()  # most steps are free, some bounce
    yaw = np.arctan2(vel[..., 1], vel[..., 0])
    dyaw = np.abs(_wrap_angle(np.diff(yaw, axis=0)))
    limit = turns * dt + 1e-12
    assert np.all(dyaw[free] <= np.broadcast_to(limit, dyaw.shape)[free])
    turning = turns > 1.0
    assert np.max(dyaw[:, turning][free[:, turning]]) > 0.5 * turns[turning].min() * dt  # they do turn
    # the heading's cosine and sine, turned by rotations (or taken afresh on large turns), stay
    # those of the heading angle
    np.testing.assert_allclose(prm[..., MV.MV_COS_YAW], np.cos(prm[..., MV.MV_YAW]), rtol=0, atol=1e-13)
    np.testing.assert_allclose(prm[..., MV.MV_SIN_YAW], np.sin(prm[..., MV.MV_YAW]), rtol=0, atol=1e-13)
    if dim == 3:
        np.testing.assert_allclose(prm[..., MV.MV_COS_PITCH], np.cos(prm[..., MV.MV_PITCH]), rtol=0, atol=1e-13)
        np.testing.assert_allclose(prm[..., MV.MV_SIN_PITCH], np.sin(prm[..., MV.MV_PITCH]), rtol=0, atol=1e-13)
    assert (turns * dt > MV.SMALL_TURN).any() and (turns * dt <= MV.SMALL_TURN).any()  # both ways of turning
    if dim == 3:
        pitch = np.arctan2(vel[..., 2], np.hypot(vel[..., 0], vel[..., 1]))
        assert np.all(np.abs(pitch) <= MV.MAX_PITCH + 1e-12)
        dpitch = np.abs(np.diff(pitch, axis=0))
        assert np.all(dpitch[free] <= np.broadcast_to(limit, dpitch.shape)[free])
        assert np.abs(pitch).max() > 0.1  # they climb and dive


@pytest.mark.parametrize("dim", [2, 3])
def test_random_walk_is_a_function_of_its_key(dim):
    mk = Circle if dim == 2 else Sphere
    c = (0.0, 0.0) if dim == 2 else (0.0, 0.0, 5.0)
    obs = [MovingObstacle(mk(c, 0.3), RandomWalk((0.5, 3.0), 2.0, 0.3)) for _ in range(3)]
    bounds = np.array([[-30.0] * dim, [30.0] * dim])
    bounds[:, -1] = (0.0, 30.0) if dim == 3 else bounds[:, -1]
    ta, a = _drive(obs, bounds, 200, 0.1, dim, rng=np.random.default_rng(1))
    tb, b = _drive(obs, bounds, 200, 0.1, dim, rng=np.random.default_rng(1))
    tc, c_ = _drive(obs, bounds, 200, 0.1, dim, rng=np.random.default_rng(2))
    assert np.array_equal(ta.key, tb.key) and not np.array_equal(ta.key, tc.key)
    assert len(set(ta.key.tolist())) == 3  # one key per walker
    np.testing.assert_array_equal(a["ref"], b["ref"])
    np.testing.assert_array_equal(a["vel"], b["vel"])
    assert not np.any(np.all(a["ref"][-1] == c_["ref"][-1], axis=1))
    # the same key, set by hand, gives the same path; the walkers with their own keys differ
    _, d = _drive(obs, bounds, 200, 0.1, dim, rng=np.random.default_rng(9), key=ta.key)
    np.testing.assert_array_equal(a["ref"], d["ref"])
    assert not np.array_equal(a["ref"][:, 0], a["ref"][:, 1])


def test_random_walk_needs_a_generator_and_linear_does_not():
    walk = MovingSet((MovingObstacle(Circle((0.0, 0.0), 0.3), RandomWalk()),), [[-5, -5], [5, 5]])
    with pytest.raises(ValueError, match="generator"):
        DynamicTable(1, 2).install(0, walk, None)
    line = MovingSet((MovingObstacle(Circle((0.0, 0.0), 0.3), Linear((1.0, 0.0))),), [[-5, -5], [5, 5]])
    t = DynamicTable(1, 2)
    t.install(0, line, None)
    assert t.key.tolist() == [0]
    with pytest.raises(ValueError, match="3D"):
        DynamicTable(1, 3).install(0, line, None)
