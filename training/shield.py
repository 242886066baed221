"""The shield: the paper's basic velocity command modification (eqs. 6-8) applied to any command.

A learned (or any) policy outputs a normalised velocity command ``a`` (the env's action,
``v_cmd = v_max * a / max(1, |a|)``). Before it reaches the vehicle, the shield removes
part of its component toward the obstacle that the radar reports (eqs. 6-8 as read in ``docs/paper.md``):

    v_mod = v_cmd - k_avoid (v_cmd . e0) e0,     if an obstacle is in range and v_cmd . e0 > 0
    k_avoid = min(1, exp(-|r0| + r_cr + r_avoid)),   r_cr = (v . e0)^2 / (2 a_max)

where ``r0 = range * e0`` and ``e0`` is the radar axis (the crude radar reports every return
along its axis). Everything comes from the observation alone (ranges, radar axis, velocity),
so the same function serves the training wrapper and the deployed policy. With several
radar bins the nearest bin's range is used along the axis (conservative).

Eqs. 6-8 act on what the radar sees now. :class:`MemoryShield` adds what it has seen: it
dead-reckons the position from the observed velocities, remembers the returns, and keeps the
command from closing in on a remembered point within a margin (its guarantee and assumptions
are in its docstring; ``ShieldedPolicy(..., memory=True)``, ``make_vec_shield(..., memory=True)``,
``ShieldWrapper(env, memory=True)``).
"""

from __future__ import annotations

import math
from typing import Any, Optional

import gymnasium as gym
import numpy as np

from radar_avoid_gym.baselines import avoidance
from radar_avoid_gym.dynamics import saturate_norm
from radar_avoid_gym.observation import ObservationLayout


class ShieldParams:
    """Physical constants the shields need (defaults: the paper's, and the env's ``dt``).

    :param radar_range: m; :param v_max: m/s; :param a_max: m/s^2; :param r_avoid: m (eq. 7).
    :param dt: control period, s (the memory shield's dead reckoning).
    :param margin: the memory shield's base margin from remembered returns, m (:func:`memory_margin`).
    :param merge: a return within this distance (m) of a remembered one is not stored again.
    :param capacity: remembered returns per vehicle.
    :param fov_deg: the radar's full field of view, degrees (the memory shield's refutation test).
    :param braking: add eq. 8's critical range along each direction to the margin (:func:`memory_margin`).
    :param refute_tol: a remembered point inside the cone counts as refuted when it is closer than the
        current range minus this (m; it absorbs the dead reckoning's rounding).
    :param cone_exempt: constrain only remembered points outside the current cone (inside it, the radar
        sees them now or has refuted them; eqs. 6-8 act on the current return).
    :param keep_speed: scale the projected command back to the length asked (a direction inside the
        same cone), so that the vehicle slides along remembered obstacles instead of slowing down.
    :raises ValueError: a value out of its range (named).
    """

    def __init__(
        self,
        radar_range: float = 15.0,
        v_max: float = 3.0,
        a_max: float = 3.0,
        r_avoid: float = 1.0,
        dt: float = 0.05,
        margin: float = 0.5,
        merge: float = 0.25,
        capacity: int = 64,
        fov_deg: float = 40.0,
        braking: bool = False,
        refute_tol: float = 0.05,
        cone_exempt: bool = True,
        keep_speed: bool = True,
    ) -> None:
        for name, val in (
            ("radar_range", radar_range),
            ("v_max", v_max),
            ("a_max", a_max),
            ("dt", dt),
            ("fov_deg", fov_deg),
        ):
            if not (isinstance(val, (int, float)) and math.isfinite(val) and val > 0):
                raise ValueError(f"ShieldParams: {name} must be a finite number > 0, got {val!r}")
        for name, val in (("r_avoid", r_avoid), ("margin", margin), ("merge", merge), ("refute_tol", refute_tol)):
            if not (isinstance(val, (int, float)) and math.isfinite(val) and val >= 0):
                raise ValueError(f"ShieldParams: {name} must be a finite number >= 0 (m), got {val!r}")
        if isinstance(capacity, bool) or not isinstance(capacity, (int, np.integer)) or not 1 <= capacity <= 100_000:
            raise ValueError(f"ShieldParams: capacity must be an integer in [1, 100000], got {capacity!r}")
        if fov_deg >= 360:
            raise ValueError(f"ShieldParams: fov_deg must be in (0, 360) degrees, got {fov_deg!r}")
        for name, val in (("braking", braking), ("cone_exempt", cone_exempt), ("keep_speed", keep_speed)):
            if not isinstance(val, (bool, np.bool_)):
                raise ValueError(f"ShieldParams: {name} must be a bool, got {val!r}")
        self.radar_range = float(radar_range)
        self.v_max = float(v_max)
        self.a_max = float(a_max)
        self.r_avoid = float(r_avoid)
        self.dt = float(dt)
        self.margin = float(margin)
        self.merge = float(merge)
        self.capacity = int(capacity)
        self.fov_deg = float(fov_deg)
        self.braking = bool(braking)
        self.refute_tol = float(refute_tol)
        self.cone_exempt = bool(cone_exempt)
        self.keep_speed = bool(keep_speed)

    @classmethod
    def from_env(cls, env: Any, **memory: Any) -> "ShieldParams":
        """The constants of an env (``memory``: ``margin``, ``merge``, ``capacity`` overrides)."""
        cfg = getattr(env, "unwrapped", env).config
        memory.setdefault("fov_deg", cfg.radar.fov_deg)
        return cls(cfg.radar.range, cfg.vehicle.v_max, cfg.vehicle.a_max, cfg.task.r_avoid, cfg.vehicle.dt, **memory)

    def as_dict(self) -> dict:
        return dict(
            radar_range=self.radar_range,
            v_max=self.v_max,
            a_max=self.a_max,
            r_avoid=self.r_avoid,
            dt=self.dt,
            margin=self.margin,
            merge=self.merge,
            capacity=self.capacity,
            fov_deg=self.fov_deg,
            braking=self.braking,
            refute_tol=self.refute_tol,
            cone_exempt=self.cone_exempt,
            keep_speed=self.keep_speed,
        )


