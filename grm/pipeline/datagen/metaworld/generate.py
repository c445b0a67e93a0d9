"""`grm datagen metaworld`: plan, render (in parallel, resumable), write a LeRobot dataset."""

from __future__ import annotations

import json
import shutil
from dataclasses import dataclass, field
from pathlib import Path

import polars as pl

from grm.console import progress_bar
from grm.contracts import SIDECAR_PATH
from grm.executor import LocalExecutor
from grm.fingerprint import fingerprint_json
from grm.manifest import code_versions
from grm.pipeline.datagen.metaworld.config import MetaworldConfig
from grm.pipeline.datagen.metaworld.rollout import plan_episodes
from grm.pipeline.datagen.metaworld.staging import render_to_staging, staged_path
from grm.pipeline.datagen.metaworld.writer import GENERATION_RECORD, write_dataset


class DatagenError(RuntimeError):
    """Generation cannot start or finish; the message says why and what to do."""


@dataclass
class GenerationReport:
    out: Path
    state: str  # "generated" | "up to date"
    crashed: dict[str, str] = field(default_factory=dict)  # plan key -> why the simulator failed (not written)


def _record(config: MetaworldConfig) -> dict:
    return {"config": config.params(), "versions": code_versions("metaworld", "mujoco", "lerobot")}


def generate(config: MetaworldConfig, out: Path, workers: int = 1) -> GenerationReport:
    """Generate the dataset at `out`; a finished dataset with the same parameters is left as is.

    Rendered episodes wait in OUT.staging/ until the dataset is written, so a killed
    run re-renders only what it had not finished; the dataset appears at OUT
    only once complete.
    """
    out = out.resolve()
    record = _record(config)
    if out.exists():
        existing = out / GENERATION_RECORD
        if existing.exists() and json.loads(existing.read_text()) == record:
            return GenerationReport(out, "up to date")
        raise DatagenError(
            f"{out} already exists and was not generated with these parameters; remove it or pick another --out"
        )
    staging = out.with_name(f"{out.name}.staging") / fingerprint_json(record)[:12]
    staging.mkdir(parents=True, exist_ok=True)
    plans = plan_episodes(
        list(config.tasks), config.episodes_per_task, list(config.modes), config.seed, list(config.cameras), config.size
    )
    report = GenerationReport(out, "generated")
    pending = [p for p in plans if not staged_path(staging, p).exists()]
    with progress_bar() as progress:
        bar = progress.add_task("render episodes", total=len(plans), completed=len(plans) - len(pending))
        for _, result in LocalExecutor(workers).run(render_to_staging, [(p, staging) for p in pending]):
            if result["error"]:
                report.crashed[result["key"]] = result["error"]
            progress.advance(bar)
    staged = [staged_path(staging, p) for p in plans if staged_path(staging, p).exists()]
    if not staged:
        raise DatagenError(f"every episode crashed in the simulator: {report.crashed}")
    writing = out.with_name(f"{out.name}.writing")
    shutil.rmtree(writing, ignore_errors=True)  # an interrupted write starts over; rendering is what resumes
    with progress_bar() as progress:
        bar = progress.add_task("write LeRobot dataset", total=len(staged))
        write_dataset(writing, config, staged, record, lambda n: progress.advance(bar, n))
    writing.rename(out)
    shutil.rmtree(staging.parent, ignore_errors=True)
    return report


def summarize_generated(out: Path) -> pl.DataFrame:
    """Per task: episodes, frames and outcomes of a generated dataset (from its sidecar and lerobot metadata)."""
    sidecar = pl.read_parquet(out / SIDECAR_PATH)
    lengths = pl.read_parquet(out / "meta" / "episodes" / "*" / "*.parquet", columns=["episode_index", "length"])
    return (
        sidecar.join(lengths, on="episode_index")
        .group_by("generator_task")
        .agg(
            pl.len().alias("episodes"),
            pl.col("length").sum().alias("frames"),
            *[(pl.col("outcome") == o).sum().alias(o) for o in ("success", "partial", "failure")],
        )
        .sort("generator_task")
    )
