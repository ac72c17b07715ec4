"""The closed-loop runner: the process settings it runs its loop in."""

from dataclasses import replace

import torch

from workbench.loop import ControlAction
from workbench.sim.runner import run_batch
from workbench.sim.scenarios import get_scenario

SHORT = replace(get_scenario("paper-5.1"), start="12:00", end="12:05")


class _ThreadRecorder:
    """A constant flow per loop that records the torch threads it is stepped with."""

    name = "threads"

    def __init__(self) -> None:
        self.threads: list[int] = []

    def step(self, observation, reference_c):
        self.threads.append(torch.get_num_threads())
        return ControlAction(0.6)


def test_the_loop_runs_on_one_torch_thread_and_restores_the_caller_s():
    before = torch.get_num_threads()
    torch.set_num_threads(2)
    try:
        controllers = [_ThreadRecorder(), _ThreadRecorder()]
        run_batch([SHORT, SHORT], controllers, [0, 1])
        assert all(c.threads == [1] * len(SHORT.times_s()) for c in controllers)
        assert torch.get_num_threads() == 2
    finally:
        torch.set_num_threads(before)