def layout_for(dim: int, bins: int = 1, params: Optional[ShieldParams] = None) -> ObservationLayout:
    p = params or ShieldParams()
    return ObservationLayout(dim=dim, bins=bins, radar_range=p.radar_range, v_max=p.v_max)


def shield_actions(obs: np.ndarray, actions: np.ndarray, layout: ObservationLayout, params: ShieldParams) -> np.ndarray:
    """Shielded normalised actions (B, d) for observations (B, n) and actions (B, d) (eqs. 6-8).

    Returns the modified command divided by ``v_max`` (norm <= 1), float32.
    """
    obs = np.atleast_2d(np.asarray(obs, dtype=float))
    a = np.atleast_2d(np.asarray(actions, dtype=float))
    a = np.where(np.isfinite(a), a, 0.0)
    s = layout.slices
    v_cmd = params.v_max * saturate_norm(a, 1.0)  # the env's command: v_max * a / max(1, |a|)
    rng_norm = obs[:, s["ranges"]].min(axis=1)
    r = rng_norm * params.radar_range
    e0 = obs[:, s["radar_axis"]]
    e0 = e0 / np.maximum(np.linalg.norm(e0, axis=1, keepdims=True), 1e-9)
    v = obs[:, s["velocity"]] * params.v_max
    k = avoidance.k_avoid(r, avoidance.critical_range(v, e0, params.a_max), params.r_avoid)
    v_mod, _ = avoidance.basic_modification(v_cmd, e0, k, detected=rng_norm < 1.0)
    return (v_mod / params.v_max).astype(np.float32)


# ----------------------------------------------------------------------------------- memory shield
def memory_margin(closing: np.ndarray, params: ShieldParams) -> np.ndarray:
    """The memory shield's margin (m) toward a remembered point: ``margin`` (+ ``max(v . n, 0)^2 / (2 a_max)``
    with ``params.braking``).

    ``closing`` is the vehicle's velocity component toward the point (m/s); the braking term is
    eq. 8's critical range along that direction, so the margin widens with the speed at which
    the vehicle closes in (off by default: measured, it stops the agents in dense forests).
    """
    c = np.maximum(np.asarray(closing, dtype=float), 0.0)
    return params.margin + (c * c / (2.0 * params.a_max) if params.braking else 0.0 * c)


