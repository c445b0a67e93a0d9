"""Thread counts come from the cores the process may use, not the machine's count."""

import os

import torch

from grm.train import threads
from grm.train.args import TrainArgs


def test_training_threads_are_the_cores_left_after_one_per_loader_worker(monkeypatch):
    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: {0, 1, 2, 3}, raising=False)
    monkeypatch.setattr(os, "cpu_count", lambda: 64)  # the machine: not what this process may use
    assert threads.available_cores() == 4
    assert threads.training_threads(0, workers=2) == 2
    assert threads.training_threads(0, workers=0) == 4
    assert threads.training_threads(0, workers=6) == 1  # never fewer than one
    assert threads.training_threads(3, workers=2) == 3  # --threads N is taken as given


def test_a_loader_worker_runs_one_thread():
    before = torch.get_num_threads()
    try:
        threads.one_thread_worker(0)
        assert torch.get_num_threads() == 1
    finally:
        torch.set_num_threads(before)


def test_threads_is_an_option_that_does_not_change_the_run():
    assert TrainArgs().threads == 0
    assert TrainArgs(threads=1).identity() == TrainArgs(threads=4).identity()  # a run may resume with another
