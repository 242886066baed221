"""Layout checks of a drawn matplotlib figure, shared by the picture tests.

Every check draws the figure on its Agg canvas and compares window extents (pixels) through the
renderer: the legend inside the figure and outside every axes' data area, every axes' labels
present with a unit in parentheses, every visible text inside the canvas.
"""

from __future__ import annotations

import re
from typing import Any

#: The units an axis label may name in parentheses ("x (m)", "success (%)", "forest density (trees/m²)").
UNITS = frozenset({"m", "s", "%", "deg", "m/s", "m/s$^2$", "m/s²", "trees/m²", "× reference counts/m²"})
#: tolerance of the extent comparisons (pixels): anti-aliasing and rounding
TOL = 1.0


def renderer_of(fig: Any) -> Any:
    fig.canvas.draw()
    return fig.canvas.get_renderer()


def _inside(inner: Any, outer: Any, tol: float = TOL) -> bool:
    return (
        inner.x0 >= outer.x0 - tol
        and inner.y0 >= outer.y0 - tol
        and inner.x1 <= outer.x1 + tol
        and inner.y1 <= outer.y1 + tol
    )


def _overlap(a: Any, b: Any, tol: float = TOL) -> bool:
    return a.x0 < b.x1 - tol and b.x0 < a.x1 - tol and a.y0 < b.y1 - tol and b.y0 < a.y1 - tol


def legends(fig: Any) -> list[Any]:
    out = list(fig.legends)
    for ax in fig.axes:
        if ax.get_legend() is not None:
            out.append(ax.get_legend())
    return out


def legend_problems(fig: Any, r: Any = None) -> list[str]:
    """The legend lies inside the figure and overlaps no axes' data area (the axes box) and no other text."""
    r = r or renderer_of(fig)
    probs = []
    for leg in legends(fig):
        box = leg.get_window_extent(r)
        if not _inside(box, fig.bbox):
            probs.append(f"legend {box.extents.round(1)} leaves the figure {fig.bbox.extents.round(1)}")
        for ax in fig.axes:
            if _overlap(box, ax.bbox):
                probs.append(f"legend {box.extents.round(1)} covers the data area {ax.bbox.extents.round(1)} of {ax!r}")
        own = {id(t) for t in leg.texts} | {id(leg.get_title())}
        for t in visible_texts(fig):
            if id(t) not in own and _overlap(box, t.get_window_extent(r)):
                probs.append(f"legend {box.extents.round(1)} covers the text {t.get_text()[:40]!r}")
    return probs


def axis_labels(ax: Any) -> list[str]:
    labels = [ax.get_xlabel(), ax.get_ylabel()]
    if getattr(ax, "name", "") == "3d":
        labels.append(ax.get_zlabel())
    return labels


def label_problems(fig: Any, skip: tuple = ()) -> list[str]:
    """Every axes (but those in ``skip``) has x, y (and z) labels, each with a unit in parentheses."""
    probs = []
    for ax in fig.axes:
        if ax in skip or not ax.get_visible() or not ax.axison:
            continue
        for lab in axis_labels(ax):
            if not lab.strip():
                probs.append(f"{ax!r}: an axis has no label")
            elif not any(g.strip() in UNITS for g in re.findall(r"\(([^()]*)\)", lab)):
                probs.append(f"{ax!r}: label {lab!r} names no unit in parentheses")
    return probs


def _undrawn_tick_labels(fig: Any) -> set[int]:
    """ids of the tick labels matplotlib does not draw (their tick lies outside the view interval)."""
    out: set[int] = set()
    for ax in fig.axes:
        for axis in getattr(ax, "_axis_map", {}).values():
            lo, hi = sorted(axis.get_view_interval())
            eps = 1e-9 * max(1.0, abs(lo), abs(hi))
            for tick in axis.get_major_ticks() + axis.get_minor_ticks():
                if not lo - eps <= tick.get_loc() <= hi + eps:
                    out.update(id(t) for t in (tick.label1, tick.label2))
    return out


def visible_texts(fig: Any) -> list[Any]:
    """Every visible, non-empty Text artist the figure draws (titles, labels, ticks, legend, captions)."""
    from matplotlib.text import Text

    undrawn = _undrawn_tick_labels(fig)
    return [
        t
        for t in fig.findobj(Text)
        if t.get_visible()
        and t.get_text().strip()
        and id(t) not in undrawn
        and (t.axes is None or t.axes.get_visible())
    ]


def text_problems(fig: Any, r: Any = None) -> list[str]:
    """Every visible text lies inside the canvas."""
    r = r or renderer_of(fig)
    probs = []
    for t in visible_texts(fig):
        box = t.get_window_extent(r)
        if not _inside(box, fig.bbox):
            probs.append(
                f"text {t.get_text()[:60]!r} at {box.extents.round(1)} leaves the canvas {fig.bbox.extents.round(1)}"
            )
    return probs


def axes_problems(fig: Any, r: Any = None) -> list[str]:
    """Every axes with what it draws around its data (tick labels, axis labels, title) inside the canvas."""
    r = r or renderer_of(fig)
    probs = []
    for ax in fig.axes:
        if not ax.get_visible():
            continue
        box = ax.get_tightbbox(r, bbox_extra_artists=[])
        if box is not None and not _inside(box, fig.bbox, tol=2.0):
            probs.append(f"{ax!r} with its labels {box.extents.round(1)} leaves the canvas {fig.bbox.extents.round(1)}")
    return probs


def layout_problems(fig: Any, legend: bool = True) -> list[str]:
    """All of the above (``legend``: the figure must have a legend)."""
    probs = []
    if legend and not legends(fig):
        probs.append("no legend")
    r = renderer_of(fig)  # drawn once: the checks read the same layout
    return probs + legend_problems(fig, r) + label_problems(fig) + text_problems(fig, r) + axes_problems(fig, r)