def project_cone(v: np.ndarray, normals: np.ndarray, tol: float = 1e-12) -> np.ndarray:
    """The point of the cone ``{w : w . n_i <= 0 for every row n_i of normals}`` closest to ``v``.

    Exact Euclidean projection onto a polyhedral cone in 2 or 3 dimensions: the projection lies
    in the relative interior of a face, whose span is the whole space (``v`` itself), one plane
    ``n_i^perp``, (3D) one line ``n_i x n_j``, or the apex 0; every candidate is built and the
    feasible one nearest ``v`` is returned (0 is always feasible). ``normals`` are unit vectors (m, d).
    """
    v = np.asarray(v, dtype=float)
    n = np.asarray(normals, dtype=float).reshape(-1, v.shape[0])
    if n.shape[0] == 0 or np.all(n @ v <= tol):
        return v.copy()
    cands = [np.zeros_like(v)]
    cands.append(v[None, :] - (n @ v)[:, None] * n)  # onto each plane n_i^perp
    if v.shape[0] == 3 and n.shape[0] > 1:
        i, j = np.triu_indices(n.shape[0], 1)
        u = np.cross(n[i], n[j])
        nu = np.linalg.norm(u, axis=1)
        ok = nu > 1e-9
        u = u[ok] / nu[ok, None]
        cands.append((u @ v)[:, None] * u)  # onto each line n_i x n_j (both signs: the coefficient picks one)
    c = np.vstack([np.atleast_2d(x) for x in cands])
    feasible = np.all(c @ n.T <= tol * (1.0 + np.linalg.norm(v)), axis=1)
    feasible[0] = True
    c = c[feasible]
    return c[np.argmin(np.linalg.norm(c - v, axis=1))]


