"""The reactive laws compiled: perception (eqs. 5-8) and one command per law, looping over rows.

One implementation of each law serves a batch of N observations and a single one (N = 1): the
Python ``predict`` of :class:`~.policy.ReactivePolicy` prepares the state and the random draws
and makes one call to :func:`decide`. The arithmetic is that of the numpy building blocks of
:mod:`.avoidance` (their docstrings give the equations and the errata), in the same order, so
the two agree to rounding; the numpy reference laws of the tests check it.

Arguments (plain arrays: numba unboxes them in C, a few tenths of a microsecond each):

* ``obs`` float64 (N, size): observations, decoded with the column offsets ``cols``.
* ``cols`` int64 (len(Cols)): the :class:`~radar_avoid_gym.observation.ObservationLayout`'s
  first column of each field, the bin count and the dimension, read by name through :data:`C`.
* ``prm`` float64 (len(Params)): the env's constants and the law's parameters, read by name
  through :data:`P` (a named tuple of indexes, a compile-time constant).
* ``bin_cs`` float64 (bins, 2): cosine and sine of each bin's centre angle (rad, positive =
  counter-clockwise), as in :func:`.avoidance.bin_directions`.
* ``state`` float64 (N, state_size): the recurrent state, updated in place; ``draws`` float64
  (N, k): uniforms in [0, 1), k per row.

World frame (x east, y north, z up), metres, seconds, m/s, m/s^2. No fastmath: NaN and infinite
inputs propagate as in numpy, and ``predict`` maps non-finite commands to 0 as before.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from radar_avoid_gym.observation import ALTITUDE_SCALE, GOAL_DISTANCE_SCALE, ObservationLayout

from .avoidance import VERTICAL_EPS

#: Actions are saturated to this norm (a hair below 1 so float32 rounding never exceeds it).
ACTION_NORM_LIMIT = 1.0 - 1e-6

# law codes (``law`` argument of :func:`decide` and :func:`commands`)
(
    NOMINAL,
    BASIC,
    RANDOM,
    TURN_2D,
    SAFE_2D,
    CONE_3D,
    PERPENDICULAR_3D,
    CLIMB_3D,
    COMBINED_3D,
    TURN_FOLLOW_2D,
    RANDOM_CYCLE,
    WALL_FOLLOW_2D,
) = range(12)
# phases of the stateful laws (state column 0)
CRUISE, BRAKE, MANOEUVRE = 0.0, 1.0, 2.0
# modes of ``wall_follow`` (state column 0)
GOAL, FOLLOW = 0.0, 1.0
# ``Params.apply`` codes, in the order of :data:`.laws.APPLY_MODES`
APPLY_MODIFICATION, APPLY_K_AVOID, APPLY_CRITICAL, APPLY_SLOW = 0.0, 1.0, 2.0, 3.0
# ``Params.bin_reading`` codes, in the order of :data:`.policy.BIN_READINGS`
READ_BEARING, READ_MIN_RANGE = 0.0, 1.0
# eq. 13 at gamma = 90 deg, the fallback of eq. 15 when the cross product vanishes
_COS_HALF_PI = float(np.cos(np.pi / 2.0))
_SIN_HALF_PI = float(np.sin(np.pi / 2.0))


class Params(NamedTuple):
    """Names of the entries of the parameter vector ``prm`` (the values: :func:`param_vector`)."""

    v_max: float  # speed limit (m/s)
    a_max: float  # acceleration limit (m/s^2)
    tau_v: float  # velocity loop time constant (s)
    tau_x: float  # position time constant of eq. 5 (s)
    dt: float  # control period (s)
    radar_range: float  # m
    r_avoid: float  # eq. 7 (m)
    conservative_r_cr: float  # 1: eq. 8 with the nominal command instead of the velocity
    bin_reading: float  # READ_BEARING or READ_MIN_RANGE
    v_mag: float  # augmentation magnitude (m/s)
    v_min: float  # speed below which the vehicle counts as stopped / the kick acts (m/s)
    apply: float  # APPLY_* code of the turn augmentations
    cos_gamma: float  # cosine of the law's angle: 2D the signed turn (positive = right), 3D eq. 13's gamma
    sin_gamma: float  # its sine
    ccw: float  # 1: eq. 15's counter-clockwise perpendicular, 0: clockwise
    require_detection: float  # 1: the random kick needs an obstacle in range
    evade_distance: float  # sidestep length of ``safe`` (m)
    v_climb: float  # climb rate (m/s)
    climb_step: float  # altitude gained per stop (m)
    cone: float  # ``combined``'s augmentation: 1 eq. 13, 0 eqs. 14-15
    v_trigger: float  # speed below which ``random_cycle`` kicks (m/s)
    hold: float  # kick duration of ``random_cycle`` (s)
    # ``wall_follow`` (:func:`wall_follow_2d`)
    side: float  # 1: the wall on the left (``direction="right"``), -1: on the right
    clearance: float  # distance kept from a followed wall (m)
    r_follow: float  # range of a straight wall at the clearance flown parallel to it (m)
    v_follow: float  # following speed (m/s)
    v_orbit: float  # speed of the orbit of a remembered return (m/s)
    steer_gain: float  # steering gain (rad per relative range error)
    max_steer: float  # largest steering toward the wall side (rad)
    leave_sin: float  # sine of the margin by which the goal must lie on the free side to leave
    orbit_gain: float  # radial gain of the orbit (rad per relative distance error)
    lookahead: float  # horizon of the range prediction (s)
    rate_tau: float  # time constant of the range-rate filter (s)
    min_follow: float  # least time in FOLLOW before leaving (s)
    speed_floor: float  # least speed close to the wall, a fraction of v_follow
    edge_cos: float  # cosine of the turn to the cone's edge on the wall side, ``-side half_angle``
    edge_sin: float  # its sine


class Cols(NamedTuple):
    """Names of the entries of ``cols``: first observation column of each field, bins, dimension."""

    ranges: int
    axis: int
    velocity: int
    goal_direction: int
    goal_distance: int
    altitude: int  # -1 in 2D
    bins: int
    dim: int


#: Index of each parameter in ``prm`` (``prm[P.v_max]``).
P = Params(*range(len(Params._fields)))
#: Index of each entry in ``cols`` (``cols[C.velocity]``).
C = Cols(*range(len(Cols._fields)))


class Percept(NamedTuple):
    """Eqs. 5-8 for a batch of B observations (world frame, SI units), the fields of
    :class:`~.policy.Perception` in its order (``altitude`` is zeros in 2D)."""

    ranges: np.ndarray  # (B, bins) m
    axis: np.ndarray  # (B, d) unit radar axis
    velocity: np.ndarray  # (B, d) m/s
    speed: np.ndarray  # (B,) m/s
    goal_vector: np.ndarray  # (B, d) m
    goal_distance: np.ndarray  # (B,) m
    altitude: np.ndarray  # (B,) m
    detected: np.ndarray  # (B,) bool
    r0: np.ndarray  # (B,) m
    e0: np.ndarray  # (B, d) unit
    v_nom: np.ndarray  # (B, d) m/s, eq. 5
    r_cr: np.ndarray  # (B,) m, eq. 8
    k: np.ndarray  # (B,) eq. 7
    v_mod: np.ndarray  # (B, d) m/s, eq. 6
    active: np.ndarray  # (B,) bool
    critical: np.ndarray  # (B,) bool


def param_vector(**values: float) -> np.ndarray:
    """The parameter vector ``prm`` from :class:`Params` names (missing ones are 0).

    :raises ValueError: a name that is not a :class:`Params` field.
    """
    prm = np.zeros(len(Params._fields))
    for name, value in values.items():
        if name not in Params._fields:
            raise ValueError(f"unknown kernel parameter {name!r}; allowed: {', '.join(Params._fields)}")
        prm[getattr(P, name)] = float(value)
    return prm


def column_vector(layout: ObservationLayout) -> np.ndarray:
    """``cols`` for an :class:`~radar_avoid_gym.observation.ObservationLayout`."""
    s = layout.slices
    alt = s["altitude"].start if "altitude" in s else -1
    return np.array(
        [
            s["ranges"].start,
            s["radar_axis"].start,
            s["velocity"].start,
            s["goal_direction"].start,
            s["goal_distance"].start,
            alt,
            layout.bins,
            layout.dim,
        ],
        dtype=np.int64,
    )


# ---------------------------------------------------------------------- row helpers
@njit(cache=True)
def _dot(a, b, d):
    s = 0.0
    for j in range(d):
        s += a[j] * b[j]
    return s


@njit(cache=True)
def saturate_row(x, d, limit):
    """Scale ``x[:d]`` in place down to Euclidean norm ``limit`` (m/s or 1) if it is longer.

    The arithmetic of :func:`radar_avoid_gym.dynamics.saturate_norm` for one row, non-finite
    rows included: a row with a NaN is left as it is, one with an infinite entry is scaled by 0,
    and a finite row whose squares overflow is first divided by its largest magnitude.
    """
    n = math.sqrt(_dot(x, x, d))
    scale = limit / n if n > limit else 1.0
    if not math.isfinite(n):
        finite = True
        for j in range(d):
            finite = finite and math.isfinite(x[j])
        if finite:  # the squares overflowed
            big = 0.0
            for j in range(d):
                big = max(big, abs(x[j]))
            for j in range(d):
                x[j] = x[j] / big
            f = limit / math.sqrt(_dot(x, x, d))
            for j in range(d):
                x[j] = x[j] * f
            return
    for j in range(d):
        x[j] = x[j] * scale


@njit(cache=True)
def _horizontal_unit(v, out):
    """``out`` = the x-y unit direction of the 3-vector ``v`` (x where it is vertical or zero)."""
    n = math.sqrt(v[0] * v[0] + v[1] * v[1] + 0.0 * 0.0)
    if n < VERTICAL_EPS:
        out[0], out[1], out[2] = 1.0, 0.0, 0.0
    else:
        out[0], out[1], out[2] = v[0] / n, v[1] / n, 0.0 / n


@njit(cache=True)
def cone_direction(e0, cos_g, sin_g, reference, out):
    """Eq. 13: ``out`` = the unit vector at angle gamma from the unit 3-vector ``e0`` with the
    largest z (:func:`.avoidance.cone_direction_max_z`; ``reference``'s horizontal direction
    where ``e0`` is vertical)."""
    ez = e0[2]
    s2 = 1.0 - ez * ez
    if s2 < 0.0:
        s2 = 0.0
    s = math.sqrt(s2)
    if s < 1e-6:
        _horizontal_unit(reference, out)
    else:
        out[0] = (0.0 - ez * e0[0]) / s
        out[1] = (0.0 - ez * e0[1]) / s
        out[2] = (1.0 - ez * ez) / s
    for j in range(3):
        out[j] = cos_g * e0[j] + sin_g * out[j]
    n = math.sqrt(_dot(out, out, 3))
    for j in range(3):
        out[j] = out[j] / n


@njit(cache=True)
def _cross(a, b, out):
    out[0] = a[1] * b[2] - a[2] * b[1]
    out[1] = a[2] * b[0] - a[0] * b[2]
    out[2] = a[0] * b[1] - a[1] * b[0]


@njit(cache=True)
def perpendicular_direction(e0, cos_g, sin_g, ccw, reference, out, u):
    """Eqs. 14-15: ``out`` = ``(u x e0) / |u x e0|``, ``u`` from eq. 13 (gamma = 90 deg where the
    product vanishes), negated unless ``ccw`` (:func:`.avoidance.perpendicular_direction`);
    ``u`` is scratch (3,)."""
    cone_direction(e0, cos_g, sin_g, reference, u)
    _cross(u, e0, out)
    n = math.sqrt(_dot(out, out, 3))
    if n < VERTICAL_EPS:
        cone_direction(e0, _COS_HALF_PI, _SIN_HALF_PI, reference, u)
        _cross(u, e0, out)
        n = math.sqrt(_dot(out, out, 3))
    for j in range(3):
        out[j] = out[j] / n if ccw else -(out[j] / n)


@njit(cache=True)
def _random_unit(dr, d, out):
    """Eq. 10's direction from uniforms (:func:`.avoidance.random_unit_vectors`)."""
    if d == 2:
        a = 2.0 * math.pi * dr[0]
        out[0], out[1] = math.cos(a), math.sin(a)
    else:
        z = 2.0 * dr[0] - 1.0
        a = 2.0 * math.pi * dr[1]
        r2 = 1.0 - z * z
        r = math.sqrt(r2 if r2 > 0.0 else 0.0)
        out[0], out[1], out[2] = r * math.cos(a), r * math.sin(a), z


