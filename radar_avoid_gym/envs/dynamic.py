"""The core's table of moving rows: moving obstacles per group, vehicle bodies, their grids.

Its arrays are those of :class:`~radar_avoid_gym.geometry.moving.DynamicArrays`. A *group* is
the set of vehicles that fly in one field (the single and the vector env: one vehicle per group,
group ``i`` for vehicle ``i``; the multi-vehicle env: all vehicles of a field). Each group holds
its moving obstacles in its own region of the mover arrays: installing a new set writes that
region only (in place when it fits, else a new region at the end; regions no group uses are
reclaimed by a compaction when they outweigh the live ones), so sub-envs of different sizes
never restack each other.
"""

from __future__ import annotations

from typing import Optional

import numpy as np

from ..geometry import moving as MV
from ..moving import MovingSet, PackedMoving


class DynamicTable:
    """Moving rows of ``n`` vehicles in ``dim`` dimensions (see the module docstring)."""

    def __init__(self, n: int, dim: int) -> None:
        self.n, self.dim = int(n), int(dim)
        self.local = np.zeros((0, 13))
        self.ref = np.zeros((0, 3))
        self.vel = np.zeros((0, 3))
        self.prm = np.zeros((0, MV.MV_COLS))
        self.key = np.zeros(0, np.uint64)
        self.waypoints = np.zeros((0, 3))
        self.obs = np.zeros((n, 13))
        self.src = np.zeros((n, 3))
        self.disp = np.zeros((n, 3))
        self.poly = np.zeros((0, 8, 5))
        self.groups = np.zeros((n, MV.G_COLS))
        self.slots = np.zeros((n, 9))
        self.slots[:, 4:6] = 1.0
        self.slots[:, 8] = 1.0
        self.cells = np.zeros(1, np.int64)
        self.items = np.zeros(1, np.int64)
        self.group_of = np.arange(n, dtype=np.int64)
        self.members = np.arange(n, dtype=np.int64)
        self.member_start = np.arange(n + 1, dtype=np.int64)
        self.shared = np.zeros(n, np.int64)
        #: each group's regions: (mover base, capacity), (waypoint base, capacity)
        self._region: list[tuple[int, int]] = [(0, 0)] * n
        self._wp_region: list[tuple[int, int]] = [(0, 0)] * n
        self._live_movers = 0  # the sum of the mover capacities in _region (kept as a running count)
        self._arrays: Optional[MV.DynamicArrays] = None
        self._tuple: Optional[tuple] = None
        self.compactions = 0

    # ------------------------------------------------------------------ groups
    def set_groups(self, group_of: np.ndarray) -> None:
        """Assign every vehicle a group (an int in [0, n)); a group of several vehicles is shared:
        each of them is an obstacle to the others."""
        g = np.asarray(group_of, dtype=np.int64).reshape(-1)
        if g.shape != (self.n,) or g.min() < 0 or g.max() >= self.n:
            raise ValueError(f"group_of must be {self.n} group indices in [0, {self.n - 1}]")
        self.group_of = g.copy()
        order = np.argsort(g, kind="stable")
        self.members = order.astype(np.int64)
        counts = np.bincount(g, minlength=self.n)
        self.member_start = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
        self.shared = (counts > 1).astype(np.int64)
        self._layout()

    @property
    def enabled(self) -> bool:
        return bool(self.shared.any() or len(self.local) and self.groups[:, MV.G_MV_COUNT].any())

    def _layout(self) -> None:
        """Item regions of every group's grid and the cell table (after any capacity change)."""
        cap = np.array([c for _, c in self._region], np.int64)
        per = cap + np.where(self.shared > 0, np.diff(self.member_start), 0)
        need = MV.ITEMS_PER_ROW * per
        base = np.concatenate([[0], np.cumsum(need)[:-1]])
        self.groups[:, MV.G_ITEM_BASE] = base
        self.groups[:, MV.G_ITEM_CAP] = need
        if self.enabled:
            if len(self.items) < max(int(need.sum()), 1):
                self.items = np.zeros(max(int(need.sum()), 1), np.int64)
            if len(self.cells) < self.n * MV.CELLS_PER_GROUP:
                self.cells = np.zeros(self.n * MV.CELLS_PER_GROUP, np.int64)
        self._arrays = None

    # ------------------------------------------------------------------ moving obstacles
    def install(self, g: int, moving: Optional[MovingSet], rng: Optional[np.random.Generator]) -> None:
        """Give group ``g`` the obstacles of ``moving`` (None: none) at their start poses; random
        walks draw their keys from ``rng`` (only when the set has one)."""
        packed: Optional[PackedMoving] = None if moving is None or len(moving) == 0 else moving.pack()
        if packed is not None and packed.dim != self.dim:
            raise ValueError(f"a {packed.dim}D moving set cannot serve a {self.dim}D environment")
        n = 0 if packed is None else len(packed)
        base, cap = self._region[g]
        changed = False
        if n > cap:
            self._live_movers += n - cap
            base, cap = self._grow("movers", n), n
            self._region[g] = (base, cap)
            changed = True
        nw = 0 if packed is None else len(packed.waypoints)
        wbase, wcap = self._wp_region[g]
        if nw > wcap:
            wbase, wcap = self._grow("waypoints", nw), nw
            self._wp_region[g] = (wbase, wcap)
        was = int(self.groups[g, MV.G_MV_COUNT])
        self.groups[g, MV.G_MV_BASE] = base
        self.groups[g, MV.G_MV_COUNT] = n
        if packed is not None:
            sl = slice(base, base + n)
            self.local[sl] = packed.local
            self.ref[sl] = packed.ref
            self.vel[sl] = packed.vel
            prm = packed.prm.copy()
            prm[:, MV.MV_WP_BASE] += wbase
            self.prm[sl] = prm
            self.waypoints[wbase : wbase + nw] = packed.waypoints
            self.groups[g, MV.G_LO : MV.G_LO + self.dim] = packed.bounds[0]
            self.groups[g, MV.G_HI : MV.G_HI + self.dim] = packed.bounds[1]
            walk = prm[:, MV.MV_MODEL] == MV.WANDER
            keys = np.zeros(n, np.uint64)
            if walk.any():
                if rng is None:
                    raise ValueError("random walks need a generator for their keys")
                keys[walk] = rng.integers(0, 2**63, size=int(walk.sum()), dtype=np.int64).astype(np.uint64)
            self.key[sl] = keys
        if changed or (was == 0) != (n == 0):
            self._layout()
        if self._garbage() > max(256, 2 * self._live()):
            self._compact()
        if n:
            MV.place_group(self.arrays(), g)

    def kernel_arrays(self) -> Optional[tuple]:
        """What the step kernel takes: the arrays as a plain tuple, or None when nothing moves."""
        if self._arrays is None:
            self.arrays()
        return self._tuple

    def _live(self) -> int:
        return self._live_movers

    def _garbage(self) -> int:
        return len(self.local) - self._live()

    def _grow(self, what: str, n: int) -> int:
        """Append ``n`` rows to the mover (or waypoint) arrays; return where they start."""
        if what == "waypoints":
            base = len(self.waypoints)
            self.waypoints = np.concatenate([self.waypoints, np.zeros((n, 3))])
            self._arrays = None
            return base
        base = len(self.local)
        self.local = np.concatenate([self.local, np.zeros((n, 13))])
        self.ref = np.concatenate([self.ref, np.zeros((n, 3))])
        self.vel = np.concatenate([self.vel, np.zeros((n, 3))])
        self.prm = np.concatenate([self.prm, np.zeros((n, MV.MV_COLS))])
        self.key = np.concatenate([self.key, np.zeros(n, np.uint64)])
        # bodies follow the movers: row M + i is vehicle i's body (rewritten at every placement and step)
        m = base
        self.obs = np.concatenate([self.obs[:m], np.zeros((n, 13)), self.obs[m:]])
        self.src = np.concatenate([self.src[:m], np.zeros((n, 3)), self.src[m:]])
        self.disp = np.concatenate([self.disp[:m], np.zeros((n, 3)), self.disp[m:]])
        self._arrays = None
        return base

    def _compact(self) -> None:
        """Rewrite the mover arrays with only the regions in use, keeping every group's state."""
        keep = [(g, b, c) for g, (b, c) in enumerate(self._region) if c]
        idx = np.concatenate([np.arange(b, b + c) for _, b, c in keep]) if keep else np.zeros(0, np.int64)
        m_old = len(self.local)
        for name in ("local", "ref", "vel", "prm", "key"):
            setattr(self, name, getattr(self, name)[idx])
        rows = np.concatenate([idx, m_old + np.arange(self.n)])
        self.obs, self.src, self.disp = self.obs[rows], self.src[rows], self.disp[rows]
        at = 0
        for g, b, c in keep:
            self._region[g] = (at, c)
            self.groups[g, MV.G_MV_BASE] = at
            at += c
        self._layout()
        self.compactions += 1

    # ------------------------------------------------------------------ the kernel's view
    def arrays(self) -> MV.DynamicArrays:
        """The arrays as the compiled functions take them: views of two buffers (rebuilt only after
        a reallocation; the table's attributes become views of the same buffers)."""
        if self._arrays is None:
            self._pack()
            self._arrays = MV.DynamicArrays(
                self.obs,
                self.poly,
                self.slots,
                self.cells,
                self.items,
                self.src,
                self.disp,
                self.local,
                self.ref,
                self.vel,
                self.prm,
                self.key,
                self.waypoints,
                self.groups,
                self.group_of,
                self.members,
                self.member_start,
                self.shared,
            )
            self._tuple = (self._fbuf, self._ibuf, self._sizes) if self.enabled else None
        return self._arrays

    def _pack(self) -> None:
        """Copy every array into one float64 and one int64 buffer and rebind them as views there."""
        parts = [(name, getattr(self, name)) for name, _ in MV.FLOAT_FIELDS]
        fbuf = np.concatenate([a.reshape(-1) for _, a in parts]) if parts else np.zeros(0)
        ints = [
            getattr(self, name).view(np.int64) if name == "key" else getattr(self, name).astype(np.int64, copy=False)
            for name in MV.INT_FIELDS
        ]
        ibuf = np.concatenate([a.reshape(-1) for a in ints])
        o = 0
        for name, a in parts:
            setattr(self, name, fbuf[o : o + a.size].reshape(a.shape))
            o += a.size
        j = 0
        for name, a in zip(MV.INT_FIELDS, ints):
            view = ibuf[j : j + a.size]
            setattr(self, name, view.view(np.uint64) if name == "key" else view)
            j += a.size
        m, g = len(self.local), len(self.groups)
        self._sizes = np.array(
            [len(self.obs), m, len(self.waypoints), g, len(self.cells), len(self.items), self.n], np.int64
        )
        self._fbuf, self._ibuf = fbuf, ibuf

    def moving_poses(self, g: int) -> tuple[np.ndarray, np.ndarray]:
        """(packed rows at the pose now, velocities (m/s)) of group ``g``'s moving obstacles."""
        b, n = int(self.groups[g, MV.G_MV_BASE]), int(self.groups[g, MV.G_MV_COUNT])
        rows = np.zeros((n, 13))
        for j in range(n):
            MV.translate_row(self.local, b + j, rows, j, *self.ref[b + j])
        return rows, self.vel[b : b + n, : self.dim].copy()

    def __getstate__(self) -> dict:
        state = dict(self.__dict__)
        state["_arrays"] = state["_tuple"] = None
        for name in ("_fbuf", "_ibuf", "_sizes"):
            state.pop(name, None)
        # the views are copied as separate arrays; arrays() packs them into buffers again
        return {k: (v.copy() if isinstance(v, np.ndarray) else v) for k, v in state.items()}
