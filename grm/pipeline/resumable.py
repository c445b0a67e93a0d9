"""Resumable stage work: each task's output tables are written once, under completion names.

A task whose part files all exist is done; a killed run (or a killed driver)
re-runs only the others. The task itself writes its part files, atomically, so
a half-written part never counts as done, a retried task rewrites the same
bytes, and bulk data (JPEG frames, pairs) never passes through the driver.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Iterable, Sequence
from contextlib import ExitStack
from pathlib import Path
from typing import Protocol

import pyarrow as pa
import pyarrow.parquet as pq

from grm.atomic import PARQUET_OPTIONS, atomic_path, write_json_atomic, write_row_groups
from grm.executor import Executor

# A task gives its outputs whole ({output: table}) or as a stream of (output, table) pieces, each written as it
# comes (a stage that makes big rows, like JPEG frames, then holds one piece at a time, not a whole shard).
TaskOutput = dict[str, pa.Table] | Iterable[tuple[str, pa.Table]]


class Task(Protocol):
    task_id: str  # names the part files: must be stable across runs

    @property
    def size(self) -> int: ...  # units of progress the task stands for


def part_path(work_dir: Path, task: Task, output: str) -> Path:
    return work_dir / f"{task.task_id}.{output}.parquet"


def stats_path(work_dir: Path, task: Task) -> Path:
    return work_dir / f"{task.task_id}.stats.json"


def write_task_outputs(
    fn: Callable[[Task], TaskOutput], args: tuple, paths: dict[str, Path], row_groups_by: dict[str, str]
) -> None:
    """Run one task where the executor put it, write its tables as they come, then its stats."""
    (task,) = args
    started = time.perf_counter()
    result = fn(task)
    pieces = result.items() if isinstance(result, dict) else result
    rows: dict[str, int] = {}
    with ExitStack() as files:
        writers: dict[str, pq.ParquetWriter] = {}
        for output, table in pieces:
            if output not in writers:
                tmp = files.enter_context(atomic_path(paths[output]))
                writers[output] = files.enter_context(pq.ParquetWriter(tmp, table.schema, **PARQUET_OPTIONS))
            write_row_groups(writers[output], table, row_groups_by.get(output))
            rows[output] = rows.get(output, 0) + len(table)
        if missing := sorted(set(paths) - set(writers)):
            raise ValueError(f"{getattr(fn, '__qualname__', fn)} gave no table for {missing}")
    seconds = round(time.perf_counter() - started, 3)
    stats = {"task_id": task.task_id, "size": task.size, "rows": rows, "seconds": seconds, "pid": os.getpid()}
    write_json_atomic(stats, stats_path(next(iter(paths.values())).parent, task))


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

    `fn(task)` gives every name in `outputs` at least one table; `row_groups_by`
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
    calls = [(fn, (t,), {o: part_path(work_dir, t, o) for o in outputs}, row_groups_by or {}) for t in pending]
    for i, _ in executor.run(write_task_outputs, calls):
        advance(pending[i].size)
    collect = outputs if collect is None else collect
    return [{o: pq.read_table(part_path(work_dir, t, o)) for o in collect} for t in tasks]