@njit(cache=True)
def _brake(velocity, speed, prm, d, out):
    """``out`` = :func:`.avoidance.brake_command`: decelerate at a_max straight to rest (m/s)."""
    lim = prm[P.a_max] * prm[P.dt]
    dv = lim if speed > lim else speed
    den = speed if speed > 0.0 else 1.0
    f = prm[P.tau_v] * dv / prm[P.dt]
    for j in range(d):
        out[j] = velocity[j] - f * (velocity[j] / den)


@njit(cache=True)
def _augment(v_mod, f, direction, d, out):
    """``out = v_mod + f direction`` (eq. 9: ``v_mod + v_c``, m/s)."""
    for j in range(d):
        out[j] = v_mod[j] + f * direction[j]


@njit(cache=True)
def _rotate(e, c, s, out):
    """Eq. 12: ``out = R(g) e`` with the paper's matrix (positive g = clockwise)."""
    out[0] = c * e[0] + s * e[1]
    out[1] = -s * e[0] + c * e[1]


# ---------------------------------------------------------------------- perception
@njit(cache=True)
def perceive(obs, cols, prm, bin_cs):
    """Decode observations (B, size) and compute eqs. 5-8 for every row: a :class:`Percept`."""
    n = obs.shape[0]
    d, bins = cols[C.dim], cols[C.bins]
    c_rng, c_ax, c_vel = cols[C.ranges], cols[C.axis], cols[C.velocity]
    c_gd, c_dist, c_alt = cols[C.goal_direction], cols[C.goal_distance], cols[C.altitude]
    r_max, v_max, a_max, r_avoid = prm[P.radar_range], prm[P.v_max], prm[P.a_max], prm[P.r_avoid]
    tau_x = prm[P.tau_x]
    threshold = r_max * (1.0 - 1e-6)
    bearing = bins > 1 and prm[P.bin_reading] == READ_BEARING
    conservative = prm[P.conservative_r_cr] != 0.0
    ranges = np.empty((n, bins))
    axis = np.empty((n, d))
    velocity = np.empty((n, d))
    speed = np.empty(n)
    goal_vector = np.empty((n, d))
    goal_distance = np.empty(n)
    altitude = np.zeros(n)
    detected = np.zeros(n, dtype=np.bool_)
    r0 = np.empty(n)
    e0 = np.empty((n, d))
    v_nom = np.empty((n, d))
    r_cr = np.empty(n)
    k = np.empty(n)
    v_mod = np.empty((n, d))
    active = np.zeros(n, dtype=np.bool_)
    critical = np.zeros(n, dtype=np.bool_)
    h = np.empty(3)
    for i in range(n):
        o = obs[i]
        # the nearest bin reporting a range below the radar range (bin 0 where none does)
        nearest, best = 0, np.inf
        for b in range(bins):
            r = o[c_rng + b] * r_max
            ranges[i, b] = r
            if r < threshold:
                detected[i] = True
                if r < best:
                    nearest, best = b, r
        r0[i] = best if detected[i] else r_max
        for j in range(d):
            axis[i, j] = o[c_ax + j]
            velocity[i, j] = o[c_vel + j] * v_max
        speed[i] = math.sqrt(_dot(velocity[i], velocity[i], d))
        dist = o[c_dist] * GOAL_DISTANCE_SCALE
        goal_distance[i] = dist
        for j in range(d):
            goal_vector[i, j] = o[c_gd + j] * dist
        if d == 3:
            altitude[i] = o[c_alt] * ALTITUDE_SCALE
        # e0: the radar axis, or the nearest bin's centre direction (bin_directions)
        ax = axis[i]
        if not bearing:
            for j in range(d):
                e0[i, j] = ax[j]
        else:
            c, s = bin_cs[nearest, 0], bin_cs[nearest, 1]
            if d == 2:
                e0[i, 0] = c * ax[0] - s * ax[1]
                e0[i, 1] = s * ax[0] + c * ax[1]
            else:
                h[0] = 0.0 * ax[2] - 1.0 * ax[1]  # z x axis, as numpy's cross
                h[1] = 1.0 * ax[0] - 0.0 * ax[2]
                h[2] = 0.0 * ax[1] - 0.0 * ax[0]
                hn = math.sqrt(_dot(h, h, 3))
                if hn < 1e-9:
                    h[0], h[1], h[2] = 0.0, 1.0, 0.0
                else:
                    for j in range(3):
                        h[j] = h[j] / hn
                for j in range(3):
                    e0[i, j] = c * ax[j] + s * h[j]
        en = math.sqrt(_dot(e0[i], e0[i], d))
        en = en if en > 0.0 else 1.0
        for j in range(d):
            e0[i, j] = e0[i, j] / en
        # eq. 5
        for j in range(d):
            v_nom[i, j] = goal_vector[i, j] / tau_x
        saturate_row(v_nom[i], d, v_max)
        # eq. 8, closing speed clipped at 0
        closing = _dot(v_nom[i] if conservative else velocity[i], e0[i], d)
        if closing < 0.0:
            closing = 0.0
        r_cr[i] = closing * closing / (2.0 * a_max)
        # eq. 7
        if detected[i]:
            t = -r0[i] + r_cr[i] + r_avoid
            if t > 0.0:
                t = 0.0
            g = math.exp(t)
            k[i] = 1.0 if g > 1.0 else g
        else:
            k[i] = 0.0
        # eq. 6
        along = _dot(v_nom[i], e0[i], d)
        active[i] = detected[i] and along > 0.0
        f = k[i] * along if active[i] else 0.0
        for j in range(d):
            v_mod[i, j] = v_nom[i, j] - f * e0[i, j]
        critical[i] = active[i] and r0[i] <= r_cr[i] + r_avoid
    return Percept(
        ranges,
        axis,
        velocity,
        speed,
        goal_vector,
        goal_distance,
        altitude,
        detected,
        r0,
        e0,
        v_nom,
        r_cr,
        k,
        v_mod,
        active,
        critical,
    )


