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
import shutil
import tempfile
from pathlib import Path
from typing import Any, Callable, Iterable, Union

PathLike = Union[str, "os.PathLike[str]"]

__all__ = ["atomic_write_bytes", "atomic_write_many", "atomic_write_set", "atomic_write_text", "atomic_write_json", "atomic_save", "check_writable",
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


SET_STORE = ".results"


def atomic_write_set(folder: PathLike, files: "dict[str, bytes]") -> list[Path]:
    """Replace a *set* of files of ``folder`` at once: a reader never sees new and old files mixed.

    The files are written into a new folder ``folder/.results/<generation>/``, which becomes
    current with one atomic rename of the symlink ``.results/current``; each ``folder/<name>``
    is a symlink to ``.results/current/<name>`` (made once, atomically replacing a plain file
    of an older version). A kill at any moment leaves the previous complete set or the new one.
    """
    folder = Path(folder)
    store = folder / SET_STORE
    store.mkdir(parents=True, exist_ok=True)
    gen = Path(tempfile.mkdtemp(prefix="set-", dir=str(store)))
    try:
        for name, data in files.items():
            if "/" in name or name.startswith("."):
                raise ValueError(f"atomic_write_set: {name!r} is not a plain file name")
            fd = os.open(gen / name, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
            try:
                _write_all(fd, bytes(data))
                os.fsync(fd)
            finally:
                os.close(fd)
        os.chmod(gen, 0o755)
        _replace_symlink(store / "current", gen.name)
    except BaseException:
        shutil.rmtree(gen, ignore_errors=True)
        raise
    for name in files:
        link = folder / name
        target = f"{SET_STORE}/current/{name}"
        if not (link.is_symlink() and os.readlink(link) == target):
            _replace_symlink(link, target)
    for old in store.glob("set-*"):  # earlier generations (and those of killed writes)
        if old.name != gen.name:
            shutil.rmtree(old, ignore_errors=True)
    return [folder / n for n in files]


def _replace_symlink(link: Path, target: str) -> None:
    tmp = link.parent / f".{link.name}.{os.getpid()}.{os.urandom(4).hex()}{TMP_SUFFIX}"
    os.symlink(target, tmp)
    try:
        os.replace(tmp, link)
    except BaseException:
        os.unlink(tmp)
        raise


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
