"""The ingest stage: sources -> `episodes.parquet`, resumable, incremental per source."""

from __future__ import annotations

import shutil
from dataclasses import dataclass, field
from typing import Any

import pyarrow as pa
import pyarrow.compute as pc

from grm.contracts import EPISODE_RECORDS, EPISODES
from grm.corpus import Corpus
from grm.corpus_lock import corpus_lock
from grm.executor import Executor, LocalExecutor
from grm.fingerprint import fingerprint_json, fingerprint_tree
from grm.manifest import StageRecord, code_versions
from grm.pipeline.ingest.candidate import EpisodeCandidate
from grm.pipeline.ingest.lerobot import lerobot_candidates
from grm.pipeline.ingest.raw_video import raw_video_candidates
from grm.pipeline.ingest.source import SourceError, SourceSpec
from grm.pipeline.ingest.verify import VERIFY_MODES, verify_batch
from grm.pipeline.stage import Stage, StageTask
from grm.splits import SplitFractions
from grm.stages import output_sizes

READERS = {"lerobot": lerobot_candidates, "raw_video": raw_video_candidates}


@dataclass(frozen=True)
class IngestOptions:
    verify: str = "packets"  # bitstream damage is caught by `grm frames`, which decodes anyway
    splits: SplitFractions = field(default_factory=SplitFractions)
    batch_size: int = 16  # episodes per resumable task

    def __post_init__(self):
        if self.verify not in VERIFY_MODES:
            raise ValueError(f"verify must be one of {VERIFY_MODES}, got {self.verify!r}")


@dataclass
class SourceResult:
    name: str
    state: str  # "ingested" | "up to date" | "failed"
    ok: int = 0
    quarantined: int = 0
    error: str | None = None


@dataclass(frozen=True)
class IngestTask(StageTask):
    counted = "candidates"
    spec: SourceSpec
    candidates: list[EpisodeCandidate]
    verify: str