# ---------------------------------------------------------------------- the laws, one row each
@njit(cache=True)
def _turn_gain(active, k, critical, detected, speed, prm):
    """Factor of ``v_mag`` per ``apply`` (0 where the turn augmentation does not act)."""
    mode = prm[P.apply]
    if mode == APPLY_MODIFICATION:
        return 1.0 if active else 0.0
    if mode == APPLY_K_AVOID:
        return k if active else 0.0
    if mode == APPLY_CRITICAL:
        return 1.0 if critical else 0.0
    return 1.0 if (detected and speed < prm[P.v_min]) else 0.0


@njit(cache=True)
def _turn_2d(e0, v_mod, gain, prm, follow, out, tmp):
    """``turn`` (2D): eqs. 11-12, ``v_c = gain v_mag R(gamma) e0``; with ``follow`` the magnitude
    also beats eq. 6's opposing leftover (``turn_follow``)."""
    _rotate(e0, prm[P.cos_gamma], prm[P.sin_gamma], tmp)
    f = prm[P.v_mag]
    if follow:
        opposing = -(v_mod[0] * tmp[0] + v_mod[1] * tmp[1])
        if opposing < 0.0:
            opposing = 0.0
        f = f + opposing
    _augment(v_mod, f * gain, tmp, 2, out)


