"""The field gallery: one top-view picture per generator, drawn by the package's renderer."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("matplotlib")

from radar_avoid_gym.fields import FIELD_DIMS, GENERATORS
from radar_avoid_gym.render.gallery import (
    LAW_BY_DIM,
    gallery_items,
    main,
    render_field,
    write_gallery,
)

ROOT = Path(__file__).resolve().parents[2]


def test_one_item_per_generator_in_its_own_dimension():
    items = gallery_items()
    assert [i.field for i in items] == list(GENERATORS)
    for item in items:
        dim = 2 if 2 in FIELD_DIMS[item.field] else 3
        assert item.env_id == f"RadarAvoid{dim}D-v0" and item.law == LAW_BY_DIM[dim]
        assert item.filename == f"gallery_{item.field}.png"


@pytest.mark.parametrize("fields", [["nowhere"], [], ["forest", "Forest"]])
def test_unknown_or_empty_field_lists_are_refused(fields):
    with pytest.raises(ValueError, match="fields"):
        gallery_items(fields)


@pytest.mark.parametrize(
    "kwargs, name",
    [
        ({"seed": -1}, "seed"),
        ({"seed": 2**32}, "seed"),
        ({"seed": True}, "seed"),
        ({"size_in": 1.0}, "size_in"),
        ({"size_in": float("nan")}, "size_in"),
        ({"dpi": 10}, "dpi"),
        ({"dpi": 100.0}, "dpi"),
    ],
)
def test_bad_parameters_name_themselves(tmp_path, kwargs, name):
    with pytest.raises(ValueError, match=name):
        render_field(gallery_items(["empty"])[0], tmp_path / "x.png", **kwargs)


def test_pictures_are_written_at_the_asked_size(tmp_path):
    from PIL import Image

    rows = write_gallery(tmp_path, ["empty", "village"], seed=0, size_in=3.0, dpi=50)
    assert [r["field"] for r in rows] == ["empty", "village"]
    for r in rows:
        img = np.asarray(Image.open(r["file"]).convert("RGB"))
        assert img.shape == (150, 150, 3)
        assert len(np.unique(img.reshape(-1, 3), axis=0)) > 20  # a drawing, not a blank page
    # the empty field holds no obstacle: the safe law flies straight to the goal
    assert rows[0]["success"] and not rows[0]["collision"]
    assert rows[0]["path_m"] == pytest.approx(np.hypot(100.0, 65.0), rel=0.05)


def test_command_line_reports_a_bad_field(capsys, tmp_path):
    with pytest.raises(SystemExit) as e:
        main(["--out", str(tmp_path), "--fields", "nowhere"])
    assert e.value.code == 2 and "unknown field" in capsys.readouterr().err


def test_the_documentation_shows_every_field():
    page = (ROOT / "docs" / "gallery.md").read_text(encoding="utf-8")
    for item in gallery_items():
        assert (ROOT / "docs" / "pictures" / item.filename).is_file(), item.filename
        assert f"(pictures/{item.filename})" in page, item.field
    assert set(re.findall(r"pictures/gallery_(\w+)\.png", page)) == set(GENERATORS)
