"""Resumable stage work: each task's output table is written once, under a completion name.

A task whose part file exists is done; a killed run re-runs only the others.
Part files are written atomically, so a half-written part never counts as done.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

from grm.atomic import write_parquet_atomic
from pipeline.executor import LocalExecutor


@dataclass(frozen=True)
class Task:
    task_id: str  # names the part file: must be stable across runs
    args: tuple
    size: int = 1  # units of progress the task stands for (episodes, pairs...)


def run_tasks(
    fn: Callable[..., pa.Table],
    tasks: Sequence[Task],
    work_dir: Path,
    executor: LocalExecutor,
    advance: Callable[[int], None] = lambda n: None,
) -> list[pa.Table]:
    """Run the tasks not yet done, keep each result as a part file, return all results in task order."""
    work_dir.mkdir(parents=True, exist_ok=True)
    part = {t.task_id: work_dir / f"{t.task_id}.parquet" for t in tasks}
    if len(part) != len(tasks):
        raise ValueError("task ids must be unique")
    pending = [t for t in tasks if not part[t.task_id].exists()]
    advance(sum(t.size for t in tasks) - sum(t.size for t in pending))
    for i, table in executor.run(fn, [t.args for t in pending]):
        write_parquet_atomic(table, part[pending[i].task_id])
        advance(pending[i].size)
    return [pq.read_table(part[t.task_id]) for t in tasks]
