"""Connecting to Ray, the optional engine of ``--ray`` and ``--backend rllib`` (extra ``ray``).

Nothing here imports Ray at module import: :func:`require_ray` imports it when a command asks
for it, and raises :class:`RayMissing` -- an ``ImportError`` whose message names the extra --
when it is not installed. The command-line entry points turn that into a one-line error
(:func:`exit_if_missing`).

Addresses (``--ray ADDRESS``):

* ``local`` -- start a Ray instance on this machine for the command (shut down at its end);
* ``auto`` -- the running cluster this node belongs to, or the one in ``RAY_ADDRESS``;
* ``HOST:PORT`` (the head's GCS address printed by ``ray start --head``) or ``ray://HOST:10001``
  (Ray Client).

If Ray is already initialised in this process (a test, a notebook), that instance is used and
left running.
"""

from __future__ import annotations

import sys
from typing import Any, Callable, Optional

#: how to get the optional dependencies, quoted in every "Ray is missing" message
INSTALL_HINT = 'pip install "radar-avoid-gym[ray]"'


class RayMissing(ImportError):
    """Ray (or RLlib's requirements) is not installed; the message names the extra to install."""


def require_ray(what: str = "--ray", rllib: bool = False) -> Any:
    """The ``ray`` module; :class:`RayMissing` naming the extra when it (or RLlib's deps) is absent.

    :param what: the option or command that needs Ray, for the message.
    :param rllib: also check the packages RLlib needs beside Ray (dm_tree, lz4, ...).
    """
    try:
        import ray
    except ImportError as e:
        raise RayMissing(f"{what} needs Ray, which is not installed: {INSTALL_HINT}") from e
    if rllib:
        for mod in ("tree", "lz4", "ormsgpack", "scipy", "pandas", "pyarrow"):
            try:
                __import__(mod)
            except ImportError as e:
                raise RayMissing(
                    f"{what} needs RLlib's requirement {mod!r}, which is not installed: {INSTALL_HINT}"
                ) from e
    return ray


def exit_if_missing(fn: Callable[[], Any], what: str = "--ray") -> Any:
    """``fn()``; a :class:`RayMissing` becomes ``SystemExit`` with its one-line message (exit code 2)."""
    try:
        return fn()
    except RayMissing as e:
        print(f"radar-avoid: error: {e}", file=sys.stderr)
        raise SystemExit(2) from None


def resolve_address(address: Optional[str]) -> Optional[str]:
    """The address given to ``ray.init``: None for ``local``; ``auto`` stays ``auto``.

    :raises ValueError: an empty address.
    """
    if address is None:
        address = "auto"
    address = str(address).strip()
    if not address:
        raise ValueError("--ray: give an address (local, auto, HOST:PORT or ray://HOST:PORT)")
    if address == "local":
        return None
    return address


def init_ray(address: Optional[str] = "auto", num_cpus: Optional[int] = None, what: str = "--ray") -> bool:
    """Connect to (or start) Ray; returns True when this call started it (the caller shuts it down).

    :param address: see the module docstring (``local``, ``auto``, an address).
    :param num_cpus: CPUs of a ``local`` instance (default: all of this machine's).
    """
    ray = require_ray(what)
    if ray.is_initialized():
        return False
    addr = resolve_address(address)
    kwargs: dict[str, Any] = {"log_to_driver": False}
    if addr is None:
        # address "local": a new instance even where another Ray runs on this machine (None would join it)
        kwargs.update(num_cpus=num_cpus, include_dashboard=False)
        ray.init(address="local", **kwargs)
    else:
        _check_reachable(addr)
        try:
            ray.init(address=addr, **kwargs)
        except ConnectionError as e:
            raise ConnectionError(
                f"--ray {address}: no Ray cluster there ({e}); start one with `ray start --head` or use --ray local"
            ) from e
    return True


def _check_reachable(address: str, timeout_s: float = 5.0) -> None:
    """A ``HOST:PORT`` address must accept a TCP connection (Ray itself would retry for minutes).

    :raises ConnectionError: nothing listens there.
    """
    import socket

    if address == "auto" or "://" in address:
        return
    host, sep, port = address.rpartition(":")
    if not sep or not port.isdigit():
        raise ValueError(f"--ray {address!r}: expected local, auto, HOST:PORT or ray://HOST:PORT")
    try:
        socket.create_connection((host, int(port)), timeout=timeout_s).close()
    except OSError as e:
        raise ConnectionError(
            f"--ray {address}: no Ray cluster answers there ({e}); start one with "
            "`ray start --head`, or use --ray local"
        ) from e
