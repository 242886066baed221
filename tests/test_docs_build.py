"""The documentation site builds with ``mkdocs build --strict`` (warnings are errors).

Skipped, naming what is missing, when the ``docs`` extra (mkdocs, its Material theme,
mkdocstrings-python) is not installed: ``pip install -e ".[docs]"``.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow
pytest.importorskip("mkdocs", reason='the docs extra is not installed (pip install -e ".[docs]")')
pytest.importorskip("material", reason="the MkDocs Material theme is not installed (the docs extra)")
pytest.importorskip("mkdocstrings_handlers.python", reason="mkdocstrings-python is not installed (the docs extra)")

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def site(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("site")
    env = dict(os.environ, NO_MKDOCS_2_WARNING="1")
    proc = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(out)],
        check=False,
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, f"mkdocs build --strict failed:\n{proc.stdout}\n{proc.stderr}"
    return out


def test_strict_build_writes_every_page(site: Path):
    for page in (
        "index.html",
        "envs/index.html",
        "gallery/index.html",
        "training/index.html",
        "benchmark/index.html",
        "bench/index.html",
        "ablation/index.html",
        "paper/index.html",
        "ray/index.html",
        "changelog/index.html",
        "reference/envs/index.html",
    ):
        assert (site / page).is_file(), page


def test_api_reference_is_generated_from_the_docstrings(site: Path):
    envs = (site / "reference" / "envs" / "index.html").read_text(encoding="utf-8")
    assert "RadarAvoid2DEnv" in envs and "Action Space" in envs
    laws = (site / "reference" / "baselines" / "index.html").read_text(encoding="utf-8")
    assert "radar_avoid_gym.baselines.laws" in laws
    training = (site / "reference" / "training" / "index.html").read_text(encoding="utf-8")
    assert "load_run" in training


def test_changelog_page_includes_the_changelog(site: Path):
    first = next(
        line for line in (ROOT / "CHANGELOG.md").read_text(encoding="utf-8").splitlines() if line.startswith("## ")
    )
    assert first[3:].strip() in (site / "changelog" / "index.html").read_text(encoding="utf-8")


def test_gallery_pictures_are_part_of_the_site(site: Path):
    from radar_avoid_gym.fields import GENERATORS

    for name in GENERATORS:
        assert (site / "pictures" / f"gallery_{name}.png").is_file(), name
