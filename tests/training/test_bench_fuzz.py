"""Property-based fuzz of the bench's command line and of the records it reads back (hypothesis).

* argv lists built from the parser's real options and junk values: a normal parse, or
  ``SystemExit(2)`` with a one-line ``error:`` message -- never another exception (no bench runs);
* mutations of a valid finished cell and of a valid result set (wrong types, missing and extra
  keys, NaN and infinities, huge numbers, deep nesting, junk text): a :class:`RecordError` (the
  bench runs the cell again), or a record the bench's own code then uses without error.
"""

from __future__ import annotations

import contextlib
import copy
import io
import json
import tempfile
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from radar_avoid_gym.jsonio import RecordError
from radar_avoid_gym.training import bench

SETTINGS = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])

# ----------------------------------------------------------------------------------- argv
PARSER = bench.build_parser()
OPTIONS = sorted({o for a in PARSER._actions for o in a.option_strings if o not in ("-h", "--help")})
junk = st.one_of(
    st.sampled_from(
        [
            "0",
            "1",
            "2",
            "-1",
            "3",
            "99999",
            "1e3",
            "2.5",
            "nan",
            "",
            " ",
            "=",
            "-",
            "--",
            "law:",
            "forest",
            "x=",
            "=y",
            "a=b",
            "r=/nonexistent",
            "local",
            "1" * 5000,
            "\x00",
            "\udcff",
            "-q",
            "--tiny",
        ]
    ),
    st.text(max_size=8),
    st.integers(-(10**6), 10**6).map(str),
)
FLAGS = sorted({o for a in PARSER._actions for o in a.option_strings if a.nargs == 0} - {"-h", "--help"})
GOOD = {
    "--out": ["out/x"],
    "--seeds": ["1", "4"],
    "--workers": ["1", str(bench.max_workers())],
    "--only": ["law:", "agent:"],
    "--fields": ["forest", "wall"],
    "--ray": ["local"],
}
token = st.one_of(st.sampled_from(OPTIONS), junk, st.sampled_from(OPTIONS).map(lambda o: o[:4]))
#: an option with a valid value (a normal parse is likely), an option with junk, a flag, or junk
chunk = st.one_of(
    st.sampled_from(sorted(GOOD)).flatmap(lambda o: st.sampled_from(GOOD[o]).map(lambda v: [o, v])),
    st.tuples(st.sampled_from(OPTIONS), junk).map(list),
    st.sampled_from(FLAGS).map(lambda f: [f]),
    token.map(lambda t: [t]),
)


@SETTINGS
@given(argv=st.lists(chunk, max_size=6).map(lambda cs: [t for c in cs for t in c]))
def test_parser_parses_or_exits_2_on_one_line(argv):
    err = io.StringIO()
    try:
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
            a = PARSER.parse_args(argv)
    except SystemExit as e:
        text = err.getvalue()
        assert e.code == 2, (argv, e.code, text)
        assert text.count("\n") == 1 and text.startswith("radar-avoid bench: error: "), (argv, text)
        assert "Traceback" not in text
        return
    assert err.getvalue() == ""
    assert 1 <= a.workers <= bench.max_workers()
    assert a.seeds is None or a.seeds >= 1
    assert not (a.full and a.tiny) and not (a.resume and a.fresh)


# ----------------------------------------------------------------------------------- records
weird = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-(10**30), 10**30),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=6),
    st.lists(st.integers(), max_size=3),
    st.dictionaries(st.text(max_size=3), st.integers(), max_size=2),
    st.just("__DEEP__"),
)
DEEP = st.integers(10, 5000)


def _deep_text(obj: object, depth: int) -> str:
    """JSON text of ``obj`` (bare NaN allowed, as a careless writer makes) with "__DEEP__" nested ``depth`` deep."""
    return json.dumps(obj).replace('"__DEEP__"', "[" * depth + "]" * depth)


