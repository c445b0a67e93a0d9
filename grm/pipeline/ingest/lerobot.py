"""LeRobot v3.0 datasets from a local root, read through lerobot's own metadata classes.

Videos are not decoded here: each episode becomes a candidate that points at its
[from_timestamp, to_timestamp) window of each camera's video file. Per-frame
columns (success flags, language) are read from the data parquet files, one file
at a time, so one unreadable file quarantines only its own episodes. A dataset
made by `grm datagen` also carries meta/grm_episodes.parquet (outcome from the
simulator, paraphrases, ground-truth keyframes), which takes precedence.
"""

from __future__ import annotations

import json
from collections import defaultdict
from pathlib import Path
from typing import Any

import polars as pl
import pyarrow as pa
import pyarrow.parquet as pq

from grm.columns import ColumnRef
from grm.contracts import EPISODE_SIDECAR, SIDECAR_PATH, ContractError
from grm.pipeline.ingest.candidate import CameraVideo, EpisodeCandidate, resolve_task
from grm.pipeline.ingest.source import SourceError, SourceSpec
from grm.pipeline.lerobot_import import quiet_lerobot_import
from grm.video import VideoSegment
from grm.vocabulary import OUTCOMES

SUCCESS_COLUMNS = ("next.success", "is_episode_successful", "success")  # searched in this order
OUTCOME_COLUMN = "outcome"  # an episode-level column holding one of OUTCOMES


def _check_layout(root: Path) -> None:
    """Fail before lerobot would fall back to downloading missing metadata from the Hub."""
    info_path = root / "meta" / "info.json"
    if not info_path.exists():
        raise SourceError(f"{root}: not a LeRobot dataset (meta/info.json missing)")
    try:
        version = json.loads(info_path.read_text()).get("codebase_version", "?")
    except (OSError, json.JSONDecodeError) as exc:
        raise SourceError(f"{info_path}: unreadable ({exc})") from exc
    if not str(version).startswith("v3"):
        raise SourceError(
            f"{root}: LeRobot dataset version {version}; only v3.x is read. Convert it with lerobot's "
            "`python -m lerobot.datasets.v30.convert_dataset_v21_to_v30`"
        )
    for required in ("meta/tasks.parquet", "meta/episodes"):
        if not (root / required).exists():
            raise SourceError(f"{root}: LeRobot metadata incomplete ({required} missing)")


def _load_metadata(spec: SourceSpec):
    _check_layout(spec.root)
    quiet_lerobot_import()
    from lerobot.datasets.dataset_metadata import LeRobotDatasetMetadata

    try:
        return LeRobotDatasetMetadata(repo_id=f"local/{spec.name}", root=spec.root)
    except Exception as exc:  # lerobot raises many kinds; all mean the same to us
        raise SourceError(f"{spec.root}: lerobot cannot read the metadata ({type(exc).__name__}: {exc})") from exc


def _camera_views(spec: SourceSpec, meta) -> dict[str, str]:
    videos = [k for k in meta.video_keys if k not in meta.depth_keys]
    if spec.views:
        for camera in spec.views:
            if camera in meta.image_keys:
                raise SourceError(f"{spec.root}: camera {camera!r} is stored as images; only video cameras are read")
            if camera not in videos:
                raise SourceError(f"{spec.root}: no video camera {camera!r} (cameras: {videos})")
        return dict(spec.views)
    views = {camera: spec.view_of(camera) for camera in videos}
    unnamed = [camera for camera, view in views.items() if view is None]
    if unnamed or not views:
        hint = " ".join(f"--view {camera}=VIEW" for camera in unnamed)
        raise SourceError(
            f"{spec.root}: camera(s) {unnamed or videos} have no canonical view; map them ({hint}) "
            "or with `views:` in the catalog"
        )
    return views


def _frame_columns(spec: SourceSpec, meta, episode_columns: list[str]) -> tuple[str | None, str | None]:
    """(episode-level success/outcome column, frame-level success column) to read outcomes from."""
    frame_columns = {k for k, f in meta.features.items() if f["dtype"] not in ("video", "image")}
    for key in spec.task_keys:
        if key not in frame_columns:
            raise SourceError(f"{spec.root}: task key {key!r} is not a data column (columns: {sorted(frame_columns)})")
    for key in (spec.gripper_key, spec.ee_position_key):
        if key is not None and ColumnRef.parse(key).name not in frame_columns:
            columns = sorted(frame_columns)
            raise SourceError(f"{spec.root}: signal column {key!r} is not a data column (columns: {columns})")
    if spec.success_key:
        if spec.success_key in episode_columns:
            return spec.success_key, None
        if spec.success_key in frame_columns:
            return None, spec.success_key
        raise SourceError(f"{spec.root}: success key {spec.success_key!r} is neither an episode nor a data column")
    for column in (OUTCOME_COLUMN, *SUCCESS_COLUMNS):
        if column in episode_columns:
            return column, None
    return None, next((c for c in SUCCESS_COLUMNS if c in frame_columns), None)