@njit(cache=True)
def _safe_2d(st, e0, v_mod, velocity, speed, detected, r0, r_cr, critical, prm, out):
    """``safe`` (2D): cruise, brake inside the critical range, sidestep ``R(gamma) e0`` at v_max.
    State row ``st`` = ``[phase, dx, dy, travelled (m)]``, updated in place."""
    phase = st[0]
    if phase == CRUISE and critical:
        phase = BRAKE
    go = phase == BRAKE and speed < prm[P.v_min]
    if go:
        _rotate(e0, prm[P.cos_gamma], prm[P.sin_gamma], st[1:3])
        st[3] = 0.0
        phase = MANOEUVRE
    elif phase == MANOEUVRE:
        st[3] = st[3] + speed * prm[P.dt]
        if detected and r0 <= r_cr + prm[P.r_avoid] and e0[0] * st[1] + e0[1] * st[2] > 0.5:
            phase = BRAKE  # an obstacle ahead on the sidestep
    if phase == MANOEUVRE and st[3] >= prm[P.evade_distance]:
        phase = CRUISE
    st[0] = phase
    if phase == BRAKE:
        _brake(velocity, speed, prm, 2, out)
    elif phase == MANOEUVRE:
        out[0], out[1] = prm[P.v_max] * st[1], prm[P.v_max] * st[2]
    else:
        out[0], out[1] = v_mod[0], v_mod[1]


