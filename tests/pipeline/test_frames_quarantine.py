"""Verify once: ingest reads every packet (truncated files), `grm frames` decodes and quarantines what fails to."""

from __future__ import annotations

import json
from pathlib import Path

import av
import pyarrow.parquet as pq
import pytest

import grm.pipeline.frames as frames_stage
from grm.contracts import EPISODES, FRAME_INDEX, FRAMES, PAIRS
from grm.corpus import Corpus
from grm.pipeline.frames import FramesConfig, FramesStage, build_frames
from grm.pipeline.ingest.run import IngestOptions, ingest
from grm.pipeline.ingest.source import SourceSpec
from grm.pipeline.keyframes import build_keyframes
from grm.pipeline.pairs.config import PairConfig
from grm.pipeline.pairs.stage import build_pairs
from grm.pipeline.sample import ChunkSizes, SampleConfig, build_states
from grm.stages import verify_outputs
from grm.train.data import PairStream
from tests.builders import corrupt_middle
from tests.video.test_sparse_decode import picture

LENGTH = 90
CAMERAS = ("cam_high", "cam_left_wrist")


def write_h264(path: Path, n: int = LENGTH) -> None:
    """H.264 with B-frames, header first (faststart, as LeRobot's encoder writes it), like a robot logger's."""
    with av.open(str(path), "w", options={"movflags": "faststart"}) as container:
        stream = container.add_stream("libx264", rate=15, options={"bf": "3", "g": "30", "crf": "10"})
        stream.width, stream.height, stream.pix_fmt = 64, 48, "yuv420p"
        for i in range(n):
            for packet in stream.encode(av.VideoFrame.from_ndarray(picture(i), format="rgb24")):
                container.mux(packet)
        for packet in stream.encode():
            container.mux(packet)


