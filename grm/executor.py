"""Executors run independent pipeline tasks; stages don't care which one they get.

A task is a module-level function plus picklable arguments, so the same task runs
inline, in a local process pool, or (later) on a cluster.
"""

from __future__ import annotations

import multiprocessing
import os
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from typing import Any


def default_workers() -> int:
    return max(1, len(os.sched_getaffinity(0)))


class LocalExecutor:
    """Runs tasks inline (workers=1) or in a pool of spawned worker processes."""

    def __init__(self, workers: int = 1):
        if workers < 1:
            raise ValueError(f"workers must be >= 1, got {workers}")
        self.workers = workers

    def run(self, fn: Callable[..., Any], arg_tuples: Sequence[tuple]) -> Iterator[tuple[int, Any]]:
        """Yield (task position, result) as tasks finish; a task's exception propagates."""
        if self.workers == 1 or len(arg_tuples) <= 1:
            for i, args in enumerate(arg_tuples):
                yield i, fn(*args)
            return
        # spawn, not fork: the parent may hold threads (PyAV, torch) that fork would copy broken
        context = multiprocessing.get_context("spawn")
        with ProcessPoolExecutor(max_workers=min(self.workers, len(arg_tuples)), mp_context=context) as pool:
            pending = {pool.submit(fn, *args): i for i, args in enumerate(arg_tuples)}
            while pending:
                done, _ = wait(pending, return_when=FIRST_COMPLETED)
                for future in done:
                    yield pending.pop(future), future.result()
