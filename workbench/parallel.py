"""Threads and worker processes: how many threads each may use, and no worker outliving its driver.

Examples
--------
>>> import torch
>>> before = torch.get_num_threads()
>>> one_torch_thread(); torch.get_num_threads()
1
>>> torch.set_num_threads(before)
"""

from __future__ import annotations

import ctypes
import ctypes.util
import os
import signal
import sys
from concurrent.futures import ThreadPoolExecutor
from contextlib import contextmanager
from typing import Iterator

import torch

from workbench.errors import ConfigError

__all__ = ["one_torch_thread", "torch_threads", "array_threads", "set_array_threads", "array_pool", "die_with_parent",
           "worker_init"]

#: Threads an array program (the batched plant) may share its work among: the machine's
#: cores; a pool worker, whose pool already fills the cores, uses one.
_array_threads = os.cpu_count() or 1

_pool: ThreadPoolExecutor | None = None

#: prctl(2) option: the signal a process gets when its parent dies (Linux).
_PR_SET_PDEATHSIG = 1


def one_torch_thread() -> None:
    """Give this (worker) process one torch thread: the pool already fills the cores.

    Without it every worker starts one thread per core, and two workers on two cores run
    several times slower than one.
    """
    torch.set_num_threads(1)


def array_threads() -> int:
    """Threads a numpy array program of this process may use (see :func:`set_array_threads`)."""
    return _array_threads


def set_array_threads(n: int) -> None:
    """Let array programs of this process use ``n`` threads (1 = none beside the caller).

    Examples
    --------
    >>> before = array_threads()
    >>> set_array_threads(1); array_threads()
    1
    >>> set_array_threads(before)
    """
    global _array_threads
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise ConfigError(f"array threads must be an integer >= 1, got {n!r}")
    _array_threads = n


def array_pool(threads: int) -> ThreadPoolExecutor:
    """A pool of at least ``threads`` threads that array programs share their blocks among
    (numpy and the compiled field kernel release the GIL while they compute); made once per
    process."""
    global _pool
    if _pool is None or _pool._max_workers < threads:
        _pool = ThreadPoolExecutor(max_workers=threads, thread_name_prefix="array")
    return _pool


def _forget_pool_after_fork() -> None:
    """A forked child has none of its parent's threads: it makes its own pool if it needs one."""
    global _pool
    _pool = None


os.register_at_fork(after_in_child=_forget_pool_after_fork)


@contextmanager
def torch_threads(n: int) -> Iterator[None]:
    """Run the block with ``n`` torch intra-op threads, restoring the count afterwards.

    Work made of many tiny tensor operations (a recurrence over samples with a hyperstate
    of two) runs fastest on one thread: waking a second one for each operation costs more
    than the operation.

    Examples
    --------
    >>> import torch
    >>> before = torch.get_num_threads()
    >>> with torch_threads(1):
    ...     torch.get_num_threads()
    1
    >>> torch.get_num_threads() == before
    True
    """
    before = torch.get_num_threads()
    torch.set_num_threads(n)
    try:
        yield
    finally:
        torch.set_num_threads(before)


def die_with_parent() -> bool:
    """Ask the kernel to kill this process when its parent dies (Linux ``PR_SET_PDEATHSIG``),
    so that a killed campaign driver leaves no orphaned workers; returns whether it could."""
    if not sys.platform.startswith("linux"):
        return False
    libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
    return libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0) == 0


def worker_init() -> None:
    """Initializer of every pool worker: one torch thread, no array threads, and death with
    the driver."""
    one_torch_thread()
    set_array_threads(1)
    die_with_parent()

