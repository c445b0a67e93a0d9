"""`grm adapt`: one-shot adaptation of a trained GRM to one demonstration (eq. 12).

The demonstration's states are sampled as in the labelling stage (eq. 1), all
its defined (BEFORE, AFTER) pairs labelled with eq. 2, and the model fine-tuned
on them: with the hop MSE of eq. 12 for the compact model, with its answer loss
(cross-entropy on `<score>...`) for the VLM, whose hop comes out of generation.
"""

from __future__ import annotations

from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow.compute as pc
import torch

from grm.authors_format import read_keyframes
from grm.console import console, progress_bar
from grm.contracts import EPISODES, KEYFRAMES
from grm.corpus import Corpus
from grm.frame_store import target_size
from grm.hops import hop_label, points_per_segment, sample_state_frames
from grm.models.hop_model import HopModel, load_hop_model
from grm.models.samples import PairSample
from grm.segments import keyframes_from_segments
from grm.train.args import AdaptArgs
from grm.train.run_dir import RUN_FILE, append_metrics, open_run, read_result, record_result, truncate_metrics
from grm.video import FrameReader, VideoDecodeError, VideoSegment, count_decodable_frames, probe_video
from grm.vocabulary import CANONICAL_VIEWS

VIDEO_SUFFIXES = (".mp4", ".mkv", ".mov", ".avi")


def corpus_demonstration(corpus: Path, episode_id: str) -> tuple[dict[str, Any], list[int]]:
    """(episode row, keyframes) of an ingested episode; its keyframes.parquet row if the stage ran."""
    target = Corpus(corpus)
    episodes = target.read(EPISODES)
    rows = episodes.filter(pc.equal(episodes.column("episode_id"), episode_id)).to_pylist()
    if not rows or rows[0]["status"] != "ok":
        raise ValueError(f"{corpus}: no usable episode {episode_id!r}")
    episode = rows[0]
    if target.has(KEYFRAMES):
        found = [k for k in target.read(KEYFRAMES).to_pylist() if k["episode_id"] == episode_id and k["status"] == "ok"]
        if found:
            return episode, found[0]["keyframes"]
    if episode["dataset_keyframes"]:
        return episode, keyframes_from_segments(episode["dataset_keyframes"], episode["n_frames"])[0]
    return episode, [0, episode["n_frames"] - 1]


def folder_demonstration(folder: Path, task: str, views: dict[str, str]) -> tuple[dict[str, Any], list[int]]:
    """An episode row for a folder of per-camera videos (camera file stems, or --view CAMERA=VIEW)."""
    if not Path(folder).is_dir():
        raise ValueError(f"--video {folder}: not a folder of per-camera videos (CAMERA.mp4, ...)")
    files = {p.stem: p for p in sorted(Path(folder).iterdir()) if p.suffix.lower() in VIDEO_SUFFIXES}
    unknown = sorted(set(views) - set(files))
    named = {camera: views.get(camera, camera if camera in CANONICAL_VIEWS else None) for camera in files}
    if unknown or not any(named.values()):
        hint = " ".join(f"--view {camera}=VIEW" for camera, view in named.items() if view is None)
        raise ValueError(
            f"{folder}: " + (f"no camera {', '.join(unknown)}; " if unknown else "")
            + f"cameras: {', '.join(files) or 'none (no video file)'}; map them to views "
            f"({', '.join(CANONICAL_VIEWS)}) with {hint or '--view CAMERA=VIEW'}"
        )  # fmt: skip
    videos = [{"view": view, "camera": camera, "path": str(files[camera]), "from_timestamp": None,
               "to_timestamp": None} for camera, view in named.items() if view is not None]  # fmt: skip
    try:
        counts = {v["camera"]: count_decodable_frames(VideoSegment(v["path"])) for v in videos}
    except VideoDecodeError as exc:
        raise ValueError(f"{exc}: every --video camera must be a decodable video (re-encode it)") from exc
    if min(counts.values()) < 2:
        raise ValueError(f"{folder}: cameras {counts} hold fewer than 2 decodable frames: not a demonstration")
    if len(set(counts.values())) != 1:
        raise ValueError(f"{folder}: cameras disagree on length {counts}")
    n_frames = next(iter(counts.values()))
    episode = {"episode_id": f"folder:{Path(folder).name}", "task": task, "views": [v["view"] for v in videos],
               "videos": videos, "n_frames": n_frames, "fps": probe_video(videos[0]["path"]).fps}  # fmt: skip
    keyframes_file = Path(folder) / "annotated_keyframes.json"
    if keyframes_file.exists():
        return episode, keyframes_from_segments(read_keyframes(keyframes_file), n_frames)[0]
    return episode, [0, n_frames - 1]


