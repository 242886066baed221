"""``radar-avoid ablation``: a tiny run builds the table; a rerun trains and evaluates nothing."""

from __future__ import annotations

import json
import math

import pytest

pytest.importorskip("stable_baselines3")
pytest.importorskip("sb3_contrib")

from radar_avoid_gym.training import ablation as abl  # noqa: E402
from radar_avoid_gym.training.bench import BENCH_SEED_BASE, cell_path, suite, wilson  # noqa: E402
from radar_avoid_gym.training.train import load_hyperparams  # noqa: E402

BUDGET = 1500
EPISODES = 2
FIELD = "forest-tiny"
# the shipped rows, with fewer EvalCallback episodes during training, and PPO with shorter rollouts so
# that one fits in the budget (n_steps 64 x 16 envs), to keep the test short
TABLE = {
    "ppo": abl.VARIANTS["ppo"] + " --eval-episodes 2 --hyperparams n_steps:64",
    "sac-fs4": abl.VARIANTS["sac-fs4"] + " --eval-episodes 2",
}


def outcome(rows):
    """What a cell decides (seeded episodes); not its timing (decision_ms) nor NaN-valued means."""
    keys = (
        "field",
        "variant",
        "mode",
        "policy",
        "episodes",
        "success",
        "success_lo",
        "success_hi",
        "collision",
        "timeout",
        "train_wall_s",
        "n_envs",
    )
    return [tuple(r[k] for k in keys) for r in rows]


def run(out, **kw):
    return abl.ablation(
        str(out),
        fields=[FIELD],
        variants=list(TABLE),
        timesteps=BUDGET,
        episodes=EPISODES,
        suite_kind="tiny",
        verbose=False,
        table=TABLE,
        **kw,
    )


@pytest.fixture(scope="module")
def first(tmp_path_factory):
    out = tmp_path_factory.mktemp("ablation")
    return out, run(out)


@pytest.mark.slow
def test_the_table_has_one_row_per_variant_and_evaluation(first):
    out, res = first
    rows = res["rows"]
    assert [(r["variant"], r["mode"]) for r in rows] == [
        ("ppo", "agent"),
        ("ppo", "memshield"),
        ("sac-fs4", "agent"),
        ("sac-fs4", "memshield"),
    ]
    assert {r["field"] for r in rows} == {FIELD}
    by = {(r["variant"], r["mode"]): r for r in rows}
    assert by[("ppo", "agent")]["algo"] == "ppo" and by[("sac-fs4", "agent")]["algo"] == "sac"
    assert by[("ppo", "agent")]["memory"] == "none" and by[("sac-fs4", "memshield")]["memory"] == "frame stack 4"
    assert {r["shield"] for r in rows if r["mode"] == "agent"} == {"none"}
    assert {r["shield"] for r in rows if r["mode"] == "memshield"} == {"memory shield"}
    # the bench's policies (run: / memshield-run:) on the bench's held-out seeds
    assert {r["policy"] for r in rows} == {"run:ppo", "memshield-run:ppo", "run:sac-fs4", "memshield-run:sac-fs4"}
    for path in (out / "cells").glob("*.json"):
        cell = json.loads(path.read_text())
        assert [e["seed"] for e in cell["rows"]] == [BENCH_SEED_BASE + i for i in range(EPISODES)]
    assert res["cells_done"] == res["cells_total"] == 4 and res["runs_done"] == res["runs_total"] == 2


def test_each_cell_has_its_wilson_interval(first):
    out, res = first
    for r in res["rows"]:
        assert r["episodes"] == EPISODES
        k = round(r["success"] * EPISODES)
        lo, hi = wilson(k, EPISODES)
        assert math.isclose(r["success_lo"], lo) and math.isclose(r["success_hi"], hi)
        assert 0.0 <= r["success_lo"] <= r["success"] <= r["success_hi"] <= 1.0 and r["success_hi"] > r["success_lo"]
        assert math.isclose(r["success"] + r["collision"] + r["timeout"], 1.0)


def test_runs_are_recorded_at_equal_budgets(first):
    out, res = first
    recs = {r["variant"]: r for r in res["runs"]}
    assert set(recs) == set(TABLE)
    for v, rec in recs.items():
        assert rec["budget"] == BUDGET and rec["timesteps"] >= BUDGET and rec["seed"] == 0
        assert rec["train_wall_s"] > 0 and rec["field"] == FIELD
        assert rec["n_envs"] == load_hyperparams(rec["algo"], "RadarAvoid2D-v0")["n_envs"]
        assert rec["command"].startswith("radar-avoid train " + TABLE[v])
        assert "--no-curriculum" in rec["args"] and f"--timesteps {BUDGET}" in " ".join(rec["args"])
        assert rec["env_kwargs"] == next(c.kwargs for c in suite("tiny") if c.label == FIELD)
    assert recs["sac-fs4"]["frame_stack"] == 4 and recs["ppo"]["frame_stack"] == 0
    # every row carries its run's wall time and n_envs
    for r in res["rows"]:
        assert r["train_wall_s"] == recs[r["variant"]]["train_wall_s"] and r["n_envs"] == recs[r["variant"]]["n_envs"]


def test_the_files_hold_the_table(first):
    out, res = first
    md = (out / "ablation.md").read_text()
    table = [line for line in md.splitlines() if line.startswith(f"| {FIELD} |")]
    assert len(table) == 4
    assert sum("| sac-fs4 | sac | frame stack 4 |" in line for line in table) == 2
    assert f"Budget {BUDGET:,} env steps" in md and "Partial" not in md
    assert f"{BENCH_SEED_BASE:,}..{BENCH_SEED_BASE + EPISODES - 1:,}" in md
    data = json.loads((out / "ablation.json").read_text())
    assert data["budget"] == BUDGET and len(data["rows"]) == 4 and len(data["runs"]) == 2


