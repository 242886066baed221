"""Plots of the sensor study (PNG, drawn on an Agg canvas; the ``render`` extra's matplotlib).

* ``sensors_<field>.png``: success and collision rate (percent) against density, one column per
  law, one line per highlighted sensor (:func:`.report.highlight_sensors`; the paper's dashed, on top);
* ``sensors_sweeps_<field>.png``: success rate against each swept parameter (cone width in deg,
  bins, range in m), one row per law, one line per density.

Error bars are the 95 % Wilson interval of the cell's episodes. Legends sit below the panels,
outside the data area. Files are written atomically.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Sequence

from radar_avoid_gym.atomic import atomic_save

from .plan import Sensor, StudyField
from .report import PARAMETERS, highlight_sensors
from .runner import StudyResult

__all__ = ["plot_density", "plot_sweeps", "write_plots"]

#: one colour per highlighted sensor, in the order of :func:`.report.highlight_sensors`
SENSOR_COLORS = ("#000000", "#ff7f0e", "#d62728", "#17becf", "#1f77b4", "#bcbd22", "#2ca02c", "#9467bd")
#: one marker per highlighted sensor (lines that coincide stay visible)
SENSOR_MARKERS = ("o", "v", "^", "s", "D", "<", ">", "P")


def _figure(width: float, height: float, rows: int, cols: int) -> tuple[Any, list[list[Any]]]:
    from radar_avoid_gym.render._backend import require_matplotlib

    require_matplotlib()
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height))
    FigureCanvasAgg(fig)
    axes = [[fig.add_subplot(rows, cols, i * cols + j + 1) for j in range(cols)] for i in range(rows)]
    return fig, axes


def _percent_axis(ax: Any, label: str) -> None:
    from matplotlib.ticker import PercentFormatter

    ax.set_ylim(-0.04, 1.04)
    ax.yaxis.set_major_formatter(PercentFormatter(1.0, decimals=0))
    ax.set_ylabel(label)
    ax.grid(alpha=0.3)


def _bars(r: Any, column: str) -> tuple[float, float, float]:
    rate = r.count(column) / r.n
    lo, hi = r.interval(column)
    return rate, max(0.0, rate - lo), max(0.0, hi - rate)


def _legend_below(fig: Any, axes: Sequence[Any], ncol: int) -> None:
    handles, labels = [], []
    for ax in axes:
        for h, lab in zip(*ax.get_legend_handles_labels()):
            if lab not in labels:
                handles.append(h)
                labels.append(lab)
    fig.legend(handles, labels, loc="upper center", bbox_to_anchor=(0.5, 0.0), ncol=ncol, fontsize=8, frameon=False)


def _save(fig: Any, path: Path) -> Path:
    return atomic_save(path, lambda buf: fig.savefig(buf, format="png", dpi=100, bbox_inches="tight"))


def plot_density(res: StudyResult, f: StudyField, densities: Sequence[float], path: Path) -> Path:
    """Success (top row) and collision rate (bottom row) against density, a column per law."""
    plan = res.plan
    laws = plan.laws(f.dim)
    fig, axes = _figure(3.6 * max(1, len(laws)) + 0.6, 6.4, 2, max(1, len(laws)))
    sensors = highlight_sensors(plan)
    for j, law in enumerate(laws):
        for i, column in enumerate(("success", "collision")):
            ax = axes[i][j]
            for k, (label, s) in enumerate(sensors):
                pts = [(d, res.find(f.name, d, f"law:{law}", s)) for d in densities]
                pts = [(d, r) for d, r in pts if r is not None]
                if not pts:
                    continue
                vals = [_bars(r, column) for _, r in pts]
                ax.errorbar(
                    [d for d, _ in pts],
                    [v[0] for v in vals],
                    yerr=[[v[1] for v in vals], [v[2] for v in vals]],
                    marker=SENSOR_MARKERS[k % len(SENSOR_MARKERS)],
                    ms=4,
                    lw=1.4,
                    capsize=2,
                    color=SENSOR_COLORS[k % len(SENSOR_COLORS)],
                    label=label,
                    ls="--" if k == 0 else "-",
                    zorder=3 if k == 0 else 2,
                )
            _percent_axis(ax, f"{column} rate" if j == 0 else "")
            short = f.density_unit.split(" (")[0]  # "trees/m^2", "density scale" (its meaning in the title)
            ax.set_xlabel((short if short.startswith("density") else f"density ({short})") if i == 1 else "")
            if i == 0:
                ax.set_title(law, fontsize=10)
    fig.suptitle(
        f"{f.name}: success and collisions against density ({f.density_unit}) per sensor "
        f"({plan.episodes} episodes per point; bars: 95 % Wilson interval)",
        fontsize=10,
    )
    fig.tight_layout(rect=(0.0, 0.0, 1.0, 0.97))  # room for the title
    _legend_below(fig, [a for row in axes for a in row], ncol=min(4, len(sensors)))
    return _save(fig, path)


def plot_sweeps(res: StudyResult, f: StudyField, densities: Sequence[float], path: Path) -> Path:
    """Success against each swept parameter, a row per law and a line per density."""
    from matplotlib import colormaps

    plan = res.plan
    laws = plan.laws(f.dim)
    fig, axes = _figure(12.0, 2.6 * max(1, len(laws)) + 0.6, max(1, len(laws)), len(PARAMETERS))
    cmap = colormaps["viridis"]
    for i, law in enumerate(laws):
        for j, (p, name, attr, unit) in enumerate(PARAMETERS):
            ax = axes[i][j]
            sweep: Sequence[Sensor] = plan.sweep(p)
            for k, d in enumerate(densities):
                pts = [(getattr(s, attr), res.find(f.name, d, f"law:{law}", s)) for s in sweep]
                pts = [(x, r) for x, r in pts if r is not None]
                if not pts:
                    continue
                vals = [_bars(r, "success") for _, r in pts]
                ax.errorbar(
                    [x for x, _ in pts],
                    [v[0] for v in vals],
                    yerr=[[v[1] for v in vals], [v[2] for v in vals]],
                    marker="o",
                    ms=3.5,
                    lw=1.3,
                    capsize=2,
                    color=cmap(k / max(1, len(densities) - 1) * 0.9),
                    label=f"density {d:g}",
                )
            ax.axvline(
                getattr(plan.base, attr), color="grey", ls=":", lw=1.0, label=f"paper sensor ({plan.base.label})"
            )
            _percent_axis(ax, f"{law}\nsuccess rate" if j == 0 else "")
            unit_text = {"deg": "field of view (deg)", "bins": "angular bins", "m": "radar range (m)"}[unit]
            ax.set_xlabel(unit_text if i == len(laws) - 1 else "")
            if p == "bins":
                ax.set_xticks(sorted({s.bins for s in sweep}))
            if i == 0:
                ax.set_title(f"{name} (others as the paper's)", fontsize=10)
    fig.suptitle(
        f"{f.name}: success against one sensor parameter at a time; density in {f.density_unit} "
        f"({plan.episodes} episodes per point; bars: 95 % Wilson interval)",
        fontsize=10,
    )
    fig.tight_layout(rect=(0.0, 0.0, 1.0, 0.97))  # room for the title
    _legend_below(fig, [a for row in axes for a in row], ncol=min(6, len(densities) + 1))
    return _save(fig, path)


def write_plots(res: StudyResult, folder: Path) -> dict[str, Path]:
    """Both plots of every field family into ``folder``; returns ``{title: path}``."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    out: dict[str, Path] = {}
    for f, densities in res.plan.fields():
        short = f.field
        out[f"{f.name}: success and collisions against density"] = plot_density(
            res, f, densities, folder / f"sensors_{short}.png"
        )
        out[f"{f.name}: success against each sensor parameter"] = plot_sweeps(
            res, f, densities, folder / f"sensors_sweeps_{short}.png"
        )
    return out
