"""The bounded JSON reader: one-line RecordErrors for oversize, deep, broken or mistyped records."""

from __future__ import annotations

import json

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from radar_avoid_gym import jsonio
from radar_avoid_gym.jsonio import RecordError, read_json


def test_reads_a_valid_record(tmp_path):
    p = tmp_path / "r.json"
    p.write_text(json.dumps({"a": [1, 2, {"b": None}]}))
    assert read_json(p, expect=dict) == {"a": [1, 2, {"b": None}]}


@pytest.mark.parametrize("depth", [jsonio.MAX_RECORD_DEPTH + 1, 5000, 200_000])
def test_deep_nesting_is_a_record_error_not_a_recursion_error(tmp_path, depth):
    p = tmp_path / "deep.json"
    p.write_text("[" * depth + "]" * depth)
    with pytest.raises(RecordError, match="nested deeper"):
        read_json(p)


def test_nesting_at_the_limit_reads(tmp_path):
    d = jsonio.MAX_RECORD_DEPTH
    p = tmp_path / "ok.json"
    p.write_text("[" * d + "]" * d)
    read_json(p)


def test_oversize_file_is_refused_before_reading(tmp_path, monkeypatch):
    monkeypatch.setattr(jsonio, "MAX_RECORD_BYTES", 10)
    p = tmp_path / "big.json"
    p.write_text(json.dumps(list(range(100))))
    with pytest.raises(RecordError, match="at most 10"):
        read_json(p)


@pytest.mark.parametrize("text", ["", "{", "nul", "\xff\xfe", '{"a": 1,}'])
def test_broken_json_is_a_record_error_naming_the_file(tmp_path, text):
    p = tmp_path / "broken.json"
    p.write_bytes(text.encode("latin-1"))
    with pytest.raises(RecordError, match="broken.json"):
        read_json(p)


def test_expected_type_is_checked(tmp_path):
    p = tmp_path / "list.json"
    p.write_text("[1, 2]")
    with pytest.raises(RecordError, match="JSON object"):
        read_json(p, expect=dict)
    assert read_json(p, expect=list) == [1, 2]


@pytest.mark.parametrize("value", [True, 1.5, "3", None, -1, 11])
def test_expect_int_refuses_bools_floats_and_out_of_range(value):
    with pytest.raises(RecordError, match="'n' must be an integer in \\[0, 10\\]"):
        jsonio.expect_int(value, "rec", "n", 0, 10)


@pytest.mark.parametrize("value", [float("nan"), float("inf"), True, "1", -0.5])
def test_expect_float_refuses_non_finite_bools_and_out_of_range(value):
    with pytest.raises(RecordError, match="'x'"):
        jsonio.expect_float(value, "rec", "x", 0.0)


def test_expect_keys_names_the_unknown_ones():
    with pytest.raises(RecordError, match="'zz'"):
        jsonio.expect_keys({"a": 1, "zz": 2}, "rec", ["a"])


json_values = st.recursive(
    st.none() | st.booleans() | st.floats() | st.integers() | st.text(max_size=5),
    lambda kids: st.lists(kids, max_size=4) | st.dictionaries(st.text(max_size=4), kids, max_size=4),
    max_leaves=30,
)


@settings(max_examples=100, deadline=None)
@given(value=json_values, cut=st.integers(0, 200))
def test_any_text_reads_or_is_a_record_error(value, cut):
    text = json.dumps(value)[:cut]
    try:
        jsonio.parse_json(text, "fuzz")
    except RecordError as e:
        assert "fuzz" in str(e)


@pytest.mark.parametrize("value", [10**400, -(10**400)])
def test_expect_float_turns_integers_beyond_the_float_range_into_a_record_error(value):
    with pytest.raises(RecordError, match="finite number"):
        jsonio.expect_float(value, "rec", "x")
    assert jsonio.expect_float(value, "rec", "x", finite=False) in (float("inf"), float("-inf"))
