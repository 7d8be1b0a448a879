"""Worker processes that stop with the command: pools killed on Ctrl-C or SIGTERM, and
children that die with their parent even when it is killed outright (Linux); processes
that run runs keep the memory they free for the next run."""

from __future__ import annotations

import ctypes
import gc
import multiprocessing
import platform
import signal
import sys
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor
from contextlib import contextmanager
from typing import Any

_PR_SET_PDEATHSIG = 1
# glibc's mallopt parameters, and what a process that runs runs sets them to
_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD = -1, -3
MMAP_THRESHOLD_BYTES = 32 * 1024 * 1024  # glibc's largest: blocks above it are mapped
TRIM_THRESHOLD_BYTES = 64 * 1024 * 1024  # free memory the heap keeps before it shrinks
_holding: bool | None = None  # whether this process holds its freed memory


def hold_freed_memory() -> bool:
    """Let glibc's malloc keep the memory this process frees, for its next run; whether it
    does (once a process; False where the C library is not glibc, or refuses).

    A run allocates and frees tables of about a megabyte (its signals, noise and
    reference, the criteria's temporaries). glibc gives such blocks back to the kernel
    and the next run faults them in again: about 1900 page faults a run by default, and
    4500 (a run 14 % slower) where ``MALLOC_TRIM_THRESHOLD_`` is set, as Dask sets it for
    its workers, which also stops glibc from raising its thresholds itself. With blocks up
    to 32 MB on the heap and up to 64 MB of free memory kept at the top of each malloc
    arena (a worker runs one run at a time: one arena does the work), a run faults in a
    few pages (``tests/test_processes.py``; ``make bench`` reports the faults a run).
    Memory stays bounded: what one run frees, the next reuses. This replaces the two
    thresholds a ``MALLOC_*_`` variable or ``GLIBC_TUNABLES`` may have set.
    """
    global _holding
    if _holding is None:
        _holding = glibc() and all(
            ctypes.CDLL(None).mallopt(parameter, value) == 1  # glibc: 1 when it takes it
            for parameter, value in (
                (_M_MMAP_THRESHOLD, MMAP_THRESHOLD_BYTES),
                (_M_TRIM_THRESHOLD, TRIM_THRESHOLD_BYTES),
            )
        )
    return _holding


def glibc() -> bool:
    """Whether this process's C library is glibc (its allocator reads ``mallopt``)."""
    return platform.libc_ver()[0] == "glibc"


def die_with_parent() -> None:
    """Ask the kernel to kill this process when its parent dies (a no-op off Linux)."""
    if sys.platform.startswith("linux"):
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)


def _worker_started() -> None:
    die_with_parent()
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's to handle
    # What the worker inherited (modules, the compiled kernel: a few hundred thousand
    # objects) lives as long as it does: the garbage collector need not walk it on every
    # full collection, which took 5-10 % of a run, nor write to its shared pages.
    gc.freeze()


@contextmanager
def worker_pool(jobs: int) -> Iterator[ProcessPoolExecutor]:
    """A pool of ``jobs`` forked workers (they inherit the loaded kernel). Leaving it by an
    exception (Ctrl-C, SIGTERM, an error) cancels what is queued and kills what runs,
    instead of waiting for every queued task as the executor's own exit does."""
    pool = ProcessPoolExecutor(
        max_workers=jobs,
        mp_context=multiprocessing.get_context("fork"),
        initializer=_worker_started,
    )
    try:
        yield pool
    except BaseException:
        processes = list((pool._processes or {}).values())  # private: no public API in 3.11
        pool.shutdown(wait=False, cancel_futures=True)
        for process in processes:
            process.kill()
        for process in processes:
            process.join()
        raise
    pool.shutdown()


def _call(packed: tuple[Callable[..., Any], tuple[Any, ...]]) -> Any:
    function, arguments = packed
    return function(*arguments)


def map_in_workers(
    function: Callable[..., Any],
    arguments: Sequence[tuple[Any, ...]],
    jobs: int,
    serial_below: int = 2,
    before_fork: Callable[[], Any] | None = None,
) -> list[Any]:
    """``[function(*a) for a in arguments]``, in order: on ``jobs`` forked workers, or in
    this process for one job or fewer than ``serial_below`` calls (a pool costs more than
    it saves there). ``before_fork`` runs first when a pool is used (load what the workers
    should inherit)."""
    if jobs <= 1 or len(arguments) < serial_below:
        return [function(*a) for a in arguments]
    if before_fork is not None:
        before_fork()
    chunksize = max(1, len(arguments) // (8 * jobs))
    with worker_pool(jobs) as pool:
        return list(pool.map(_call, [(function, a) for a in arguments], chunksize=chunksize))
