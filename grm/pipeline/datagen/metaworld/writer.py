"""Staged Metaworld episodes -> a LeRobot v3.0 dataset (lerobot's own writer) plus grm's episode sidecar."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa

from grm.atomic import write_json_atomic, write_parquet_atomic
from grm.contracts import EPISODE_SIDECAR, SIDECAR_PATH
from grm.pipeline.datagen.metaworld.config import CAMERA_VIEWS, MetaworldConfig
from grm.pipeline.datagen.metaworld.staging import load_staged
from grm.pipeline.datagen.metaworld.tasks import TASKS
from grm.pipeline.lerobot_import import quiet_lerobot_import, quiet_libav

GENERATION_RECORD = "meta/grm_datagen.json"  # the generation parameters: a later run compares against them
STATE_DIM, ACTION_DIM = 39, 4  # Metaworld's observation and action


def _features(config: MetaworldConfig) -> dict[str, dict]:
    size = config.size
    features = {
        f"observation.images.{CAMERA_VIEWS[c]}": {
            "dtype": "video",
            "shape": (size, size, 3),
            "names": ["height", "width", "channels"],
        }
        for c in config.cameras
    }
    features["observation.state"] = {"dtype": "float32", "shape": (STATE_DIM,), "names": None}
    features["action"] = {"dtype": "float32", "shape": (ACTION_DIM,), "names": ["dx", "dy", "dz", "grip"]}
    features["next.success"] = {"dtype": "bool", "shape": (1,), "names": None}
    return features


def write_dataset(root: Path, config: MetaworldConfig, staged: list[Path], record: dict[str, Any], advance) -> None:
    """Write the staged episodes, in order, as a LeRobot dataset at `root` (which must not exist yet)."""
    os.environ.setdefault("SVT_LOG", "1")  # the AV1 encoder prints its whole config per video otherwise
    import datasets

    quiet_lerobot_import()
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    datasets.disable_progress_bars()  # lerobot maps over every episode; one bar per episode is noise here
    fps = round(load_staged(staged[0])[0]["fps"])
    dataset = LeRobotDataset.create(
        repo_id="grm/metaworld", fps=fps, features=_features(config), root=root, use_videos=True, robot_type="sawyer"
    )
    sidecar = []
    for episode_index, path in enumerate(staged):
        meta, arrays = load_staged(path)
        task = TASKS[meta["plan"]["task"]]
        for t in range(len(arrays["states"])):
            frame = {f"observation.images.{CAMERA_VIEWS[c]}": arrays[f"image_{c}"][t] for c in config.cameras}
            frame["observation.state"] = arrays["states"][t]
            frame["action"] = arrays["actions"][t]
            frame["next.success"] = np.array([arrays["success"][t]])
            frame["task"] = task.text
            dataset.add_frame(frame)
        with quiet_libav():  # lerobot's writer would print a libav info line per camera
            dataset.save_episode(parallel_encoding=False)  # tiny videos: worker processes cost more than they save
        sidecar.append(
            {
                "episode_index": episode_index,
                "outcome": meta["outcome"],
                "task_variants": list(task.paraphrases),
                "keyframes": meta["keyframes"],
                "generation_mode": meta["variant"],
                "max_progress": float(arrays["progress"].max()),
                "final_success": bool(arrays["success"][-1]),
                "generator_task": task.env_name,
                "seed": meta["plan"]["seed"],
            }
        )
        advance(1)
    with quiet_libav():
        dataset.finalize()
    table = EPISODE_SIDECAR.conform(
        pa.Table.from_pylist(sidecar, schema=EPISODE_SIDECAR.schema), str(root / SIDECAR_PATH)
    )
    write_parquet_atomic(table, root / SIDECAR_PATH)
    write_json_atomic(record, root / GENERATION_RECORD)
