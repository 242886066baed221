"""The examples of README.md and of the documentation pages run as written, and the README's
tables and links hold.

Every ```python block of README.md and of docs/*.md is executed in a fresh namespace, with a
temporary folder as the working directory. A block preceded (on the line before its fence) by an
HTML comment ``<!-- not-run: reason -->`` is skipped, with that reason. A block that imports an
optional dependency that is not installed is skipped too, naming it.
"""

from __future__ import annotations

import ast
import importlib.util
import re
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
DOCS = ROOT / "docs"

_FENCE = re.compile(r"^```(\w*)\s*$")
_NOT_RUN = re.compile(r"^<!--\s*not-run:\s*(?P<reason>\S.*?)\s*-->$")


@dataclass(frozen=True)
class Block:
    """One fenced code block: its file, the line of its opening fence (1-based), language, code."""

    path: Path
    line: int
    lang: str
    code: str
    not_run: str | None

    @property
    def id(self) -> str:
        return f"{self.path.relative_to(ROOT)}:{self.line}"


def code_blocks(path: Path) -> list[Block]:
    """The fenced blocks of a Markdown file (fences at the start of a line)."""
    lines = path.read_text(encoding="utf-8").splitlines()
    blocks: list[Block] = []
    i = 0
    while i < len(lines):
        m = _FENCE.match(lines[i])
        if m is None:
            i += 1
            continue
        start, lang = i, m.group(1)
        j = i + 1
        while j < len(lines) and lines[j].strip() != "```":
            j += 1
        if j == len(lines):
            raise AssertionError(f"{path}:{start + 1}: unclosed code fence")
        prev = lines[start - 1].strip() if start > 0 else ""
        marker = _NOT_RUN.match(prev)
        blocks.append(
            Block(
                path,
                start + 1,
                lang,
                "\n".join(lines[start + 1 : j]) + "\n",
                marker.group("reason") if marker else None,
            )
        )
        i = j + 1
    return blocks


def python_blocks() -> list[Block]:
    files = [README] + sorted(DOCS.glob("*.md"))
    return [b for f in files for b in code_blocks(f) if b.lang == "python"]


def _missing_imports(code: str) -> list[str]:
    """Top-level packages the code imports that are not installed."""
    roots = set()
    for node in ast.walk(ast.parse(code)):
        if isinstance(node, ast.Import):
            roots.update(a.name.split(".")[0] for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            roots.add(node.module.split(".")[0])
    return sorted(r for r in roots if importlib.util.find_spec(r) is None)


BLOCKS = python_blocks()


def test_the_readme_has_its_examples():
    readme = [b for b in BLOCKS if b.path == README]
    assert len(readme) >= 2, "README.md lost its first examples"
    assert all(b.not_run is None for b in readme), "every Python block of the README runs"


@pytest.mark.slow
@pytest.mark.parametrize("block", BLOCKS, ids=[b.id for b in BLOCKS])
def test_python_block_runs(block: Block, tmp_path, monkeypatch):
    if block.not_run is not None:
        pytest.skip(f"not run: {block.not_run}")
    missing = _missing_imports(block.code)
    if missing:
        pytest.skip(f"needs {', '.join(missing)}")
    monkeypatch.chdir(tmp_path)
    namespace = {"__name__": "__main__"}
    exec(compile(block.code, block.id, "exec"), namespace)  # noqa: S102 (the documentation's own examples)


def test_not_run_markers_carry_a_reason():
    for f in [README] + sorted(DOCS.glob("*.md")):
        for k, line in enumerate(f.read_text(encoding="utf-8").splitlines(), 1):
            if line.strip().startswith("<!--") and "not-run" in line:
                assert _NOT_RUN.match(line.strip()), f"{f.name}:{k}: write <!-- not-run: reason -->"


def test_code_block_parser_reads_markers(tmp_path):
    page = tmp_path / "p.md"
    page.write_text(
        "text\n\n```python\nx = 1\n```\n\n<!-- not-run: needs a cluster -->\n```python\ny = 2\n```\n```bash\nls\n```\n",
        encoding="utf-8",
    )
    blocks = code_blocks(page)
    assert [(b.line, b.lang, b.not_run) for b in blocks] == [
        (3, "python", None),
        (8, "python", "needs a cluster"),
        (11, "bash", None),
    ]
    assert blocks[0].code == "x = 1\n"
    page.write_text("```python\nx = 1\n", encoding="utf-8")
    with pytest.raises(AssertionError, match="unclosed"):
        code_blocks(page)


def test_quickstart_commands_are_the_two_documented_ones():
    bash = [b.code.strip() for b in code_blocks(README) if b.lang == "bash"]
    assert bash[:2] == [
        'python3 -m venv .venv && . .venv/bin/activate && pip install -e ".[train,render]" && radar-avoid bench',
        'python3 -m venv .venv && . .venv/bin/activate && pip install -e ".[test]" && python -m pytest -n auto',
    ]


def _table_rows(text: str, header: str) -> list[list[str]]:
    """The body rows of the Markdown table whose header line starts with ``header``."""
    lines = text.splitlines()
    start = next(k for k, line in enumerate(lines) if line.startswith(header))
    rows = []
    for line in lines[start + 2 :]:
        if not line.startswith("|"):
            break
        rows.append([c.strip() for c in line.strip().strip("|").split("|")])
    return rows


def test_readme_tables_name_the_registered_ids_and_every_field():
    import radar_avoid_gym
    from radar_avoid_gym.fields import FIELD_DIMS

    text = README.read_text(encoding="utf-8")
    ids = [r[0].strip("`") for r in _table_rows(text, "| id |")]
    assert ids == list(radar_avoid_gym.ENV_IDS)
    fields = {r[0].strip("`"): {int(d) for d in r[1].split(",")} for r in _table_rows(text, "| field (`field=`) |")}
    assert fields == {name: set(dims) for name, dims in FIELD_DIMS.items()}


_LINK = re.compile(r"\]\(([^)\s]+)\)")


def test_readme_links_point_at_files_of_the_repository():
    links = _LINK.findall(README.read_text(encoding="utf-8"))
    local = [u for u in links if not re.match(r"^[a-z]+://", u)]
    assert local, "the README links to the documentation pages"
    for url in local:
        target = url.split("#", 1)[0]
        assert not target.startswith(("/", "..")), url
        assert (ROOT / target).is_file(), f"README.md links to {url}, which is not in the repository"
