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
from grm.fingerprint import fingerprint_json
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


def upstream_fingerprints(corpus: Corpus, stage: str) -> dict[str, str]:
    """{upstream stage: fingerprint of its recorded outputs}, after checking each is current."""
    stages = corpus.manifest.stages
    out = {}
    for dep in STAGE_DEPENDENCIES[stage]:
        record = stages.get(dep)
        if record is None:
            raise StaleInputError(f"{corpus.root} has no {dep} output yet: run `grm {dep}` first")
        if STAGE_DEPENDENCIES[dep] and _stage_inputs(record) != upstream_fingerprints(corpus, dep):
            raise StaleInputError(
                f"{corpus.root}: the {dep} output is out of date (its inputs changed): re-run `grm {dep}`"
            )
        out[dep] = fingerprint_json(record.outputs)
    return out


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
            and all((corpus.root / output).exists() for output in record.outputs)
        )

    def work_dir(self, corpus: Corpus) -> Path:
        """Checkpoints of this exact run (other parameters never reuse them)."""
        return corpus.work_dir(self.name) / fingerprint_json([self.params, self.inputs, self.versions])[:12]

    def record(self, corpus: Corpus, outputs: dict[str, str]) -> None:
        corpus.manifest.record(self.name, StageRecord(self.params, self.inputs, outputs, self.versions))
        shutil.rmtree(corpus.work_dir(self.name), ignore_errors=True)


def publish_directory(finished: Path, target: Path) -> None:
    """Swap a finished shard directory into place; the old one is removed only after the swap."""
    old = target.with_name(f".{target.name}.old-{os.getpid()}")
    if target.exists():
        target.rename(old)
    finished.rename(target)
    shutil.rmtree(old, ignore_errors=True)
