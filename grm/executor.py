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
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any, Protocol

from grm.cli_options import option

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


@dataclass(frozen=True)
class ExecutorSpec:
    """Where a stage's tasks run: `--executor`, `--workers`, `--ray-address`, `--cpus-per-task` of every stage."""

    kind: str = option(
        "local", flag="--executor", help="local: worker processes here; ray: Ray tasks (see --ray-address)."
    )
    workers: int = option(0, min=0, help="Worker processes (or local Ray CPUs); 0 = one per CPU core.")
    ray_address: str | None = option(
        None,
        help="Ray cluster to run on (auto, HOST:6379 or ray://HOST:10001); every node must see the corpus and "
        "sources at the same paths. Without it, --executor ray starts a local Ray instance of --workers CPUs.",
    )
    cpus_per_task: float = option(1.0, min=0.01, help="CPUs Ray reserves for each task.")

    def __post_init__(self):
        if self.kind not in EXECUTORS:
            raise ValueError(f"--executor must be one of {EXECUTORS}, got {self.kind!r}")
        if self.kind == "local" and self.ray_address is not None:
            raise ValueError("--ray-address needs --executor ray")

    def make(self) -> Executor:
        """The executor; `workers` 0 = one per CPU core (local, or a local Ray instance)."""
        if self.kind == "local":
            return LocalExecutor(self.workers or default_workers())
        from grm.ray_executor import RayExecutor

        return RayExecutor(address=self.ray_address, num_cpus=self.workers or None, cpus_per_task=self.cpus_per_task)

    @contextmanager
    def open(self) -> Iterator[Executor]:
        executor = self.make()
        try:
            yield executor
        finally:
            executor.close()
