"""Independent tasks (shear points, replicas, study rungs) on local processes or a Dask cluster.

``run_tasks(function, payloads, jobs=..., scheduler=...)`` calls ``function(payload)`` for
every payload and yields ``(key, result)`` as each finishes, in completion order:

* ``scheduler=None, jobs=1``: in this process, one after the other;
* ``scheduler=None, jobs>1``: a pool of ``jobs`` spawned processes (OpenMP threads do not
  survive a fork);
* ``scheduler="tcp://host:port"`` (or a ``distributed.Client``): tasks go to that Dask
  distributed cluster (dask.distributed; a worker that dies has its task moved to another
  worker by the scheduler).

A task that raises does not stop the others: the caller receives every finished result
first (and checkpoints it), then one :class:`TaskFailure` naming the failed keys, so a
restart never recomputes a finished task.

A local pool does not outlive its caller: SIGTERM to the calling process (a batch system's
stop, ``kill``) is turned into ``SystemExit`` while the pool runs, and any exit of the caller
before the tasks are done (that, Ctrl-C, an error while it handles a result) terminates the
pool's processes instead of leaving them running unsupervised. The tasks' own checkpoints
keep what they had finished.
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import multiprocessing
import signal
import threading
from collections.abc import Callable, Hashable, Iterable, Iterator
from typing import Any

from shearlab.errors import InputError, SimulationError


class TaskFailure(SimulationError):
    """Some tasks failed; the finished ones were delivered before this was raised."""

    def __init__(self, failures: dict):
        self.failures = failures
        detail = "; ".join(f"{key}: {type(err).__name__}: {err}" for key, err in failures.items())
        super().__init__(f"{len(failures)} task(s) failed ({detail})")


def check_scheduler(address: str | None) -> None:
    """Bad ``--scheduler`` values stop before anything runs, naming the allowed form."""
    if address is None or not isinstance(address, str):
        return
    if not address.startswith(("tcp://", "tls://", "inproc://", "ws://", "wss://")):
        raise InputError(f"--scheduler = {address!r}: allowed a Dask scheduler address such as "
                         f"tcp://host:8786")


def _client(scheduler):
    from distributed import Client

    if isinstance(scheduler, Client):
        return scheduler, False
    check_scheduler(scheduler)
    try:
        return Client(scheduler, timeout="20s"), True
    except OSError as error:
        raise InputError(f"--scheduler = {scheduler!r}: no Dask scheduler answers there ({error}): "
                         f"allowed the address of a running dask scheduler") from None


@contextlib.contextmanager
def _sigterm_as_exit():
    """While the block runs, SIGTERM raises ``SystemExit(143)`` (the shell's code for it) in
    the main thread instead of ending the process at once, so ``run_tasks`` can stop its pool.
    Signal handlers belong to the main thread; elsewhere nothing changes."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def stop(signum, frame):
        raise SystemExit(128 + signum)

    previous = signal.signal(signal.SIGTERM, stop)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def _terminate(pool: cf.ProcessPoolExecutor) -> None:
    """End a process pool now: its running tasks are killed (SIGTERM), queued ones dropped.
    ``shutdown`` alone waits for running tasks; Python 3.14's ``terminate_workers`` does this."""
    processes = list((getattr(pool, "_processes", None) or {}).values())
    for process in processes:
        if process.is_alive():
            process.terminate()
    pool.shutdown(wait=False, cancel_futures=True)
    for process in processes:
        process.join(timeout=10)
        if process.is_alive():  # a task that handles SIGTERM itself (a nested pool) and hangs
            process.kill()
            process.join(timeout=10)


def _collect(futures: dict, completed, failures: dict) -> Iterator[tuple[Hashable, Any]]:
    """Results of ``completed`` futures (concurrent.futures or dask: both have ``result()``);
    a failed one is noted in ``failures`` and the others still come."""
    for future in completed:
        key = futures[future]
        try:
            result = future.result()
        except Exception as error:  # noqa: BLE001 - reported with its key by the caller
            failures[key] = error
            continue
        yield key, result


def run_tasks(function: Callable[[Any], Any], payloads: dict[Hashable, Any] | Iterable[tuple[Hashable, Any]],
              *, jobs: int = 1, scheduler=None) -> Iterator[tuple[Hashable, Any]]:
    """Run ``function`` on each payload; yield ``(key, result)`` as they finish (see module doc)."""
    items = list(payloads.items() if isinstance(payloads, dict) else payloads)
    failures: dict = {}
    if scheduler is not None:
        from distributed import as_completed

        client, owned = _client(scheduler)
        try:
            futures = {client.submit(function, payload, key=f"shearlab-{key}-{id(payload)}", pure=False): key
                       for key, payload in items}
            yield from _collect(futures, as_completed(list(futures)), failures)
        finally:
            if owned:
                client.close()
    elif jobs <= 1 or len(items) <= 1:
        for key, payload in items:
            try:
                result = function(payload)
            except SimulationError as error:
                failures[key] = error
                continue
            yield key, result
    else:
        context = multiprocessing.get_context("spawn")
        pool = cf.ProcessPoolExecutor(max_workers=min(jobs, len(items)), mp_context=context)
        with _sigterm_as_exit():
            try:
                futures = {pool.submit(function, payload): key for key, payload in items}
                yield from _collect(futures, cf.as_completed(futures), failures)
            except BaseException:  # SIGTERM, Ctrl-C, the caller's error or close(): no orphans
                _terminate(pool)
                raise
        pool.shutdown()
    if failures:
        raise TaskFailure(failures)