class IngestStage(Stage):
    """Incremental per source: a source whose files, options and code versions are unchanged is not read again."""

    name = "ingest"
    outputs = ("episodes",)
    libraries = ("pyarrow", "av", "lerobot")

    def __init__(self, corpus: Corpus, config: IngestOptions, specs: list[SourceSpec]):
        super().__init__(corpus, config)
        names = [s.name for s in specs]
        if len(set(names)) != len(names):
            raise ValueError(f"source names must be unique, got {names}")
        self.specs = specs
        self.versions = code_versions(*self.libraries)

    def source_params(self, spec: SourceSpec) -> dict[str, Any]:
        return {"source": spec.params(), "verify": self.config.verify}

    def plan_source(self, spec: SourceSpec) -> list[IngestTask]:
        candidates: list[EpisodeCandidate] = READERS[spec.format](spec)
        step = self.config.batch_size
        return [
            IngestTask(f"batch-{i // step:06d}", spec, batch, self.config.verify)
            for i in range(0, len(candidates), step)
            if (batch := candidates[i : i + step])
        ]

    def plan(self) -> list[IngestTask]:
        return [task for spec in self.specs for task in self.plan_source(spec)]

    @staticmethod
    def run_task(task: IngestTask) -> dict[str, pa.Table]:
        return verify_batch(task.spec, task.candidates, task.verify)

    def ingest_source(self, spec: SourceSpec, fingerprint: str, executor: Executor) -> list[dict[str, pa.Table]]:
        tasks = self.plan_source(spec)
        run_key = fingerprint_json([self.source_params(spec), fingerprint, self.versions])[:12]
        work_dir = self.corpus.work_dir(self.name) / f"{spec.name}-{run_key}"
        parts = self.execute(tasks, work_dir, executor, label=f"ingest {spec.name}")
        self.keep_task_stats(tasks, work_dir, f"{self.name}-{spec.name}")
        # Done: drop this run's checkpoints and those of earlier, abandoned runs of the same source.
        for stale in work_dir.parent.iterdir():
            if stale.name.rsplit("-", 1)[0] == spec.name:
                shutil.rmtree(stale, ignore_errors=True)
        self.corpus.prune_work_dirs()
        return parts

    def run(self, executor: Executor | None = None) -> list[SourceResult]:
        """Ingest the sources under the corpus's write lock; those already in the corpus and not named are kept."""
        with corpus_lock(self.corpus.root, "grm ingest " + " ".join(spec.name for spec in self.specs)):
            return self._run(executor or LocalExecutor())

    def _run(self, executor: Executor) -> list[SourceResult]:
        self.corpus.root.mkdir(parents=True, exist_ok=True)
        prior = self.corpus.manifest.stages.get(self.name)
        has_episodes = prior is not None and self.corpus.has(EPISODES)
        ingested = set(pc.unique(self.corpus.read(EPISODES).column("source")).to_pylist()) if has_episodes else set()
        params = {"sources": dict(prior.params["sources"]) if prior else {}, "splits": vars(self.config.splits)}
        inputs = dict(prior.inputs) if prior else {}
        parts, failed, read = [], {}, set()
        for spec in self.specs:
            try:
                fingerprint = fingerprint_tree(spec.root)
                current = (
                    prior is not None
                    and prior.versions == self.versions
                    and params["sources"].get(spec.name) == self.source_params(spec)
                    and inputs.get(spec.name) == fingerprint
                    and spec.name in ingested
                )
                if not current:
                    parts += self.ingest_source(spec, fingerprint, executor)
                    params["sources"][spec.name], inputs[spec.name] = self.source_params(spec), fingerprint
                    read.add(spec.name)
            except (SourceError, OSError) as exc:
                failed[spec.name] = str(exc)
        self.read_sources = read
        if not parts and not ingested:
            return [SourceResult(name, "failed", error=error) for name, error in failed.items()]
        outputs = self.publish([], parts, None)
        # A source whose first ingest failed has no rows, so it gets no record either.
        kept = set(pc.unique(self.corpus.read(EPISODES).column("source")).to_pylist())
        params["sources"] = {n: p for n, p in params["sources"].items() if n in kept}
        inputs = {n: f for n, f in inputs.items() if n in kept}
        sizes = output_sizes(self.corpus, outputs)
        self.corpus.manifest.record(self.name, StageRecord(params, inputs, outputs, self.versions, sizes))
        return [self._result(spec.name, failed.get(spec.name)) for spec in self.specs]

    def publish(self, tasks, parts, work_dir) -> dict[str, str]:
        """The re-read sources' episodes (parts) merged with the other sources already in the corpus."""
        prior = self.corpus.manifest.stages.get(self.name)
        existing = self.corpus.read(EPISODES) if self.corpus.has(EPISODES) else None
        tables = [part["episodes"] for part in parts]
        if existing is not None:
            others = pc.invert(pc.is_in(existing.column("source"), pa.array(sorted(self.read_sources), pa.string())))
            tables.insert(0, existing.filter(others).drop_columns(["split"]))
        records = EPISODE_RECORDS.conform(pa.concat_tables(tables), "ingested episodes")
        table = EPISODES.conform(_with_splits(records, self.config.splits), "ingested episodes")
        if prior is not None and existing is not None and existing.equals(table):
            return {EPISODES.filename: prior.outputs[EPISODES.filename]}  # nothing changed: leave the file alone
        return {EPISODES.filename: self.corpus.write(EPISODES, table)}

    def _result(self, name: str, error: str | None) -> SourceResult:
        if error is not None:
            return SourceResult(name, "failed", error=error)
        episodes = self.corpus.read(EPISODES)
        status = episodes.filter(pc.equal(episodes.column("source"), name)).column("status")
        ok = pc.sum(pc.equal(status, "ok")).as_py() or 0
        state = "ingested" if name in self.read_sources else "up to date"
        return SourceResult(name, state, ok, len(status) - ok)


def _with_splits(records: pa.Table, splits: SplitFractions) -> pa.Table:
    records = records.sort_by("episode_id")
    split = [splits.assign(eid) for eid in records.column("episode_id").to_pylist()]
    return records.append_column("split", pa.array(split, pa.string()))


def ingest(
    corpus: Corpus, specs: list[SourceSpec], options: IngestOptions, executor: Executor | None = None
) -> list[SourceResult]:
    """Ingest `specs` into the corpus; sources already in it and not named here are kept."""
    return IngestStage(corpus, options, specs).run(executor)
