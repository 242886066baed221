"""A rendered picture under a caption band whose lines always fit the canvas.

:func:`save_captioned` (used by ``radar-avoid demo``) draws a caption above an RGB picture: each
caption line wider than the picture is wrapped at word boundaries (measured with the Agg
renderer at the caption's font size), and the band grows to hold every line, so no caption
text is ever cut at the picture's edges. Matplotlib Agg only, no pyplot.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from radar_avoid_gym.render._backend import require_matplotlib

__all__ = ["CAPTION_MARGIN_PX", "captioned_figure", "save_captioned", "wrap_to_width"]

#: Free pixels left and right of the caption lines.
CAPTION_MARGIN_PX = 12.0
_DPI = 100.0


def _text_width(renderer: Any, text: str, prop: Any) -> float:
    w, _, _ = renderer.get_text_width_height_descent(text, prop, ismath=False)
    return float(w)


def wrap_to_width(text: str, width_px: float, fontsize: float = 9.0, dpi: float = _DPI) -> list[str]:
    """The lines of ``text`` (split at its newlines), each wrapped at spaces to at most ``width_px`` pixels.

    A single word wider than ``width_px`` stays on its own line (nothing is dropped).

    :param width_px: the widest line allowed, pixels (> 0).
    :param fontsize: font size, points (> 0).
    :raises ValueError: ``width_px`` or ``fontsize`` not positive.
    """
    if not width_px > 0:
        raise ValueError(f"width_px must be > 0 pixels, got {width_px!r}")
    if not fontsize > 0:
        raise ValueError(f"fontsize must be > 0 points, got {fontsize!r}")
    require_matplotlib()
    from matplotlib.backends.backend_agg import RendererAgg
    from matplotlib.font_manager import FontProperties

    renderer = RendererAgg(16, 16, dpi)
    prop = FontProperties(size=fontsize)
    lines: list[str] = []
    for para in text.split("\n"):
        words = para.split(" ")
        line = ""
        for word in words:
            cand = word if not line else f"{line} {word}"
            if line and _text_width(renderer, cand, prop) > width_px:
                lines.append(line)
                line = word
            else:
                line = cand
        lines.append(line)
    return lines


def captioned_figure(rgb: np.ndarray, caption: str, fontsize: float = 9.0) -> Any:
    """A :class:`~matplotlib.figure.Figure` of the picture ``rgb`` (uint8 ``(H, W, 3)``) under ``caption``.

    The figure is ``W`` pixels wide (at 100 dpi) and ``H`` plus the caption band high; the band
    holds every wrapped line (:func:`wrap_to_width`) with a margin above and below.

    :raises ValueError: ``rgb`` not a uint8 ``(H, W, 3|4)`` array.
    """
    arr = np.asarray(rgb)
    if arr.dtype != np.uint8 or arr.ndim != 3 or arr.shape[2] not in (3, 4):
        raise ValueError(f"captioned_figure needs a uint8 (H, W, 3|4) array, got {arr.dtype} {arr.shape}")
    require_matplotlib()
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    h, w = arr.shape[:2]
    lines = wrap_to_width(caption, w - 2.0 * CAPTION_MARGIN_PX, fontsize, _DPI) if caption else []
    line_px = 1.25 * fontsize * _DPI / 72.0
    band = (len(lines) * line_px + 14.0) if lines else 0.0
    fig = Figure(figsize=(w / _DPI, (h + band) / _DPI), dpi=_DPI)
    FigureCanvasAgg(fig)
    ax = fig.add_axes((0.0, 0.0, 1.0, h / (h + band)))
    ax.imshow(arr, interpolation="nearest")
    ax.axis("off")
    if lines:
        fig.text(
            0.5, 1.0 - 6.0 / (h + band), "\n".join(lines), ha="center", va="top", fontsize=fontsize, linespacing=1.25
        )
    return fig


def save_captioned(rgb: np.ndarray, caption: str, path: str | os.PathLike, fontsize: float = 9.0) -> Path:
    """Write the picture ``rgb`` under ``caption`` (see :func:`captioned_figure`) to ``path`` as PNG."""
    fig = captioned_figure(rgb, caption, fontsize)
    fig.savefig(os.fspath(path), dpi=_DPI)
    return Path(path)
