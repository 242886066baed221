"""Crash-safe writes: a kill or a full disk while writing leaves the old file (or file set), never a part."""

from __future__ import annotations

import errno
import json
import math
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from radar_avoid_gym import atomic


def _killed_while_writing(code: str, cwd: Path) -> int:
    """Run ``code`` in a child whose writes SIGKILL it half-way through the first large write."""
    prelude = textwrap.dedent("""
        import os, signal
        from radar_avoid_gym import atomic
        def half_then_die(fd, data):
            if len(data) > 100:
                os.write(fd, bytes(data[: len(data) // 2]))
                os.kill(os.getpid(), signal.SIGKILL)
            os.write(fd, bytes(data))
        atomic._write_all = half_then_die
    """)
    r = subprocess.run(
        [sys.executable, "-c", prelude + textwrap.dedent(code)], cwd=cwd, capture_output=True, timeout=60
    )
    return r.returncode


def test_sigkill_mid_write_leaves_the_old_file(tmp_path):
    p = tmp_path / "f.txt"
    atomic.atomic_write_text(p, "old\n")
    rc = _killed_while_writing(f"atomic.atomic_write_text({str(p)!r}, 'new ' * 1000)", tmp_path)
    assert rc == -9
    assert p.read_text() == "old\n"
    atomic.remove_stale_temps(tmp_path)
    assert sorted(x.name for x in tmp_path.iterdir()) == ["f.txt"]


def test_disk_full_leaves_the_old_file_and_no_temp(tmp_path, monkeypatch):
    p = tmp_path / "f.bin"
    atomic.atomic_write_bytes(p, b"old")

    def full(fd, data):
        os.write(fd, bytes(data[:3]))
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(atomic, "_write_all", full)
    with pytest.raises(OSError, match="No space left"):
        atomic.atomic_write_bytes(p, b"new data")
    assert p.read_bytes() == b"old"
    assert [x.name for x in tmp_path.iterdir()] == ["f.bin"]


def test_file_set_is_replaced_at_once(tmp_path):
    atomic.atomic_write_set(tmp_path, {"a.csv": b"1\n", "b.md": b"one"})
    assert (tmp_path / "a.csv").read_bytes() == b"1\n" and (tmp_path / "b.md").read_bytes() == b"one"
    # a kill half-way through the new set: both old files, never one new beside one old
    code = f"atomic.atomic_write_set({str(tmp_path)!r}, {{'a.csv': b'2\\n', 'b.md': b'two' * 100}})"
    assert _killed_while_writing(code, tmp_path) == -9
    assert (tmp_path / "a.csv").read_bytes() == b"1\n" and (tmp_path / "b.md").read_bytes() == b"one"
    atomic.atomic_write_set(tmp_path, {"a.csv": b"3\n", "b.md": b"three"})
    assert (tmp_path / "a.csv").read_bytes() == b"3\n" and (tmp_path / "b.md").read_bytes() == b"three"
    assert len(list((tmp_path / atomic.SET_STORE).glob("set-*"))) == 1  # old generations are removed
    # a plain file of an older version becomes part of the set
    (tmp_path / "c.json").write_text("{}")
    atomic.atomic_write_set(tmp_path, {"c.json": b"[]"})
    assert (tmp_path / "c.json").is_symlink() and (tmp_path / "c.json").read_text() == "[]"


def test_check_writable(tmp_path, monkeypatch):
    assert atomic.check_writable(tmp_path / "new" / "sub") == tmp_path / "new" / "sub"
    (tmp_path / "file").write_text("x")
    with pytest.raises(OSError, match="out .* is not writable"):
        atomic.check_writable(tmp_path / "file", "out")

    def read_only(fd, data):
        raise OSError(errno.EROFS, "Read-only file system")

    monkeypatch.setattr(atomic, "_write_all", read_only)
    with pytest.raises(OSError, match="Read-only file system"):
        atomic.check_writable(tmp_path, "out")
    assert sorted(x.name for x in tmp_path.iterdir()) == ["file", "new"]  # no test file left behind


def _strict_load(text: str):
    def refuse(name):
        raise ValueError(f"bare {name}")

    return json.loads(text, parse_constant=refuse)


