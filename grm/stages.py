"""Bookkeeping every corpus stage shares: what it depends on, whether its output is current, where it works.

A stage's inputs are the fingerprints of the outputs its upstream stages
recorded in the manifest; a stage whose parameters, inputs and code versions
match its own record is done. Reading an upstream output that is itself out of
date (its own inputs changed since it ran) is refused with the command to re-run.
"""

from __future__ import annotations

import os
import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from grm.corpus import Corpus
from grm.fingerprint import fingerprint_file, fingerprint_json
from grm.manifest import StageRecord, code_versions

STAGE_DEPENDENCIES: dict[str, tuple[str, ...]] = {
    "ingest": (),
    "keyframes": ("ingest",),
    "sample": ("ingest", "keyframes"),
    "pairs": ("ingest", "sample"),
    "frames": ("ingest", "pairs"),
    "stats": ("ingest", "keyframes", "sample", "pairs"),  # reports: read, never recorded
    "export": ("ingest", "pairs", "frames"),
}


class StaleInputError(RuntimeError):
    """An upstream output is missing or out of date; the message says which command to run."""


def damaged_outputs(corpus: Corpus, record: StageRecord) -> list[str]:
    """What is wrong with a record's outputs on disk: missing files, or sizes other than those recorded.

    A size check costs a stat per file; `grm verify` also compares every file's sha256.
    """
    problems = []
    for output in record.outputs:
        size = corpus.size(output)
        if size is None:
            problems.append(f"{output} is missing")
        elif output in record.sizes and size != record.sizes[output]:
            problems.append(f"{output} is {size} bytes, the manifest recorded {record.sizes[output]}")
    return problems


def verify_outputs(corpus: Corpus) -> dict[str, list[str]]:
    """{stage: problems} for every recorded stage: missing files, wrong sizes, sha256 other than recorded."""
    report = {}
    for name, record in sorted(corpus.manifest.stages.items()):
        problems = damaged_outputs(corpus, record)
        broken = {p.split(" ", 1)[0] for p in problems}
        for output, sha in record.outputs.items():
            if output not in broken and fingerprint_file(corpus.root / output) != sha:
                problems.append(f"{output}: its bytes changed since `grm {name}` wrote it (sha256 differs)")
        report[name] = problems
    return report


def output_sizes(corpus: Corpus, outputs: dict[str, str]) -> dict[str, int]:
    return {output: corpus.size(output) for output in outputs}


def upstream_fingerprints(corpus: Corpus, stage: str) -> dict[str, str]:
    """{upstream stage: fingerprint of its recorded outputs}, after checking each is current and intact."""
    stages = corpus.manifest.stages
    out = {}
    for dep in STAGE_DEPENDENCIES[stage]:
        record = stages.get(dep)
        if record is None:
            raise StaleInputError(f"{corpus.root} has no {dep} output yet: run `grm {dep}` first")
        if damaged := damaged_outputs(corpus, record):
            raise StaleInputError(f"{corpus.root}: the {dep} output is damaged ({'; '.join(damaged[:3])}): "
                                  f"re-run `grm {dep}` (`grm verify` checks every output)")  # fmt: skip
        if STAGE_DEPENDENCIES[dep] and _stage_inputs(record) != upstream_fingerprints(corpus, dep):
            raise StaleInputError(
                f"{corpus.root}: the {dep} output is out of date (its inputs changed): re-run `grm {dep}`"
            )
        out[dep] = fingerprint_json(record.outputs)
    return out


def stale_reason(corpus: Corpus, stage: str) -> str | None:
    """Why a stage's recorded outputs are not current (None: they are), with the command that fixes it."""
    record = corpus.manifest.stages.get(stage)
    if record is None:
        return f"not in the manifest: re-run `grm {stage}`"
    if damaged := damaged_outputs(corpus, record):
        return f"damaged ({damaged[0]}): re-run `grm {stage}`"
    try:
        current = upstream_fingerprints(corpus, stage)
    except StaleInputError as exc:
        return str(exc).removeprefix(f"{corpus.root}: ")
    if _stage_inputs(record) != current:
        return f"stale (its inputs changed since it ran): re-run `grm {stage}`"
    return None


def _stage_inputs(record) -> dict[str, str]:
    """The part of a record's inputs that are upstream stage outputs."""
    return {k: v for k, v in record.inputs.items() if k in STAGE_DEPENDENCIES}


@dataclass(frozen=True)
class StageRun:
    """One run of a stage: its name, parameters, upstream fingerprints and code versions."""

    name: str
    params: dict[str, Any]
    inputs: dict[str, str]
    versions: dict[str, str]

    @classmethod
    def plan(
        cls, corpus: Corpus, name: str, params: dict[str, Any], *libraries: str, extra_inputs: dict | None = None
    ) -> StageRun:
        """`extra_inputs`: fingerprints of inputs that are not stage outputs (e.g. the annotation store)."""
        inputs = upstream_fingerprints(corpus, name) | (extra_inputs or {})
        return cls(name, params, inputs, code_versions(*libraries))

    def is_done(self, corpus: Corpus) -> bool:
        record = corpus.manifest.stages.get(self.name)
        return (
            record is not None
            and record.same_run(self.params, self.inputs, self.versions)
            and not damaged_outputs(corpus, record)
        )

    def work_dir(self, corpus: Corpus) -> Path:
        """Checkpoints of this exact run (other parameters never reuse them)."""
        return corpus.work_dir(self.name) / fingerprint_json([self.params, self.inputs, self.versions])[:12]

    def record(self, corpus: Corpus, outputs: dict[str, str]) -> None:
        record = StageRecord(self.params, self.inputs, outputs, self.versions, output_sizes(corpus, outputs))
        corpus.manifest.record(self.name, record)
        shutil.rmtree(corpus.work_dir(self.name), ignore_errors=True)
        corpus.prune_work_dirs()


def publish_directory(finished: Path, target: Path) -> None:
    """Swap a finished shard directory into place; the old one is removed only after the swap."""
    old = target.with_name(f".{target.name}.old-{os.getpid()}")
    if target.exists():
        target.rename(old)
    finished.rename(target)
    shutil.rmtree(old, ignore_errors=True)
