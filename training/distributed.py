"""``radar-avoid bench --ray ADDRESS``: the bench's cells as Ray tasks.

:class:`RayExecutor` is a :class:`concurrent.futures.Executor`: ``submit(fn, *args)`` runs
``fn`` as a Ray remote task and returns the task's :class:`~concurrent.futures.Future`
(``ObjectRef.future()``), so :func:`radar_avoid_gym.training.bench.bench` takes it unchanged
(``executor=``) and keeps its behaviour: each finished cell is written to disk as its future
completes, the progress bar counts finished cells whichever node ran them, and a rerun into
the same folder continues from the finished cells.

Each cell's result depends only on its job (seeded episodes), so a run on a cluster gives the
same rows, episode by episode, as a local run (only the measured ``decision_ms`` differs). A
task whose worker process or node dies is run again by Ray (``max_retries``); an exception
raised by the cell itself is not retried and reaches the caller.

Every node needs the package installed (same version) with the ``ray`` extra; ``--run
LABEL=DIR`` folders must be readable on every node (a shared filesystem).
"""

from __future__ import annotations

from concurrent.futures import Executor, Future
from typing import Any, Callable, Optional

from .raysupport import init_ray, require_ray


class RayExecutor(Executor):
    """Run submitted functions as Ray tasks (one CPU each by default).

    :param address: ``local`` (start Ray here), ``auto`` / None (the running cluster or
        ``RAY_ADDRESS``), or a cluster address; an already initialised Ray is reused.
    :param num_cpus: CPUs per task (>0).
    :param max_retries: how often a task is rerun after its worker died (>=0).
    :param local_cpus: CPUs of a ``local`` instance (default: all).
    """

    def __init__(
        self,
        address: Optional[str] = "auto",
        num_cpus: float = 1.0,
        max_retries: int = 3,
        local_cpus: Optional[int] = None,
    ) -> None:
        if not (isinstance(num_cpus, (int, float)) and num_cpus > 0):
            raise ValueError(f"num_cpus must be > 0, got {num_cpus!r}")
        if not (isinstance(max_retries, int) and max_retries >= 0):
            raise ValueError(f"max_retries must be an int >= 0, got {max_retries!r}")
        self._ray = require_ray("--ray")
        self._started = init_ray(address, num_cpus=local_cpus)
        self.num_cpus = float(num_cpus)
        self.max_retries = max_retries
        self._remote: dict[Callable, Any] = {}
        self._pending: dict[int, Any] = {}
        self._closed = False

    def submit(self, fn: Callable, /, *args: Any, **kwargs: Any) -> Future:  # type: ignore[override]
        """Run ``fn(*args, **kwargs)`` as a Ray task; its future (``ObjectRef.future()``)."""
        if self._closed:
            raise RuntimeError("cannot submit to a RayExecutor after shutdown")
        remote = self._remote.get(fn)
        if remote is None:
            remote = self._ray.remote(num_cpus=self.num_cpus, max_retries=self.max_retries, retry_exceptions=False)(fn)
            self._remote[fn] = remote
        ref = remote.remote(*args, **kwargs)
        fut = ref.future()
        self._pending[id(fut)] = ref
        fut.add_done_callback(lambda f: self._pending.pop(id(f), None))
        return fut

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False) -> None:
        """Cancel unfinished tasks when asked; shut Ray down if this executor started it."""
        if self._closed:
            return
        self._closed = True
        if cancel_futures:
            for ref in list(self._pending.values()):
                try:
                    self._ray.cancel(ref, force=True)
                except Exception:  # noqa: BLE001  (already finished or gone)
                    pass
        elif wait and self._pending:
            self._ray.wait(list(self._pending.values()), num_returns=len(self._pending))
        if self._started and self._ray.is_initialized():
            self._ray.shutdown()


def cluster_cpus() -> int:
    """CPUs of the connected Ray cluster (for the bench's table: ``workers``)."""
    ray = require_ray("--ray")
    return int(ray.cluster_resources().get("CPU", 0))


def make_executor(address: str) -> RayExecutor:
    """The executor of ``radar-avoid bench --ray ADDRESS``: a one-line error and exit 2 without the extra."""
    from .raysupport import exit_if_missing

    import sys

    try:
        ex = exit_if_missing(lambda: RayExecutor(address))
    except (ConnectionError, ValueError) as e:
        print(f"radar-avoid bench: error: {e}", file=sys.stderr)
        raise SystemExit(2) from None
    ex.workers = max(1, cluster_cpus())  # type: ignore[attr-defined]  (the table's "workers")
    return ex
