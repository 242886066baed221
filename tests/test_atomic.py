"""Crash-safe writes: a kill or a full disk while writing leaves the old file (or file set), never a part."""

from __future__ import annotations

import errno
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
    r = subprocess.run([sys.executable, "-c", prelude + textwrap.dedent(code)], cwd=cwd, capture_output=True, timeout=60)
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
