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
"""

from __future__ import annotations

import concurrent.futures as cf
import multiprocessing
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
        with cf.ProcessPoolExecutor(max_workers=min(jobs, len(items)), mp_context=context) as pool:
            futures = {pool.submit(function, payload): key for key, payload in items}
            yield from _collect(futures, cf.as_completed(futures), failures)
    if failures:
        raise TaskFailure(failures)
