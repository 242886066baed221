"""``radar-avoid guarantees``: the falsification search of the stated guarantee conditions.

Runs every (law, dim, envelope, rep) cell into ``--out`` (cached: a rerun skips finished cells),
prints the envelope table, saves the worst collision outside of each law as a replayable JSON
file (``--out``/counterexamples, and ``--counterexamples DIR``) with a picture each
(``--pictures DIR``: ``guarantee_<law>_<d>d.png``), and with ``--docs PATH`` writes the table
into that document's generated section. ``--address`` runs the pending cells on Ray (the ``ray``
extra; imported only then). Deterministic under ``--seed``.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Optional, Sequence

from radar_avoid_gym.argtypes import OneLineParser, int_in, one_line
from radar_avoid_gym.atomic import atomic_write_json, atomic_write_text

__all__ = ["main", "build_parser"]


def build_parser() -> OneLineParser:
    from .search import LAW_CELLS

    p = OneLineParser(
        prog="radar-avoid guarantees",
        description="search for collisions inside and outside the reactive laws' guarantee conditions",
    )
    p.add_argument("--out", default="out/guarantees", help="results folder (default out/guarantees; cached, resumable)")
    p.add_argument("--seed", type=int_in(0, 2**32 - 1), default=0, help="search seed (default 0)")
    p.add_argument("--quick", action="store_true", help="a few episodes per cell (for CI; the same as --size quick)")
    p.add_argument(
        "--size",
        choices=("quick", "standard", "full"),
        default="full",
        help="search size (default full: 102,400 episodes per law inside; standard: a quarter of it, "
        "the same cells as full's first quarter)",
    )
    p.add_argument(
        "--laws",
        nargs="+",
        default=None,
        choices=sorted({law for law, _ in LAW_CELLS}),
        help="only these laws (default all)",
    )
    p.add_argument(
        "--address",
        default=None,
        help="run the cells on Ray: local, auto, HOST:PORT or ray://HOST:PORT (needs the ray extra)",
    )
    p.add_argument("--docs", default=None, metavar="MD", help="write the table into this document's generated section")
    p.add_argument(
        "--pictures", default=None, metavar="DIR", help="draw each counterexample to DIR/guarantee_<law>_<d>d.png"
    )
    p.add_argument(
        "--counterexamples", default=None, metavar="DIR", help="also copy the counterexample JSON files to DIR"
    )
    return p


def main(argv: Optional[Sequence[str]] = None) -> int:
    parser = build_parser()
    a = parser.parse_args(list(sys.argv[1:] if argv is None else argv))
    try:
        return _run(a)
    except (ValueError, OSError, ImportError) as e:
        parser.exit(2, f"radar-avoid guarantees: error: {one_line(e)}\n")


def _run(a) -> int:
    from . import runner
    from .search import SIZES

    size_name = "quick" if a.quick else a.size
    out = Path(a.out)
    records = runner.run(out, SIZES[size_name], a.seed, a.laws, a.address)
    rows = runner.table_rows(records)
    table = runner.table_markdown(rows, size_name, a.seed)
    print(table)
    atomic_write_text(out / "table.md", table)
    atomic_write_json(
        out / "results.json",
        {"size": size_name, "seed": a.seed, "rows": rows, "summary": runner.summary(rows)},
        indent=1,
    )
    paths = runner.write_counterexamples(records, out / "counterexamples")
    if a.counterexamples:
        runner.write_counterexamples(records, Path(a.counterexamples))
    for p in paths:
        rec = runner.load_counterexample(p)
        line = f"counterexample: {p}"
        if a.pictures:
            Path(a.pictures).mkdir(parents=True, exist_ok=True)
            png = Path(a.pictures) / f"guarantee_{rec['law']}_{rec['dim']}d.png"
            o = runner.picture(rec, png)
            line += f" -> {png} ({'collision' if o.collision[0] else 'NO COLLISION on replay'})"
        print(line)
    if a.docs:
        runner.write_doc_table(Path(a.docs), table)
        print(f"table written to {a.docs}")
    inside = runner.summary(rows)["inside_collisions"]
    if inside:
        print(f"{inside} collisions inside a stated envelope: the condition is wrong", file=sys.stderr)
        return 1
    return 0