@njit(cache=True)
def _direction_3d(e0, goal_vector, prm, cone, out, scratch):
    """The 3D turn direction: eq. 13 (``cone``) or eqs. 14-15, with the law's gamma."""
    if cone:
        cone_direction(e0, prm[P.cos_gamma], prm[P.sin_gamma], goal_vector, out)
    else:
        perpendicular_direction(e0, prm[P.cos_gamma], prm[P.sin_gamma], prm[P.ccw] != 0.0, goal_vector, out, scratch)


@njit(cache=True)
def _climb_3d(st, altitude, r0_close, overhead_e0z, speed, critical, prm, out):
    """The phases of ``climb`` (3D): brake to hover inside the critical range, climb
    ``climb_step``, continue. State row ``st`` = ``[phase, z_start (m)]``, updated in place;
    ``r0_close``: an obstacle within ``r_cr + r_avoid``; ``altitude`` in m. Returns the new phase
    and writes the climb command to ``out`` while climbing (the caller brakes or cruises)."""
    phase = st[0]
    if phase == CRUISE and critical:
        phase = BRAKE
    if phase == BRAKE and speed < prm[P.v_min]:
        st[1] = altitude
        phase = MANOEUVRE
    elif phase == MANOEUVRE:
        target = st[1] + prm[P.climb_step]
        top = ALTITUDE_SCALE - 1e-3
        if target > top:
            target = top
        if altitude >= target or (r0_close and overhead_e0z > 0.5):
            phase = CRUISE
    st[0] = phase
    if phase == MANOEUVRE:
        out[0], out[1], out[2] = 0.0, 0.0, prm[P.v_climb]
    return phase


