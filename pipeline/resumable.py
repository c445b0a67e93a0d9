"""Resumable stage work: each task's output tables are written once, under completion names.

A task whose part files all exist is done; a killed run re-runs only the others.
Part files are written atomically, so a half-written part never counts as done.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

from grm.atomic import write_parquet_atomic
from grm.executor import LocalExecutor


@dataclass(frozen=True)
class Task:
    task_id: str  # names the part files: must be stable across runs
    args: tuple
    size: int = 1  # units of progress the task stands for (episodes, pairs...)


def part_path(work_dir: Path, task: Task, output: str) -> Path:
    return work_dir / f"{task.task_id}.{output}.parquet"


def run_tasks(
    fn: Callable[..., dict[str, pa.Table]],
    tasks: Sequence[Task],
    work_dir: Path,
    executor: LocalExecutor,
    outputs: tuple[str, ...],
    advance: Callable[[int], None] = lambda n: None,
    row_groups_by: dict[str, str] | None = None,
) -> list[dict[str, pa.Table]]:
    """Run the tasks not yet done and return every task's {output: table}, in task order.

    `fn(*task.args)` returns one table per name in `outputs`; `row_groups_by`
    maps an output to a column whose runs of equal values become row groups.
    """
    if len({t.task_id for t in tasks}) != len(tasks):
        raise ValueError("task ids must be unique")
    work_dir.mkdir(parents=True, exist_ok=True)
    row_groups_by = row_groups_by or {}

    def done(task: Task) -> bool:
        return all(part_path(work_dir, task, o).exists() for o in outputs)

    pending = [t for t in tasks if not done(t)]
    advance(sum(t.size for t in tasks) - sum(t.size for t in pending))
    for i, tables in executor.run(fn, [t.args for t in pending]):
        for output in outputs:
            write_parquet_atomic(tables[output], part_path(work_dir, pending[i], output), row_groups_by.get(output))
        advance(pending[i].size)
    return [{o: pq.read_table(part_path(work_dir, t, o)) for o in outputs} for t in tasks]