def demonstration_samples(
    episode: dict[str, Any], keyframes: list[int], args: AdaptArgs, image_size: int | None
) -> list[PairSample]:
    """All defined pairs of the demonstration's sampled states (a seeded subset of `args.pairs`), with pictures."""
    span, n_segments = keyframes[-1] - keyframes[0], len(keyframes) - 1
    m = points_per_segment(span, args.chunk_size, n_segments)
    if m < 1:
        raise ValueError(f"{episode['episode_id']}: too short to sample with --chunk-size {args.chunk_size}")
    frames, _ = sample_state_frames(keyframes, m)
    last = len(frames) - 1
    p, q = np.meshgrid(np.arange(last + 1), np.arange(last + 1), indexing="ij")
    p, q = p.ravel(), q.ravel()
    keep = (p != q) & (((q > p) & (p < last)) | ((q < p) & (p > 0)))
    p, q = p[keep], q[keep]
    chosen = np.sort(np.random.default_rng(args.seed).choice(len(p), min(args.pairs, len(p)), replace=False))
    hops = hop_label(p[chosen], q[chosen], last)
    reader = FrameReader(episode)
    if image_size is not None:
        size = (image_size, image_size)
    else:
        probe = probe_video(episode["videos"][0]["path"])
        size = target_size(probe.height, probe.width, "256")
    wanted = sorted({frames[0], frames[-1], *(frames[i] for i in p[chosen]), *(frames[i] for i in q[chosen])})
    pictures = reader.read(wanted, size)
    at = {f: i for i, f in enumerate(wanted)}
    views = episode["views"]

    def shots(frame: int) -> list[np.ndarray]:
        return [pictures[v][at[frame]] for v in views]

    return [
        PairSample(
            task=episode["task"],
            views=views,
            view_mask=[True] * len(views),
            init_visible=True,
            goal_visible=True,
            hop=float(h),
            pair_id=f"{episode['episode_id']}:{a}:{b}",
            images={
                "init": shots(frames[0]),
                "goal": shots(frames[-1]),
                "before": shots(frames[a]),
                "after": shots(frames[b]),
            },
        )  # fmt: skip
        for a, b, h in zip(p[chosen], q[chosen], hops, strict=True)
    ]


def mse_on(model: HopModel, samples: list[PairSample]) -> float:
    predicted = model.predict(samples)
    target = np.array([s.hop for s in samples])
    return float(np.mean(np.where(np.isnan(predicted), 4.0, (predicted - target) ** 2)))


def adapt(parent: Path, out: Path, episode: dict[str, Any], keyframes: list[int], args: AdaptArgs) -> dict[str, Any]:
    """Fine-tune the parent run's model on one demonstration; write a new run that records its parent."""
    model = load_hop_model(parent)
    identity = {"kind": model.kind, "parent": str(Path(parent).resolve()), "demonstration": episode["episode_id"],
                "keyframes": keyframes, "adapt": asdict(args)}  # fmt: skip
    run = open_run(out, identity, resume=(Path(out) / RUN_FILE).exists(), option="--out")
    if (finished := read_result(run)) is not None:
        console.print(f"{run}: up to date (adapted earlier)")
        return finished
    truncate_metrics(run, 0)  # a killed adaptation of the same demonstration starts over
    console.print(f"adapt: reading {episode['episode_id']}'s frames")
    samples = demonstration_samples(episode, keyframes, args, model.image_size)
    before = mse_on(model, samples)
    torch.manual_seed(args.seed)
    module = model.module
    module.train()
    optimizer = torch.optim.AdamW([p for p in module.parameters() if p.requires_grad], lr=args.lr)
    order = np.random.default_rng(args.seed)
    with progress_bar() as progress:
        bar = progress.add_task("adapt", total=args.steps)
        for step in range(1, args.steps + 1):
            batch = [samples[i] for i in order.choice(len(samples), min(args.batch_size, len(samples)), replace=False)]
            loss = model.loss(model.collate(batch))  # eq. 12 for the compact model
            loss.backward()
            optimizer.step()
            optimizer.zero_grad()
            append_metrics(run, {"step": step, "loss": float(loss.item())})
            progress.update(bar, advance=1, description=f"adapt loss {loss.item():.4f}")
    after = mse_on(model, samples)
    model.save_pretrained(run / "model")
    result = {"pairs": len(samples), "mse_before": before, "mse_after": after}
    record_result(run, result)
    return result
