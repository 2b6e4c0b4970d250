"""Numba compilation options shared by every engine kernel.

* ``cache=True``: compiled specialisations are stored beside the sources and reused.
* ``error_model='numpy'``: division by zero gives inf/NaN instead of a Python exception; it
  removes a zero test from every division in the hot loops, and the run-time guards catch
  NaN and inf.
* ``fastmath`` without ``nnan``/``ninf``: fused multiply-add, reciprocal and reassociation
  are allowed, while NaN and inf keep their meaning so the guards still see them.
"""

from __future__ import annotations

import hashlib
import os
import types as pytypes
from pathlib import Path

import numba
import numpy as np
from numba import njit, types
from numba.core import cgutils
from numba.extending import intrinsic


def _use_versioned_cache() -> None:
    """Keep compiled kernels in a folder named after a hash of the engine's sources.

    Numba checks only the timestamp of the file that defines a kernel, not of the kernels it
    calls: an edit of ``laws.py`` would leave a stale ``step.py`` kernel in the cache. A
    folder per source hash makes every edit (or upgrade) compile afresh. A user's
    ``NUMBA_CACHE_DIR`` is respected.
    """
    if os.environ.get("NUMBA_CACHE_DIR"):
        return
    here = Path(__file__).parent
    digest = hashlib.sha256()
    for source in sorted(here.glob("*.py")):
        digest.update(source.name.encode())
        digest.update(source.read_bytes())
    numba.config.CACHE_DIR = str(here / "__pycache__" / f"numba-{digest.hexdigest()[:12]}")


_use_versioned_cache()

def check_threads(threads, name: str = "threads") -> int:
    """``threads`` as an int, or an :class:`InputError` naming the limit and where it comes
    from: Numba runs at most ``NUMBA_NUM_THREADS`` threads (default: the machine's cores)."""
    from shearlab.errors import InputError

    limit = numba.config.NUMBA_NUM_THREADS
    if isinstance(threads, bool) or not isinstance(threads, (int, np.integer)) or not 1 <= threads <= limit:
        source = (f"NUMBA_NUM_THREADS={os.environ['NUMBA_NUM_THREADS']} in the environment"
                  if os.environ.get("NUMBA_NUM_THREADS") else "the cores of this machine")
        raise InputError(f"{name} = {threads!r}: allowed 1 … {limit} ({source})")
    return int(threads)


FASTMATH = frozenset({"nsz", "arcp", "contract", "afn", "reassoc"})


def kernel(*args, parallel: bool = False, inline: str = "never"):
    """``@kernel`` or ``@kernel(parallel=True)``: ``njit`` with the engine's options."""
    options = dict(cache=True, error_model="numpy", fastmath=set(FASTMATH), parallel=parallel,
                   inline=inline)
    if args and callable(args[0]):
        return njit(**options)(args[0])
    return njit(**options)


def serial_twin(dispatcher, suffix: str = "_one_thread"):
    """``dispatcher``'s function compiled again without ``parallel``: its ``prange`` loops run
    as plain loops, for scenes on one thread.

    On one thread the parallel region only costs: Numba's parfor passes and the gufunc they
    make roughly double the compile time of every specialisation (measured: a second and a
    third ``advance_kernel`` variant 23 s and 29 s parallel, 13 s and 15 s serial), and each
    step enters and leaves the threading layer. The twin is the same source, so it computes
    the same steps; what differs from the parallel kernel on one thread is round-off.

    The twin is a copy of the function under its own name: Numba's cache keys a compiled
    version by the function's name and bytecode, not by its ``parallel`` flag, so under the
    same name the two would overwrite each other's cache entries.
    """
    original = dispatcher.py_func
    twin = pytypes.FunctionType(original.__code__, original.__globals__, original.__name__ + suffix,
                                original.__defaults__, original.__closure__)
    twin.__qualname__ = original.__qualname__ + suffix
    twin.__module__ = original.__module__
    twin.__doc__ = original.__doc__
    return kernel(twin, inline=dispatcher.targetoptions.get("inline", "never"))


@intrinsic
def fetch_add(typingctx, counters, index, value):
    """``counters[index] += value`` as one atomic operation; returns the old value.

    The engine's dynamic schedule (``step.take_chunk``): each thread of a parallel loop
    takes the next chunk of its own run of work, then of the others', from per-thread
    counters until none is left, so a thread that is slowed down (a shared host's other
    tenants, a heavier part of the bed) takes fewer chunks instead of holding the others at
    the loop's end; with ``value`` 0 it reads a flag another thread set. Numba's ``prange``
    splits statically on the OpenMP layer (``numba.set_parallel_chunksize`` did not change
    that here, measured)."""
    def codegen(context, builder, signature, args):
        array_type = signature.args[0]
        array = context.make_array(array_type)(context, builder, args[0])
        pointer = cgutils.get_item_pointer(context, builder, array_type, array, [args[1]])
        # acquire-release: a flag set after a chunk's writes publishes them to the thread
        # that reads the flag (on x86 the same instruction as relaxed; it stops the compiler
        # moving the chunk's stores past the flag)
        return builder.atomic_rmw("add", pointer, args[2], "acq_rel")

    return types.int64(types.int64[::1], types.intp, types.int64), codegen
