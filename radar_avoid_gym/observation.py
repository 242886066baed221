"""The observation layout: a public contract read by name, never by magic index.

The observation is one flat float32 vector. Its fields, in order:

==================  ======  ===========================================  ==========
name                size    meaning                                      range
==================  ======  ===========================================  ==========
``ranges``          bins    radar range per bin / radar_range (1 = none) [0, 1]
``radar_axis``      d       unit vector of the radar cone axis           [-1, 1]
``velocity``        d       velocity / v_max                             [-1, 1]
``goal_direction``  d       unit vector from the vehicle to the goal     [-1, 1]
``goal_distance``   1       min(distance to goal, 100 m) / 100 m         [0, 1]
``altitude``        1 (3D)  min(z, 100 m) / 100 m                        [0, 1]
==================  ======  ===========================================  ==========

d is 2 or 3. The goal distance saturates at :data:`GOAL_DISTANCE_SCALE`;
beyond it the paper's nominal command is saturated anyway (it needs the
exact distance only within v_max * tau_x of the goal), so the reactive laws
can act from the observation alone. Use :meth:`ObservationLayout.decode` to
get the fields back in metres and metres per second.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Goal distances are normalised by, and saturate at, this many metres.
GOAL_DISTANCE_SCALE = 100.0
#: Altitudes are normalised by, and saturate at, this many metres.
ALTITUDE_SCALE = 100.0


class ColumnLayout:
    """Named column ranges of a flat vector whose ``fields`` are (name, width) pairs, in order.

    Shared by the observation layout and the core's state buffer layout.
    """

    @property
    def fields(self) -> tuple[tuple[str, int], ...]:
        raise NotImplementedError

    @property
    def slices(self) -> dict[str, slice]:
        """``name -> slice`` of every field."""
        out, i = {}, 0
        for name, n in self.fields:
            out[name] = slice(i, i + n)
            i += n
        return out

    @property
    def size(self) -> int:
        """Total width (the sum of the field widths)."""
        return sum(n for _, n in self.fields)


@dataclass(frozen=True)
class ObservationLayout(ColumnLayout):
    """Named slices of the flat observation for a ``dim``-D env with ``bins`` radar bins."""

    dim: int
    bins: int
    radar_range: float
    v_max: float

    @property
    def fields(self) -> tuple[tuple[str, int], ...]:
        f = [
            ("ranges", self.bins),
            ("radar_axis", self.dim),
            ("velocity", self.dim),
            ("goal_direction", self.dim),
            ("goal_distance", 1),
        ]
        if self.dim == 3:
            f.append(("altitude", 1))
        return tuple(f)

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """(low, high) float32 arrays of the observation Box."""
        low = np.full(self.size, -1.0, dtype=np.float32)
        high = np.ones(self.size, dtype=np.float32)
        for name in ("ranges", "goal_distance", "altitude"):
            if name in self.slices:
                low[self.slices[name]] = 0.0
        return low, high

    def build(
        self, ranges: np.ndarray, axis: np.ndarray, velocity: np.ndarray, position: np.ndarray, goal: np.ndarray
    ) -> np.ndarray:
        """Observations (B, size) float32 from batched physical quantities (metres, m/s)."""
        b = len(ranges)
        out = np.empty((b, self.size), dtype=np.float32)
        s = self.slices
        out[:, s["ranges"]] = np.clip(ranges / self.radar_range, 0.0, 1.0)
        out[:, s["radar_axis"]] = axis
        out[:, s["velocity"]] = np.clip(velocity / self.v_max, -1.0, 1.0)
        to_goal = goal - position
        dist = np.sqrt(np.einsum("ij,ij->i", to_goal, to_goal))
        out[:, s["goal_direction"]] = np.where(dist[:, None] > 0, to_goal / np.where(dist > 0, dist, 1.0)[:, None], 0.0)
        out[:, s["goal_distance"]] = np.minimum(dist, GOAL_DISTANCE_SCALE)[:, None] / GOAL_DISTANCE_SCALE
        if self.dim == 3:
            out[:, s["altitude"]] = np.clip(position[:, 2:3], 0.0, ALTITUDE_SCALE) / ALTITUDE_SCALE
        return out

    def decode(self, obs: np.ndarray) -> dict[str, np.ndarray]:
        """Physical fields of observations (B, size) or (size,): ranges (m), radar_axis, velocity (m/s),
        goal_vector (m, saturated at GOAL_DISTANCE_SCALE), goal_distance (m), altitude (m, 3D)."""
        o = np.asarray(obs, dtype=float)
        single = o.ndim == 1
        o = np.atleast_2d(o)
        s = self.slices
        dist = o[:, s["goal_distance"]] * GOAL_DISTANCE_SCALE
        out = {
            "ranges": o[:, s["ranges"]] * self.radar_range,
            "radar_axis": o[:, s["radar_axis"]],
            "velocity": o[:, s["velocity"]] * self.v_max,
            "goal_direction": o[:, s["goal_direction"]],
            "goal_distance": dist[:, 0],
            "goal_vector": o[:, s["goal_direction"]] * dist,
        }
        if self.dim == 3:
            out["altitude"] = o[:, s["altitude"]][:, 0] * ALTITUDE_SCALE
        if single:
            out = {k: v[0] for k, v in out.items()}
        return out
