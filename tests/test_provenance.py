"""Folder marks: a mark verifies only under this user's key at the folder's own path."""

from __future__ import annotations

import shutil

import pytest

from radar_avoid_gym import provenance
from radar_avoid_gym.provenance import MARK_FILE, UntrustedFolderError, is_own, mark_own, require_own


@pytest.fixture(autouse=True)
def key(tmp_path, monkeypatch):
    monkeypatch.setenv(provenance.KEY_ENV, str(tmp_path / "keys" / "owner.key"))
    return tmp_path / "keys" / "owner.key"


def test_a_marked_folder_is_own_and_the_key_is_private(tmp_path, key):
    d = tmp_path / "run"
    d.mkdir()
    assert not is_own(d)
    mark_own(d)
    assert is_own(d)
    assert key.stat().st_mode & 0o077 == 0 and len(key.read_bytes()) == 32


def test_a_copied_or_moved_folder_is_not_own(tmp_path):
    d = tmp_path / "run"
    d.mkdir()
    mark_own(d)
    shutil.copytree(d, tmp_path / "copy")
    assert not is_own(tmp_path / "copy")
    d.rename(tmp_path / "moved")
    assert not is_own(tmp_path / "moved")


def test_a_mark_made_under_another_key_is_not_own(tmp_path, monkeypatch):
    d = tmp_path / "run"
    d.mkdir()
    mark_own(d)
    monkeypatch.setenv(provenance.KEY_ENV, str(tmp_path / "other.key"))
    assert not is_own(d)


@pytest.mark.parametrize("content", ["", "0" * 64, "zz", "\xff"])
def test_a_forged_mark_is_not_own(tmp_path, content):
    d = tmp_path / "run"
    d.mkdir()
    mark_own(tmp_path)  # (the key exists)
    (d / MARK_FILE).write_text(content, encoding="latin-1")
    assert not is_own(d)


def test_a_symlinked_mark_is_not_own(tmp_path):
    mine, d = tmp_path / "mine", tmp_path / "run"
    mine.mkdir()
    d.mkdir()
    mark_own(mine)
    (d / MARK_FILE).symlink_to(mine / MARK_FILE)
    assert not is_own(d)


def test_require_own_refuses_without_trust_and_marks_with_it(tmp_path):
    d = tmp_path / "run"
    d.mkdir()
    with pytest.raises(UntrustedFolderError, match="--trust-pickle"):
        require_own(d, "--resume")
    with pytest.warns(UserWarning, match="trusts it"):
        require_own(d, "--resume", trust=True)
    assert is_own(d)
    require_own(d, "--resume")  # now silent
