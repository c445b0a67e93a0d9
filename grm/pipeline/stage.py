"""The one base of every per-episode corpus stage (ingest, keyframes, sample, pairs, frames).

A stage holds only its own logic: `plan()` cuts its work into typed tasks,
`run_task(task)` computes one task's tables where the executor puts it (a
worker process, a Ray node), and `publish()` turns the finished part files into
the corpus's outputs. `Stage.run` does the bookkeeping once for all of them:
whether the stage is already current (parameters, upstream fingerprints, code
versions), resumable part files under the corpus's work directory, the progress
bar, per-task stats, and the manifest record.
"""

from __future__ import annotations

import json
import shutil
from abc import ABC, abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

import pyarrow as pa

from grm.atomic import write_json_atomic
from grm.console import progress_bar
from grm.corpus import Corpus
from grm.corpus_lock import corpus_lock
from grm.executor import Executor, LocalExecutor
from grm.fingerprint import fingerprint_file
from grm.pipeline.resumable import TaskOutput, part_path, run_tasks, stats_path
from grm.stages import StageRun, publish_directory


@dataclass(frozen=True)
class StageTask:
    """One unit of a stage's work; `task_id` names its part files and must be stable across runs."""

    task_id: str
    counted: ClassVar[str]  # the list field whose length is the task's units of progress (its episodes)

    @property
    def size(self) -> int:
        return len(getattr(self, self.counted))


class Stage(ABC):
    """A corpus stage: subclasses set `name`, `outputs`, and implement plan / run_task / publish."""

    name: ClassVar[str]
    outputs: ClassVar[tuple[str, ...]]  # the tables each task writes as part files
    collect: ClassVar[tuple[str, ...] | None] = None  # the outputs publish() reads back (None: all)
    row_groups_by: ClassVar[dict[str, str]] = {}  # output -> column whose runs of equal values are row groups
    libraries: ClassVar[tuple[str, ...]] = ("pyarrow",)  # whose versions make a run current
    updates_upstream: ClassVar[bool] = False  # publish() may re-record upstream outputs (frames' quarantine)

    def __init__(self, corpus: Corpus, config: Any = None):
        self.corpus, self.config = corpus, config

    def params(self) -> dict[str, Any]:
        """The parameters recorded in the manifest (a change re-runs the stage)."""
        return self.config.params()

    def extra_inputs(self) -> dict[str, str]:
        """Fingerprints of inputs that are not upstream stage outputs (e.g. the annotation store)."""
        return {}

    @abstractmethod
    def plan(self) -> Sequence[StageTask]:
        """The tasks of this run, from the corpus's current upstream tables."""

    @staticmethod
    @abstractmethod
    def run_task(task: StageTask) -> TaskOutput:
        """One task's tables, {output: table} or streamed (output, table) pieces (runs in a worker)."""

    @abstractmethod
    def publish(self, tasks: Sequence[StageTask], parts: list[dict[str, pa.Table]], work_dir: Path) -> dict[str, str]:
        """Write the stage's outputs from the finished tasks; return {output path: sha256} for the manifest."""

    def run(self, executor: Executor | None = None) -> bool:
        """Run the stage unless it is current (under the corpus's write lock); True when it wrote its outputs."""
        with corpus_lock(self.corpus.root, f"grm {self.name}"):
            run = StageRun.plan(
                self.corpus, self.name, self.params(), *self.libraries, extra_inputs=self.extra_inputs()
            )
            if run.is_done(self.corpus):
                return False
            tasks = self.plan()
            work_dir = run.work_dir(self.corpus)
            parts = self.execute(tasks, work_dir, executor)
            outputs = self.publish(tasks, parts, work_dir)
            if self.updates_upstream:  # record the upstream fingerprints as they are now
                run = StageRun.plan(
                    self.corpus, self.name, self.params(), *self.libraries, extra_inputs=self.extra_inputs()
                )
            self.keep_task_stats(tasks, work_dir)
            run.record(self.corpus, outputs)
            return True

    def execute(
        self, tasks: Sequence[StageTask], work_dir: Path, executor: Executor | None = None, label: str | None = None
    ) -> list[dict[str, pa.Table]]:
        """Run the tasks not done yet under `work_dir` with a progress bar; the `collect` tables of every task."""
        with progress_bar() as progress:
            bar = progress.add_task(label or self.name, total=sum(t.size for t in tasks))
            return run_tasks(
                type(self).run_task, tasks, work_dir, executor or LocalExecutor(), self.outputs,
                lambda n: progress.advance(bar, n), self.row_groups_by, self.collect,
            )  # fmt: skip

    def publish_shards(self, tasks: Sequence[StageTask], work_dir: Path, output: str, folder: str) -> dict[str, str]:
        """Each task's `output` part becomes CORPUS/folder/part-NNNNN.parquet, swapped in whole."""
        shards = work_dir / "publish"
        shutil.rmtree(shards, ignore_errors=True)
        shards.mkdir()
        outputs = {}
        for i, task in enumerate(tasks):
            name = f"part-{i:05d}.parquet"
            part_path(work_dir, task, output).rename(shards / name)
            outputs[f"{folder}/{name}"] = fingerprint_file(shards / name)
        publish_directory(shards, self.corpus.root / folder)
        return outputs

    def keep_task_stats(self, tasks: Sequence[StageTask], work_dir: Path, stem: str | None = None) -> None:
        """Every task's stats (rows per output, seconds, worker) in CORPUS/.stats/<stem>.json, kept after the run."""
        stats = [json.loads(p.read_text()) for t in tasks if (p := stats_path(work_dir, t)).exists()]
        stem = stem or self.name
        write_json_atomic({"stage": self.name, "tasks": stats}, self.corpus.root / ".stats" / f"{stem}.json")