def test_json_is_strict_non_finite_floats_become_null(tmp_path):
    import numpy as np

    obj = {
        "nan": float("nan"),
        "inf": float("inf"),
        "ninf": -math.inf,
        "np": np.float64("nan"),
        "ok": 1.5,
        "nested": [{"x": (float("nan"), 2)}],
        "odd": object(),
    }
    p = atomic.atomic_write_json(tmp_path / "a.json", obj, default=lambda o: float("nan"), indent=1)
    data = _strict_load(p.read_text())  # no bare NaN / Infinity anywhere
    assert data == {
        "nan": None,
        "inf": None,
        "ninf": None,
        "np": None,
        "ok": 1.5,
        "nested": [{"x": [None, 2]}],
        "odd": None,
    }
    assert atomic.json_text({"a": [math.nan]}) == '{"a": [null]}'
    assert obj["nan"] != obj["nan"]  # the caller's object is not changed


def test_writers_refuse_linked_folders_below_root(tmp_path):
    root, elsewhere = tmp_path / "out", tmp_path / "elsewhere"
    root.mkdir()
    elsewhere.mkdir()
    (root / "sub").symlink_to(elsewhere)
    for write in (
        lambda: atomic.atomic_write_bytes(root / "sub" / "f", b"x", root=root),
        lambda: atomic.atomic_write_json(root / "sub" / "deeper" / "f.json", {}, root=root),
        lambda: atomic.real_dir(root / "sub" / "deeper", root),
    ):
        with pytest.raises(atomic.UnsafePathError, match="sub.* is a symbolic link"):
            write()
    assert list(elsewhere.iterdir()) == []
    # a file link is replaced, not written through; root itself may be a link
    (tmp_path / "target.txt").write_text("keep")
    (root / "f.txt").symlink_to(tmp_path / "target.txt")
    (tmp_path / "root-link").symlink_to(root)
    atomic.atomic_write_text(tmp_path / "root-link" / "f.txt", "new", root=tmp_path / "root-link")
    assert (tmp_path / "target.txt").read_text() == "keep" and not (root / "f.txt").is_symlink()
    assert atomic.real_dir(root / "a" / "b", root) == root / "a" / "b" and (root / "a" / "b").is_dir()
    (root / "file").write_text("x")
    with pytest.raises(NotADirectoryError, match="is not a folder"):
        atomic.real_dir(root / "file" / "b", root)
    with pytest.raises(ValueError, match="not inside"):
        atomic.real_dir(tmp_path / "other", root)


def test_file_set_refuses_a_linked_store_and_never_follows_old_generations(tmp_path):
    folder, elsewhere = tmp_path / "f", tmp_path / "elsewhere"
    folder.mkdir()
    elsewhere.mkdir()
    (folder / atomic.SET_STORE).symlink_to(elsewhere)
    with pytest.raises(atomic.UnsafePathError, match=r"\.results"):
        atomic.atomic_write_set(folder, {"a.csv": b"1"})
    assert list(elsewhere.iterdir()) == []
    (folder / atomic.SET_STORE).unlink()
    atomic.atomic_write_set(folder, {"a.csv": b"1"})
    (elsewhere / "precious").write_text("keep")
    (folder / atomic.SET_STORE / "set-planted").symlink_to(elsewhere)
    atomic.atomic_write_set(folder, {"a.csv": b"2"})
    assert (elsewhere / "precious").read_text() == "keep" and not (folder / atomic.SET_STORE / "set-planted").exists()
    assert (folder / "a.csv").read_bytes() == b"2"


def test_written_files_respect_the_umask_and_keep_an_existing_mode(tmp_path):
    import os
    import stat

    from radar_avoid_gym.atomic import atomic_write_bytes, atomic_write_many, current_umask

    old = os.umask(0o027)
    try:
        assert current_umask() == 0o027
        a = atomic_write_bytes(tmp_path / "a.json", b"{}")
        assert stat.S_IMODE(a.stat().st_mode) == 0o640  # 0o666 less the umask, as open() makes it
        os.umask(0o002)
        b, c = atomic_write_many({tmp_path / "b.md": b"x", tmp_path / "c.md": b"y"})
        assert stat.S_IMODE(b.stat().st_mode) == stat.S_IMODE(c.stat().st_mode) == 0o664
        os.chmod(a, 0o600)
        atomic_write_bytes(a, b"[]")  # a replaced file keeps the mode its owner gave it
        assert stat.S_IMODE(a.stat().st_mode) == 0o600 and a.read_bytes() == b"[]"
    finally:
        os.umask(old)
