"""``radar-avoid sensors``: run (or resume) the sensor study and write its tables and plots.

Writes to ``--out`` (default ``out/sensors``; ``--quick``: ``out/sensors-quick``): ``cells/`` (the
cache of finished cells), ``cells.csv`` (one row per cell), ``sensors.md`` (the generated tables)
and, without ``--docs``, the plots. With ``--docs FILE`` (the full study's default:
``docs/sensors.md``) the generated section of FILE is replaced and the plots go to
``pictures/`` beside it. A rerun reads every finished cell from the cache and computes only the
rest, so an interrupted study resumes where it stopped.
"""

from __future__ import annotations

import argparse
import csv
import io
import sys
import time
from pathlib import Path
from typing import Optional, Sequence

from radar_avoid_gym.argtypes import OneLineParser, int_in, one_line
from radar_avoid_gym.atomic import atomic_write_text, check_writable

from .plan import MAX_EPISODES, MAX_SEED, StudyPlan, make_plan
from .report import markdown, replace_section
from .runner import StudyResult, run_study

__all__ = ["build_parser", "main", "write_outputs", "cells_csv"]

#: the full study's document (relative to the working folder: the repository root)
DEFAULT_DOCS = Path("docs/sensors.md")


def build_parser() -> argparse.ArgumentParser:
    p = OneLineParser(
        prog="radar-avoid sensors",
        description="the sensor study: success and collisions of the reactive laws against radar "
        "field of view, bins and range over forest and 3D mixed-field densities",
    )
    p.add_argument("--quick", action="store_true", help="the small study (seconds to a minute; for CI)")
    p.add_argument("--out", default=None, help="output folder (default out/sensors; --quick: out/sensors-quick)")
    p.add_argument(
        "--episodes", type=int_in(1, MAX_EPISODES), default=None, help="episodes per cell (default 32; --quick: 4)"
    )
    p.add_argument(
        "--seed", type=int_in(0, MAX_SEED - MAX_EPISODES), default=None, help="first episode seed (default 3000000)"
    )
    p.add_argument("--no-agents", action="store_true", help="do not fly the shipped learned agents")
    g = p.add_mutually_exclusive_group()
    g.add_argument(
        "--docs",
        default=None,
        help="Markdown file whose generated section is replaced, plots in pictures/ beside it "
        f"(default {DEFAULT_DOCS} for the full study, none with --quick)",
    )
    g.add_argument("--no-docs", action="store_true", help="write the tables and plots to --out only")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress lines")
    return p


def cells_csv(res: StudyResult) -> str:
    """One CSV row per cell: where, who, which sensor, counts, rates and 95 % Wilson intervals."""
    buf = io.StringIO(newline="")
    w = csv.writer(buf)
    w.writerow(
        [
            "field",
            "density",
            "policy",
            "sensor",
            "range_m",
            "fov_deg",
            "bins",
            "reading",
            "episodes",
            "success",
            "success_lo",
            "success_hi",
            "collision",
            "collision_lo",
            "collision_hi",
            "timeout",
            "wall_s",
        ]
    )
    for r in res.cells:
        c, s = r.cell, r.cell.sensor
        w.writerow(
            [
                c.study_field.name,
                f"{c.density:g}",
                c.policy,
                s.key,
                f"{s.range_m:g}",
                f"{s.fov_deg:g}",
                s.bins,
                s.reading,
                r.n,
                f"{r.success:.4f}",
                *(f"{v:.4f}" for v in r.interval("success")),
                f"{r.collision:.4f}",
                *(f"{v:.4f}" for v in r.interval("collision")),
                f"{r.timeout:.4f}",
                f"{r.wall_s:.2f}",
            ]
        )
    return buf.getvalue()


def write_outputs(res: StudyResult, out: Path, docs: Optional[Path] = None) -> dict[str, Path]:
    """Write ``cells.csv``, ``sensors.md`` and the plots; with ``docs``, its generated section too.

    :raises ValueError: ``docs`` lacks the section markers (nothing is written to it then).
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    pictures_dir = out if docs is None else Path(docs).parent / "pictures"
    text = Path(docs).read_text() if docs is not None else None
    if text is not None:
        replace_section(text, "", str(docs))  # check the markers before any work
    files: dict[str, Path] = {"cells.csv": atomic_write_text(out / "cells.csv", cells_csv(res))}
    try:
        from .plots import write_plots

        plots = write_plots(res, pictures_dir)
    except ImportError as e:  # no matplotlib: the tables still come
        print(f"radar-avoid sensors: no plots ({one_line(e)})", file=sys.stderr)
        plots = {}
    files.update({p.name: p for p in plots.values()})
    rel_to = out if docs is None else Path(docs).parent
    links = {title: p.relative_to(rel_to).as_posix() for title, p in plots.items()}
    section = markdown(res, links)
    files["sensors.md"] = atomic_write_text(out / "sensors.md", section)
    if docs is not None and text is not None:
        files[str(docs)] = atomic_write_text(Path(docs), replace_section(text, section, str(docs)))
    return files


def _plan(args: argparse.Namespace) -> StudyPlan:
    over = {}
    if args.episodes is not None:
        over["episodes"] = args.episodes
    if args.seed is not None:
        over["seed"] = args.seed
    if args.no_agents:
        over["agents"] = ()
    return make_plan("quick" if args.quick else "full", **over)


def main(argv: Optional[Sequence[str]] = None) -> int:
    parser = build_parser()
    args = parser.parse_args(list(sys.argv[1:] if argv is None else argv))
    try:
        plan = _plan(args)
        out = Path(args.out or ("out/sensors-quick" if args.quick else "out/sensors"))
        check_writable(out, "sensors --out")
        docs = None
        if not args.no_docs:
            docs = Path(args.docs) if args.docs else (None if args.quick else DEFAULT_DOCS)
        if docs is not None:
            replace_section(docs.read_text(), "", str(docs))
        t0 = time.perf_counter()
        log = None if args.quiet else (lambda line: print(line, file=sys.stderr, flush=True))
        res = run_study(plan, out / "cells", log=log)
        files = write_outputs(res, out, docs)
    except (ValueError, OSError) as e:
        parser.exit(2, f"{parser.prog}: error: {one_line(e)}\n")
    print(
        f"radar-avoid sensors: {len(res.cells)} cells ({res.computed} computed, {res.reused} from the cache) "
        f"in {time.perf_counter() - t0:.0f} s"
    )
    for name, path in files.items():
        print(f"{name:>28s}: {path}")
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
