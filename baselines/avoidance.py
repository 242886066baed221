"""The building blocks of the paper's reactive laws, batched over a leading axis.

Every function takes arrays of shape (B, d) (d = 2 or 3) or (B,) and returns
arrays of the same leading size. The package's laws run compiled (:mod:`.kernels`,
the same arithmetic row by row); these numpy functions document the equations, serve
laws written in numpy on :meth:`.policy.ReactivePolicy._command`, and are the
reference the compiled laws are tested against. Frames and units: world frame (x east,
y north, z up), metres, seconds, m/s, m/s^2; angles in radians unless a name
ends in ``_deg``.

Equations (paper numbering, corrected as in ``docs/paper.md``):

* nominal tracking, eq. 5: ``v_nom = sat((x_f - x) / tau_x, v_max)``
  (:func:`radar_avoid_gym.dynamics.nominal_command`, re-exported here);
* critical range, eq. 8: ``r_cr = (v . e0)^2 / (2 a_max)``, the stopping distance
  toward the obstacle; here ``v . e0`` is clipped at 0 (a vehicle moving away from
  the obstacle needs no stopping distance toward it). With one radar bin
  ``e0 = v / |v|`` and the clip never acts;
* avoidance gain, eq. 7: ``k_avoid = min(1, exp(-|r0| + r_cr + r_avoid))``;
* basic modification, eq. 6 with the erratum (``e0`` in place of ``r0`` inside the
  dot product): ``v_mod = v_nom - k_avoid (v_nom . e0) e0``, applied only where an
  obstacle is detected and ``v_nom . e0 > 0``;
* 2D turn, eq. 12: ``e0_gamma = R(gamma) e0`` with the paper's matrix
  ``R = [[cos, sin], [-sin, cos]]``, which turns *clockwise* (to the right, seen
  from above with z up) for ``gamma > 0``. This module keeps that convention: a
  positive angle is a right turn;
* 3D cone direction with maximal z, eq. 13 (garbled in print, see ``docs/paper.md``):
  ``u = cos(gamma) e0 + sin(gamma) (z - e0z e0) / sqrt(1 - e0z^2)``;
* 3D perpendicular direction, eqs. 14-15: ``(u x e0) / |u x e0|``. Since
  ``u x e0 = sin(gamma) (w x e0)`` with ``w = (z - e0z e0) / sqrt(1 - e0z^2)``,
  this is the horizontal unit vector ``(-e0y, e0x, 0) / sqrt(e0x^2 + e0y^2)``:
  perpendicular to ``e0`` and to z, on the *left* of ``e0`` (counter-clockwise seen
  from above) for any gamma in (0, 180) deg -- gamma only fixes the sign.
"""

from __future__ import annotations

import numpy as np

from radar_avoid_gym.dynamics import nominal_command

__all__ = [
    "nominal_command",
    "critical_range",
    "k_avoid",
    "basic_modification",
    "rotation_2d",
    "rotate_2d",
    "cone_direction_max_z",
    "perpendicular_direction",
    "horizontal_unit",
    "random_unit_vectors",
    "brake_command",
    "bin_directions",
    "bin_centre_angles",
    "cycle_speed",
    "cycle_angle",
]

#: Below this norm a horizontal projection is treated as undefined (e0 vertical).
VERTICAL_EPS = 1e-9


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.einsum("ij,ij->i", a, b)


def critical_range(velocity: np.ndarray, e0: np.ndarray, a_max: float) -> np.ndarray:
    """Eq. 8: ``r_cr = max(v . e0, 0)^2 / (2 a_max)`` (m), the distance needed to stop toward ``e0``."""
    closing = np.maximum(_dot(velocity, e0), 0.0)
    return closing * closing / (2.0 * a_max)


def k_avoid(r0_norm: np.ndarray, r_cr: np.ndarray, r_avoid: float) -> np.ndarray:
    """Eq. 7: ``min(1, exp(-|r0| + r_cr + r_avoid))``: 1 inside ``r_cr + r_avoid``, decaying beyond it."""
    return np.minimum(1.0, np.exp(np.minimum(-np.asarray(r0_norm) + r_cr + r_avoid, 0.0)))


