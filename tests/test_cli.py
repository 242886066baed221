"""The ``radar-avoid`` command line."""

from __future__ import annotations

import json

import pytest

from radar_avoid_gym.cli import build_parser, main


def test_demo_flies_the_reactive_laws_and_writes_pictures(tmp_path, capsys):
    assert main(["demo", "--out", str(tmp_path)]) == 0
    rows = json.loads((tmp_path / "demo_metrics.json").read_text())
    assert [r["policy"] for r in rows] == ["random", "perpendicular"]
    assert [r["scenario"] for r in rows] == ["paper-fig5", "paper-fig8"]
    assert {r["env"] for r in rows} == {"RadarAvoid2D-v0", "RadarAvoid3D-v0"}
    for r in rows:
        assert r["steps"] > 0 and r["path_length_m"] > 0
        assert r["success"] and not r["collision"]  # the default demo flies to the goal in 2D and 3D
        assert (tmp_path / r["picture"].split("/")[-1]).stat().st_size > 1000
    assert "RadarAvoid3D-v0" in capsys.readouterr().out


def test_unknown_subcommand_is_an_error():
    with pytest.raises(SystemExit):
        build_parser().parse_args(["fly"])
