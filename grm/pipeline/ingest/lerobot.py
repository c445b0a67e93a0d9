"""LeRobot v3.0 datasets from a local root, read through lerobot's own metadata classes.

Videos are not decoded here: each episode becomes a candidate that points at its
[from_timestamp, to_timestamp) window of each camera's video file, or, for a camera
stored as images (`image` features), at its rows of the data parquet file. Per-frame
columns (task index, success flags, language) are read from the data parquet files,
one file at a time, so one unreadable file quarantines only its own episodes. Tasks
are looked up from each frame's `task_index` in meta/tasks, as lerobot does (the
`tasks` column of meta/episodes is not always there). A dataset made by `grm datagen`
also carries meta/grm_episodes.parquet (outcome from the simulator, paraphrases,
ground-truth keyframes), which takes precedence.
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
from grm.pipeline.ingest.source import SourceError, SourceSpec, source_reader
from grm.pipeline.lerobot_import import quiet_lerobot_import
from grm.video import ImageRows, Source, VideoSegment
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
    """camera -> view of the RGB cameras read (video or image features; depth maps are not pictures)."""
    cameras = [k for k in meta.camera_keys if k not in meta.depth_keys]
    if not cameras:
        raise SourceError(f"{spec.root}: the dataset has no camera (no video or image feature in meta/info.json)")
    if spec.views:
        for camera in spec.views:
            if camera not in cameras:
                raise SourceError(f"{spec.root}: no camera {camera!r} (cameras: {cameras})")
        return dict(spec.views)
    views = {camera: spec.view_of(camera) for camera in cameras}
    unnamed = [camera for camera, view in views.items() if view is None]
    if unnamed:
        hint = " ".join(f"--view {camera}=VIEW" for camera in unnamed)
        raise SourceError(
            f"{spec.root}: camera(s) {unnamed} have no canonical view; map them ({hint}) "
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
    """Per episode in one data file: row count, first and last row, its task indices in order of appearance,
    first value of each task key, whether success ever held."""
    aggregations = [
        pl.len().alias("rows"),
        pl.col("row").min().alias("first_row"),
        pl.col("row").max().alias("last_row"),
        pl.col("task_index").unique(maintain_order=True).alias("task_indices"),
    ]
    aggregations += [pl.col(k).first().alias(k) for k in task_keys]
    if success_column:
        aggregations.append(pl.col(success_column).cast(pl.Boolean).any().alias("success"))
    columns = ["episode_index", "task_index", *task_keys, *([success_column] if success_column else [])]
    table = pl.read_parquet(root / data_file, columns=columns, row_index_name="row")
    return {row["episode_index"]: row for row in table.group_by("episode_index").agg(aggregations).to_dicts()}


def _task_texts(task_indices: list[int], tasks: dict[int, str]) -> list[str]:
    unknown = [i for i in task_indices if i not in tasks]
    if unknown:
        raise ValueError(f"task_index {unknown} not in meta/tasks (it has {len(tasks)} task(s))")
    return [tasks[i] for i in task_indices]


def _rows_problem(fact: dict[str, Any] | None, length: int) -> str | None:
    """Why the data parquet rows of an episode cannot back it, if they cannot."""
    if fact is None:
        return "episode is empty: no rows in the data parquet"
    if fact["rows"] != length:
        return f"data parquet has {fact['rows']} rows but meta/episodes says length {length}"
    if fact["last_row"] - fact["first_row"] + 1 != fact["rows"]:
        return f"its rows in the data parquet are not contiguous (rows {fact['first_row']}..{fact['last_row']})"
    return None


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


def _camera_source(meta, root: Path, ep: dict[str, Any], camera: str, fact: dict[str, Any] | None) -> Source:
    """The episode's window of the camera's video file, or of the data parquet for a camera stored as images."""
    fps = float(meta.fps)
    if camera in meta.image_keys:
        first, rows = (fact["first_row"], fact["rows"]) if fact else (0, 0)  # no rows: quarantined anyway
        data_file = meta.data_path.format(chunk_index=ep["data/chunk_index"], file_index=ep["data/file_index"])
        return ImageRows(str(root / data_file), camera, first / fps, (first + rows) / fps, fps)
    video_file = meta.video_path.format(
        video_key=camera, chunk_index=ep[f"videos/{camera}/chunk_index"], file_index=ep[f"videos/{camera}/file_index"]
    )
    return VideoSegment(
        path=str(root / video_file),
        from_timestamp=float(ep[f"videos/{camera}/from_timestamp"]),
        to_timestamp=float(ep[f"videos/{camera}/to_timestamp"]),
        fps=fps,
    )


@source_reader
def lerobot_candidates(spec: SourceSpec) -> list[EpisodeCandidate]:
    meta = _load_metadata(spec)
    sidecar = _read_sidecar(spec.root)
    views = _camera_views(spec, meta)
    episodes = meta.episodes.to_list()
    tasks = {} if meta.tasks is None else {int(i): str(t) for t, i in meta.tasks["task_index"].items()}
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
        fact = facts.get(index)
        for camera, view in views.items():
            segment = _camera_source(meta, spec.root, ep, camera, fact)
            cand.cameras.append(CameraVideo(view=view, camera=camera, segment=segment))
        cand.problem = file_problems.get(index) or _rows_problem(fact, ep["length"])
        if cand.problem is None:
            cand.expected_frames, cand.expected_from = fact["rows"], "the data parquet"
        texts: list[str] = []
        if spec.task_keys and fact:
            texts = [fact.get(k) or "" for k in spec.task_keys]
        elif fact:
            try:
                texts = _task_texts(fact["task_indices"], tasks)
            except ValueError as exc:
                cand.problem = cand.problem or str(exc)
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
