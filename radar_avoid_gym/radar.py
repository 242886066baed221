"""The crude radar on top of the world geometry: pointing, bins and noise.

The cone points along the vehicle velocity (paper Section II). When the speed
is below ``RadarConfig.min_speed`` (default 0.05 m/s) the velocity does not
define a direction and the axis keeps its last direction; at reset the axis
points from the start toward the goal. Ranges are metres from the vehicle;
"nothing in the bin" reads as the maximum range.

These are the public, validated entry points (a bad argument raises ``ValueError`` naming it);
the compiled env step does the same pointing and scanning in its own kernel, without
per-step checks.
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from .config import RadarConfig
from .geometry.primitives import _holds_bool


def _real_rows(value, name: str, dim: int | None = None) -> np.ndarray:
    """``value`` as a finite float64 (B, d) array (d = ``dim`` when given), else ValueError naming it."""
    want = f"{name} must be a finite real array of shape (B, {dim if dim else 'd'})"
    try:
        raw = np.asarray(value)
    except (TypeError, ValueError):
        raise ValueError(f"{want}, got {value!r:.80}") from None
    if (
        raw.dtype.kind not in "iuf"
        or raw.ndim != 2
        or (dim is not None and raw.shape[1] != dim)
        or (not isinstance(value, np.ndarray) and _holds_bool(value))
    ):
        raise ValueError(f"{want}, got shape {raw.shape} and dtype {raw.dtype}")
    arr = raw.astype(np.float64, copy=False)
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{want}, got NaN or inf")
    return arr


def update_axis(axis: np.ndarray, velocity: np.ndarray, min_speed: float) -> np.ndarray:
    """New unit radar axes (B, d): v / |v| where |v| >= ``min_speed``, else the previous axis.

    :param axis: (B, d) the current unit axes; :param velocity: (B, d) m/s, same shape, finite;
    :param min_speed: m/s, finite and > 0 (at 0 a vehicle at rest would get a zero axis).
    """
    axis = _real_rows(axis, "axis")
    velocity = _real_rows(velocity, "velocity", axis.shape[1])
    if velocity.shape != axis.shape:
        raise ValueError(f"velocity must have the shape of axis {axis.shape}, got {velocity.shape}")
    real = isinstance(min_speed, (int, float, np.integer, np.floating)) and not isinstance(min_speed, (bool, np.bool_))
    if not (real and math.isfinite(min_speed) and min_speed > 0):
        raise ValueError(f"min_speed must be a finite number > 0 m/s, got {min_speed!r:.80}")
    speed = np.sqrt(np.einsum("ij,ij->i", velocity, velocity))
    moving = speed >= min_speed
    return np.where(moving[:, None], velocity / np.where(moving, speed, 1.0)[:, None], axis)


class Radar:
    """The radar's optional noise model (the scan itself is the step kernel's, or :meth:`~radar_avoid_gym.geometry.world.World.radar_scan`)."""

    def __init__(self, config: RadarConfig) -> None:
        if not isinstance(config, RadarConfig):
            raise ValueError(f"config must be a RadarConfig, got {type(config).__name__}")
        self.config = config

    def add_noise(self, ranges: np.ndarray, rngs: Sequence[np.random.Generator]) -> np.ndarray:
        """Noisy copy of ``ranges`` (B, bins); row ``i`` draws only from ``rngs[i]``.

        Detections (range < max) get Gaussian range noise and are dropped with
        ``miss_prob``; empty bins report a uniform random range with
        ``false_alarm_prob``. Results are clipped to [0, max range].

        :param ranges: (B, bins) m, finite, in [0, range] (any number of columns: each is noised alike).
        :param rngs: B ``numpy.random.Generator``, one per row.
        """
        noise = self.config.noise
        r_max = self.config.range
        ranges = _real_rows(ranges, "ranges")
        if not np.all((ranges >= 0.0) & (ranges <= r_max)):
            raise ValueError(f"ranges must lie in [0, {r_max:g}] m (the radar range)")
        rngs = list(rngs)
        if len(rngs) != len(ranges) or not all(isinstance(g, np.random.Generator) for g in rngs):
            raise ValueError(
                f"rngs must be {len(ranges)} numpy.random.Generator (one per row of ranges), got "
                f"{len(rngs)} of types {sorted({type(g).__name__ for g in rngs})}"
            )
        if not noise.enabled:
            return ranges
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
