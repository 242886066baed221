"""Running the search: a cached, resumable results folder, local or on Ray, and its reports.

Layout of the results folder ``OUT`` (every file written atomically, :mod:`radar_avoid_gym.atomic`):

* ``cells/<law>-<d>d-<envelope>-<rep>.json``: one finished cell (:func:`.search.run_cell`). A rerun
  skips every cell whose file holds the same spec (law, dim, envelope, rep, seed, size, env
  configuration, format); a missing, unreadable or different one is run again.
* ``counterexamples/<law>_<d>d.json``: the worst collision found outside for each law
  (:func:`.search.counterexample_record`), replayable with :func:`replay`.
* ``table.md``, ``results.json``: the envelope table and its rows.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any, Callable, Iterable, Optional

import numpy as np

from radar_avoid_gym.atomic import atomic_write_json, atomic_write_text, check_writable

from .envelope import CONDITIONS
from .family import FieldFamily
from .fields import BallField
from .rollout import Outcome, replay_env
from .search import FORMAT, LAW_CELLS, OUTSIDE, Size, cell_name, cell_specs, counterexample_record, run_cell

__all__ = [
    "run",
    "table_rows",
    "table_markdown",
    "write_doc_table",
    "replay",
    "load_counterexample",
    "picture",
    "DOC_START",
    "DOC_END",
]

DOC_START = "<!-- guarantees-table:start (written by `radar-avoid guarantees --docs`) -->"
DOC_END = "<!-- guarantees-table:end -->"


def _cached(path: Path, spec: dict) -> Optional[dict]:
    try:
        rec = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    if not isinstance(rec, dict) or rec.get("format") != FORMAT or rec.get("spec") != spec:
        return None
    return rec


def run(
    out: Path,
    size: Size,
    seed: int,
    laws: Optional[list[str]] = None,
    address: Optional[str] = None,
    log: Callable[[str], None] = print,
    job: Callable[[dict], dict] = run_cell,
) -> list[dict]:
    """Run (or read back) every cell of the search into ``out/cells`` and return the cell records.

    :param address: a Ray address (``local``, ``auto``, ``HOST:PORT``): the pending cells run as Ray
        tasks; None runs them here one after the other.
    :param job: the cell function (:func:`.search.run_cell`).
    """
    out = Path(out)
    check_writable(out, "results folder")
    cells_dir = out / "cells"
    cells_dir.mkdir(exist_ok=True)
    specs = cell_specs(size, seed, laws)
    records: dict[str, dict] = {}
    pending = []
    for spec in specs:
        rec = _cached(cells_dir / f"{cell_name(spec)}.json", spec)
        if rec is None:
            pending.append(spec)
        else:
            records[cell_name(spec)] = rec
    log(f"{len(specs)} cells: {len(records)} cached, {len(pending)} to run")

    def done(rec: dict) -> None:
        name = cell_name(rec["spec"])
        atomic_write_json(cells_dir / f"{name}.json", rec, root=out)
        records[name] = rec
        log(
            f"  {name}: {rec['episodes']} episodes, {rec['collisions']} collisions, worst clearance "
            f"{_m(rec['worst_clearance'])}, {rec['episodes_per_s'] or 0:.0f} episodes/s"
        )

    if pending and address is not None:
        from radar_avoid_gym.training.raysupport import init_ray, require_ray

        ray = require_ray("radar-avoid guarantees --address")
        started = init_ray(address, what="radar-avoid guarantees --address")
        try:
            remote = ray.remote(num_cpus=1)(job)
            refs = [remote.remote(spec) for spec in pending]
            while refs:
                ready, refs = ray.wait(refs, num_returns=1)
                done(ray.get(ready[0]))
        finally:
            if started:
                ray.shutdown()
    else:
        for spec in pending:
            done(job(spec))
    return [records[cell_name(s)] for s in specs]


def _m(v: Optional[float]) -> str:
    if v is None or not math.isfinite(v):
        return "-"
    return f"{v:.3f} m" if abs(v) >= 1e-3 else f"{v:.1e} m"


def table_rows(records: Iterable[dict]) -> list[dict]:
    """One row per (law, dim): episodes, collisions and worst clearance inside and outside."""
    rows: dict[tuple[str, int], dict] = {}
    for rec in records:
        spec = rec["spec"]
        key = (spec["law"], int(spec["dim"]))
        row = rows.setdefault(
            key,
            {
                "law": key[0],
                "dim": key[1],
                "condition": spec["condition"],
                "inside_episodes": 0,
                "inside_collisions": 0,
                "inside_worst": None,
                "outside_episodes": 0,
                "outside_collisions": 0,
                "outside_worst": None,
                "outside_what": OUTSIDE[spec["condition"]][2],
                "wall_s": 0.0,
            },
        )
        side = spec["envelope"]
        row[f"{side}_episodes"] += rec["episodes"]
        row[f"{side}_collisions"] += rec["collisions"]
        w = rec["worst_clearance"]
        if w is not None and (row[f"{side}_worst"] is None or w < row[f"{side}_worst"]):
            row[f"{side}_worst"] = w
        row["wall_s"] += rec["wall_s"]
    order = {lc: i for i, lc in enumerate(LAW_CELLS)}
    return sorted(rows.values(), key=lambda r: order[(r["law"], r["dim"])])


def table_markdown(rows: list[dict], size_name: str, seed: int) -> str:
    """The envelope table (Markdown) with a line on its size and speed."""
    lines = [
        "| law | dim | condition | episodes inside | collisions inside | worst clearance inside | "
        "outside: what is dropped | episodes outside | collisions outside |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| `{r['law']}` | {r['dim']}D | {r['condition']}: {CONDITIONS[r['condition']].summary} | "
            f"{r['inside_episodes']:,} | {r['inside_collisions']} | {_m(r['inside_worst'])} | "
            f"{r['outside_what']} | {r['outside_episodes']:,} | {r['outside_collisions']} |"
        )
    episodes = sum(r["inside_episodes"] + r["outside_episodes"] for r in rows)
    wall = sum(r["wall_s"] for r in rows)
    rate = f"{episodes / wall:.0f}" if wall > 0 else "-"
    lines += [
        "",
        f"Size `{size_name}`, seed {seed}: {episodes:,} episodes in {wall:.0f} s of cell time "
        f"({rate} episodes/s on one core). Worst clearance: the least clearance over the episodes "
        "that did not collide.",
    ]
    return "\n".join(lines) + "\n"


def write_doc_table(doc: Path, table: str) -> None:
    """Replace the marked generated section of ``doc`` by ``table`` (atomic write).

    :raises ValueError: the document lacks the markers.
    """
    text = Path(doc).read_text()
    a, b = text.find(DOC_START), text.find(DOC_END)
    if a < 0 or b < a:
        raise ValueError(f"{doc} has no generated section: add the lines {DOC_START!r} and {DOC_END!r}")
    atomic_write_text(doc, text[: a + len(DOC_START)] + "\n\n" + table + "\n" + text[b:])


def write_counterexamples(records: Iterable[dict], folder: Path) -> list[Path]:
    """The worst collision outside of each (law, dim) as ``folder/<law>_<d>d.json``; returns the paths."""
    best: dict[tuple[str, int], tuple[float, dict]] = {}
    for rec in records:
        spec = rec["spec"]
        if spec["envelope"] != "outside" or not rec["counterexamples"]:
            continue
        key = (spec["law"], int(spec["dim"]))
        c = counterexample_record(rec, 0)
        if key not in best:
            best[key] = (0.0, c)
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for (law, dim), (_, c) in sorted(best.items()):
        p = folder / f"{law}_{dim}d.json"
        atomic_write_json(p, c, indent=1)
        paths.append(p)
    return paths


def load_counterexample(path: Path) -> dict:
    """A counterexample record, checked: the law, the env configuration and the field are valid, and
    the stored parameters decode to the stored field (``ValueError`` naming what is wrong)."""
    rec = json.loads(Path(path).read_text())
    for key in ("law", "dim", "env_kwargs", "max_flight_time", "family", "params", "episode_seed", "field"):
        if key not in rec:
            raise ValueError(f"{path}: counterexample lacks {key!r}")
    field = BallField.from_dict(rec["field"])
    family = FieldFamily(int(rec["family"]["dim"]), int(rec["family"]["n_obstacles"]))
    decoded = family.decode(np.asarray(rec["params"], dtype=float))
    for name in ("centers", "radii", "start", "goal"):
        if not np.allclose(getattr(decoded, name), getattr(field, name), rtol=0.0, atol=1e-9):
            raise ValueError(f"{path}: the parameters do not decode to the stored field ({name} differs)")
    return rec


def replay(rec: dict, record: bool = False) -> tuple[Outcome, Optional[dict]]:
    """Fly a counterexample again through the public env (:func:`.rollout.replay_env`)."""
    return replay_env(
        rec["law"],
        BallField.from_dict(rec["field"]),
        int(rec["episode_seed"]),
        rec["env_kwargs"],
        float(rec["max_flight_time"]),
        record=record,
    )


def picture(rec: dict, path: Path) -> Outcome:
    """Replay ``rec`` and draw its path with the project's renderer to ``path`` (PNG)."""
    from radar_avoid_gym.render import RenderFrame, render_rgb, save_png

    out, trace = replay(rec, record=True)
    assert trace is not None
    cfg = trace["config"]
    field = BallField.from_dict(rec["field"])
    what = "collision" if out.collision[0] else "no collision"
    t = int(out.steps[0]) * cfg.vehicle.dt
    title = f"{rec['law']} {rec['dim']}D, outside {rec['condition']}: {what} after {t:.1f} s (dt {cfg.vehicle.dt:g} s)"
    frame = RenderFrame(
        dim=field.dim,
        shapes=field.world().shapes,
        ground=field.dim == 3,
        position=trace["positions"][-1],
        velocity=trace["velocities"][-1],
        radar_axis=trace["axes"][-1],
        radar_ranges=trace["ranges"][-1],
        radar_range=cfg.radar.range,
        radar_fov_deg=cfg.radar.fov_deg,
        goal=field.goal,
        start=field.start,
        trail=trace["positions"],
        goal_radius=cfg.task.goal_radius,
        vehicle_radius=cfg.vehicle.radius,
        title=title,
    )
    save_png(render_rgb(frame, width=1000 if field.dim == 3 else 800, height=700), path)
    return out


def summary(rows: list[dict]) -> dict[str, Any]:
    """Totals of the table: episodes inside and outside, collisions inside (must be 0), outside."""
    return {
        "inside_episodes": sum(r["inside_episodes"] for r in rows),
        "inside_collisions": sum(r["inside_collisions"] for r in rows),
        "outside_episodes": sum(r["outside_episodes"] for r in rows),
        "outside_collisions": sum(r["outside_collisions"] for r in rows),
    }
