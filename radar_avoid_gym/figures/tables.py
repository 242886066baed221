"""The study tables: rows per study cell (:func:`_group`, :func:`_wall_table`), CSV and markdown.

Rates in the markdown tables are whole percentages, as in the plots and the bench's tables.
"""

from __future__ import annotations

import csv
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from radar_avoid_gym.evaluation import EpisodeResult, Trajectory
from radar_avoid_gym.figures.claims import _rate, bootstrap_median
from radar_avoid_gym.figures.theory import V_MIN, cycle_speed, rest_extent
from radar_avoid_gym.stats import wilson

__all__ = ["density_markdown"]


# ---------------------------------------------------------------------------- tables
def _group(results: Mapping[str, tuple[list[EpisodeResult], list[Trajectory]]], prefix: str) -> list[dict[str, Any]]:
    """One row per study cell of ``prefix`` (``density2``, ``density3``, ``rate``): rates in [0, 1] with the
    Wilson interval of the success rate, the median minimum clearance (m) of the episodes without a
    collision with its 95 % bootstrap interval, the median path ratio of the successes."""
    out = []
    for key, (rows, _) in results.items():
        parts = key.split("|")
        if parts[0] != prefix:
            continue
        ok = [r for r in rows if r.success]
        k = sum(r.success for r in rows)
        lo, hi = wilson(k, len(rows))
        clear = [r.min_clearance for r in rows if not r.collision]
        clear_lo, clear_hi = bootstrap_median(clear)
        out.append(
            {
                "study": prefix,
                "kind": parts[1] if prefix.startswith("density") else "",
                "law": parts[2] if prefix.startswith("density") else parts[1],
                "x": float(parts[-1]),
                "episodes": len(rows),
                "success_rate": k / len(rows),
                "success_lo": lo,
                "success_hi": hi,
                "collision_rate": _rate(rows, "collision"),
                "timeout_rate": _rate(rows, "timeout"),
                "min_clearance_median": float(np.median(clear)) if clear else float("nan"),
                "min_clearance_lo": clear_lo,
                "min_clearance_hi": clear_hi,
                "path_ratio_median": float(np.median([r.path_ratio for r in ok])) if ok else float("nan"),
            }
        )
    return sorted(out, key=lambda d: (d["kind"], d["law"], d["x"]))


def _wall_table(results: Mapping[str, tuple[list[EpisodeResult], list[Trajectory]]]) -> list[dict[str, Any]]:
    out = []
    for key, (rows, _) in results.items():
        parts = key.split("|")
        if parts[0] != "wall":
            continue
        r = rows[0]
        beta, e = float(parts[2]), float(parts[3])
        out.append(
            {
                "law": parts[1],
                "bearing_deg": beta,
                "extent_m": e,
                "success": r.success,
                "collision": r.collision,
                "timeout": r.timeout,
                "time_s": r.time_s,
                "min_clearance": r.min_clearance,
                "predicted_pass": e < rest_extent(beta, 50.0),
            }
        )
    return sorted(out, key=lambda d: (d["law"], d["bearing_deg"], d["extent_m"]))


def _write_csv(path: Path, dicts: Sequence[Mapping[str, Any]]) -> None:
    if not dicts:
        path.write_text("")
        return
    with path.open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(dicts[0]))
        w.writeheader()
        for d in dicts:
            w.writerow(d)


def _grid_markdown(rows: Sequence[Mapping[str, Any]], xname: str, cell: Any, group: str = "law") -> str:
    xs = sorted({r["x"] for r in rows})
    groups = list(dict.fromkeys(r[group] if group == "law" else (r["kind"], r["law"]) for r in rows))
    lines = [
        f"| {'law' if group == 'law' else 'field, law'} | " + " | ".join(f"{xname} {x:g}" for x in xs) + " |",
        "|---|" + "---|" * len(xs),
    ]
    for gname in groups:
        cells = []
        for x in xs:
            m = [r for r in rows if r["x"] == x and (r[group] if group == "law" else (r["kind"], r["law"])) == gname]
            cells.append(cell(m[0]) if m else "-")
        label = gname if isinstance(gname, str) else f"{gname[0]}, {gname[1]}"
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def _rates_markdown(rates: Sequence[Mapping[str, Any]], h_tau: float = 0.5) -> str:
    dts = sorted({r["x"] for r in rates})
    head = ["| dt (s) | h = dt/tau_v | cycle speed s (m/s) | s vs v_min |", "|---|---|---|---|"]
    for dt in dts:
        s = cycle_speed(dt, h_tau)
        head.append(f"| {dt:g} | {dt / h_tau:.3f} | {s:.3f} | {'above' if s > V_MIN else 'below'} |")
    fmt = lambda m: f"{_pct(m['success_rate'])} / {_pct(m['collision_rate'])} / {m['min_clearance_median']:.2f}"
    return (
        "\n".join(head)
        + "\n\nsuccess (%) / collisions (%) / median min clearance (m), forest of 0.25 m trees:\n\n"
        + _grid_markdown(rates, "dt", fmt)
    )


def _wall_markdown(wall: Sequence[Mapping[str, Any]]) -> str:
    out = []
    for law in dict.fromkeys(r["law"] for r in wall):
        rows = [r for r in wall if r["law"] == law]
        es = sorted({r["extent_m"] for r in rows})
        bs = sorted({r["bearing_deg"] for r in rows})
        out.append(
            f"**{law}**: outcome per goal bearing beta (deg, rows) and wall extent past the crossing E (m, columns); "
            f"S = success, R = at rest / time-out, C = collision; (p) = the rest-point bound predicts a pass "
            f"(E < E*(beta)):\n"
        )
        out.append("| beta \\ E | " + " | ".join(f"{e:g}" for e in es) + " | E* (m) |")
        out.append("|---|" + "---|" * (len(es) + 1))
        for b in bs:
            cells = []
            for e in es:
                m = [r for r in rows if r["bearing_deg"] == b and r["extent_m"] == e]
                if not m:
                    cells.append("-")
                    continue
                r = m[0]
                mark = "S" if r["success"] else ("C" if r["collision"] else "R")
                cells.append(mark + (" (p)" if r["predicted_pass"] else ""))
            out.append(f"| {b:g} | " + " | ".join(cells) + f" | {rest_extent(b, 50.0):.1f} |")
        out.append("")
    return "\n".join(out) + "\n"


def _pct(rate: float) -> str:
    """A rate in [0, 1] as a whole percentage (``-`` for NaN)."""
    return "-" if not np.isfinite(rate) else f"{100.0 * rate:.0f} %"


def density_markdown(density2: Sequence[Mapping[str, Any]], density3: Sequence[Mapping[str, Any]]) -> str:
    """``density.md``: success (%) with its 95 % Wilson interval per law against the density."""
    fmt = lambda m: f"{_pct(m['success_rate'])} [{100 * m['success_lo']:.0f}, {100 * m['success_hi']:.0f}]"
    return (
        "### 2D success (%, 95 % Wilson interval) against forest density (trees/m^2), dt 0.01 s\n\n"
        + _grid_markdown(density2, "", fmt, group="kind")
        + "\n### 3D success (%, 95 % Wilson interval) against the mixed density scale "
        "(1 = the generator's reference counts per m^2), dt 0.01 s\n\n" + _grid_markdown(density3, "", fmt)
    )