def test_a_rerun_trains_and_evaluates_nothing(first, monkeypatch):
    out, res = first
    from radar_avoid_gym.training import train as train_mod

    def no_training(argv):
        raise AssertionError(f"a rerun trained: {argv}")

    monkeypatch.setattr(train_mod, "main", no_training)
    again = run(out)
    assert again["trained"] == [] and again["evaluated"] == []
    assert outcome(again["rows"]) == outcome(res["rows"])
    # a lost cell (a kill between the run and its evaluation) is evaluated again, alone
    victim = abl.cell_job(
        next(
            r
            for r in abl.plan([FIELD], list(TABLE), BUDGET, EPISODES, suite_kind="tiny", table=TABLE)[1]
            if r.variant == "sac-fs4"
        ),
        "memshield",
        out,
    )
    cell_path(out, victim).unlink()
    partial = run(out)
    assert (
        partial["trained"] == [] and len(partial["evaluated"]) == 1 and partial["evaluated"][0].endswith(":memshield")
    )
    assert outcome(partial["rows"]) == outcome(res["rows"])  # seeded episodes: the same cell again


@pytest.mark.parametrize(
    "kw, needle",
    [
        ({"variants": ["nope"]}, "--variants: 'nope' is no variant"),
        ({"fields": ["nope"]}, "--fields: 'nope' is no field"),
        ({"timesteps": 0}, "--timesteps must be an integer in .1, 10_000_000_000., got 0"),
        ({"timesteps": 10**11}, "--timesteps must be an integer in .1, 10_000_000_000., got 100000000000"),
        ({"episodes": 0}, "--episodes must be an integer in .1, 10000., got 0"),
        ({"threads": 10**6}, "--threads must be an integer in .1, 256., got 1000000"),
        (
            {"table": {"bad": "--algo ppo --hyperparams gamma:2"}, "variants": ["bad"]},
            "--variants: variant 'bad' .* hyperparameter 'gamma' must be a finite number in",
        ),
        ({"table": {"bad": "--algo nope"}, "variants": ["bad"]}, "--variants: variant 'bad'"),
        ({"table": {"bad": "--algo ppo --timesteps 5"}, "variants": ["bad"]}, "which the ablation sets for every row"),
    ],
)
def test_bad_input_names_the_parameter(tmp_path, kw, needle):
    args = {"fields": ["forest-dense"], "variants": ["ppo"], **kw}
    with pytest.raises(ValueError, match=needle.replace("(", r"\(")):
        abl.ablation(str(tmp_path), verbose=False, **args)
    assert not (tmp_path / "runs").exists()  # refused before any work


@pytest.mark.parametrize(
    "argv, needle",
    [
        (["--variants", "nope"], "--variants: 'nope' is no variant"),
        (["--fields", "forest"], "--fields: 'forest' is no field"),
        (["--timesteps", "0"], "--timesteps: expected an integer in [1, 10_000_000_000], got '0'"),
        (["--episodes", "1e9"], "--episodes: expected an integer in [1, 10000], got '1e9'"),
        (["--threads", "-1"], "--threads: expected an integer in [1, 256], got '-1'"),
    ],
)
def test_the_cli_subcommand_gives_one_line_errors(tmp_path, capsys, argv, needle):
    from radar_avoid_gym.cli import main

    with pytest.raises(SystemExit) as e:
        main(["ablation", "--out", str(tmp_path), *argv])
    assert e.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert needle in err[-1] and "Traceback" not in "\n".join(err)


def test_help_names_every_option_and_every_variant():
    parser = abl.build_parser()
    text = parser.format_help()
    assert "``" not in text and ":mod:" not in text
    for action in parser._actions:  # noqa: SLF001
        if action.dest != "help":
            assert action.help and action.help.strip(), action.dest
    for v in abl.VARIANTS:
        assert v in text


@pytest.mark.parametrize("linked", [abl.RUNS_DIR, abl.CELLS_DIR])
def test_a_planted_folder_link_is_refused_before_anything_trains(tmp_path, linked):
    from radar_avoid_gym.atomic import UnsafePathError

    out, elsewhere = tmp_path / "out", tmp_path / "elsewhere"
    out.mkdir()
    elsewhere.mkdir()
    (out / linked).symlink_to(elsewhere, target_is_directory=True)
    with pytest.raises(UnsafePathError, match="link"):
        run(out)
    assert list(elsewhere.iterdir()) == []


def test_a_planted_run_folder_link_is_refused(tmp_path):
    from radar_avoid_gym.atomic import UnsafePathError

    out, elsewhere = tmp_path / "out", tmp_path / "elsewhere"
    (out / abl.RUNS_DIR).mkdir(parents=True)
    elsewhere.mkdir()
    _, runs = abl.plan([FIELD], list(TABLE), BUDGET, EPISODES, 0, "tiny", TABLE)
    runs[0].dir(out).symlink_to(elsewhere, target_is_directory=True)
    with pytest.raises(UnsafePathError):
        abl.train_run(runs[0], out, fresh=False)
    assert list(elsewhere.iterdir()) == []


def test_default_variants_are_named_rows_and_the_others_are_asked_for():
    assert set(abl.DEFAULT_VARIANTS) < set(abl.VARIANTS)
    assert list(abl.select_variants(None)) == list(abl.DEFAULT_VARIANTS)
    assert abl.select_variants(["ppo-fs8"]) == {"ppo-fs8": "--algo ppo --frame-stack 8"}
    with pytest.raises(ValueError, match="ppo-fs9"):
        abl.select_variants(["ppo-fs9"])
