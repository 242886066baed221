"""Point-mass double integrator with Euclidean-norm limits, and the paper's nominal tracking law.

All functions are batched over a leading axis: arrays of shape (B, d) with
d = 2 or 3, world frame, metres and seconds. The reactive laws (``baselines``), the
shields and residual policies (``training``) use its saturation and eq. 5; the step kernel
(:mod:`radar_avoid_gym.envs.step_kernel`) does the same arithmetic compiled, and the numpy
reference core of the tests (``tests/envs/oracle_core.py``) steps with :func:`tracking_step`.

Model (paper eqs. 1-3): x'' = a, |v| <= v_max, |a| <= a_max.

Nominal tracking (eqs. 4-5, docs/paper.md): v_cmd = sat((x_f - x) / tau_x, v_max),
a_cmd = sat((v_cmd - v) / tau_v, a_max), where sat(u, m) scales u down to norm m.

Integration over one control period dt with the acceleration held constant:

    v' = P(v + a dt),   x' = x + (v + v') dt / 2,

where P projects onto the ball |v| <= v_max. Without saturation this is the
exact solution of the double integrator. When the speed limit binds, the
realised acceleration (v' - v) / dt still has norm <= |a| <= a_max (the
projection is non-expansive and leaves v fixed), and the velocity along the
step, linear between v and v', stays inside the ball, so |v| <= v_max holds at
every instant for any dt.
"""

from __future__ import annotations

import numpy as np


def saturate_norm(u: np.ndarray, limit: float | np.ndarray) -> np.ndarray:
    """Scale each row of ``u`` (B, d) down to Euclidean norm at most ``limit`` (direction kept).

    The one numpy norm saturation of the package (laws, shields, residual policies, the test
    oracles); the step kernel's compiled ``_saturate`` does the same arithmetic per row, and
    ``tests/test_saturation.py`` checks that they agree. ``limit`` (in the units of ``u``) is a
    scalar or one value per row; rows with a NaN or an infinite entry are the caller's to clean.

    The norm of a row whose squares overflow (entries up to DBL_MAX) is taken after dividing by
    its largest component, and such a row (its norm exceeds any finite ``limit``) is scaled from
    that divided row, so it keeps its direction instead of overflowing to inf or 0.
    """
    u = np.asarray(u, dtype=float)
    n = np.sqrt(np.einsum("ij,ij->i", u, u))
    lim = np.broadcast_to(np.asarray(limit, dtype=float), n.shape)
    scale = np.where(n > lim, lim / np.where(n > 0, n, 1.0), 1.0)
    out = u * scale[:, None]
    over = ~np.isfinite(n) & np.all(np.isfinite(u), axis=1)
    if over.any():  # the squares overflowed: scale the rows divided by their largest entry
        w = u[over] / np.max(np.abs(u[over]), axis=1)[:, None]
        out[over] = w * (lim[over] / np.sqrt(np.einsum("ij,ij->i", w, w)))[:, None]
    return out


def nominal_command(goal_vector: np.ndarray, tau_x: float, v_max: float) -> np.ndarray:
    """Eq. 5, the nominal velocity command (m/s): ``sat(goal_vector / tau_x, v_max)``.

    ``goal_vector`` (B, d) is x_f - x (m), ``tau_x`` the position time constant (s), ``v_max``
    the speed limit (m/s). The observation saturates the goal distance at 100 m; the command
    is the same as with the exact distance whenever that exceeds ``v_max * tau_x``.
    """
    return saturate_norm(goal_vector / tau_x, v_max)


def acceleration_command(v_cmd: np.ndarray, velocity: np.ndarray, tau_v: float, a_max: float) -> np.ndarray:
    """The velocity loop (m/s^2): sat((v_cmd - v) / tau_v, a_max)."""
    return saturate_norm((v_cmd - velocity) / tau_v, a_max)


def integrate(
    position: np.ndarray, velocity: np.ndarray, acceleration: np.ndarray, dt: float, v_max: float
) -> tuple[np.ndarray, np.ndarray]:
    """One step of the limited double integrator (see the module docstring). Returns (x', v')."""
    v_new = saturate_norm(velocity + acceleration * dt, v_max)
    x_new = position + (velocity + v_new) * (dt / 2.0)
    return x_new, v_new


def tracking_step(
    position: np.ndarray,
    velocity: np.ndarray,
    v_cmd: np.ndarray,
    dt: float,
    v_max: float,
    a_max: float,
    tau_v: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Velocity command -> saturated command -> acceleration loop -> integration.

    Returns (x', v', a) where ``a`` is the commanded (saturated) acceleration.
    """
    acc = acceleration_command(saturate_norm(v_cmd, v_max), velocity, tau_v, a_max)
    x_new, v_new = integrate(position, velocity, acc, dt, v_max)
    return x_new, v_new, acc
