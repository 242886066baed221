"""The project's modules import each other without a cycle.

Every module of ``radar_avoid_gym`` (with ``baselines/`` and ``training/``, installed as
``radar_avoid_gym.baselines`` and ``radar_avoid_gym.training``) is parsed with :mod:`ast`;
every ``import`` / ``from ... import`` of a project module -- at the top of a module and inside
functions, classes or ``try`` blocks alike, relative ones resolved against the importing
module's package -- is an edge of the graph. ``from P import name`` is an edge to the
submodule ``P.name`` when there is one, else to ``P``. A package's ``__init__`` is the node of
the package name; importing ``P.sub`` is an edge to ``P.sub`` only (not to ``P``'s ``__init__``:
Python runs it first, but it finishes before ``P.sub`` starts, so it does not close a cycle
through ``P.sub`` unless ``P``'s ``__init__`` itself imports back, which is its own edge).

A function-local import hides a cycle from Python at import time but not from this test:
the modules must form a layered graph.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
#: package name -> its folder in the repository (pyproject's ``package-dir``)
PACKAGE_DIRS = {
    "radar_avoid_gym": ROOT / "radar_avoid_gym",
    "radar_avoid_gym.baselines": ROOT / "baselines",
    "radar_avoid_gym.training": ROOT / "training",
}


def project_modules() -> dict[str, tuple[Path, bool]]:
    """Module name -> (its file, whether it is a package ``__init__``), over every package folder."""
    mods: dict[str, tuple[Path, bool]] = {}
    for pkg, folder in PACKAGE_DIRS.items():
        for f in sorted(folder.rglob("*.py")):
            rel = f.relative_to(folder)
            if any(part.startswith(".") or part == "__pycache__" for part in rel.parts):
                continue
            parts = list(rel.with_suffix("").parts)
            # a nested folder that is one of the other package dirs is never below another (they are siblings)
            is_pkg = parts[-1] == "__init__"
            if is_pkg:
                parts = parts[:-1]
            name = ".".join([pkg, *parts])
            mods[name] = (f, is_pkg)
    return mods


def _resolve(module: str, is_pkg: bool, level: int, target: str | None) -> str:
    """The absolute name of ``from <level dots><target> import ...`` in ``module``."""
    if level == 0:
        return target or ""
    base = module.split(".") if is_pkg else module.split(".")[:-1]
    if level > 1:
        base = base[: len(base) - (level - 1)]
    return ".".join(base + ([target] if target else []))


def _owner(name: str, mods: dict) -> str | None:
    """The project module ``name`` names, or the nearest enclosing one (``a.b.c`` -> ``a.b`` if ``a.b.c`` is none)."""
    parts = name.split(".")
    while parts:
        cand = ".".join(parts)
        if cand in mods:
            return cand
        parts.pop()
    return None


def import_edges(module: str, path: Path, is_pkg: bool, mods: dict) -> dict[str, int]:
    """The project modules that ``module`` imports anywhere in its file -> the line of the first such import."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    out: dict[str, int] = {}

    def add(target: str | None, line: int) -> None:
        if target is not None and target != module and target not in out:
            out[target] = line

    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.split(".")[0] == "radar_avoid_gym":
                    add(_owner(alias.name, mods), node.lineno)
        elif isinstance(node, ast.ImportFrom):
            base = _resolve(module, is_pkg, node.level, node.module)
            if base.split(".")[0] != "radar_avoid_gym":
                continue
            for alias in node.names:
                sub = f"{base}.{alias.name}"
                add(sub if sub in mods else _owner(base, mods), node.lineno)
    return out


def import_graph() -> dict[str, dict[str, int]]:
    mods = project_modules()
    return {m: import_edges(m, f, is_pkg, mods) for m, (f, is_pkg) in mods.items()}


def find_cycle(graph: dict[str, dict[str, int]]) -> list[str] | None:
    """One cycle of ``graph`` as ``[a, b, ..., a]`` (depth-first search), or None."""
    WHITE, GREY, BLACK = 0, 1, 2
    color = {m: WHITE for m in graph}
    stack: list[str] = []

    def visit(m: str) -> list[str] | None:
        color[m] = GREY
        stack.append(m)
        for n in sorted(graph.get(m, {})):
            if color.get(n, BLACK) == GREY:
                return stack[stack.index(n) :] + [n]
            if color.get(n) == WHITE:
                found = visit(n)
                if found:
                    return found
        stack.pop()
        color[m] = BLACK
        return None

    for m in sorted(graph):
        if color[m] == WHITE:
            found = visit(m)
            if found:
                return found
    return None


def _describe(cycle: list[str], graph: dict[str, dict[str, int]]) -> str:
    mods = project_modules()
    steps = [f"{a} imports {b} ({mods[a][0].relative_to(ROOT)}:{graph[a][b]})" for a, b in zip(cycle, cycle[1:])]
    return "import cycle: " + " -> ".join(cycle) + "\n  " + "\n  ".join(steps)


def test_every_package_folder_is_parsed():
    mods = project_modules()
    for name in (
        "radar_avoid_gym",
        "radar_avoid_gym.training.bench",
        "radar_avoid_gym.training.agents",
        "radar_avoid_gym.baselines.laws",
        "radar_avoid_gym.envs.vector",
        "radar_avoid_gym.cli",
    ):
        assert name in mods, name
    assert len(mods) > 50


def test_edges_include_function_local_and_relative_imports(tmp_path):
    mods = {
        "radar_avoid_gym": None,
        "radar_avoid_gym.training": None,
        "radar_avoid_gym.training.a": None,
        "radar_avoid_gym.training.b": None,
        "radar_avoid_gym.training.c": None,
        "radar_avoid_gym.config": None,
    }
    f = tmp_path / "a.py"
    f.write_text(
        "import os\nfrom . import b\n\ndef f():\n    from .c import thing\n    from ..config import X\n"
        "    import radar_avoid_gym.training.b.missing\n",
        encoding="utf-8",
    )
    edges = import_edges("radar_avoid_gym.training.a", f, False, mods)
    assert edges == {"radar_avoid_gym.training.b": 2, "radar_avoid_gym.training.c": 5, "radar_avoid_gym.config": 6}


def test_find_cycle_finds_and_lists_one():
    assert find_cycle({"a": {"b": 1}, "b": {"c": 1}, "c": {}}) is None
    cyc = find_cycle({"a": {"b": 1}, "b": {"c": 1}, "c": {"a": 1}, "d": {"a": 1}})
    assert cyc is not None and cyc[0] == cyc[-1] and set(cyc) == {"a", "b", "c"}


@pytest.mark.parametrize("seed_cycle", [("radar_avoid_gym.training.agents", "radar_avoid_gym.training.bench")])
def test_a_planted_cycle_is_caught(seed_cycle):
    graph = import_graph()
    a, b = seed_cycle
    graph[a] = dict(graph[a], **{b: 1})
    graph[b] = dict(graph[b], **{a: 1})
    assert find_cycle(graph) is not None


def test_no_import_cycle():
    graph = import_graph()
    cycle = find_cycle(graph)
    assert cycle is None, _describe(cycle, graph)
