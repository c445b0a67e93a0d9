"""Resumable stage work: each task's output tables are written once, under completion names.

A task whose part files all exist is done; a killed run (or a killed driver)
re-runs only the others. The task itself writes its part files, atomically, so
a half-written part never counts as done, a retried task rewrites the same
bytes, and bulk data (JPEG frames, pairs) never passes through the driver.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from contextlib import ExitStack
from dataclasses import dataclass
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

from grm.atomic import PARQUET_OPTIONS, atomic_path, write_row_groups
from grm.executor import Executor

# A task gives its outputs whole ({output: table}) or as a stream of (output, table) pieces, each written as it
# comes (a stage that makes big rows, like JPEG frames, then holds one piece at a time, not a whole shard).
TaskOutput = dict[str, pa.Table] | Iterable[tuple[str, pa.Table]]


@dataclass(frozen=True)
class Task:
    task_id: str  # names the part files: must be stable across runs
    args: tuple
    size: int = 1  # units of progress the task stands for (episodes, pairs...)


def part_path(work_dir: Path, task: Task, output: str) -> Path:
    return work_dir / f"{task.task_id}.{output}.parquet"


def write_task_outputs(
    fn: Callable[..., TaskOutput], args: tuple, paths: dict[str, Path], row_groups_by: dict[str, str]
) -> None:
    """Run one task where the executor put it and write its tables as they come."""
    result = fn(*args)
    pieces = result.items() if isinstance(result, dict) else result
    with ExitStack() as files:
        writers: dict[str, pq.ParquetWriter] = {}
        for output, table in pieces:
            if output not in writers:
                tmp = files.enter_context(atomic_path(paths[output]))
                writers[output] = files.enter_context(pq.ParquetWriter(tmp, table.schema, **PARQUET_OPTIONS))
            write_row_groups(writers[output], table, row_groups_by.get(output))
        if missing := sorted(set(paths) - set(writers)):
            raise ValueError(f"{getattr(fn, '__name__', fn)} gave no table for {missing}")


def run_tasks(
    fn: Callable[..., TaskOutput],
    tasks: Sequence[Task],
    work_dir: Path,
    executor: Executor,
    outputs: tuple[str, ...],
    advance: Callable[[int], None] = lambda n: None,
    row_groups_by: dict[str, str] | None = None,
    collect: tuple[str, ...] | None = None,
) -> list[dict[str, pa.Table]]:
    """Run the tasks not yet done; return every task's {output: table} for the `collect` outputs, in task order.

    `fn(*task.args)` gives every name in `outputs` at least one table; `row_groups_by`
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
