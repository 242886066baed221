"""Headless matplotlib plumbing: the lazy import, a small figure cache, pixels out.

Figures are created with :class:`matplotlib.figure.Figure` and an Agg canvas
directly, never through :mod:`matplotlib.pyplot`: they are invisible to
pyplot's figure registry, work whatever backend the user selected, and need no
display. A bounded cache keeps one figure per layout and size, so rendering a
video does not build a new figure per frame and cannot leak figures.
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from typing import Any, Callable

import numpy as np

__all__ = ["require_matplotlib", "CachedFigure", "cached_figure", "figure_rgb", "clear_cache", "cache_size", "DPI"]

#: Dots per inch of the cached figures; sizes in points scale with it.
DPI = 100.0

#: Most figures kept alive at once (one per distinct layout and pixel size).
MAX_CACHED_FIGURES = 6

_INSTALL_HINT = "rendering needs matplotlib: pip install radar-avoid-gym[render]"


def require_matplotlib() -> Any:
    """Import and return :mod:`matplotlib`, or raise an ImportError with the install hint."""
    try:
        import matplotlib
        from matplotlib.backends.backend_agg import FigureCanvasAgg  # noqa: F401
    except ImportError as exc:  # pragma: no cover - exercised in a subprocess test
        raise ImportError(_INSTALL_HINT) from exc
    return matplotlib


class CachedFigure:
    """A figure with its Agg canvas and named axes, built once by a layout function.

    :param fig: the :class:`matplotlib.figure.Figure`.
    :param canvas: its :class:`~matplotlib.backends.backend_agg.FigureCanvasAgg`.
    :param axes: named axes (e.g. ``{"top": ax, "side": ax}``).
    """

    def __init__(self, fig: Any, canvas: Any, axes: dict[str, Any]) -> None:
        self.fig = fig
        self.canvas = canvas
        self.axes = axes
        self.lock = threading.Lock()

    def axes_pixels(self, name: str) -> tuple[float, float]:
        """Width and height (pixels) of the drawing box of axes ``name``."""
        pos = self.axes[name].get_position()
        w, h = self.fig.bbox.width, self.fig.bbox.height
        return pos.width * w, pos.height * h


_cache: "OrderedDict[tuple, CachedFigure]" = OrderedDict()
_cache_lock = threading.Lock()


def cached_figure(key: tuple, width: int, height: int, build: Callable[[Any], dict[str, Any]]) -> CachedFigure:
    """The cached figure for ``key`` of ``width`` x ``height`` pixels, built on first use.

    :param key: layout identity; the pixel size is appended to it.
    :param build: ``build(fig) -> {name: axes}`` adds the axes to a fresh figure.
    """
    require_matplotlib()
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    full_key = (*key, int(width), int(height))
    with _cache_lock:
        entry = _cache.get(full_key)
        if entry is not None:
            _cache.move_to_end(full_key)
            return entry
        fig = Figure(figsize=(width / DPI, height / DPI), dpi=DPI)
        canvas = FigureCanvasAgg(fig)
        entry = CachedFigure(fig, canvas, build(fig))
        _cache[full_key] = entry
        while len(_cache) > MAX_CACHED_FIGURES:
            _, old = _cache.popitem(last=False)
            old.fig.clear()
        return entry


def clear_cache() -> None:
    """Drop every cached figure (frees their memory)."""
    with _cache_lock:
        for entry in _cache.values():
            entry.fig.clear()
        _cache.clear()


def cache_size() -> int:
    """Number of figures held by the cache."""
    return len(_cache)


def figure_rgb(entry: CachedFigure, width: int, height: int) -> np.ndarray:
    """Draw ``entry`` and return a contiguous uint8 ``(height, width, 3)`` copy of its pixels.

    Agg may round the canvas to one pixel less or more than asked; the result
    is cropped or edge-padded to the exact size.
    """
    entry.canvas.draw()
    rgba = np.asarray(entry.canvas.buffer_rgba())
    rgb = rgba[:height, :width, :3]
    if rgb.shape[0] != height or rgb.shape[1] != width:
        rgb = np.pad(rgb, ((0, height - rgb.shape[0]), (0, width - rgb.shape[1]), (0, 0)), mode="edge")
    return np.array(rgb, dtype=np.uint8, order="C", copy=True)