class MemoryShield:
    """A shield with memory: eqs. 6-8 on the current return, plus a margin from returns seen before.

    The radar sees only a 40 deg cone along the velocity, so an obstacle beside the vehicle --
    one it passed, or one the cone swept over while turning -- is invisible at the moment the
    policy turns toward it; eqs. 6-8 alone (:func:`shield_actions`) then let the command through.
    This shield keeps, per vehicle, what the observations have shown:

    * **dead reckoning** of the position in a frame fixed at the episode start, from the
      observed velocities by the env's own integration rule (``x' = x + (v + v') dt / 2``,
      :mod:`radar_avoid_gym.dynamics`): exact up to float32 rounding of the observation;
    * **remembered returns**: every step whose nearest range ``r`` is below the radar range
      stores the point ``x + r e`` (``e`` the radar axis: where the crude radar puts the return);
      a new point within ``merge`` metres of a stored one is not stored again; when all
      ``capacity`` slots are taken the point farthest from the vehicle is replaced;
    * **refutation**: the radar reports the nearest obstacle point anywhere in its cone, so a
      remembered point strictly inside the current cone and nearer than the current range (less
      ``refute_tol``) is not on an obstacle -- typically a return that was off the axis -- and is
      forgotten;
    * the command: first eqs. 6-8 on the current return (unless ``basic=False``, for a policy
      that applies them already), then its exact Euclidean projection (:func:`project_cone`)
      onto ``{v_cmd : v_cmd . n_i <= 0}`` for every remembered point ``q_i`` inside its margin
      (``|q_i - x| < memory_margin(v . n_i)``, ``n_i = (q_i - x) / |q_i - x|``).

    **Guarantee** (what the property tests check): for every remembered point inside its margin,
    the output command has no component toward it (``v_out . n_i <= 0``, up to float32 rounding);
    ``|v_out| <= |v_in|`` (a projection onto a cone through 0); when the radar reports a return,
    no more component along its axis than eqs. 6-8 let through (``v_out . e <= max(v_68 . e, 0)``:
    the rescaling to the asked speed is cut back where it would undo eqs. 6-8); and a command that already
    satisfies every constraint passes unchanged (after eqs. 6-8). It never needs to stop the
    vehicle entirely when a feasible direction exists: 0 is the answer only when every
    direction closes in on some remembered point.

    **Assumptions** under which this keeps the vehicle clear of the obstacles it has seen:
    static obstacles; the return lies on the radar axis (the crude radar's reading, which the
    refutation corrects in part: a real return may be up to half the field of view off the axis, so the remembered point can be off
    by up to ``2 r sin(fov/4)``, 5.2 m at 15 m, 0.35 m at 1 m); the velocity loop can follow
    the command (the margin's braking term assumes ``a_max`` available along ``n_i``); and
    ``merge`` and ``capacity`` large enough for the field (a point not stored is not protected,
    except by a stored one within ``merge``). It says nothing about obstacles never seen: the
    shield cannot help where the cone never looked.

    Batched: one memory per row of the observation batch; ``episode_start`` (SB3's flag)
    clears the rows that start a new episode, and a change of batch size clears all.
    """

    def __init__(self, dim: int, bins: int = 1, params: Optional[ShieldParams] = None, basic: bool = True) -> None:
        self.params = params or ShieldParams()
        self.layout = layout_for(dim, bins, self.params)
        self.dim = int(dim)
        self.basic = bool(basic)
        self._pos: Optional[np.ndarray] = None

    def reset(self, batch: Optional[int] = None) -> None:
        """Forget everything (``batch``: the number of rows of the next call, if known)."""
        self._pos = None
        if batch is not None:
            self._alloc(batch)

    def _alloc(self, b: int) -> None:
        k = self.params.capacity
        self._pos = np.zeros((b, self.dim))
        self._v = np.zeros((b, self.dim))
        self._fresh = np.ones(b, dtype=bool)
        self._mem = np.zeros((b, k, self.dim))
        self._valid = np.zeros((b, k), dtype=bool)
        self._e = np.zeros((b, self.dim))

    def clear(self, rows: np.ndarray) -> None:
        """Forget the memory of the rows where ``rows`` (bool mask) is true."""
        if self._pos is None:
            return
        rows = np.asarray(rows, dtype=bool)
        self._pos[rows] = 0.0
        self._v[rows] = 0.0
        self._fresh[rows] = True
        self._valid[rows] = False

    @property
    def position(self) -> np.ndarray:
        """The dead-reckoned positions (B, d), m, in each row's episode-start frame."""
        return self._pos.copy()

    def memory(self, row: int) -> np.ndarray:
        """The remembered points (k, d) of ``row``, m, in its episode-start frame."""
        return self._mem[row][self._valid[row]].copy()

    def observe(self, obs: np.ndarray, episode_start: Optional[np.ndarray] = None) -> None:
        """Update the dead reckoning and the memory with observations (B, n)."""
        obs = np.atleast_2d(np.asarray(obs, dtype=float))
        b = obs.shape[0]
        if self._pos is None or self._pos.shape[0] != b:
            self._alloc(b)
        if episode_start is not None:
            self.clear(np.asarray(episode_start, dtype=bool).reshape(b))
        p, s = self.params, self.layout.slices
        v = obs[:, s["velocity"]] * p.v_max
        moved = ~self._fresh
        self._pos[moved] += (self._v[moved] + v[moved]) * (p.dt / 2.0)
        self._v = v
        self._fresh[:] = False
        rng = obs[:, s["ranges"]].min(axis=1)
        e = obs[:, s["radar_axis"]]
        e = e / np.maximum(np.linalg.norm(e, axis=1, keepdims=True), 1e-9)
        cos_half = math.cos(math.radians(p.fov_deg) / 2.0)
        self._e = e
        # refuted: strictly inside the cone and nearer than the range it reports now
        q = self._mem - self._pos[:, None, :]
        d = np.linalg.norm(q, axis=2)
        inside = np.einsum("bkd,bd->bk", q, e) > (cos_half + 1e-6) * d
        self._valid &= ~(inside & (d < (rng * p.radar_range - p.refute_tol)[:, None]))
        for i in np.flatnonzero(rng < 1.0):
            q = self._pos[i] + rng[i] * p.radar_range * e[i]
            valid = self._valid[i]
            if valid.any():
                d = np.linalg.norm(self._mem[i] - q, axis=1)
                if np.any(valid & (d <= p.merge)):
                    continue
            if not valid.all():
                slot = int(np.argmin(valid))
            else:
                slot = int(np.argmax(np.linalg.norm(self._mem[i] - self._pos[i], axis=1)))
            self._mem[i, slot] = q
            self._valid[i, slot] = True

    def constraints(self, row: int) -> np.ndarray:
        """Unit normals (m, d) toward the remembered points of ``row`` inside their margin and out of the cone.

        A point strictly inside the current cone is left to the radar (it sees it now, or has
        refuted it): the memory covers what the cone does not.
        """
        q = self.memory(row) - self._pos[row]
        d = np.linalg.norm(q, axis=1)
        keep = d > 1e-9
        q, d = q[keep], d[keep]
        n = q / d[:, None]
        active = d < memory_margin(n @ self._v[row], self.params)
        if self.params.cone_exempt:
            active &= ~(n @ self._e[row] > math.cos(math.radians(self.params.fov_deg) / 2.0) + 1e-6)
        return n[active]

    def __call__(self, obs: np.ndarray, actions: np.ndarray, episode_start: Optional[np.ndarray] = None) -> np.ndarray:
        """Observe ``obs`` (B, n), then shield the normalised ``actions`` (B, d); float32 (B, d), norm <= 1."""
        obs = np.atleast_2d(np.asarray(obs, dtype=float))
        self.observe(obs, episode_start)
        p = self.params
        if self.basic:
            a = shield_actions(obs, actions, self.layout, p).astype(float)
        else:
            a = np.atleast_2d(np.asarray(actions, dtype=float)).reshape(obs.shape[0], self.dim)
            a = np.where(np.isfinite(a), a, 0.0)
            a = saturate_norm(a, 1.0)
        detected = obs[:, self.layout.slices["ranges"]].min(axis=1) < 1.0
        for i in np.flatnonzero(self._valid.any(axis=1)):
            n = self.constraints(i)
            if len(n):
                w = project_cone(a[i], n)
                nw = np.linalg.norm(w)
                if p.keep_speed and nw > 1e-6:  # slide along the constraints at the asked speed (still in the cone)
                    w = w * (np.linalg.norm(a[i]) / nw)
                if detected[i]:  # never more toward the current return than eqs. 6-8 let through
                    toward, allowed = float(w @ self._e[i]), max(float(a[i] @ self._e[i]), 0.0)
                    if toward > allowed:
                        w = w * (allowed / toward)
                a[i] = w
        return a.astype(np.float32)


