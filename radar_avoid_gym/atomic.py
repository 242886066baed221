"""Crash-safe file writes: a temporary name in the same folder, then an atomic rename.

A reader of ``path`` sees either the old file or the complete new one, never a torn
file: a kill (even SIGKILL) while writing leaves the old file in place and at most a
``.<name>.<random>.tmp`` file beside it, which the next write does not need and
:func:`remove_stale_temps` deletes. The data is flushed with ``fsync`` before the
rename (a power loss keeps the old or the new file too).

Also :func:`check_writable`: try a folder before any long work, so that a read-only or
missing output folder fails at once with a message naming it.
"""

from __future__ import annotations

import errno
import io
import json
import os
import tempfile
from pathlib import Path
from typing import Any, Callable, Iterable, Union

PathLike = Union[str, "os.PathLike[str]"]

__all__ = ["atomic_write_bytes", "atomic_write_many", "atomic_write_text", "atomic_write_json", "atomic_save", "check_writable",
           "remove_stale_temps", "TMP_SUFFIX"]

TMP_SUFFIX = ".tmp"


def _write_all(fd: int, data: bytes) -> None:
    view = memoryview(data)
    while view:
        n = os.write(fd, view)
        view = view[n:]


def atomic_write_bytes(path: PathLike, data: bytes) -> Path:
    """Write ``data`` to ``path`` through a temporary file and a rename (see the module doc).

    On any error (disk full, permission, a signal's exception) the temporary file is
    removed, the old ``path`` is untouched and the error propagates.
    """
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=TMP_SUFFIX, dir=str(path.parent))
    try:
        try:
            _write_all(fd, bytes(data))
            os.fsync(fd)
        finally:
            os.close(fd)
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise
    return path


def atomic_write_many(files: "dict[PathLike, bytes]") -> list[Path]:
    """Write several files as a set: every temporary file first (flushed), then the renames.

    A kill or an error while writing leaves all the old files; only the renames at the end
    (microseconds) separate the first new file from the last.
    """
    temps: list[tuple[str, Path]] = []
    try:
        for path, data in files.items():
            path = Path(path)
            fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=TMP_SUFFIX, dir=str(path.parent))
            temps.append((tmp, path))
            try:
                _write_all(fd, bytes(data))
                os.fsync(fd)
            finally:
                os.close(fd)
        for tmp, path in temps:
            os.replace(tmp, path)
    except BaseException:
        for tmp, _ in temps:
            try:
                os.unlink(tmp)
            except OSError:
                pass
        raise
    return [p for _, p in temps]


def atomic_write_text(path: PathLike, text: str) -> Path:
    """:func:`atomic_write_bytes` of UTF-8 text."""
    return atomic_write_bytes(path, text.encode("utf-8"))


def atomic_write_json(path: PathLike, obj: Any, **dumps_kwargs: Any) -> Path:
    """:func:`atomic_write_bytes` of ``json.dumps(obj, **dumps_kwargs)``."""
    return atomic_write_text(path, json.dumps(obj, **dumps_kwargs))


def atomic_save(path: PathLike, save: Callable[[io.BytesIO], Any]) -> Path:
    """Call ``save(buffer)`` (e.g. ``model.save``, ``np.savez``) into memory, then write it atomically."""
    buf = io.BytesIO()
    save(buf)
    return atomic_write_bytes(path, buf.getvalue())


def check_writable(folder: PathLike, what: str = "output folder") -> Path:
    """Create ``folder`` if needed and check that a file can be written there.

    :raises PermissionError: (or another ``OSError``) with a message naming ``what`` and the folder.
    """
    folder = Path(folder)
    try:
        folder.mkdir(parents=True, exist_ok=True)
        if not folder.is_dir():
            raise NotADirectoryError(errno.ENOTDIR, "not a folder", str(folder))
        atomic_write_bytes(folder / ".write-test", b"ok")
        os.unlink(folder / ".write-test")
    except OSError as e:
        cls = type(e) if type(e) is not OSError else PermissionError
        raise cls(e.errno, f"{what} {str(folder)!r} is not writable: {e.strerror or e}") from e
    return folder


def remove_stale_temps(folder: PathLike, names: Iterable[str] = ()) -> int:
    """Delete temporary files left by killed writes in ``folder`` (of ``names`` only, if given)."""
    folder = Path(folder)
    wanted = set(names)
    n = 0
    for p in folder.glob(f".*{TMP_SUFFIX}"):
        base = p.name[1:].rsplit(".", 2)[0]
        if wanted and base not in wanted:
            continue
        try:
            p.unlink()
            n += 1
        except OSError:
            pass
    return n
