"""The authors' way: every frame of every camera to its own JPEG file, then the pair records as JSON of paths."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import av
import cv2

from grm.contracts import EPISODES, PAIRS
from grm.corpus import Corpus
from grm.frame_store import target_size
from grm.pipeline.export.authors import question
from grm.score_text import format_score


def extract_video(path: str, out_dir: str, size: str, quality: int) -> int:
    """One camera of one episode: decode every frame, resize, one JPEG file per frame."""
    folder = Path(out_dir)
    folder.mkdir(parents=True, exist_ok=True)
    params = [cv2.IMWRITE_JPEG_QUALITY, quality]
    with av.open(path) as container:
        stream = container.streams.video[0]
        stream.thread_type = "AUTO"
        height, width = target_size(stream.codec_context.height, stream.codec_context.width, size)
        n = -1
        for n, frame in enumerate(container.decode(stream)):
            image = frame.to_ndarray(format="bgr24", height=height, width=width, interpolation="AREA")
            cv2.imwrite(str(folder / f"{n:06d}.jpg"), image, params)
    return n + 1


def authors_item(pair: dict, image: Callable[[str, str, int], str]) -> dict:
    """One record as the authors train on it: the pair's image files (references on the first view) and its Q/A."""
    kept = [v for v, keep in zip(pair["views"], pair["view_mask"], strict=True) if keep]
    first = pair["views"][0]
    references = [("init_frame", "init_visible"), ("goal_frame", "goal_visible")]
    files = [image(pair["reference_episode_id"], first, pair[frame]) for frame, shown in references if pair[shown]]
    files += [image(pair["episode_id"], v, pair[side]) for side in ("before_frame", "after_frame") for v in kept]
    asked = question(pair["task_text"], first, pair["init_visible"], pair["goal_visible"], kept)
    answer = format_score(pair["hop_percent"])
    chat = [{"from": "human", "value": asked}, {"from": "gpt", "value": answer}]
    return {"id": pair["pair_id"], "image": files, "task": pair["task_text"], "conversations": chat}


def write_authors_records(corpus: Corpus, images: Path, out: Path) -> int:
    """The pairs the pairs stage made, as the authors' JSON of image paths under `images` (one file per split)."""
    cameras = {
        e["episode_id"]: (e["source_key"], {v["view"]: v["camera"] for v in e["videos"]})
        for e in corpus.read(EPISODES).to_pylist()
    }

    def image(episode_id: str, view: str, frame: int) -> str:
        key, camera = cameras[episode_id]
        return f"{images}/{key}/{camera[view]}/{frame:06d}.jpg"

    splits: dict[str, list[dict]] = {}
    for pair in corpus.read_shards(PAIRS).to_pylist():
        splits.setdefault(pair["split"], []).append(authors_item(pair, image))
    out.mkdir(parents=True, exist_ok=True)
    for split, items in splits.items():
        (out / f"{split}.json").write_text(json.dumps(items, indent=1))
    return sum(len(items) for items in splits.values())
