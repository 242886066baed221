"""Crash-safe file writes: a temporary name in the same folder, then an atomic rename.

A reader of ``path`` sees either the old file or the complete new one, never a torn
file: a kill (even SIGKILL) while writing leaves the old file in place and at most a
``.<name>.<random>.tmp`` file beside it, which the next write does not need and
:func:`remove_stale_temps` deletes. The data is flushed with ``fsync`` before the
rename (a power loss keeps the old or the new file too).

Also :func:`check_writable`: try a folder before any long work, so that a read-only or
missing output folder fails at once with a message naming it.

Symbolic links: a *file* link at ``path`` is replaced by the new file (the rename replaces the
link, never what it points to). A *folder* link is never written through: given ``root`` (an
output folder), the writers refuse a ``path`` any of whose folders below ``root`` is a symbolic
link (:class:`UnsafePathError`), and :func:`real_dir` makes the subfolders of an output folder
as real folders, refusing linked ones; the set store ``.results`` of :func:`atomic_write_set`
is always checked so. ``root`` itself (and its parents) are the caller's choice and followed.
The check runs just before each write (a link made in the microseconds between the check and
the write is not caught).

JSON: :func:`json_text` (and so :func:`atomic_write_json`) writes strict JSON: NaN and
+-Infinity become ``null``, so no file written here holds a bare ``NaN`` that strict parsers reject.
"""

from __future__ import annotations

import errno
import io
import json
import math
import os
import shutil
import stat
import tempfile
from pathlib import Path
from typing import Any, Callable, Iterable, Optional, Union

PathLike = Union[str, "os.PathLike[str]"]

__all__ = [
    "atomic_write_bytes",
    "atomic_write_many",
    "atomic_write_set",
    "atomic_write_text",
    "atomic_write_json",
    "atomic_save",
    "check_writable",
    "remove_stale_temps",
    "TMP_SUFFIX",
    "UnsafePathError",
    "real_dir",
    "check_no_linked_dirs",
    "finite_json",
    "json_text",
]

TMP_SUFFIX = ".tmp"


class UnsafePathError(ValueError):
    """A folder below an output folder is a symbolic link: writing through it would write elsewhere."""


def _linked(p: Path, what: str) -> UnsafePathError:
    try:
        target = os.readlink(p)
    except OSError:
        target = "?"
    return UnsafePathError(
        f"{what}: {str(p)!r} is a symbolic link (to {target!r}); refusing to write through a "
        "linked folder -- remove the link (what it points to is not touched) or choose another "
        "folder"
    )


def _below(folder: Path, root: Path, what: str) -> tuple[str, ...]:
    """The parts of ``folder`` below ``root`` (ValueError if it is not inside or climbs with ``..``)."""
    try:
        parts = folder.relative_to(root).parts
    except ValueError:
        raise ValueError(f"{what}: {str(folder)!r} is not inside {str(root)!r}") from None
    if ".." in parts:
        raise ValueError(f"{what}: {str(folder)!r} climbs out of {str(root)!r} ('..')")
    return parts


def check_no_linked_dirs(folder: PathLike, root: PathLike, what: str = "output folder") -> Path:
    """``folder`` if none of its folders from ``root`` (exclusive) down to itself is a symbolic link.

    Missing folders are fine (nothing is written through them). ``root`` itself is not checked.

    :raises UnsafePathError: naming ``what`` and the linked folder.
    :raises ValueError: ``folder`` is not inside ``root``.
    """
    folder, root = Path(folder), Path(root)
    p = root
    for part in _below(folder, root, what):
        p = p / part
        if p.is_symlink():
            raise _linked(p, what)
    return folder


def real_dir(folder: PathLike, root: PathLike, what: str = "output folder") -> Path:
    """Make ``folder`` (and its missing parents below ``root``) as real folders, refusing symbolic links.

    ``root`` is created if missing (and followed if it is a link: it is the caller's choice).

    :raises UnsafePathError: a folder below ``root`` on the way is a symbolic link.
    :raises NotADirectoryError: one is a file.
    """
    folder, root = Path(folder), Path(root)
    parts = _below(folder, root, what)
    root.mkdir(parents=True, exist_ok=True)
    p = root
    for part in parts:
        p = p / part
        try:
            os.mkdir(p)
        except FileExistsError:
            pass
        if p.is_symlink():  # (checked after mkdir: a link made meanwhile is caught too)
            raise _linked(p, what)
        if not p.is_dir():
            raise NotADirectoryError(errno.ENOTDIR, f"{what}: {str(p)!r} is not a folder", str(p))
    return folder


