"""Worker processes for parallel runs."""

from __future__ import annotations


def one_torch_thread() -> None:
    """Give this (worker) process one torch thread: the pool already fills the cores.

    Without it every worker starts one thread per core, and two workers on two cores run
    several times slower than one.
    """
    import torch

    torch.set_num_threads(1)
