"""Executors run independent pipeline tasks; stages don't care which one they get.

A task is a module-level function plus picklable arguments, so the same task runs
inline, in a local process pool, or as a Ray task on a cluster (grm/ray_executor.py).
Tasks write their own outputs (see grm/pipeline/resumable.py) and return small
summaries, so no executor carries a corpus's bulk through the driver.
"""

from __future__ import annotations

import multiprocessing
import os
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from typing import Any, Protocol

EXECUTORS = ("local", "ray")


class ExecutorError(RuntimeError):
    """The executor itself failed (not a task): Ray missing or unreachable, a task lost past its retries."""


class Executor(Protocol):
    def run(self, fn: Callable[..., Any], arg_tuples: Sequence[tuple]) -> Iterator[tuple[int, Any]]:
        """Yield (task position, result) as tasks finish; a task's exception propagates."""
        ...

    def close(self) -> None: ...


def default_workers() -> int:
    return max(1, len(os.sched_getaffinity(0)))


class LocalExecutor:
    """Runs tasks inline (workers=1) or in a pool of spawned worker processes."""

    def __init__(self, workers: int = 1):
        if workers < 1:
            raise ValueError(f"workers must be >= 1, got {workers}")
        self.workers = workers

    def __repr__(self) -> str:
        return f"LocalExecutor(workers={self.workers})"

    def run(self, fn: Callable[..., Any], arg_tuples: Sequence[tuple]) -> Iterator[tuple[int, Any]]:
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

    def close(self) -> None:
        pass


def make_executor(
    kind: str = "local", workers: int = 0, ray_address: str | None = None, cpus_per_task: float = 1.0
) -> Executor:
    """The executor a command line asks for; `workers` 0 = one per CPU core (local, or a local Ray instance)."""
    if kind == "local":
        if ray_address is not None:
            raise ValueError("--ray-address needs --executor ray")
        return LocalExecutor(workers or default_workers())
    if kind == "ray":
        from grm.ray_executor import RayExecutor

        return RayExecutor(address=ray_address, num_cpus=workers or None, cpus_per_task=cpus_per_task)
    raise ValueError(f"--executor must be one of {EXECUTORS}, got {kind!r}")
