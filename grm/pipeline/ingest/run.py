"""The ingest stage: sources -> `episodes.parquet`, resumable, incremental per source."""

from __future__ import annotations

import shutil
from dataclasses import dataclass, field

import pyarrow as pa
import pyarrow.compute as pc

from grm.console import progress_bar
from grm.contracts import EPISODE_RECORDS, EPISODES
from grm.corpus import Corpus
from grm.executor import Executor, LocalExecutor
from grm.fingerprint import fingerprint_json, fingerprint_tree
from grm.manifest import StageRecord, code_versions
from grm.pipeline.ingest.candidate import EpisodeCandidate
from grm.pipeline.ingest.lerobot import lerobot_candidates
from grm.pipeline.ingest.raw_video import raw_video_candidates
from grm.pipeline.ingest.source import SourceError, SourceSpec
from grm.pipeline.ingest.verify import VERIFY_MODES, verify_batch
from grm.pipeline.resumable import Task, run_tasks
from grm.splits import SplitFractions

STAGE = "ingest"
READERS = {"lerobot": lerobot_candidates, "raw_video": raw_video_candidates}


@dataclass(frozen=True)
class IngestOptions:
    verify: str = "full"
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


def _source_params(spec: SourceSpec, options: IngestOptions) -> dict:
    return {"source": spec.params(), "verify": options.verify}


def _ingest_source(
    corpus: Corpus, spec: SourceSpec, options: IngestOptions, fingerprint: str, versions: dict, executor: Executor
) -> pa.Table:
    candidates: list[EpisodeCandidate] = READERS[spec.format](spec)
    run_key = fingerprint_json([_source_params(spec, options), fingerprint, versions])[:12]
    work_dir = corpus.work_dir(STAGE) / f"{spec.name}-{run_key}"
    step = options.batch_size
    tasks = [
        Task(task_id=f"batch-{i // step:06d}", args=(spec, candidates[i : i + step], options.verify), size=len(batch))
        for i in range(0, len(candidates), step)
        if (batch := candidates[i : i + step])
    ]
    with progress_bar() as progress:
        bar = progress.add_task(f"ingest {spec.name}", total=len(candidates))
        parts = run_tasks(
            verify_batch, tasks, work_dir, executor, ("episodes",),
            lambda n: progress.advance(bar, n),
        )  # fmt: skip
    # Done: drop this run's checkpoints and those of earlier, abandoned runs of the same source.
    for stale in work_dir.parent.iterdir():
        if stale.name.rsplit("-", 1)[0] == spec.name:
            shutil.rmtree(stale, ignore_errors=True)
    return pa.concat_tables(part["episodes"] for part in parts)


def _with_splits(records: pa.Table, splits: SplitFractions) -> pa.Table:
    records = records.sort_by("episode_id")
    split = [splits.assign(eid) for eid in records.column("episode_id").to_pylist()]
    return records.append_column("split", pa.array(split, pa.string()))


def ingest(
    corpus: Corpus, specs: list[SourceSpec], options: IngestOptions, executor: Executor | None = None
) -> list[SourceResult]:
    """Ingest `specs` into the corpus; sources already in it and not named here are kept."""
    executor = executor or LocalExecutor()
    names = [s.name for s in specs]
    if len(set(names)) != len(names):
        raise ValueError(f"source names must be unique, got {names}")
    corpus.root.mkdir(parents=True, exist_ok=True)
    manifest = corpus.manifest
    prior = manifest.stages.get(STAGE)
    existing = corpus.read(EPISODES) if corpus.has(EPISODES) else None
    versions = code_versions("pyarrow", "av", "lerobot")
    params = {"sources": dict(prior.params["sources"]) if prior else {}, "splits": vars(options.splits)}
    inputs = dict(prior.inputs) if prior else {}

    kept: dict[str, pa.Table] = {}
    if existing is not None:
        for name in pc.unique(existing.column("source")).to_pylist():
            kept[name] = existing.filter(pc.equal(existing.column("source"), name)).drop_columns(["split"])
    results = []
    for spec in specs:
        source_params = _source_params(spec, options)
        try:
            fingerprint = fingerprint_tree(spec.root)
            current = (
                prior is not None
                and prior.versions == versions
                and params["sources"].get(spec.name) == source_params
                and inputs.get(spec.name) == fingerprint
                and spec.name in kept
            )
            if not current:
                kept[spec.name] = _ingest_source(corpus, spec, options, fingerprint, versions, executor)
                params["sources"][spec.name], inputs[spec.name] = source_params, fingerprint
        except (SourceError, OSError) as exc:
            results.append(SourceResult(spec.name, "failed", error=str(exc)))
            continue
        status = kept[spec.name].column("status")
        ok = pc.sum(pc.equal(status, "ok")).as_py() or 0
        results.append(SourceResult(spec.name, "up to date" if current else "ingested", ok, len(status) - ok))

    if not kept:
        return results
    records = EPISODE_RECORDS.conform(pa.concat_tables(kept.values()), "ingested episodes")
    table = EPISODES.conform(_with_splits(records, options.splits), "ingested episodes")
    if prior is not None and existing is not None and existing.equals(table):
        sha = prior.outputs[EPISODES.filename]  # nothing changed: leave the file alone
    else:
        sha = corpus.write(EPISODES, table)
    # A source whose first ingest failed has no rows, so it gets no record either.
    params["sources"] = {n: p for n, p in params["sources"].items() if n in kept}
    inputs = {n: f for n, f in inputs.items() if n in kept}
    manifest.record(STAGE, StageRecord(params, inputs, {EPISODES.filename: sha}, versions))
    return results