def basic_modification(
    v_nom: np.ndarray, e0: np.ndarray, k: np.ndarray, detected: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Eq. 6 (corrected): subtract ``k`` times the component of ``v_nom`` along ``e0``.

    Applied only where ``detected`` and ``v_nom . e0 > 0``. Returns
    ``(v_mod, active)``, ``active`` the rows where it was applied.
    """
    along = _dot(v_nom, e0)
    active = np.asarray(detected, dtype=bool) & (along > 0.0)
    v_mod = v_nom - np.where(active, k * along, 0.0)[:, None] * e0
    return v_mod, active


def rotation_2d(gamma: float) -> np.ndarray:
    """Eq. 12's matrix ``[[cos g, sin g], [-sin g, cos g]]``: a clockwise (right) turn by ``g > 0``."""
    c, s = np.cos(gamma), np.sin(gamma)
    return np.array([[c, s], [-s, c]])


def rotate_2d(vectors: np.ndarray, gamma: float | np.ndarray) -> np.ndarray:
    """Rows of ``vectors`` (B, 2) turned by ``gamma`` (rad, scalar or (B,)); positive = clockwise (right)."""
    c, s = np.cos(gamma), np.sin(gamma)
    x, y = vectors[:, 0], vectors[:, 1]
    return np.stack([c * x + s * y, -s * x + c * y], axis=1)


def horizontal_unit(v: np.ndarray, fallback: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The horizontal (x-y) unit direction of rows of ``v`` (B, 3) as 3-vectors, and a mask of the rows
    where it is undefined (``v`` vertical or zero); those rows take ``fallback`` (B, 3) or x."""
    h = v.copy()
    h[:, 2] = 0.0
    n = np.sqrt(_dot(h, h))
    bad = n < VERTICAL_EPS
    out = h / np.where(bad, 1.0, n)[:, None]
    if bad.any():
        fb = np.zeros_like(v)
        fb[:, 0] = 1.0
        if fallback is not None:
            fb = np.where((np.sqrt(_dot(fallback, fallback)) > VERTICAL_EPS)[:, None], fallback, fb)
        out[bad] = fb[bad]
    return out, bad


def cone_direction_max_z(e0: np.ndarray, gamma: float, reference: np.ndarray | None = None) -> np.ndarray:
    """Eq. 13: the unit vector ``u`` with ``u . e0 = cos(gamma)`` whose z component is largest.

    ``u = cos(gamma) e0 + sin(gamma) w``, ``w = (z - e0z e0) / sqrt(1 - e0z^2)`` (the unit vector
    perpendicular to ``e0`` in the vertical plane through it, pointing up). Where ``e0`` is
    vertical every cone direction has the same z and eq. 13 is undefined; those rows use
    ``w`` = the horizontal part of ``reference`` (B, 3), e.g. the goal direction, or x.

    :param e0: unit obstacle directions (B, 3).
    :param gamma: cone half-angle (rad), in [0, pi].
    """
    s2 = np.maximum(1.0 - e0[:, 2] ** 2, 0.0)
    s = np.sqrt(s2)
    vertical = s < 1e-6
    z = np.zeros_like(e0)
    z[:, 2] = 1.0
    w = (z - e0[:, 2:3] * e0) / np.where(vertical, 1.0, s)[:, None]
    if vertical.any():
        ref, _ = horizontal_unit(reference if reference is not None else np.zeros_like(e0))
        w[vertical] = ref[vertical]
    u = np.cos(gamma) * e0 + np.sin(gamma) * w
    return u / np.sqrt(_dot(u, u))[:, None]


def perpendicular_direction(
    e0: np.ndarray, gamma: float, ccw: bool = True, reference: np.ndarray | None = None
) -> np.ndarray:
    """Eqs. 14-15: ``(u x e0) / |u x e0|`` with ``u`` from eq. 13; flipped when ``ccw`` is False.

    For ``gamma`` in (0, pi) this is the horizontal unit vector on the left of ``e0``
    (counter-clockwise seen from above), whatever ``gamma``; see the module docstring.
    Where ``e0`` is vertical, ``u`` uses ``reference`` as in :func:`cone_direction_max_z`.
    """
    u = cone_direction_max_z(e0, gamma, reference)
    p = np.cross(u, e0)
    n = np.sqrt(_dot(p, p))
    bad = n < VERTICAL_EPS  # gamma = 0 or pi: the cone degenerates to the axis
    if bad.any():
        p[bad] = np.cross(
            cone_direction_max_z(e0[bad], np.pi / 2.0, None if reference is None else reference[bad]), e0[bad]
        )
        n = np.sqrt(_dot(p, p))
    p = p / n[:, None]
    return p if ccw else -p


def random_unit_vectors(draws: np.ndarray, dim: int) -> np.ndarray:
    """Uniformly distributed unit vectors from uniform draws in [0, 1).

    2D: one draw per row, angle ``2 pi u``. 3D: two draws per row, ``z = 2 u1 - 1``,
    azimuth ``2 pi u2`` (Archimedes: uniform on the sphere).

    :param draws: (B, 1) in 2D, (B, 2) in 3D.
    """
    if dim == 2:
        a = 2.0 * np.pi * draws[:, 0]
        return np.stack([np.cos(a), np.sin(a)], axis=1)
    z = 2.0 * draws[:, 0] - 1.0
    a = 2.0 * np.pi * draws[:, 1]
    r = np.sqrt(np.maximum(1.0 - z * z, 0.0))
    return np.stack([r * np.cos(a), r * np.sin(a), z], axis=1)


def brake_command(velocity: np.ndarray, a_max: float, tau_v: float, dt: float) -> np.ndarray:
    """A velocity command (m/s) that decelerates at ``a_max`` straight to rest (deadbeat).

    The env's velocity loop is ``a = sat((v_cmd - v) / tau_v, a_max)``; this returns
    ``v_cmd = v + tau_v a_des`` with ``a_des = -min(|v|, a_max dt) / dt * v / |v|``, so the
    vehicle brakes with full authority and stops exactly (no overshoot into reverse) after
    about ``|v| / a_max`` seconds, within the critical range ``|v|^2 / (2 a_max)`` (+ one step).
    """
    speed = np.sqrt(_dot(velocity, velocity))
    dv = np.minimum(speed, a_max * dt)
    unit = velocity / np.where(speed > 0, speed, 1.0)[:, None]
    return velocity - (tau_v * dv / dt)[:, None] * unit


def bin_centre_angles(bins: int, half_angle: float) -> np.ndarray:
    """Lateral angles (rad, counter-clockwise = left positive) of the centres of the radar's
    ``bins`` bins across the FOV ``[-half_angle, half_angle]``: ``-a + (i + 1/2) 2 a / bins``."""
    width = 2.0 * half_angle / bins
    return -half_angle + (np.arange(bins) + 0.5) * width


def bin_directions(axis: np.ndarray, bins: int, half_angle: float) -> np.ndarray:
    """Centre directions of the radar bins (B, bins, d) for unit radar axes (B, d).

    The radar's convention (:mod:`radar_avoid_gym.geometry.scan`): bin 0 is the
    rightmost slice, bin ``bins - 1`` the leftmost; bin ``i`` spans lateral angles
    ``[-a + i w, -a + (i + 1) w]`` (``a`` = half FOV, ``w = 2 a / bins``, positive =
    left, counter-clockwise). In 3D the lateral angle is measured about the radar's up
    vector, toward ``h = unit(z x e)`` (``y`` when the axis is vertical). With one bin
    the only direction is the axis itself (the paper's ``r0 = range * v / |v|``).
    """
    b, d = axis.shape
    if bins == 1:
        return axis[:, None, :].copy()
    psi = bin_centre_angles(bins, half_angle)
    c, s = np.cos(psi), np.sin(psi)
    if d == 2:
        x, y = axis[:, 0:1], axis[:, 1:2]
        return np.stack([c * x - s * y, s * x + c * y], axis=2)
    z = np.array([0.0, 0.0, 1.0])
    h = np.cross(z, axis)
    n = np.sqrt(_dot(h, h))
    vertical = n < 1e-9
    h = np.where(vertical[:, None], np.array([0.0, 1.0, 0.0]), h / np.where(vertical, 1.0, n)[:, None])
    return c[None, :, None] * axis[:, None, :] + s[None, :, None] * h[:, None, :]


def cycle_angle(h: float) -> float:
    """Half-angle theta (rad) of the period-2 cycle of the sampled eqs. 6-8, ``h = dt / tau_v``.

    ``tan(2 theta) = sqrt(2h - h^2) / (1 - h)``, i.e. ``tan(theta) = sqrt(h / (2 - h))``: the
    velocity alternates between ``+theta`` and ``-theta`` about the nominal command.
    """
    if not 0.0 < h < 1.0:
        raise ValueError(f"h = dt / tau_v must be in (0, 1), got {h!r}")
    return 0.5 * float(np.arctan2(np.sqrt(2.0 * h - h * h), 1.0 - h))


def cycle_speed(dt: float, tau_v: float, v_nom: float = 3.0) -> float:
    """Speed (m/s) of the period-2 cycle of eqs. 6-8 sampled every ``dt`` next to an obstacle ahead.

    With ``k_avoid = 1`` and one radar bin (``e0 = v / |v|``) the command is the part of the
    nominal command ``v_nom`` (m/s, ``v_max`` far from the goal) across the velocity, and the
    velocity loop ``v <- v + h (v_cmd - v)``, ``h = dt / tau_v``, has the 2-cycle
    ``v = s (cos theta, +-sin theta)`` with ``s = v_nom h sin(theta) / sqrt(2h - h^2)`` and
    theta from :func:`cycle_angle` (0.154 m/s at dt = 0.05 s, tau_v = 0.5 s, v_nom = 3 m/s).
    Its mean velocity ``s cos(theta)`` points along the nominal command: the creep.
    """
    h = float(dt) / float(tau_v)
    th = cycle_angle(h)
    return float(v_nom) * h * float(np.sin(th)) / float(np.sqrt(2.0 * h - h * h))