def _mutate(data, obj: object) -> object:
    """One random change somewhere in ``obj`` (a copy): set a value, drop or add a key, or change a list."""
    obj = copy.deepcopy(obj)
    # pick a container inside: the top, or one of its values (a row of a cell, a summary row)
    holders = [obj]
    stack = [obj]
    while stack:
        v = stack.pop()
        kids = list(v.values()) if isinstance(v, dict) else v if isinstance(v, list) else []
        for c in kids:
            if isinstance(c, (dict, list)):
                holders.append(c)
                stack.append(c)
    h = data.draw(st.sampled_from(holders))
    op = data.draw(st.sampled_from(["set", "drop", "add", "append", "replace-all"]))
    if isinstance(h, dict) and h:
        k = data.draw(st.sampled_from(sorted(h, key=str)))
        if op == "drop":
            del h[k]
        elif op == "add":
            h[data.draw(st.text(max_size=4))] = data.draw(weird)
        else:
            h[k] = data.draw(weird)
    elif isinstance(h, list) and h:
        i = data.draw(st.integers(0, len(h) - 1))
        if op == "drop":
            del h[i]
        elif op == "append":
            h.append(data.draw(weird))
        elif op == "replace-all":
            h[:] = [data.draw(weird)] * len(h)
        else:
            h[i] = data.draw(weird)
    return obj


@pytest.fixture(scope="module")
def valid(tmp_path_factory):
    """A finished tiny bench (law:turn at both periods on the tiny forest, 2 episodes), its jobs and a scratch dir."""
    out = tmp_path_factory.mktemp("bench-fuzz")
    bench.bench(
        str(out), "tiny", seeds=2, workers=1, include_agents=False, only=["law:turn"], fields=["forest"], verbose=False
    )
    cases, jobs = bench.plan("tiny", 2, include_agents=False, only=["law:turn"], fields=["forest"])
    cell = json.loads(bench.cell_path(out, jobs[0]).read_text())
    results = json.loads((out / "bench.json").read_text())
    return {
        "cell": cell,
        "job": jobs[0],
        "results": results,
        "cases": cases,
        "scratch": Path(tempfile.mkdtemp(dir=tmp_path_factory.getbasetemp())),
    }


@pytest.mark.slow
@SETTINGS
@given(data=st.data(), n=st.integers(1, 3), depth=DEEP)
def test_mutated_cells_are_record_errors_or_usable(valid, data, n, depth):
    obj = valid["cell"]
    for _ in range(n):
        obj = _mutate(data, obj)
    path = valid["scratch"] / "cell.json"
    path.write_text(_deep_text(obj, depth))
    job = valid["job"]
    try:
        cell = bench.read_cell(path, job)
    except RecordError as e:
        assert str(path) in str(e)
        said: list[str] = []
        assert bench.load_cell(path, job, log=said.append) is None and len(said) == 1
        return
    # accepted: the bench's own code uses it as it uses a fresh cell
    s = bench.summarize_cell(cell["rows"])
    assert s["episodes"] == job.case.seeds and 0.0 <= s["success_lo"] <= s["success"] <= s["success_hi"] <= 1.0
    assert bench.load_cell(path, job) is not None


@SETTINGS
@given(data=st.data(), n=st.integers(1, 3), depth=DEEP)
def test_mutated_result_sets_are_record_errors_or_usable(valid, data, n, depth):
    obj = valid["results"]
    for _ in range(n):
        obj = _mutate(data, obj)
    path = valid["scratch"] / "bench.json"
    path.write_text(_deep_text(obj, depth))
    try:
        res = bench.read_results(path)
    except RecordError as e:
        assert str(path) in str(e)
        return
    md = bench.markdown(res["summary"], res["aim"], res["suite"], res["wall_s"], 1, valid["cases"])
    assert md.startswith("# radar-avoid bench")
    assert all(0.0 <= s["success_lo"] <= s["success"] <= s["success_hi"] <= 1.0 for s in res["summary"])
    assert res["cells_done"] <= res["cells_total"]
    assert all(isinstance(s["density"], float) and isinstance(s["episodes"], int) for s in res["summary"])


@settings(max_examples=60, deadline=None)
@given(text=st.one_of(st.text(max_size=40), st.binary(max_size=40).map(lambda b: b.decode("latin-1"))))
def test_junk_files_are_record_errors(valid, text):
    path = valid["scratch"] / "junk.json"
    path.write_bytes(text.encode("utf-8", "surrogatepass"))
    with pytest.raises(RecordError):
        bench.read_cell(path, valid["job"])
    with pytest.raises(RecordError):
        bench.read_results(path)