@njit(cache=True)
def _random_cycle(st, e0, v_mod, speed, detected, dr, prm, d, out, tmp):
    """``random_cycle``: the kick below ``v_trigger``, drawn away from ``e0`` and held ``hold`` s.
    State row ``st`` = ``[time left (s), kick direction (d)]``, updated in place."""
    fire = speed < prm[P.v_trigger] and st[0] <= 0.0
    if prm[P.require_detection] != 0.0:
        fire = fire and detected
    _random_unit(dr, d, tmp)
    toward = _dot(tmp, e0, d)
    f = 2.0 * toward if toward > 0.0 else 0.0
    if fire:
        for j in range(d):
            st[1 + j] = tmp[j] - f * e0[j]  # mirrored away from the obstacle
        st[0] = prm[P.hold]
    on = st[0] > 0.0
    for j in range(d):
        out[j] = v_mod[j] + (prm[P.v_mag] if on else 0.0) * st[1 + j]
    if on:
        st[0] = st[0] - prm[P.dt]


@njit(cache=True)
def _clip(x, lo, hi):
    """``x`` clipped to ``[lo, hi]``, NaN kept (``np.clip``)."""
    if x < lo:
        return lo
    if x > hi:
        return hi
    return x


@njit(cache=True)
def _unit_2d(x, y):
    """``(ux, uy, n)``: the 2-vector ``(x, y)`` divided by its norm ``n`` (left as it is below 1e-12)."""
    n = math.sqrt(x * x + y * y)
    den = n if n > 1e-12 else 1.0
    return x / den, y / den, n


