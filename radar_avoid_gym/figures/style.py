"""How every plot of :mod:`radar_avoid_gym.figures` and the bench looks: one style per policy, axes, legend.

* :func:`policy_style` -- a deterministic map from a policy name to a colour, a marker and a line
  style, the same in every plot. A reactive law (``"turn"``, or the bench's ``"law:turn"``) has its
  own colour and marker (:data:`radar_avoid_gym.render.style.POLICY_COLORS` / ``POLICY_MARKERS``),
  solid for the paper's laws and dashed for the project's variants; a law at another control period
  (``"law:turn@dt=0.01"``) keeps the law's colour with another marker and a dotted line. A learned
  policy (``agent:``, ``run:``) takes a colour of its network's name (never a law's colour) and a
  marker and line per wrapper (``shielded:`` dash-dot, ``memshield:`` dash-dot-dot).
  :func:`policy_styles` gives the styles of one plot's policies and moves a policy whose colour and
  marker another one of the plot already has to the next free marker, so no two policies of a plot
  share both.
* :func:`new_figure` (constrained layout), :func:`legend_right` (one legend right of every panel,
  inside the figure, outside every axes), :func:`percent_axis`, :func:`value_ticks`,
  :func:`spread_positions` (small horizontal offsets of curves drawn at the same x) and
  :func:`coinciding` (curves equal at every point, named in the legend).
"""

from __future__ import annotations

import itertools
import math
import textwrap
import zlib
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from radar_avoid_gym.render import style as render_style

__all__ = [
    "PERCENT_LABEL",
    "WILSON_NOTE",
    "PolicyStyle",
    "coinciding",
    "coinciding_note",
    "legend_right",
    "new_figure",
    "note_handle",
    "percent_axis",
    "policy_style",
    "policy_styles",
    "spread_positions",
    "value_ticks",
    "with_header",
]

#: Legend entry explaining the error bars of a rate.
WILSON_NOTE = "bars: 95 % Wilson interval"
#: The y label of every success-rate axis.
PERCENT_LABEL = "success (%)"
#: Line style of a law run at another control period than the env's.
SETTING_LINESTYLE = ":"
#: Marker and line style per wrapper of a learned policy (bench names ``<kind>:<name>``).
KIND_MARKERS = {"agent": "h", "run": "h", "shielded": "p", "shielded-run": "p", "memshield": "d", "memshield-run": "d"}
KIND_LINESTYLES: Mapping[str, Any] = {
    "agent": "-",
    "run": "-",
    "shielded": "-.",
    "shielded-run": "-.",
    "memshield": (0, (5, 1.5, 1, 1.5, 1, 1.5)),
    "memshield-run": (0, (5, 1.5, 1, 1.5, 1, 1.5)),
}
_LEARNED_MARKERS = ("h", "p", "d", "H")


@dataclass(frozen=True)
class PolicyStyle:
    """The look of one policy's curve: matplotlib colour, marker code and line style."""

    color: str
    marker: str
    linestyle: str | tuple

    def plot_kwargs(self) -> dict[str, Any]:
        """Keyword arguments of ``ax.plot`` / ``ax.errorbar`` (colour, marker, line style)."""
        return {"color": self.color, "marker": self.marker, "ls": self.linestyle}


def _stable_index(text: str, n: int) -> int:
    """A platform- and run-independent index in ``0..n-1`` from ``text`` (CRC-32, not ``hash``)."""
    return zlib.crc32(text.encode("utf-8")) % n


def _law_info(name: str) -> bool | None:
    """Whether reactive law ``name`` is one of the paper's (True), a variant (False), or no law (None)."""
    from radar_avoid_gym.baselines import LAWS

    info = LAWS.get(name)
    if info is None:
        return True if name in render_style.POLICY_COLORS else None
    return bool(info.paper)


def _law_style(law: str) -> tuple[str, str]:
    colors = render_style.POLICY_COLORS
    color = (
        colors.get(law) or render_style.OTHER_POLICY_COLORS[_stable_index(law, len(render_style.OTHER_POLICY_COLORS))]
    )
    marker = render_style.POLICY_MARKERS.get(law) or render_style.MARKERS[_stable_index(law, len(render_style.MARKERS))]
    return color, marker


def _is_law(name: str) -> bool:
    """Whether ``name`` is a reactive law (``turn``, ``law:turn``, ``law:turn@dt=0.01``)."""
    kind, sep, rest = name.partition(":")
    if not sep:
        rest = name
    elif kind != "law":
        return False
    return _law_info(rest.partition("@")[0]) is not None


