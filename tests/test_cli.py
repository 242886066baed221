"""The ``radar-avoid`` command line."""

from __future__ import annotations

import json

import pytest

from radar_avoid_gym.cli import build_parser, main


@pytest.mark.slow
def test_demo_flies_the_reactive_laws_and_writes_pictures(tmp_path, capsys):
    assert main(["demo", "--out", str(tmp_path)]) == 0
    rows = json.loads((tmp_path / "demo_metrics.json").read_text())
    assert [r["policy"] for r in rows] == ["safe", "perpendicular", "random"]
    assert [r["scenario"] for r in rows] == ["paper-fig5", "paper-fig8", None]
    assert [r["field"] for r in rows] == [None, None, "crossing"]  # the third: moving obstacles
    assert [r["env"] for r in rows] == ["RadarAvoid2D-v0", "RadarAvoid3D-v0", "RadarAvoid2D-v0"]
    assert len({r["picture"] for r in rows}) == 3
    for r in rows:
        assert r["steps"] > 0 and r["path_length_m"] > 0
        assert r["success"] and not r["collision"]  # the default demo flies to the goal in 2D, 3D and among movers
        assert (tmp_path / r["picture"].split("/")[-1]).stat().st_size > 1000
    assert "RadarAvoid3D-v0" in capsys.readouterr().out


def test_unknown_subcommand_is_an_error():
    with pytest.raises(SystemExit):
        build_parser().parse_args(["fly"])


def test_version(capsys):
    from radar_avoid_gym import __version__

    with pytest.raises(SystemExit) as e:
        main(["--version"])
    assert e.value.code == 0
    assert capsys.readouterr().out.strip() == f"radar-avoid {__version__}"


@pytest.mark.parametrize(
    "argv, needle",
    [
        (["demo", "--law-2d", "nosuchlaw"], "unknown 2D law 'nosuchlaw'; allowed: "),
        (["demo", "--law-3d", "safe"], "unknown 3D law 'safe'"),
        (["demo", "--law-moving", "climb"], "unknown 2D law 'climb'"),
        (["demo", "--seed", "-1"], "expected an integer in [0, "),
        (["train", "--algo", "ppo", "--env", "NoSuchEnv-v0", "--out", "x"], "invalid choice: 'NoSuchEnv-v0'"),
        (
            ["train", "--algo", "ppo", "--env", "RadarAvoid2D-v0", "--out", "x", "--timesteps", "0"],
            "expected an integer in [1, ",
        ),
        (["bench", "--tiny", "--fields", "nothing", "--out", "x"], "'nothing' matches no field"),
        (["bench", "--tiny", "--only", "law:nosuchlaw", "--out", "x"], "matches no policy"),
        (["bench", "--run", "nolabel", "--out", "x"], "expected LABEL=DIR"),
    ],
)
def test_bad_input_is_a_one_line_error(argv, needle, capsys, tmp_path, monkeypatch):
    if argv[0] == "train":
        pytest.importorskip("yaml")  # the train extra
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SystemExit) as e:
        main(argv)
    assert e.value.code == 2
    err = capsys.readouterr().err
    last = err.strip().splitlines()[-1]
    assert "error:" in last and needle in last, err
    assert "Traceback" not in err
    assert not (tmp_path / "x").exists() or not any((tmp_path / "x").iterdir())  # nothing was written


def _parsers():
    from radar_avoid_gym import perf
    from radar_avoid_gym.training import ablation, agents, bench, normstats, sweep, train

    top = build_parser()
    subs = top._subparsers._group_actions[0].choices  # noqa: SLF001
    out = {
        "radar-avoid": top,
        "demo": subs["demo"],
        "figures": subs["figures"],
        "train": train.build_parser(),
        "bench": bench.build_parser(),
        "ablation": ablation.build_parser(),
        "sweep": sweep.build_parser(),
    }
    for name, mod in (("perf", perf), ("ship", agents), ("normstats", normstats)):
        import argparse

        captured = {}
        real = argparse.ArgumentParser.parse_args

        def grab(self, args=None, namespace=None, _name=name):
            captured[_name] = self
            raise SystemExit(0)

        argparse.ArgumentParser.parse_args = grab
        try:
            with pytest.raises(SystemExit):
                mod.main([])
        finally:
            argparse.ArgumentParser.parse_args = real
        out[name] = captured[name]
    return out


def test_help_text_for_every_option_without_rest_markup():
    pytest.importorskip("yaml")  # the train extra
    for name, parser in _parsers().items():
        text = parser.format_help()
        assert "``" not in text and ":mod:" not in text and ":func:" not in text, name
        for action in parser._actions:  # noqa: SLF001
            if action.dest in ("help", "command"):
                continue
            assert action.help and action.help.strip(), (name, action.dest)
