"""Which output folders this user's radar-avoid made: a keyed mark for the resumes that must unpickle.

Two resumes restore state that a library keeps only as pickles: RLlib's ``restore_from_path``
(``radar-avoid train --backend rllib --resume``) and Tune's ``Tuner.restore`` (``radar-avoid sweep
--resume``). Unpickling a file runs whatever code it names, so a folder received from someone else
must not be resumed that way. Each such folder gets a mark when radar-avoid creates it:
``.radar-avoid-owner``, an HMAC-SHA256 of the folder's resolved path under a key that lives only in
this user's configuration (:func:`key_path`, mode 0600, made on first use). A resume unpickles only
in a folder whose mark verifies (:func:`is_own`); anywhere else -- a folder copied from another
machine or user, or moved -- it needs the explicit ``trust`` flag (``--trust-pickle``), which warns
and then marks the folder as this user's.

Loading a trained policy never needs this: models, statistics and RLlib modules load as data
(:mod:`radar_avoid_gym.training.modelio`).
"""

from __future__ import annotations

import hashlib
import hmac
import os
import secrets
import warnings
from pathlib import Path
from typing import Optional, Union

__all__ = ["MARK_FILE", "KEY_ENV", "key_path", "mark_own", "is_own", "require_own", "UntrustedFolderError"]

MARK_FILE = ".radar-avoid-owner"
#: environment variable naming the key file (default: ``$XDG_CONFIG_HOME/radar-avoid-gym/owner.key``)
KEY_ENV = "RADAR_AVOID_OWNER_KEY"


class UntrustedFolderError(ValueError):
    """A resume would unpickle state in a folder this user's radar-avoid did not make (the message says how to proceed)."""


def key_path() -> Path:
    """The key file: ``$RADAR_AVOID_OWNER_KEY``, else ``$XDG_CONFIG_HOME`` (or ``~/.config``)``/radar-avoid-gym/owner.key``."""
    if os.environ.get(KEY_ENV):
        return Path(os.environ[KEY_ENV])
    base = os.environ.get("XDG_CONFIG_HOME") or str(Path.home() / ".config")
    return Path(base) / "radar-avoid-gym" / "owner.key"


def _key(create: bool) -> Optional[bytes]:
    p = key_path()
    try:
        data = p.read_bytes()
        if len(data) >= 32:
            return data
    except OSError:
        pass
    if not create:
        return None
    p.parent.mkdir(parents=True, exist_ok=True)
    key = secrets.token_bytes(32)
    try:  # O_EXCL: two processes making the key at once agree on the first one's
        fd = os.open(p, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    except FileExistsError:
        return _key(create=False) or key
    with os.fdopen(fd, "wb") as f:
        f.write(key)
    return key


def _mac(key: bytes, folder: Path) -> str:
    return hmac.new(key, str(folder.resolve()).encode(), hashlib.sha256).hexdigest()


def mark_own(folder: Union[str, Path]) -> Path:
    """Mark ``folder`` (which must exist) as made by this user's radar-avoid; returns the mark file."""
    from .atomic import atomic_write_text

    folder = Path(folder)
    key = _key(create=True)
    assert key is not None
    return atomic_write_text(folder / MARK_FILE, _mac(key, folder) + "\n")


def is_own(folder: Union[str, Path]) -> bool:
    """Whether ``folder`` holds a mark that verifies under this user's key at its current path."""
    folder = Path(folder)
    mark = folder / MARK_FILE
    key = _key(create=False)
    if key is None or mark.is_symlink() or not mark.is_file():
        return False
    try:
        text = mark.read_text(encoding="ascii", errors="strict")[:200].strip()
    except (OSError, UnicodeDecodeError):
        return False
    return hmac.compare_digest(text, _mac(key, folder))


def require_own(folder: Union[str, Path], what: str, trust: bool = False, flag: str = "--trust-pickle") -> None:
    """Return if ``folder`` is this user's (:func:`is_own`) or ``trust``; else :class:`UntrustedFolderError`.

    With ``trust`` on a folder that is not marked, a warning is issued and the folder is marked.
    """
    if is_own(folder):
        return
    if not trust:
        raise UntrustedFolderError(
            f"{what}: {folder} was not made by radar-avoid under this user account, or was moved or copied; "
            f"resuming it unpickles the state saved there, which can run code: pass {flag} only for a folder "
            "you trust"
        )
    warnings.warn(
        f"{what}: {folder} is not marked as yours; unpickling its state because the caller trusts it",
        UserWarning,
        stacklevel=2,
    )
    mark_own(folder)
