"""Worker processes for parallel runs: one torch thread each.

Examples
--------
>>> import torch
>>> before = torch.get_num_threads()
>>> one_torch_thread(); torch.get_num_threads()
1
>>> torch.set_num_threads(before)
"""

from __future__ import annotations

import torch

__all__ = ["one_torch_thread"]


def one_torch_thread() -> None:
    """Give this (worker) process one torch thread: the pool already fills the cores.

    Without it every worker starts one thread per core, and two workers on two cores run
    several times slower than one.
    """
    torch.set_num_threads(1)