@njit(cache=True)
def wall_follow_2d(st, axis, velocity, goal_vector, v_mod, r, seen, active, r_cr, prm, out):
    """``wall_follow`` (2D, not the paper's; :class:`~.wall_follow.WallFollow2DLaw` gives the law):
    GOAL flies eq. 6's ``v_mod``; FOLLOW steers the predicted range to ``r_follow`` at a speed
    falling near the wall, or orbits the remembered return when nothing is in sight.

    ``r``, ``seen``, ``active``, ``r_cr``: the row's ``r0`` (m), ``detected``, eq. 6's activity and
    eq. 8 (m). State row ``st`` = ``[mode, t_follow (s), return x, y (m, relative to the vehicle),
    v_prev x, y (m/s), has_return, r_prev (m), r_rate (m/s), prev_seen]``, updated in place;
    ``out`` (2,) the command (m/s). Rotations are eq. 12's (positive = clockwise)."""
    dt, sg = prm[P.dt], prm[P.side]
    r_f, clearance, max_steer = prm[P.r_follow], prm[P.clearance], prm[P.max_steer]
    mode = st[0]
    has = st[6] > 0.5
    # the remembered return, carried by dead reckoning (the env's trapezoidal step)
    qx = st[2] - (st[4] + velocity[0]) * (dt / 2.0)
    qy = st[3] - (st[5] + velocity[1]) * (dt / 2.0)
    st[4], st[5] = velocity[0], velocity[1]
    hx, hy, _ = _unit_2d(axis[0], axis[1])
    m_range = 2.0 * r_f
    near = seen and r <= m_range
    if near:  # the return at the cone's edge on the wall side
        ec, es = prm[P.edge_cos], prm[P.edge_sin]
        qx, qy = r * (ec * hx + es * hy), r * (-es * hx + ec * hy)
    has = (has or near) and qx * qx + qy * qy <= m_range * m_range
    # range rate, low-passed; a jump (another obstacle, or none) restarts it
    r_prev, rate, prev_seen = st[7], st[8], st[9] > 0.5
    smooth = seen and prev_seen and abs(r - r_prev) < 2.0 * prm[P.v_max] * dt + 0.02
    a = dt / prm[P.rate_tau]
    a = 1.0 if a > 1.0 else a
    rate = rate + a * ((r - r_prev) / dt - rate) if smooth else 0.0
    st[7], st[8], st[9] = r, rate, 1.0 if seen else 0.0
    # mode switches
    gx, gy, _ = _unit_2d(goal_vector[0], goal_vector[1])
    goal_left = hx * gy - hy * gx  # sin of the goal's angle ccw from the axis
    if mode == GOAL and active and r <= r_f + r_cr:
        st[1] = 0.0
        mode = FOLLOW
    if mode == FOLLOW:
        st[1] = st[1] + dt
        free = sg * goal_left < -prm[P.leave_sin]
        clear = not seen or r > r_f + r_cr + clearance
        if st[1] > prm[P.min_follow] and free and clear:
            mode = GOAL
    st[0] = mode
    st[2], st[3] = qx, qy
    st[6] = 1.0 if has else 0.0
    if mode != FOLLOW:
        out[0], out[1] = v_mod[0], v_mod[1]
        return
    if not seen and has:
        # nothing in sight: orbit the remembered return at the clearance
        ux, uy, qn = _unit_2d(qx, qy)
        c, s = math.cos(sg * math.pi / 2.0), math.sin(sg * math.pi / 2.0)
        tx, ty = c * ux + s * uy, -s * ux + c * uy
        phi = _clip(prm[P.orbit_gain] * (qn - clearance) / clearance, -max_steer, max_steer)
        c, s = math.cos(-sg * phi), math.sin(-sg * phi)
        speed = prm[P.v_orbit]
        out[0], out[1] = speed * (c * tx + s * ty), speed * (-s * tx + c * ty)
        return
    # steer the predicted range to r_follow (delta > 0: toward the wall side)
    r_pred = r + prm[P.lookahead] * (0.0 if rate > 0.0 else rate)
    delta = _clip(prm[P.steer_gain] * (r_pred - r_f) / r_f, -math.pi / 2.0, max_steer)
    c_lo = 0.5 * clearance
    speed = prm[P.v_follow] * _clip((r - c_lo) / (r_f - c_lo), prm[P.speed_floor], 1.0)
    c, s = math.cos(-sg * delta), math.sin(-sg * delta)
    out[0], out[1] = speed * (c * hx + s * hy), speed * (-s * hx + c * hy)


