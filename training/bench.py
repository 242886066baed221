"""``radar-avoid bench``: every reactive law, every shipped agent and the shielded policies, side by side.

Policies (names in the table):

* ``law:<name>`` -- every law of :mod:`radar_avoid_gym.baselines` for the env's dimension (``laws_for(dim)``);
* ``agent:<name>`` -- every shipped agent (:func:`~.agents.list_agents`) of that dimension
  (a shipped agent trained with the shield in the loop is a shielded policy: ``shield`` in its json);
* ``shielded:<name>`` -- a shipped unshielded agent whose command passes through eqs. 6-8 at run time;
* ``run:<label>`` -- a training output folder given with ``--run LABEL=DIR`` (and ``shielded-run:``).

Every (policy, field) cell is one call of the evaluation harness
:func:`radar_avoid_gym.evaluation.evaluate` with ``num_envs`` = the cell's episodes (one batched
wave on the native vector env); the cells are spread over ``--workers`` processes.

Fields: the default suite (2D forest from sparse to :data:`DENSE_DENSITY`, wall, urban; 3D village
and mixed at three densities, 16 episodes per cell, 32 on the dense forest, the registered 2000-step
limit); ``--full`` adds densities, fields and episodes (64 per cell); ``--tiny`` is for tests.
Seeds start at :data:`BENCH_SEED_BASE`; training uses seeds ``< 1000`` and evaluation during
training seeds from ``EVAL_SEED_OFFSET`` = 1,000,000 (see :mod:`.train`), so no agent trained
or was selected on them.

The dense forest: :data:`DENSE_DENSITY` = 0.08 trees/m^2 is where the reactive laws break down.
Measured with the harness (16 episodes, seeds 3,000,000+, 2000 steps): the best law (``safe``)
succeeds 94% at 0.04, 44% at 0.06 (``turn`` 38%), 6% at 0.08 and 0% at 0.12; the laws fail by
timing out (stuck in front of the trees), not by collision (``random`` aside). 0.04 was the
previous "dense" level and is not dense for ``safe``.

Writes to ``--out``: ``bench.md`` (the table), ``bench.csv`` (one row per policy and field),
``episodes.csv`` (one row per episode, the harness's columns), ``bench.json``,
``success_vs_density.png`` (matplotlib) and ``.svg``: success against density per policy, for the
2D forest and the 3D mixed field.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Optional, Sequence

BENCH_SEED_BASE = 2_000_000
#: the dense forest's density (trees/m^2): the best reactive law succeeds <= 10% there (module doc)
DENSE_DENSITY = 0.08


@dataclass(frozen=True)
class Case:
    """One field of the suite."""

    label: str
    env_id: str
    kwargs: dict = field(default_factory=dict)
    family: str = ""  #: curve of the density plot ("" = not plotted)
    density: float = math.nan
    seeds: int = 16
    max_steps: Optional[int] = None  #: time limit override (None: the registered 2000 steps)

    @property
    def dim(self) -> int:
        return 2 if "2D" in self.env_id else 3


DENSE_FOREST = "forest-dense"


def suite(kind: str = "default", seeds: Optional[int] = None) -> list[Case]:
    """The benchmark fields: ``tiny`` (tests), ``default`` (<= 5 min on 2 cores), ``full``."""
    E2, E3 = "RadarAvoid2D-v0", "RadarAvoid3D-v0"
    if kind == "tiny":
        s = seeds or 2
        return [
            Case("forest-tiny", E2, {"start": [0.0, 0.0], "goal": [15.0, 0.0], "density": 0.02}, "forest-2D", 0.02, s, 200),
            Case("empty-3D-tiny", E3, {"field": "empty", "start": [0.0, 0.0, 5.0], "goal": [10.0, 0.0, 5.0]}, "", math.nan, s, 200),
        ]
    n = seeds or (16 if kind == "default" else 64)
    nd = seeds or (32 if kind == "default" else 128)
    if kind == "default":
        forest = [0.01, 0.02, 0.04, 0.06, DENSE_DENSITY]
        mixed = [0.5, 1.0, 2.0]
    else:
        forest = [0.005, 0.01, 0.02, 0.03, 0.04, 0.05, 0.06, 0.07, DENSE_DENSITY, 0.1, 0.12]
        mixed = [0.25, 0.5, 1.0, 1.5, 2.0, 3.0]
    cases = []
    for d in forest:
        dense = d == DENSE_DENSITY
        cases.append(Case(DENSE_FOREST if dense else f"forest-{d:g}", E2, {"density": d}, "forest-2D", d, nd if dense else n))
    cases += [
        Case("wall", E2, {"field": "wall"}, "", math.nan, n),
        Case("urban", E2, {"field": "urban"}, "", math.nan, n),
        Case("village-3D", E3, {"field": "village"}, "", math.nan, n),
    ]
    for d in mixed:
        cases.append(Case(f"mixed-3D-{d:g}", E3, {"field": "mixed", "density": d}, "mixed-3D", d, n))
    if kind == "full":
        cases += [Case("wall-gaps", E2, {"field": "wall", "n_gaps": 2}, "", math.nan, n),
                  Case("forest-3D", E3, {"field": "forest", "density": 0.01}, "", math.nan, n),
                  Case("urban-3D", E3, {"field": "urban"}, "", math.nan, n)]
    return cases


# ----------------------------------------------------------------------------------- policies
def policy_names(dim: int, runs: dict[str, str], include_laws: bool = True, include_agents: bool = True) -> list[str]:
    names: list[str] = []
    if include_laws:
        try:
            from radar_avoid_gym.baselines import laws_for

            names += [f"law:{n}" for n in laws_for(dim)]
        except ImportError:
            pass
    if include_agents:
        from .agents import agent_info, list_agents

        for a in list_agents():
            info = agent_info(a)
            if int(info.get("dim", 0)) != dim:
                continue
            names.append(f"agent:{a}")
            if not info.get("shield"):
                names.append(f"shielded:{a}")
    for label, d in runs.items():
        meta = json.loads((Path(d) / "train_meta.json").read_text())
        if ("2D" in meta["env_id"]) == (dim == 2):
            names.append(f"run:{label}")
            if not meta.get("shield"):
                names.append(f"shielded-run:{label}")
    return names


def build_policy(name: str, case: Case, runs: dict[str, str]) -> Any:
    """The policy called ``name``: a law name (the harness builds it for the env), an agent, a shielded one."""
    kind, _, key = name.partition(":")
    if kind == "law":
        return key
    from .agents import load_agent, load_run
    from .envs import env_info
    from .shield import ShieldedPolicy

    if kind in ("agent", "shielded"):
        base = load_agent(key)
    elif kind in ("run", "shielded-run"):
        base = load_run(runs[key])
    else:
        raise ValueError(f"unknown policy {name!r}")
    if kind.startswith("shielded"):
        info = env_info(case.env_id, case.kwargs)
        return ShieldedPolicy(base, info["dim"], info["bins"], info["params"], name=name)
    return base


def case_seeds(case: Case) -> list[int]:
    return [BENCH_SEED_BASE + i for i in range(case.seeds)]


def _job(args: tuple) -> tuple[str, str, list[dict], float]:
    from radar_avoid_gym.evaluation import evaluate, rows_to_dicts

    pname, case, runs, max_batch = args
    try:
        import torch

        torch.set_num_threads(1)
    except Exception:  # noqa: BLE001
        pass
    policy = build_policy(pname, case, runs)
    seeds = case_seeds(case)
    t0 = time.perf_counter()
    rows = evaluate(policy, case.env_id, case.kwargs, seeds=seeds, num_envs=min(len(seeds), max_batch),
                    max_episode_steps=case.max_steps, label=case.label)
    rows = rows_to_dicts(rows)
    for r in rows:
        r.update({"policy": pname, "field": case.label})
    return pname, case.label, rows, time.perf_counter() - t0


# ----------------------------------------------------------------------------------- stats
def wilson(successes: int, n: int, z: float = 1.959964) -> tuple[float, float]:
    """95% Wilson score interval of a binomial proportion."""
    if n == 0:
        return (math.nan, math.nan)
    p = successes / n
    den = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / den
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    return (max(0.0, centre - half), min(1.0, centre + half))


def summarize_cell(rows: list[dict]) -> dict:
    """The harness's :func:`~radar_avoid_gym.evaluation.summarize` plus the Wilson interval, in the table's names."""
    from radar_avoid_gym.evaluation import rows_to_dicts, summarize

    rows = rows_to_dicts(rows)
    s = summarize(rows)
    n = int(s["episodes"])
    k = sum(bool(r["success"]) for r in rows)
    lo, hi = wilson(k, n)
    return {"episodes": n, "success": s["success_rate"], "success_lo": lo, "success_hi": hi,
            "collision": s["collision_rate"], "timeout": s["timeout_rate"],
            "min_clearance_m": s["min_clearance_min"], "mean_min_clearance_m": s["min_clearance_mean"],
            "path_ratio": s["path_ratio_mean"], "time_to_goal_s": s["time_to_goal_mean"],
            "cost": s["sum_cost_mean"], "decision_ms": s["decision_ms_mean"]}


# ----------------------------------------------------------------------------------- run
def bench(out: str, kind: str = "default", seeds: Optional[int] = None, workers: int = 2, runs: Optional[dict] = None,
          include_laws: bool = True, include_agents: bool = True, only: Optional[Sequence[str]] = None,
          batch: int = 64, verbose: bool = True, fields: Optional[Sequence[str]] = None) -> dict:
    """Run the suite; write the files; return ``{"summary": rows, "aim": ..., "wall_s": ...}``.

    ``batch``: the most envs of one harness call (a cell with more episodes runs in waves).
    """
    runs = dict(runs or {})
    cases = suite(kind, seeds)
    if fields:
        cases = [c for c in cases if any(f in c.label for f in fields)]
    jobs = []
    for c in cases:
        for p in policy_names(c.dim, runs, include_laws, include_agents):
            if only and not any(o in p for o in only):
                continue
            jobs.append((p, c, runs, batch))
    # longest first for a better balance over the workers
    jobs.sort(key=lambda j: -(j[1].seeds ** 0.5) * (1.5 if j[1].dim == 3 else 1.0))
    t0 = time.perf_counter()
    results = []
    if workers > 1 and len(jobs) > 1:
        with ProcessPoolExecutor(max_workers=workers) as ex:
            for r in ex.map(_job, jobs):
                results.append(r)
                if verbose:
                    print(f"  {r[0]:28s} {r[1]:16s} {sum(x['success'] for x in r[2])}/{len(r[2])}  ({r[3]:.1f}s)", flush=True)
    else:
        for j in jobs:
            r = _job(j)
            results.append(r)
            if verbose:
                print(f"  {r[0]:28s} {r[1]:16s} {sum(x['success'] for x in r[2])}/{len(r[2])}  ({r[3]:.1f}s)", flush=True)
    wall = time.perf_counter() - t0
    order = {c.label: i for i, c in enumerate(cases)}
    summary, episodes = [], []
    for pname, label, rows, _ in results:
        c = next(c for c in cases if c.label == label)
        s = {"field": label, "env": c.env_id, "density": c.density, "policy": pname, **summarize_cell(rows)}
        summary.append(s)
        episodes.extend(rows)
    summary.sort(key=lambda s: (order[s["field"]], s["policy"]))
    aim = aim_check(summary)
    outp = Path(out)
    outp.mkdir(parents=True, exist_ok=True)
    _write_csv(outp / "bench.csv", summary)
    _write_csv(outp / "episodes.csv", episodes)
    (outp / "bench.md").write_text(markdown(summary, aim, kind, wall, workers, cases))
    (outp / "bench.json").write_text(json.dumps({"summary": summary, "aim": aim, "wall_s": wall, "suite": kind},
                                                indent=2, default=str))
    plot(summary, cases, outp)
    if verbose:
        print((outp / "bench.md").read_text())
    return {"summary": summary, "aim": aim, "wall_s": wall}


def aim_check(summary: list[dict]) -> Optional[dict]:
    """Best learned/shielded vs best law on the dense forest: success gap (points) and collision rates."""
    dense = [s for s in summary if s["field"] == DENSE_FOREST]
    laws = [s for s in dense if s["policy"].startswith("law:")]
    learned = [s for s in dense if not s["policy"].startswith("law:")]
    if not laws or not learned:
        return None
    bl = max(laws, key=lambda s: (s["success"], -s["collision"]))
    ba = max(learned, key=lambda s: (s["success"], -s["collision"]))
    gap = 100 * (ba["success"] - bl["success"])
    return {"best_law": bl["policy"], "best_law_success": bl["success"], "best_law_collision": bl["collision"],
            "best_learned": ba["policy"], "best_learned_success": ba["success"],
            "best_learned_collision": ba["collision"], "gap_points": gap,
            "met": bool(gap >= 10 and ba["collision"] <= bl["collision"])}


def _fmt(v: Any, pct: bool = False, nd: int = 2) -> str:
    if isinstance(v, float) and math.isnan(v):
        return "-"
    return f"{100 * v:.0f}%" if pct else f"{v:.{nd}f}"


def markdown(summary: list[dict], aim: Optional[dict], kind: str, wall: float, workers: int,
             cases: Optional[list[Case]] = None) -> str:
    cases = cases or []
    per_cell = sorted({c.seeds for c in cases})
    limits = sorted({c.max_steps or 2000 for c in cases})
    lines = [f"# radar-avoid bench ({kind} suite)", "",
             f"Episodes per cell: {', '.join(map(str, per_cell))} ({DENSE_FOREST}: "
             f"{next((c.seeds for c in cases if c.label == DENSE_FOREST), '-')}); time limit "
             f"{'/'.join(map(str, limits))} steps (dt 0.05 s). Seeds from {BENCH_SEED_BASE} (never used in training "
             f"or in evaluation during training). Harness: radar_avoid_gym.evaluation.evaluate, batched on the native "
             f"vector env. {wall:.0f} s wall on {workers} worker(s). {DENSE_FOREST} = forest density {DENSE_DENSITY:g} "
             "trees/m^2, where the reactive laws break down.", "",
             "| field | policy | n | success [95% Wilson] | collision | timeout | min clearance (m) | path ratio | "
             "time to goal (s) | cost | decision (ms) |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for s in summary:
        lines.append(
            f"| {s['field']} | {s['policy']} | {s['episodes']} | {_fmt(s['success'], True)} "
            f"[{_fmt(s['success_lo'], True)}, {_fmt(s['success_hi'], True)}] | {_fmt(s['collision'], True)} | "
            f"{_fmt(s['timeout'], True)} | {_fmt(s['min_clearance_m'])} | {_fmt(s['path_ratio'])} | "
            f"{_fmt(s['time_to_goal_s'], nd=1)} | {_fmt(s['cost'], nd=0)} | {_fmt(s['decision_ms'], nd=3)} |")
    lines += ["", "min clearance: the smallest over the episodes (0 after a collision); path ratio and time to goal: "
              "successful episodes; cost: steps with clearance below r_avoid per episode; decision: predict time per "
              "vehicle-step (one batched call for the cell's envs, divided by their number).", ""]
    if aim:
        lines += [f"**Aim (dense forest, {DENSE_FOREST})**: best learned/shielded `{aim['best_learned']}` "
                  f"{100 * aim['best_learned_success']:.0f}% success ({100 * aim['best_learned_collision']:.0f}% collisions) vs best "
                  f"law `{aim['best_law']}` {100 * aim['best_law_success']:.0f}% ({100 * aim['best_law_collision']:.0f}% collisions): "
                  f"{aim['gap_points']:+.0f} points -> aim {'MET' if aim['met'] else 'NOT met'} "
                  "(needs >= +10 points at no higher collision rate).", ""]
    return "\n".join(lines)


def _write_csv(path: Path, rows: list[dict]) -> None:
    if not rows:
        path.write_text("")
        return
    keys: list[str] = []
    for r in rows:
        keys += [k for k in r if k not in keys]
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=keys)
        w.writeheader()
        w.writerows(rows)


_COLORS = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f", "#bcbd22",
           "#17becf", "#000000", "#aa3377"]


def plot(summary: list[dict], cases: list[Case], outp: Path) -> list[Path]:
    """success against density per policy, one panel per family; SVG always, PNG with matplotlib."""
    fams = sorted({c.family for c in cases if c.family})
    panels = []
    for fam in fams:
        labels = {c.label: c.density for c in cases if c.family == fam}
        curves: dict[str, list[tuple[float, float, float, float]]] = {}
        for s in summary:
            if s["field"] in labels:
                curves.setdefault(s["policy"], []).append((labels[s["field"]], s["success"], s["success_lo"], s["success_hi"]))
        panels.append((fam, {k: sorted(v) for k, v in curves.items()}))
    written = []
    if not panels:
        return written
    # ---- SVG (no dependency)
    W, H, pad = 460, 320, 50
    svg = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{W * len(panels)}" height="{H + 20 * 8}" font-family="sans-serif" font-size="11">',
           f'<rect width="100%" height="100%" fill="white"/>']
    for pi, (fam, curves) in enumerate(panels):
        x0 = pi * W
        xs = [p[0] for c in curves.values() for p in c]
        xmin, xmax = (min(xs), max(xs)) if xs else (0, 1)
        if xmax == xmin:
            xmax = xmin + 1
        X = lambda x: x0 + pad + (x - xmin) / (xmax - xmin) * (W - 2 * pad)  # noqa: E731
        Y = lambda y: H - pad + (pad - H + pad) * y  # noqa: E731  (y in [0, 1])
        svg.append(f'<text x="{x0 + W / 2}" y="18" text-anchor="middle" font-size="13">success vs density: {fam}</text>')
        svg.append(f'<line x1="{X(xmin)}" y1="{Y(0)}" x2="{X(xmax)}" y2="{Y(0)}" stroke="black"/>')
        svg.append(f'<line x1="{X(xmin)}" y1="{Y(0)}" x2="{X(xmin)}" y2="{Y(1)}" stroke="black"/>')
        for t in (0, 0.25, 0.5, 0.75, 1.0):
            svg.append(f'<text x="{X(xmin) - 5}" y="{Y(t) + 4}" text-anchor="end">{int(100 * t)}%</text>')
        for x in sorted(set(xs)):
            svg.append(f'<text x="{X(x)}" y="{Y(0) + 14}" text-anchor="middle">{x:g}</text>')
        svg.append(f'<text x="{x0 + W / 2}" y="{H - 12}" text-anchor="middle">density</text>')
        for ci, (name, pts) in enumerate(sorted(curves.items())):
            col = _COLORS[ci % len(_COLORS)]
            d = " ".join(f"{X(x):.1f},{Y(y):.1f}" for x, y, _, _ in pts)
            dash = ' stroke-dasharray="5,3"' if name.startswith("law:") else ""
            svg.append(f'<polyline points="{d}" fill="none" stroke="{col}" stroke-width="2"{dash}/>')
            for x, y, lo, hi in pts:
                svg.append(f'<line x1="{X(x):.1f}" y1="{Y(lo):.1f}" x2="{X(x):.1f}" y2="{Y(hi):.1f}" stroke="{col}" stroke-opacity="0.4"/>')
                svg.append(f'<circle cx="{X(x):.1f}" cy="{Y(y):.1f}" r="3" fill="{col}"/>')
            svg.append(f'<text x="{x0 + pad}" y="{H + 12 + 14 * ci}" fill="{col}">{name}</text>')
    svg.append("</svg>")
    p = outp / "success_vs_density.svg"
    p.write_text("\n".join(svg))
    written.append(p)
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return written
    fig, axes = plt.subplots(1, len(panels), figsize=(6 * len(panels), 4.5), squeeze=False)
    for ax, (fam, curves) in zip(axes[0], panels):
        for name, pts in sorted(curves.items()):
            x = [q[0] for q in pts]
            ax.errorbar(x, [q[1] for q in pts], yerr=[[q[1] - q[2] for q in pts], [q[3] - q[1] for q in pts]],
                        label=name, marker="o", capsize=2, linestyle="--" if name.startswith("law:") else "-")
        ax.set_title(f"success vs density: {fam}")
        ax.set_xlabel("density")
        ax.set_ylabel("success")
        ax.set_ylim(-0.02, 1.02)
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(outp / "success_vs_density.png", dpi=100)
    plt.close(fig)
    written.append(outp / "success_vs_density.png")
    return written


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="radar-avoid bench", description="benchmark reactive laws, shipped agents and the shielded policy")
    p.add_argument("--out", default="out/bench", help="output folder (default out/bench)")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--full", action="store_true", help="the full suite (more densities and seeds; longer)")
    g.add_argument("--tiny", action="store_true", help="a tiny suite (tests)")
    p.add_argument("--seeds", type=int, default=None, help="episodes per field (default: the suite's)")
    p.add_argument("--workers", type=int, default=min(2, os.cpu_count() or 1))
    p.add_argument("--run", action="append", default=[], metavar="LABEL=DIR", help="also bench a training output folder")
    p.add_argument("--no-laws", action="store_true")
    p.add_argument("--no-agents", action="store_true", help="skip the shipped agents")
    p.add_argument("--only", nargs="*", default=None, help="only policies whose name contains one of these")
    p.add_argument("--fields", nargs="*", default=None, help="only fields whose label contains one of these")
    p.add_argument("-q", "--quiet", action="store_true")
    return p


def main(argv: Optional[Sequence[str]] = None) -> int:
    a = build_parser().parse_args(list(sys.argv[1:] if argv is None else argv))
    runs = dict(r.split("=", 1) for r in a.run)
    kind = "full" if a.full else "tiny" if a.tiny else "default"
    bench(a.out, kind, a.seeds, a.workers, runs, not a.no_laws, not a.no_agents, a.only, verbose=not a.quiet, fields=a.fields)
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