def policy_style(name: str) -> PolicyStyle:
    """The style of policy ``name`` in every plot (see the module docstring).

    Accepts the figures' law names (``"random"``) and the bench's names (``"law:random"``,
    ``"law:random@dt=0.01"``, ``"agent:ppo-mix-2d"``, ``"shielded:..."``, ``"memshield:..."``,
    ``"run:LABEL"``); any other string gets a colour and marker of its own from a stable hash.

    :raises ValueError: an empty name.
    """
    if not isinstance(name, str) or not name:
        raise ValueError(f"policy name must be a non-empty string, got {name!r:.80}")
    kind, sep, rest = name.partition(":")
    if not sep:
        kind, rest = "", name
    base, at, setting = rest.partition("@")
    if kind in ("", "law"):
        paper = _law_info(base)
        if paper is not None:
            color, marker = _law_style(base)
            if at:  # the same law at another setting: its colour, another marker, dotted
                i = render_style.MARKERS.index(marker) if marker in render_style.MARKERS else 0
                step = 1 + _stable_index(setting, len(render_style.MARKERS) - 1)
                return PolicyStyle(
                    color, render_style.MARKERS[(i + step) % len(render_style.MARKERS)], SETTING_LINESTYLE
                )
            return PolicyStyle(color, marker, "-" if paper else render_style.VARIANT_LINESTYLE)
    palette = render_style.OTHER_POLICY_COLORS
    color = palette[_stable_index(base, len(palette))]
    marker = KIND_MARKERS.get(kind) or _LEARNED_MARKERS[_stable_index(name, len(_LEARNED_MARKERS))]
    return PolicyStyle(color, marker, KIND_LINESTYLES.get(kind, "-") if not at else SETTING_LINESTYLE)


def _network(name: str) -> str:
    """The name of the network behind a learned policy (``memshield:ppo-mix-2d`` -> ``ppo-mix-2d``)."""
    _, sep, rest = name.partition(":")
    return (rest if sep else name).partition("@")[0]


def policy_styles(names: Iterable[str]) -> dict[str, PolicyStyle]:
    """The styles of one plot's policies: :func:`policy_style` of each, and no two sharing colour and marker.

    The reactive laws keep their own styles (they never collide). The other policies keep one
    colour per network (``agent:X``, ``shielded:X`` and ``memshield:X`` share X's colour); networks
    whose colours clash take the next free colour of
    :data:`~radar_avoid_gym.render.style.OTHER_POLICY_COLORS`, in sorted order. A policy whose
    colour and marker are still taken moves to the next free marker (then colour). The result
    does not depend on the order of ``names``.
    """
    unique = sorted(set(names), key=lambda n: (not _is_law(n), n))
    palette = render_style.OTHER_POLICY_COLORS
    network_color: dict[str, str] = {}
    for n in unique:
        if _is_law(n) or _network(n) in network_color:
            continue
        want = policy_style(n).color
        taken = set(network_color.values())
        if want in taken and len(taken) < len(palette):
            i = palette.index(want) if want in palette else 0
            want = next(
                palette[(i + k) % len(palette)]
                for k in range(1, len(palette))
                if palette[(i + k) % len(palette)] not in taken
            )
        network_color[_network(n)] = want
    out: dict[str, PolicyStyle] = {}
    used: set[tuple[str, str]] = set()
    markers = render_style.MARKERS
    colors = list(dict.fromkeys([*palette, *render_style.POLICY_COLORS.values()]))
    for n in unique:
        st = policy_style(n)
        if not _is_law(n):
            st = PolicyStyle(network_color[_network(n)], st.marker, st.linestyle)
        if (st.color, st.marker) in used:
            start = markers.index(st.marker) if st.marker in markers else 0
            cands = [(st.color, markers[(start + k) % len(markers)]) for k in range(1, len(markers))]
            cands += [(c, m) for c in colors if c != st.color for m in markers]
            color, marker = next(c for c in cands if c not in used)
            st = PolicyStyle(color, marker, st.linestyle)
        used.add((st.color, st.marker))
        out[n] = st
    return out


# ----------------------------------------------------------------------------- figures and axes
def new_figure(
    width: float, height: float, ncols: int = 1, projection: str | None = None, dpi: float = 110.0
) -> tuple[Any, list[Any]]:
    """A figure (inches, constrained layout, Agg canvas; no pyplot) with ``ncols`` axes in one row."""
    from radar_avoid_gym.render._backend import require_matplotlib

    require_matplotlib()
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    for pname, v in (("width", width), ("height", height)):
        if not (isinstance(v, (int, float)) and math.isfinite(v) and 1.0 <= v <= 60.0):
            raise ValueError(f"figure {pname} must be in [1, 60] inches, got {v!r}")
    if not isinstance(ncols, int) or not 1 <= ncols <= 12:
        raise ValueError(f"ncols must be an integer in [1, 12], got {ncols!r}")
    fig = Figure(figsize=(width, height), dpi=dpi, layout="constrained")
    FigureCanvasAgg(fig)
    axes = [fig.add_subplot(1, ncols, i + 1, projection=projection) for i in range(ncols)]
    return fig, axes


def note_handle() -> Any:
    """An invisible legend handle, for a legend line that is a note (error bars, coinciding curves)."""
    from matplotlib.lines import Line2D

    return Line2D([], [], ls="none", marker="none")