def truncate(path: Path) -> None:
    data = path.read_bytes()
    path.write_bytes(data[: len(data) * 2 // 3])


def raw_source(root: Path, episodes: int = 4) -> Path:
    root.mkdir(parents=True)
    (root / "task_instruction.json").write_text(json.dumps(["stack the cups"]))
    for e in range(episodes):
        folder = root / f"episode_{e:03d}"
        folder.mkdir()
        for camera in CAMERAS:
            write_h264(folder / f"{camera}.mp4")
        half = LENGTH // 2
        segments = [{"annotation": "reach", "start_frame_id": 0, "end_frame_id": half},
                    {"annotation": "place", "start_frame_id": half, "end_frame_id": LENGTH - 1}]  # fmt: skip
        (folder / "annotated_keyframes.json").write_text(json.dumps(segments))
    return root


def spec(root: Path) -> SourceSpec:
    return SourceSpec(name="cups", format="raw_video", root=root, views={"cam_high": "top", "cam_left_wrist": "wrist"})


def episodes(corpus: Corpus) -> dict[str, dict]:
    return {r["source_key"]: r for r in corpus.read(EPISODES).to_pylist()}


def label(corpus: Corpus) -> None:
    build_keyframes(corpus)
    build_states(corpus, SampleConfig(ChunkSizes(5)))
    build_pairs(corpus, PairConfig(pairs_per_episode=30))
    build_frames(corpus, FramesConfig(size="32"))


def test_ingest_reads_every_packet_by_default_and_full_decodes_on_request(tmp_path):
    root = raw_source(tmp_path / "src", episodes=3)
    truncate(root / "episode_001" / "cam_left_wrist.mp4")
    corrupt_middle(root / "episode_002" / "cam_high.mp4", 3000)
    corpus = Corpus(tmp_path / "packets")
    ingest(corpus, [spec(root)], IngestOptions())  # default: --verify packets
    rows = episodes(corpus)
    assert rows["episode_000"]["status"] == "ok" and rows["episode_000"]["n_frames"] == LENGTH
    assert rows["episode_001"]["status"] == "quarantined"
    assert rows["episode_001"]["error"].startswith("view wrist (cam_left_wrist): ")
    assert "cannot be read in full (truncated file?)" in rows["episode_001"]["error"]
    assert rows["episode_002"]["status"] == "ok"  # its packets are whole: only decoding finds the damage
    full = Corpus(tmp_path / "full")
    ingest(full, [spec(root)], IngestOptions(verify="full"))
    rows = episodes(full)
    assert rows["episode_001"]["status"] == rows["episode_002"]["status"] == "quarantined"
    assert "decoding failed after frame" in rows["episode_002"]["error"]


def test_frames_quarantines_episodes_whose_video_fails_to_decode(tmp_path):
    root = raw_source(tmp_path / "src")
    corrupt_middle(root / "episode_001" / "cam_high.mp4", 3000)  # bytes flipped mid-file
    truncate(root / "episode_002" / "cam_left_wrist.mp4")  # truncated, and ingest told to trust headers
    corpus = Corpus(tmp_path / "corpus")
    ingest(corpus, [spec(root)], IngestOptions(verify="header"))
    assert {r["status"] for r in episodes(corpus).values()} == {"ok"}
    label(corpus)

    index = {r["episode_id"].split(":")[1]: r for r in corpus.read(FRAME_INDEX).to_pylist()}
    assert index["episode_001"]["status"] == "skipped"
    error = index["episode_001"]["error"]
    assert "view top" in error and "decoding failed after frame" in error
    assert index["episode_002"]["status"] == "skipped"
    assert "view wrist" in index["episode_002"]["error"] and "frame" in index["episode_002"]["error"]
    rows = episodes(corpus)
    for key in ("episode_001", "episode_002"):
        assert rows[key]["status"] == "quarantined"
        assert rows[key]["error"] == "frames: " + index[key]["error"]
    for key in ("episode_000", "episode_003"):  # the others are untouched
        assert rows[key]["status"] == "ok" and rows[key]["error"] is None and index[key]["status"] == "ok"

    # The bookkeeping stays whole: every output's sha256 is the recorded one, every stage is current.
    assert verify_outputs(corpus) == {name: [] for name in corpus.manifest.stages}
    build_keyframes(corpus)
    assert not FramesStage(corpus, FramesConfig(size="32")).run()
    # Training reads the pairs of the episodes with pictures only.
    pairs = corpus.read_shards(PAIRS, ["episode_id", "split"]).to_pylist()
    usable = [p for p in pairs if p["split"] == "train" and rows[p["episode_id"].split(":")[1]]["status"] == "ok"]
    assert 0 < len(usable) < sum(p["split"] == "train" for p in pairs)
    assert sum(1 for _ in PairStream(corpus.root, "train", 32, shuffle_buffer=0, epochs=1)) == len(usable)
    # A new frames run (another size) keeps the quarantine and the same skipped rows.
    build_frames(corpus, FramesConfig(size="24"))
    again = {r["episode_id"].split(":")[1]: r for r in corpus.read(FRAME_INDEX).to_pylist()}
    assert {k: (r["status"], r["error"]) for k, r in again.items()} == {
        k: (r["status"], r["error"]) for k, r in index.items()
    }
    assert episodes(corpus) == rows


def test_a_killed_frames_run_resumes_and_quarantines_the_same(tmp_path, monkeypatch):
    root = raw_source(tmp_path / "src")
    corrupt_middle(root / "episode_002" / "cam_high.mp4", 3000)
    corpus = Corpus(tmp_path / "corpus")
    ingest(corpus, [spec(root)], IngestOptions())
    monkeypatch.setattr(frames_stage, "FRAMES_PER_SHARD", 1)  # one episode per task
    real, calls = FramesStage.run_task, []

    def dies_on_third_task(task):
        calls.append(task.task_id)
        if len(calls) == 3:
            raise KeyboardInterrupt
        yield from real(task)

    monkeypatch.setattr(FramesStage, "run_task", staticmethod(dies_on_third_task))
    with pytest.raises(KeyboardInterrupt):
        label(corpus)
    assert {r["status"] for r in episodes(corpus).values()} == {"ok"}  # nothing quarantined before the end
    calls.clear()
    build_frames(corpus, FramesConfig(size="32"))
    assert calls == ["shard-00002", "shard-00003"]  # the two finished tasks were not redone
    assert episodes(corpus)["episode_002"]["status"] == "quarantined"
    assert [r["status"] for r in corpus.read(FRAME_INDEX).to_pylist()] == ["ok", "ok", "skipped", "ok"]

    monkeypatch.setattr(FramesStage, "run_task", staticmethod(real))
    clean = Corpus(tmp_path / "clean")
    ingest(clean, [spec(root)], IngestOptions())
    label(clean)
    for name in ("episodes.parquet", "frame_index.parquet", *sorted(corpus.manifest.stages["frames"].outputs)):
        if name.startswith(FRAMES.filename):
            assert pq.read_table(corpus.root / name).equals(pq.read_table(clean.root / name)), name
    assert corpus.read(EPISODES).equals(clean.read(EPISODES))