@njit(cache=True)
def commands(law, pc, state, draws, prm):
    """Velocity commands (B, d) in m/s of the law ``law`` (a code of this module) for the
    perception ``pc`` (a :class:`Percept`); ``state`` (B, state_size) is updated in place,
    ``draws`` (B, k) read."""
    n, d = pc.v_mod.shape
    v = np.empty((n, d))
    tmp, scratch = np.empty(3), np.empty(3)
    r_avoid = prm[P.r_avoid]
    for i in range(n):
        out, e0, v_mod, speed, detected = v[i], pc.e0[i], pc.v_mod[i], pc.speed[i], pc.detected[i]
        if law == NOMINAL:
            for j in range(d):
                out[j] = pc.v_nom[i, j]
        elif law == BASIC:
            for j in range(d):
                out[j] = v_mod[j]
        elif law == RANDOM:
            # eq. 10: a kick of v_mag in a random direction below v_min
            kick = speed < prm[P.v_min] and (detected or prm[P.require_detection] == 0.0)
            _random_unit(draws[i], d, tmp)
            _augment(v_mod, prm[P.v_mag] if kick else 0.0, tmp, d, out)
        elif law == TURN_2D or law == TURN_FOLLOW_2D:
            gain = _turn_gain(pc.active[i], pc.k[i], pc.critical[i], detected, speed, prm)
            _turn_2d(e0, v_mod, gain, prm, law == TURN_FOLLOW_2D, out, tmp)
        elif law == SAFE_2D:
            _safe_2d(
                state[i], e0, v_mod, pc.velocity[i], speed, detected, pc.r0[i], pc.r_cr[i], pc.critical[i], prm, out
            )
        elif law == CONE_3D or law == PERPENDICULAR_3D:
            gain = _turn_gain(pc.active[i], pc.k[i], pc.critical[i], detected, speed, prm)
            _direction_3d(e0, pc.goal_vector[i], prm, law == CONE_3D, tmp, scratch)
            _augment(v_mod, prm[P.v_mag] * gain, tmp, 3, out)
        elif law == CLIMB_3D or law == COMBINED_3D:
            close = detected and pc.r0[i] <= pc.r_cr[i] + r_avoid
            phase = _climb_3d(state[i], pc.altitude[i], close, e0[2], speed, pc.critical[i], prm, out)
            if phase == BRAKE:
                _brake(pc.velocity[i], speed, prm, 3, out)
            elif phase == CRUISE and law == COMBINED_3D:
                # the turn beyond the critical range
                _direction_3d(e0, pc.goal_vector[i], prm, prm[P.cone] != 0.0, tmp, scratch)
                far = pc.active[i] and not pc.critical[i]
                gain = (pc.k[i] if prm[P.apply] == APPLY_K_AVOID else 1.0) if far else 0.0
                _augment(v_mod, prm[P.v_mag] * gain, tmp, 3, out)
            elif phase == CRUISE:
                for j in range(3):
                    out[j] = v_mod[j]
        elif law == RANDOM_CYCLE:
            _random_cycle(state[i], e0, v_mod, speed, detected, draws[i], prm, d, out, tmp)
        elif law == WALL_FOLLOW_2D:
            wall_follow_2d(
                state[i],
                pc.axis[i],
                pc.velocity[i],
                pc.goal_vector[i],
                v_mod,
                pc.r0[i],
                detected,
                pc.active[i],
                pc.r_cr[i],
                prm,
                out,
            )
        else:
            raise ValueError("unknown law code")
    return v


@njit(cache=True)
def actions(v_cmd, v_max):
    """Actions (B, d) float32 = v_cmd / v_max with non-finite entries 0, norm-saturated below 1."""
    n, d = v_cmd.shape
    out = np.empty((n, d), dtype=np.float32)
    u = np.empty(d)
    for i in range(n):
        for j in range(d):
            x = v_cmd[i, j]
            u[j] = (x if math.isfinite(x) else 0.0) / v_max
        saturate_row(u, d, ACTION_NORM_LIMIT)
        for j in range(d):
            out[i, j] = u[j]
    return out


@njit(cache=True)
def decide(law, obs, state, draws, cols, prm, bin_cs):
    """One decision of the law ``law`` for every row of ``obs``: ``(actions, state)``, the
    actions (B, d) float32 and ``state`` updated in place (see the module docstring)."""
    pc = perceive(obs, cols, prm, bin_cs)
    return actions(commands(law, pc, state, draws, prm), prm[P.v_max]), state
