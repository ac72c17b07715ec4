"""Worker processes for parallel runs: one torch thread each, and none outliving its driver.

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
import signal
import sys
from contextlib import contextmanager
from typing import Iterator

import torch

__all__ = ["one_torch_thread", "torch_threads", "die_with_parent", "worker_init"]

#: prctl(2) option: the signal a process gets when its parent dies (Linux).
_PR_SET_PDEATHSIG = 1


def one_torch_thread() -> None:
    """Give this (worker) process one torch thread: the pool already fills the cores.

    Without it every worker starts one thread per core, and two workers on two cores run
    several times slower than one.
    """
    torch.set_num_threads(1)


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
    """Initializer of every pool worker: one torch thread, and death with the driver."""
    one_torch_thread()
    die_with_parent()

