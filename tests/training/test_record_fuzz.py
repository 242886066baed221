"""Property-based fuzz of a run's records read back on resume: checkpoint records, run.json, sessions.json.

Mutations of the records of a real run (a value of the wrong type, a missing or unknown key,
huge integers, NaN and infinities, deep nesting, long lists, unicode, torn or garbled text)
end in a checkpoint skipped with its reason, a ``ValueError`` (``RunMismatchError``,
``ResumeError``, ``RecordError``), or -- sessions.json being accounting only -- entries left out
with a message; never another exception, and never a record accepted that the resume cannot use.
"""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path

import pytest

pytest.importorskip("stable_baselines3")
from hypothesis import HealthCheck, event, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from radar_avoid_gym.jsonio import RecordError  # noqa: E402
from radar_avoid_gym.training import checkpoints as ckp  # noqa: E402
from radar_avoid_gym.training import train  # noqa: E402
from radar_avoid_gym.training.curriculum import Curriculum  # noqa: E402

SETTINGS = settings(
    max_examples=150,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture, HealthCheck.data_too_large],
)
ENV = "RadarAvoid2D-v0"
KWARGS = {"start": [0.0, 0.0], "goal": [8.0, 0.0], "max_episode_steps": 60}
FAST = dict(
    progress_bar=False,
    tensorboard=False,
    eval_freq=64,
    eval_episodes=2,
    checkpoint_freq=64,
    n_envs=2,
    hyperparams={"n_steps": 32, "batch_size": 32, "n_epochs": 1},
    log=lambda *a: None,
)


def _deep(depth: int):
    v: object = 1
    for _ in range(depth):
        v = [v]
    return v


JUNK = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-(2**80), 2**80),
    st.sampled_from([10**30, -1, 0, 1, 2, 99, 2**63]),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([math.nan, math.inf, -math.inf]),
    st.text(max_size=8),
    st.sampled_from(["zz", "", "é💥", "radar-avoid-gym/checkpoint/1", "0" * 64]),
    st.sampled_from(
        [
            [],
            {},
            [1],
            {"stage": 0},
            {"": None},
            _deep(70),
            _deep(300),
            list(range(5000)),
            [[0.0]] * 3,
            {"timesteps": [], "results": [], "ep_lengths": [], "successes": []},
        ]
    ),
)


def mutate(data, value, depth: int = 0):
    """A copy of ``value`` with one node replaced by junk, removed, or given an unknown key."""
    if not isinstance(value, (dict, list)) or not value or data.draw(st.integers(0, 5)) == 0 or depth > 8:
        return data.draw(JUNK)
    value = json.loads(json.dumps(value))
    keys = list(value) if isinstance(value, dict) else list(range(len(value)))
    k = data.draw(st.sampled_from(keys))
    op = data.draw(st.sampled_from(["replace", "descend", "descend", "descend", "remove", "add"]))
    if op == "remove":
        del value[k]
    elif op == "add":
        if isinstance(value, dict):
            value[data.draw(st.sampled_from(["bogus", "stage", "steps", "name"]))] = data.draw(JUNK)
        else:
            value.append(data.draw(JUNK))
    elif op == "descend":
        value[k] = mutate(data, value[k], depth + 1)
    else:
        value[k] = data.draw(JUNK)
    return value


def write_mutated(data, path: Path, value) -> None:
    """The mutated record as JSON, or its text torn, garbled or emptied."""
    text = json.dumps(mutate(data, value))  # (NaN and Infinity are written as Python's json does)
    how = data.draw(st.sampled_from(["json"] * 6 + ["torn", "garbled", "empty", "bytes"]))
    if how == "torn":
        text = text[: data.draw(st.integers(0, max(0, len(text) - 1)))]
    elif how == "garbled":
        i = data.draw(st.integers(0, max(0, len(text) - 1)))
        text = text[:i] + data.draw(st.sampled_from(["\x00", "}", "[", '"', "\\", "é", "NaN"])) + text[i + 1 :]
    elif how == "empty":
        text = ""
    if how == "bytes":
        path.write_bytes(b"\xff\xfe" + text.encode()[:50])
    else:
        path.write_text(text)
    event(f"written as {how}")


@pytest.fixture(scope="module")
def run(tmp_path_factory) -> Path:
    """A run with the curriculum, normalisation and two checkpoints (64 and 128 steps)."""
    out = tmp_path_factory.mktemp("run")
    train.train("ppo", ENV, out=str(out), timesteps=128, seed=0, env_kwargs=KWARGS, curriculum=True, **FAST)
    assert ckp.candidates(out) == [128, 64]
    return out


