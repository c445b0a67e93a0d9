"""The command-line options that pick where a stage's tasks run (`--executor`, `--ray-address`, ...)."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from typing import Annotated

import typer

from grm.executor import Executor, make_executor

ExecutorOpt = Annotated[
    str, typer.Option("--executor", help="local: worker processes here; ray: Ray tasks (see --ray-address).")
]
RayAddressOpt = Annotated[
    str | None,
    typer.Option(
        help="Ray cluster to run on (auto, HOST:6379 or ray://HOST:10001); every node must see the corpus and "
        "sources at the same paths. Without it, --executor ray starts a local Ray instance of --workers CPUs."
    ),
]
CpusPerTaskOpt = Annotated[float, typer.Option(min=0.01, help="CPUs Ray reserves for each task.")]


@contextmanager
def stage_executor(kind: str, workers: int, ray_address: str | None, cpus_per_task: float) -> Iterator[Executor]:
    executor = make_executor(kind, workers, ray_address, cpus_per_task)
    try:
        yield executor
    finally:
        executor.close()
