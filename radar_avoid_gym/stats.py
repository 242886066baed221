"""Statistics and table formatting shared by the bench, the sweeps, the ablation and the figures.

One source for the binomial interval every table and plot reports (:func:`wilson`) and for the
cells of their tables (:func:`fmt_cell`).
"""

from __future__ import annotations

import math
from typing import Any, Optional

import numpy as np

#: the two-sided 95 % normal quantile used by every interval in the project
Z95 = 1.959964


def wilson(k: int, n: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval (95 % by default) of a rate k / n; ``(nan, nan)`` for ``n = 0``.

    Always ``0 <= lo <= k / n <= hi <= 1`` in floating point, with the exact endpoints
    ``lo = 0`` at ``k = 0`` and ``hi = 1`` at ``k = n`` (the textbook formula rounds
    ``hi(n, n)`` to 0.9999999999999999 for many n, which made error bars negative).

    :raises ValueError: ``n`` or ``k`` not an integer with ``0 <= k <= n``, or ``z`` not finite and > 0.
    """
    for name, v in (("n", n), ("k", k)):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)):
            raise ValueError(f"wilson: {name} must be an integer, got {v!r:.80}")
    k, n = int(k), int(n)
    if n < 0 or not 0 <= k <= max(n, 0):
        raise ValueError(f"wilson: need 0 <= k <= n, got k={k}, n={n}")
    if isinstance(z, bool) or not isinstance(z, (int, float)) or not (math.isfinite(z) and z > 0):
        raise ValueError(f"wilson: z must be a finite number > 0, got {z!r:.80}")
    if n == 0:
        return float("nan"), float("nan")
    p = k / n
    z2 = z * z
    # the endpoints (2k + z^2 -+ z sqrt(z^2 + 4k(n-k)/n)) / (2(n + z^2)): no 1 - p cancellation
    root = z * math.sqrt(z2 + 4.0 * k * (n - k) / n)
    den = 2.0 * (n + z2)
    lo = 0.0 if k == 0 else (2.0 * k + z2 - root) / den
    hi = 1.0 if k == n else (2.0 * k + z2 + root) / den
    return max(0.0, min(lo, p)), min(1.0, max(hi, p))


def fmt_cell(v: Any, pct: bool = False, nd: Optional[int] = None) -> str:
    """A table cell of a value: ``-`` for None or NaN; ``pct``: a rate in [0, 1] as a whole percentage
    (``0.25`` -> ``25%``); ``nd``: a number with ``nd`` decimals; otherwise floats with 4 significant
    digits and anything else as ``str``.

    The one formatter of the bench, sweep and ablation tables.
    """
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "-"
    if pct:
        return f"{100 * v:.0f}%"
    if nd is not None:
        return f"{v:.{nd}f}"
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)