def legend_right(
    fig: Any,
    axes: Sequence[Any],
    notes: Sequence[str] = (),
    fontsize: float = 8.0,
    title: str | None = None,
    wrap: int = 46,
    by_policy: bool = False,
) -> Any:
    """One legend (the union of the panels' labels, then ``notes``) right of every panel.

    Placed by the constrained layout outside every axes and inside the figure, so it covers no
    data and is never cut. Notes longer than ``wrap`` characters are wrapped. ``by_policy``: the
    labels are policy names, listed laws first, then by name.
    """
    handles, labels = [], []
    for ax in axes:
        for h, lab in zip(*ax.get_legend_handles_labels()):
            if lab and not lab.startswith("_") and lab not in labels:
                handles.append(h)
                labels.append(lab)
    if by_policy:
        order = sorted(range(len(labels)), key=lambda i: (not _is_law(labels[i]), labels[i]))
        handles, labels = [handles[i] for i in order], [labels[i] for i in order]
    for note in notes:
        handles.append(note_handle())
        labels.append(textwrap.fill(note, wrap))
    ncol = 1 if len(labels) <= 26 else 2
    return fig.legend(
        handles,
        labels,
        loc="outside right upper",
        fontsize=fontsize,
        ncol=ncol,
        title=title,
        title_fontsize=fontsize,
        frameon=False,
        handlelength=2.6,
    )


def percent_axis(ax: Any, label: str = PERCENT_LABEL) -> None:
    """A y axis of rates in percent: 0..100 with a small margin, ticks every 20 %."""
    ax.set_ylim(-4.0, 104.0)
    ax.set_yticks([0, 20, 40, 60, 80, 100])
    ax.set_ylabel(label)


def _fmt(v: float) -> str:
    return f"{v:.4g}"


def value_ticks(ax: Any, values: Sequence[float], log: bool = True) -> None:
    """x ticks at exactly ``values`` (the grid of a study), labelled with at most 4 significant digits."""
    from matplotlib.ticker import (
        FixedFormatter,
        FixedLocator,
        NullFormatter,
        NullLocator,
    )

    vals = sorted({float(v) for v in values})
    if log:
        ax.set_xscale("log")
    ax.xaxis.set_major_locator(FixedLocator(vals))
    ax.xaxis.set_major_formatter(FixedFormatter([_fmt(v) for v in vals]))
    ax.xaxis.set_minor_locator(NullLocator())
    ax.xaxis.set_minor_formatter(NullFormatter())
    if vals:
        lo, hi = vals[0], vals[-1]
        if log and lo > 0:
            f = (hi / lo) ** 0.1 if hi > lo else 1.3
            ax.set_xlim(lo / f, hi * f)
        else:
            pad = 0.1 * (hi - lo) if hi > lo else max(abs(lo) * 0.1, 0.5)
            ax.set_xlim(lo - pad, hi + pad)


def spread_positions(xs: Sequence[float], k: int, n: int, log: bool = True, width: float = 0.2) -> list[float]:
    """The x positions of curve ``k`` of ``n`` drawn at the same ``xs``: each moved by a small offset.

    The offsets span ``width`` of the smallest gap between neighbouring x values (in log x for
    ``log``), centred on the true x, so curves that coincide stay visible side by side and no
    curve leaves its x value's neighbourhood.
    """
    if n <= 1 or not xs:
        return [float(x) for x in xs]
    vals = sorted({float(x) for x in xs})
    if log:
        logs = [math.log10(v) for v in vals]
        gap = min((b - a for a, b in itertools.pairwise(logs)), default=0.3)
        step = width * gap / n
        return [float(x) * 10.0 ** (step * (k - (n - 1) / 2.0)) for x in xs]
    gap = min((b - a for a, b in itertools.pairwise(vals)), default=max(abs(vals[0]), 1.0))
    step = width * gap / n
    return [float(x) + step * (k - (n - 1) / 2.0) for x in xs]


def coinciding(curves: Mapping[str, tuple[Sequence[float], Sequence[float]]], tol: float = 1e-9) -> list[list[str]]:
    """Groups (two or more names, in the given order) of curves with the same x values and equal y at each."""
    names = list(curves)
    groups: list[list[str]] = []
    seen: set[str] = set()
    for i, a in enumerate(names):
        if a in seen:
            continue
        xa, ya = curves[a]
        group = [a]
        for b in names[i + 1 :]:
            xb, yb = curves[b]
            if (
                b not in seen
                and len(xa) == len(xb)
                and len(xa) > 0
                and list(xa) == list(xb)
                and all((math.isnan(p) and math.isnan(q)) or abs(p - q) <= tol for p, q in zip(ya, yb))
            ):
                group.append(b)
        if len(group) > 1:
            seen.update(group)
            groups.append(group)
    return groups


#: The legend line that introduces the notes of :func:`coinciding_note`.
COINCIDING_HEADER = "equal at every point (drawn side by side):"


def coinciding_note(panel: str, groups: Sequence[Sequence[str]]) -> list[str]:
    """Legend notes naming the curves of ``panel`` that coincide (drawn side by side)."""
    return [f"{panel}: {' = '.join(g)}" for g in groups]


def with_header(notes: Sequence[str]) -> list[str]:
    """``notes`` of coinciding curves under :data:`COINCIDING_HEADER` (nothing when there are none)."""
    return [COINCIDING_HEADER, *notes] if notes else []
