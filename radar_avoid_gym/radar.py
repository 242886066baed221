"""The crude radar on top of the world geometry: pointing, bins and noise.

The cone points along the vehicle velocity (paper Section II). When the speed
is below ``RadarConfig.min_speed`` (default 0.05 m/s) the velocity does not
define a direction and the axis keeps its last direction; at reset the axis
points from the start toward the goal. Ranges are metres from the vehicle;
"nothing in the bin" reads as the maximum range.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from .config import RadarConfig
from .geometry.world import World


def update_axis(axis: np.ndarray, velocity: np.ndarray, min_speed: float) -> np.ndarray:
    """New unit radar axes (B, d): v / |v| where |v| >= ``min_speed``, else the previous axis."""
    speed = np.sqrt(np.einsum("ij,ij->i", velocity, velocity))
    moving = speed >= min_speed
    return np.where(moving[:, None], velocity / np.where(moving, speed, 1.0)[:, None], axis)


class Radar:
    """Scans a :class:`World` for a batch of vehicles and applies the optional noise model."""

    def __init__(self, config: RadarConfig) -> None:
        self.config = config

    def scan(self, world: World, world_index: np.ndarray, position: np.ndarray, axis: np.ndarray) -> np.ndarray:
        """True ranges (B, bins) in metres, ``config.range`` where a bin sees nothing."""
        c = self.config
        return world.radar_scan(position, axis, c.range, c.half_angle, c.bins, world_index=world_index)

    def add_noise(self, ranges: np.ndarray, rngs: Sequence[np.random.Generator]) -> np.ndarray:
        """Noisy copy of ``ranges`` (B, bins); row ``i`` draws only from ``rngs[i]``.

        Detections (range < max) get Gaussian range noise and are dropped with
        ``miss_prob``; empty bins report a uniform random range with
        ``false_alarm_prob``. Results are clipped to [0, max range].
        """
        noise = self.config.noise
        if not noise.enabled:
            return ranges
        r_max = self.config.range
        out = ranges.copy()
        for i, rng in enumerate(rngs):
            row = out[i]
            seen = row < r_max
            jitter = rng.normal(0.0, noise.range_std, size=row.shape) if noise.range_std > 0 else 0.0
            miss = rng.random(row.shape) < noise.miss_prob
            false_alarm = rng.random(row.shape) < noise.false_alarm_prob
            fake = rng.uniform(0.0, r_max, size=row.shape)
            row = np.where(seen, np.clip(row + jitter, 0.0, r_max), row)
            row = np.where(seen & miss, r_max, row)
            out[i] = np.where(~seen & false_alarm, fake, row)
        return out
