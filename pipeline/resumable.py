"""Resumable stage work: each task's output tables are written once, under completion names.

A task whose part files all exist is done; a killed run (or a killed driver)
re-runs only the others. The task itself writes its part files, atomically, so
a half-written part never counts as done, a retried task rewrites the same
bytes, and bulk data (JPEG frames, pairs) never passes through the driver.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

from grm.atomic import write_parquet_atomic
from grm.executor import Executor


@dataclass(frozen=True)
class Task:
    task_id: str  # names the part files: must be stable across runs
    args: tuple
    size: int = 1  # units of progress the task stands for (episodes, pairs...)


def part_path(work_dir: Path, task: Task, output: str) -> Path:
    return work_dir / f"{task.task_id}.{output}.parquet"


def write_task_outputs(
    fn: Callable[..., dict[str, pa.Table]], args: tuple, paths: dict[str, Path], row_groups_by: dict[str, str]
) -> dict[str, int]:
    """Run one task where the executor put it and write its tables; return their row counts."""
    tables = fn(*args)
    for output, path in paths.items():
        write_parquet_atomic(tables[output], path, row_groups_by.get(output))
    return {output: len(tables[output]) for output in paths}


def run_tasks(
    fn: Callable[..., dict[str, pa.Table]],
    tasks: Sequence[Task],
    work_dir: Path,
    executor: Executor,
    outputs: tuple[str, ...],
    advance: Callable[[int], None] = lambda n: None,
    row_groups_by: dict[str, str] | None = None,
    collect: tuple[str, ...] | None = None,
) -> list[dict[str, pa.Table]]:
    """Run the tasks not yet done; return every task's {output: table} for the `collect` outputs, in task order.

    `fn(*task.args)` returns one table per name in `outputs`; `row_groups_by`
    maps an output to a column whose runs of equal values become row groups.
    `collect` (default: all outputs) names the small outputs the caller reads
    back; the others stay on disk as part files.
    """
    if len({t.task_id for t in tasks}) != len(tasks):
        raise ValueError("task ids must be unique")
    work_dir.mkdir(parents=True, exist_ok=True)

    def done(task: Task) -> bool:
        return all(part_path(work_dir, task, o).exists() for o in outputs)

    pending = [t for t in tasks if not done(t)]
    advance(sum(t.size for t in tasks) - sum(t.size for t in pending))
    calls = [(fn, t.args, {o: part_path(work_dir, t, o) for o in outputs}, row_groups_by or {}) for t in pending]
    for i, _ in executor.run(write_task_outputs, calls):
        advance(pending[i].size)
    collect = outputs if collect is None else collect
    return [{o: pq.read_table(part_path(work_dir, t, o)) for o in collect} for t in tasks]