@pytest.fixture()
def copy(run, tmp_path) -> Path:
    out = tmp_path / "run"
    shutil.copytree(run, out)
    return out


def _shape() -> ckp.RunShape:
    return ckp.RunShape(Curriculum.from_config(train.load_extras(ENV)["curriculum"]).stages)


@pytest.mark.slow
@SETTINGS
@given(data=st.data())
def test_a_mutated_checkpoint_record_is_used_only_when_valid_else_skipped_with_its_reason(data, run, copy):
    p = ckp.paths(copy, 128)["record"]
    original = json.loads(ckp.paths(run, 128)["record"].read_text())  # (the module's run is never changed)
    write_mutated(data, p, original)
    shape = _shape()
    ck, why = ckp.inspect(copy, 128, normalize=True, shape=shape)
    if ck is None:
        event("skipped")
        assert why and len(why.splitlines()) == 1 and len(why) < 3000, why
    else:  # accepted: everything the resume reads is there and in range
        event("accepted")
        rec = ck.record
        ckp.validate_record(rec, 128, True, shape)
        cur = Curriculum(shape.curriculum_stages)
        cur.restore(rec["curriculum"])
        assert 0 <= cur.stage < len(cur.stages)
        ev = rec["evaluations"]
        assert len(ev["results"]) == len(ev["timesteps"]) == len(ev["ep_lengths"])
        assert all(math.isfinite(x) for r in ev["results"] for x in r)
        best = train._best_reward(rec)  # null: no evaluation yet
        assert not math.isnan(best) and best != math.inf
    # resuming takes this checkpoint, or the previous (intact) one, and says why it skipped this one
    found, loaded, skipped = ckp.find_resumable(copy, True, lambda c: "model", shape)
    assert loaded == "model" and found.steps == (128 if ck is not None else 64)
    assert skipped == ([] if ck is not None else [f"128 steps: {why}"])
    p.write_text(json.dumps(original))


@pytest.mark.slow
@SETTINGS
@given(data=st.data())
def test_a_mutated_run_json_is_this_run_or_a_one_line_refusal(data, run, copy):
    identity = ckp.read_identity(run)
    p = copy / "run.json"
    original = json.loads((run / "run.json").read_text())
    write_mutated(data, p, original)
    try:
        got = ckp.read_identity(copy)
    except RecordError as e:
        event("unreadable")
        assert len(str(e).splitlines()) == 1
    else:
        assert isinstance(got, dict)
    for resume in (True, False):
        try:
            ckp.check_identity(copy, identity, resume=resume, force=False)
        except ckp.RunMismatchError as e:
            event(f"refused (resume={resume})")
            assert len(str(e).splitlines()) == 1 and str(copy) in str(e)
        else:  # accepted: it is this run's identity, and resuming is what it is for
            assert resume and ckp.read_identity(copy) == identity
    assert ckp.candidates(copy) == [128, 64]  # a refusal removes nothing
    p.write_text(json.dumps(original))


@SETTINGS
@given(data=st.data())
def test_a_mutated_sessions_json_loses_only_the_bad_entries(data, run, copy):
    p = copy / "sessions.json"
    original = json.loads((run / "sessions.json").read_text())
    write_mutated(data, p, original * 3)
    said: list[str] = []
    sessions = ckp.read_sessions(copy, said.append)
    assert isinstance(sessions, list) and len(sessions) <= 3 * len(original)
    for s in sessions:
        assert set(s) == set(ckp.SESSION_KEYS) and math.isfinite(s["wall_s"]) and s["wall_s"] >= 0
        assert isinstance(s["steps"], int) and not isinstance(s["steps"], bool)
    assert all(len(m.splitlines()) == 1 for m in said)
    try:
        raw = json.loads(p.read_bytes())
    except ValueError:
        raw = None
    if said and not said[0].startswith("ignoring sessions.json entry"):  # the whole file is left out, and said
        assert sessions == [] and len(said) == 1
    else:  # each entry left out is said
        assert isinstance(raw, list) and len(sessions) + len(said) == len(raw)
    p.write_text(json.dumps(original))


def test_a_record_written_before_the_first_evaluation_resumes(run, copy):
    """Strict JSON writes the -inf best reward of a run not yet evaluated as null: that record is valid."""
    p = ckp.paths(copy, 128)["record"]
    rec = json.loads(p.read_text())
    rec["best_mean_reward"] = None
    p.write_text(json.dumps(rec))
    ck, why = ckp.inspect(copy, 128, normalize=True, shape=_shape())
    assert ck is not None, why
    assert train._best_reward(ck.record) == -math.inf
