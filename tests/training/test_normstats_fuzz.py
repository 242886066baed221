"""Fuzz of the statistics record (``vecnormalize.json``): every mutation reads or is a ValueError."""

from __future__ import annotations

import copy
import json

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from radar_avoid_gym.training.normstats import NormStats, load_stats, save_stats

VALID = NormStats(np.array([0.1, -2.0, 3.0]), np.array([1.0, 0.5, 2.0]), 100.0).to_dict()
junk = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-(10**30), 10**30),
    st.floats(),
    st.text(max_size=4),
    st.lists(st.floats(), max_size=3),
    st.dictionaries(st.text(max_size=3), st.integers(), max_size=2),
)


def _paths(d, prefix=()):
    yield prefix
    if isinstance(d, dict):
        for k, v in d.items():
            yield from _paths(v, prefix + (k,))
    elif isinstance(d, list):
        for i, v in enumerate(d):
            yield from _paths(v, prefix + (i,))


PATHS = [p for p in _paths(VALID) if p]


def _mutate(doc, path, value, drop):
    doc = copy.deepcopy(doc)
    parent = doc
    for k in path[:-1]:
        parent = parent[k]
    if drop:
        del parent[path[-1]]
    else:
        parent[path[-1]] = value
    return doc


@pytest.mark.slow
@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(path=st.sampled_from(PATHS), value=junk, drop=st.booleans())
def test_a_mutated_statistics_file_reads_or_raises_a_value_error(tmp_path_factory, path, value, drop):
    p = tmp_path_factory.mktemp("s") / "vecnormalize.json"
    p.write_text(json.dumps(_mutate(VALID, path, value, drop)))
    try:
        stats = load_stats(p)
    except ValueError as e:
        assert str(p) in str(e) or "statistics" in str(e)
        return
    out = stats.normalize_obs(np.zeros((2, stats.obs_mean.size)))
    assert np.all(np.isfinite(out))  # anything that reads normalises to finite numbers


@pytest.mark.parametrize("text", ["[" * 10_000 + "]" * 10_000, "NaN", '{"format": 1}', "", "\x00\x01"])
def test_broken_statistics_files_are_value_errors(tmp_path, text):
    p = tmp_path / "vecnormalize.json"
    p.write_text(text)
    with pytest.raises(ValueError):
        load_stats(p)


def test_a_valid_file_round_trips(tmp_path):
    p = save_stats(NormStats.from_dict(VALID), tmp_path / "s.json")
    assert load_stats(p).to_dict() == VALID


def test_zero_epsilon_is_refused_since_a_zero_variance_would_divide_by_zero():
    d = copy.deepcopy(VALID)
    d["epsilon"], d["obs_rms"]["var"] = 0.0, [0.0, 0.0, 0.0]
    with pytest.raises(ValueError, match="epsilon must be > 0"):
        NormStats.from_dict(d)