def finite_json(obj: Any) -> Any:
    """``obj`` with every non-finite float (NaN, +-Infinity) replaced by None (JSON null).

    Dicts, lists and tuples are copied (tuples become lists, as JSON writes them); other values are kept.
    """
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: finite_json(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [finite_json(v) for v in obj]
    return obj


def json_text(obj: Any, **dumps_kwargs: Any) -> str:
    """``json.dumps`` writing strict JSON: non-finite floats become ``null`` (also those a ``default`` returns)."""
    default = dumps_kwargs.pop("default", None)
    if default is not None:
        dumps_kwargs["default"] = lambda o: finite_json(default(o))
    return json.dumps(finite_json(obj), allow_nan=False, **dumps_kwargs)


def _write_all(fd: int, data: bytes) -> None:
    view = memoryview(data)
    while view:
        n = os.write(fd, view)
        view = view[n:]


def current_umask() -> int:
    """The process's file mode creation mask (read from ``/proc`` where there is one, else by
    setting and restoring it)."""
    try:
        with open("/proc/self/status", encoding="ascii") as f:
            for line in f:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError):
        pass
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def _temp_file(path: Path) -> tuple[int, str]:
    """A temporary file beside ``path`` with the mode ``path`` will have: the mode of the file it
    replaces, else ``0o666`` less the umask, as ``open()`` would create it (``mkstemp`` alone
    makes every file 0600, unreadable to the others a user shares results with)."""
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=TMP_SUFFIX, dir=str(path.parent))
    try:
        try:
            mode = stat.S_IMODE(os.stat(path).st_mode)
        except OSError:
            mode = 0o666 & ~current_umask()
        os.fchmod(fd, mode)
    except BaseException:
        os.close(fd)
        os.unlink(tmp)
        raise
    return fd, tmp


def atomic_write_bytes(path: PathLike, data: bytes, root: Optional[PathLike] = None) -> Path:
    """Write ``data`` to ``path`` through a temporary file and a rename (see the module doc).

    On any error (disk full, permission, a signal's exception) the temporary file is
    removed, the old ``path`` is untouched and the error propagates.

    :param root: an output folder containing ``path``: no folder between it and ``path`` may be a
        symbolic link (:class:`UnsafePathError`).
    """
    path = Path(path)
    if root is not None:
        check_no_linked_dirs(path.parent, root)
    fd, tmp = _temp_file(path)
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
            fd, tmp = _temp_file(path)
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


def atomic_write_set(folder: PathLike, files: "dict[str, bytes]", root: Optional[PathLike] = None) -> list[Path]:
    """Replace a *set* of files of ``folder`` at once: a reader never sees new and old files mixed.

    The files are written into a new folder ``folder/.results/<generation>/``, which becomes
    current with one atomic rename of the symlink ``.results/current``; each ``folder/<name>``
    is a symlink to ``.results/current/<name>`` (made once, atomically replacing a plain file
    of an older version). A kill at any moment leaves the previous complete set or the new one.

    A symbolic link at ``.results`` (or, with ``root``, at a folder between ``root`` and ``folder``)
    is refused (:class:`UnsafePathError`); one at ``folder/<name>`` is replaced.
    """
    folder = Path(folder)
    if root is not None:
        check_no_linked_dirs(folder, root)
    store = folder / SET_STORE
    folder.mkdir(parents=True, exist_ok=True)
    real_dir(store, folder, "result set")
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
        if old.name == gen.name:
            continue
        if old.is_symlink():  # not ours: remove the link, never what it points to
            try:
                old.unlink()
            except OSError:
                pass
        else:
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


def atomic_write_text(path: PathLike, text: str, root: Optional[PathLike] = None) -> Path:
    """:func:`atomic_write_bytes` of UTF-8 text."""
    return atomic_write_bytes(path, text.encode("utf-8"), root=root)


def atomic_write_json(path: PathLike, obj: Any, root: Optional[PathLike] = None, **dumps_kwargs: Any) -> Path:
    """:func:`atomic_write_bytes` of :func:`json_text` ``(obj, **dumps_kwargs)``: strict JSON, NaN and
    +-Infinity written as ``null`` (a reader maps them back where a field may be NaN)."""
    return atomic_write_text(path, json_text(obj, **dumps_kwargs), root=root)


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