class ShieldWrapper(gym.Wrapper):
    """Gymnasium wrapper: every action passes through :func:`shield_actions` (works with rl-zoo3's ``env_wrapper``).

    ``memory=True``: through a :class:`MemoryShield` instead (cleared at every reset).
    """

    def __init__(self, env: gym.Env, memory: bool = False) -> None:
        super().__init__(env)
        u = env.unwrapped
        self.params = ShieldParams.from_env(u)
        self.layout = u.layout
        self.memory = MemoryShield(u.dim, u.config.radar.bins, self.params) if memory else None
        self._obs: Optional[np.ndarray] = None
        self._start = True

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        self._obs = np.array(obs)
        self._start = True
        return obs, info

    def step(self, action):
        if self.memory is not None:
            safe = self.memory(self._obs[None], np.asarray(action)[None], np.array([self._start]))[0]
        else:
            safe = shield_actions(self._obs[None], np.asarray(action)[None], self.layout, self.params)[0]
        self._start = False
        obs, r, te, tr, info = self.env.step(safe)
        self._obs = np.array(obs)
        return obs, r, te, tr, info


def make_vec_shield(venv, dim: int, bins: int, params: ShieldParams, memory: bool = False):
    """An SB3 ``VecEnvWrapper`` that shields the batched actions of ``venv`` (raw, un-normalised obs).

    ``memory=True``: a :class:`MemoryShield` (a row is cleared after its episode ends).
    """
    from .vecwrap import observed_action_wrapper

    layout = layout_for(dim, bins, params)
    mem = MemoryShield(dim, bins, params) if memory else None

    def transform(obs, actions, starts):
        return mem(obs, actions, starts) if mem is not None else shield_actions(obs, actions, layout, params)

    return observed_action_wrapper(venv, transform)


class ShieldedPolicy:
    """Any policy with SB3's ``predict`` whose command passes through the shield.

    :param base: the policy (learned agent, reactive law, ...).
    :param dim: 2 or 3; :param bins: radar bins; :param params: physical constants.
    :param memory: use the :class:`MemoryShield` (eqs. 6-8 plus the margin from remembered returns;
        eqs. 6-8 are not applied twice when ``base`` applies them already, a shielded agent).
    """

    def __init__(
        self,
        base: Any,
        dim: int,
        bins: int = 1,
        params: Optional[ShieldParams] = None,
        name: str = "",
        memory: bool = False,
    ) -> None:
        self.base = base
        self.params = params or ShieldParams()
        self.layout = layout_for(dim, bins, self.params)
        self.memory = MemoryShield(dim, bins, self.params, basic=not getattr(base, "shield", False)) if memory else None
        kind = "memshield" if memory else "shielded"
        self.name = name or f"{kind}({getattr(base, 'name', type(base).__name__)})"

    def reset(self, seed: Optional[int] = None) -> None:
        """Forget the memory (and the base policy's state, when it has a ``reset``)."""
        if self.memory is not None:
            self.memory.reset()
        if hasattr(self.base, "reset"):
            self.base.reset(seed=seed)

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = False):
        act, state = self.base.predict(
            observation, state=state, episode_start=episode_start, deterministic=deterministic
        )
        obs = np.asarray(observation)
        acts = np.asarray(act).reshape(-1, self.layout.dim)
        if self.memory is not None:
            out = self.memory(obs, acts, episode_start)
        else:
            out = shield_actions(obs, acts, self.layout, self.params)
        return (out[0] if obs.ndim == 1 else out), state
