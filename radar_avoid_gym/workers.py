"""Worker processes that never outlive their parent, and how many a machine should run.

A pool of worker processes (the bench's cells, the figures' episode batches) must not keep
running, holding hundreds of MB each, when the command that started it is killed -- even by
``SIGKILL``, which runs no cleanup. :func:`exit_with_parent` is the pools' ``initializer``: on
Linux the kernel kills the worker when its parent ends (``prctl(PR_SET_PDEATHSIG)``), and on
every system a daemon thread ends it within :data:`PARENT_POLL_S` seconds of being reparented.
"""

from __future__ import annotations

import os
import signal
import sys
import threading
import time

__all__ = ["max_workers", "exit_with_parent", "PARENT_POLL_S"]


def max_workers() -> int:
    """The most worker processes: the CPUs this process may run on (``sched_getaffinity``; else ``os.cpu_count()``).

    A job (a bench cell, a batch of episodes) is single-threaded and CPU-bound and a worker holds a
    few hundred MB (the env, torch, the policy), so workers beyond the CPUs add memory, not speed;
    and a pool starts every worker at once, so an unbounded count could fork thousands of processes.
    """
    try:
        n = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        n = os.cpu_count() or 1
    return max(1, n)


#: seconds between two checks of the parent by a pool worker's watchdog thread
PARENT_POLL_S = 0.25


def _parent_alive(pid: int) -> bool:
    if os.name != "posix":  # (os.kill on Windows terminates the process: assume alive, the thread watches)
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:  # (EPERM: it exists)
        return True
    return True


def exit_with_parent(parent_pid: int, pdeathsig: bool = True) -> None:
    """Initializer of a pool worker: exit when the process that started it dies (even by SIGKILL).

    Linux: ``prctl(PR_SET_PDEATHSIG, SIGKILL)`` -- the kernel kills the worker when its parent
    ends. Everywhere (and for a forkserver start, whose parent is the server): a daemon thread
    that polls ``os.getppid()`` every :data:`PARENT_POLL_S` s and ends the process when the
    parent changed (it was reparented: the parent died). A parent that died before this ran
    ends the worker at once. (``pdeathsig=False``: the thread alone, for tests.)
    """
    parent = os.getppid()
    if pdeathsig and sys.platform.startswith("linux"):
        try:
            import ctypes

            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(1, int(signal.SIGKILL), 0, 0, 0)  # PR_SET_PDEATHSIG = 1
        except (OSError, AttributeError):  # pragma: no cover - no libc prctl: the thread below remains
            pass
    if parent != parent_pid and not _parent_alive(parent_pid):
        os._exit(1)  # the parent died before this worker started

    def watch() -> None:
        while True:
            time.sleep(PARENT_POLL_S)
            if os.getppid() != parent:
                os._exit(1)

    threading.Thread(target=watch, name="parent-watch", daemon=True).start()