def _read_frame_facts(
    root: Path, data_file: str, task_keys: tuple[str, ...], success_column: str | None
) -> dict[int, dict[str, Any]]:
    """Per episode in one data file: row count, first value of each task key, whether success ever held."""
    aggregations = [pl.len().alias("rows")]
    aggregations += [pl.col(k).first().alias(k) for k in task_keys]
    if success_column:
        aggregations.append(pl.col(success_column).cast(pl.Boolean).any().alias("success"))
    columns = ["episode_index", *task_keys, *([success_column] if success_column else [])]
    table = pl.read_parquet(root / data_file, columns=columns).group_by("episode_index").agg(aggregations)
    return {row["episode_index"]: row for row in table.to_dicts()}


def _episode_outcome(value: Any) -> str:
    """An outcome string as is, a success flag as success/failure."""
    if isinstance(value, str):
        if value not in OUTCOMES:
            raise ValueError(f"outcome {value!r} is not one of {', '.join(OUTCOMES)}")
        return value
    if value is None:
        return "unknown"
    return "success" if bool(value) else "failure"


def _read_sidecar(root: Path) -> dict[int, dict[str, Any]]:
    """grm's per-episode sidecar of a generated dataset (outcome, paraphrases, keyframes), if there is one."""
    path = root / SIDECAR_PATH
    if not path.exists():
        return {}
    try:
        table = EPISODE_SIDECAR.validate(pq.read_table(path), str(path))
    except (OSError, pa.ArrowException, ContractError) as exc:
        raise SourceError(f"{path}: unusable episode sidecar ({exc})") from exc
    return {row["episode_index"]: row for row in table.to_pylist()}


def lerobot_candidates(spec: SourceSpec) -> list[EpisodeCandidate]:
    meta = _load_metadata(spec)
    sidecar = _read_sidecar(spec.root)
    views = _camera_views(spec, meta)
    episodes = meta.episodes.to_list()
    episode_success, frame_success = _frame_columns(spec, meta, meta.episodes.column_names)

    by_file: dict[str, list[int]] = defaultdict(list)
    for ep in episodes:
        by_file[meta.data_path.format(chunk_index=ep["data/chunk_index"], file_index=ep["data/file_index"])].append(
            ep["episode_index"]
        )
    facts: dict[int, dict[str, Any]] = {}
    file_problems: dict[int, str] = {}
    for data_file, indices in sorted(by_file.items()):
        try:
            facts.update(_read_frame_facts(spec.root, data_file, spec.task_keys, frame_success))
        except (OSError, pl.exceptions.PolarsError) as exc:
            for index in indices:
                file_problems[index] = f"data parquet {data_file} unreadable ({type(exc).__name__}: {exc})"

    candidates = []
    for ep in episodes:
        index = ep["episode_index"]
        cand = EpisodeCandidate(key=f"episode_{index:06d}", uri=str(spec.root), fps=float(meta.fps))
        for camera, view in views.items():
            video_file = meta.video_path.format(
                video_key=camera,
                chunk_index=ep[f"videos/{camera}/chunk_index"],
                file_index=ep[f"videos/{camera}/file_index"],
            )
            segment = VideoSegment(
                path=str(spec.root / video_file),
                from_timestamp=float(ep[f"videos/{camera}/from_timestamp"]),
                to_timestamp=float(ep[f"videos/{camera}/to_timestamp"]),
                fps=float(meta.fps),
            )
            cand.cameras.append(CameraVideo(view=view, camera=camera, segment=segment))
        fact = facts.get(index)
        if index in file_problems:
            cand.problem = file_problems[index]
        elif fact is None:
            cand.problem = "episode is empty: no rows in the data parquet"
        elif fact["rows"] != ep["length"]:
            cand.problem = f"data parquet has {fact['rows']} rows but meta/episodes says length {ep['length']}"
        else:
            cand.expected_frames, cand.expected_from = fact["rows"], "the data parquet"
        texts = [fact.get(k) or "" for k in spec.task_keys] if spec.task_keys and fact else list(ep["tasks"] or [])
        generated = sidecar.get(index)
        if generated:
            texts += generated["task_variants"]
            cand.keyframes, cand.keyframes_source = generated["keyframes"], str(spec.root / SIDECAR_PATH)
        cand.task, cand.task_variants = resolve_task(spec, texts)
        try:
            if generated:
                cand.outcome = generated["outcome"]
            elif episode_success:
                cand.outcome = _episode_outcome(ep[episode_success])
            elif frame_success and fact:
                cand.outcome = _episode_outcome(fact["success"])
            else:
                cand.outcome = spec.outcome
        except ValueError as exc:
            cand.problem = cand.problem or f"meta/episodes column {episode_success!r}: {exc}"
        candidates.append(cand)
    return candidates
