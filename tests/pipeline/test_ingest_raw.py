"""Raw per-camera video episodes (the authors' layout) written with OpenCV."""

import json
import os

import pyarrow.parquet as pq
import pytest

import grm.pipeline.ingest.run as ingest_run
from grm.contracts import EPISODES
from grm.corpus import Corpus
from grm.executor import LocalExecutor
from grm.pipeline.ingest.run import IngestOptions, ingest
from grm.pipeline.ingest.source import SourceError, SourceSpec
from grm.video import FrameReader
from tests.builders import assert_shows, build_raw, pattern, write_empty_video, write_video

VIEWS = {"cam_high": "top", "cam_left_wrist": "left_wrist"}


def spec(root, **kwargs):
    return SourceSpec(name="cups", format="raw_video", root=root, views=VIEWS, **kwargs)


def rows(corpus):
    return {r["source_key"]: r for r in corpus.read(EPISODES).to_pylist()}


def test_reads_views_tasks_keyframes_and_frame_counts(tmp_path):
    root = build_raw(tmp_path / "src", {"episode_000": 12, "episode_001": 17})
    corpus = Corpus(tmp_path / "corpus")
    [result] = ingest(corpus, [spec(root, outcome="success")], IngestOptions())
    assert (result.state, result.ok, result.quarantined) == ("ingested", 2, 0)
    by_key = rows(corpus)
    first = by_key["episode_000"]
    assert first["episode_id"] == "cups:episode_000"
    assert first["views"] == ["top", "left_wrist"]
    assert [v["camera"] for v in first["videos"]] == ["cam_high", "cam_left_wrist"]
    assert (first["n_frames"], by_key["episode_001"]["n_frames"]) == (12, 17)
    assert first["fps"] == pytest.approx(15.0)
    assert first["task"] == "stack the cups"
    assert first["task_variants"] == ["put one cup on the other"]
    assert first["outcome"] == "success" and first["status"] == "ok" and first["error"] is None
    assert first["dataset_keyframes"] == [
        {"name": "reach", "start_frame": 0, "end_frame": 6},
        {"name": "place", "start_frame": 6, "end_frame": 11},
    ]
    assert first["keyframes_source"].endswith("episode_000/annotated_keyframes.json")
    assert first["split"] in ("train", "val", "test")


def test_frames_decode_to_what_was_written(tmp_path):
    root = build_raw(tmp_path / "src", {"episode_000": 20})
    corpus = Corpus(tmp_path / "corpus")
    ingest(corpus, [spec(root)], IngestOptions())
    reader = FrameReader(rows(corpus)["episode_000"])
    wanted = [19, 3, 3, 0, 11]
    frames = reader.read(wanted)
    assert frames["top"].shape == (5, 48, 64, 3) and frames["top"].dtype.name == "uint8"
    for view, tag in (("top", 0), ("left_wrist", 1)):
        for image, index in zip(frames[view], wanted, strict=True):
            assert_shows(image, index, tag)
    small = reader.read([7], size=(24, 32), views=["left_wrist"])
    assert list(small) == ["left_wrist"] and small["left_wrist"].shape == (1, 24, 32, 3)
    assert_shows(small["left_wrist"][0], 7, 1)


def test_corrupt_video_quarantines_only_that_episode(tmp_path):
    root = build_raw(tmp_path / "src", {"episode_000": 40, "episode_001": 40, "episode_002": 40})
    (root / "episode_001" / "cam_left_wrist.mp4").write_bytes(b"not a video at all")
    corpus = Corpus(tmp_path / "corpus")
    [result] = ingest(corpus, [spec(root)], IngestOptions())
    assert (result.ok, result.quarantined) == (2, 1)
    bad = rows(corpus)["episode_001"]
    assert bad["status"] == "quarantined"
    assert "view left_wrist (cam_left_wrist)" in bad["error"] and "cannot open video" in bad["error"]
    assert {k for k, r in rows(corpus).items() if r["status"] == "ok"} == {"episode_000", "episode_002"}


def test_camera_shorter_than_the_others_is_quarantined(tmp_path):
    root = build_raw(tmp_path / "src", {"episode_000": 15, "episode_001": 15})
    write_video(root / "episode_001" / "cam_high.mp4", [pattern(i, 0) for i in range(11)])
    corpus = Corpus(tmp_path / "corpus")
    ingest(corpus, [spec(root)], IngestOptions())
    bad = rows(corpus)["episode_001"]
    assert bad["status"] == "quarantined"
    assert (
        bad["error"]
        == "cameras disagree on length (frames: view top (cam_high) 11, view left_wrist (cam_left_wrist) 15)"
    )
    assert rows(corpus)["episode_000"]["status"] == "ok"


def test_missing_camera_empty_episode_and_bad_keyframes_are_quarantined(tmp_path):
    root = build_raw(tmp_path / "src", {f"episode_00{i}": 10 for i in range(4)})
    (root / "episode_001" / "cam_left_wrist.mp4").unlink()
    for video in (root / "episode_002").glob("*.mp4"):
        video.unlink()
    (root / "episode_003" / "annotated_keyframes.json").write_text(json.dumps([{"anotation": "x"}]))
    corpus = Corpus(tmp_path / "corpus")
    ingest(corpus, [spec(root)], IngestOptions())
    by_key = rows(corpus)
    assert by_key["episode_000"]["status"] == "ok"
    assert "missing camera video 'cam_left_wrist'" in by_key["episode_001"]["error"]
    assert by_key["episode_002"]["error"] == f"episode is empty: no video files in {root / 'episode_002'}"
    assert "segment 0 needs a string 'anotation' and integer" in by_key["episode_003"]["error"]


def test_zero_frame_videos_are_an_empty_episode(tmp_path):
    root = build_raw(tmp_path / "src", {"episode_000": 10, "episode_001": 10})
    for camera in VIEWS:
        write_empty_video(root / "episode_001" / f"{camera}.mp4")
    corpus = Corpus(tmp_path / "corpus")
    ingest(corpus, [spec(root)], IngestOptions())
    assert rows(corpus)["episode_001"]["error"].endswith("cam_high.mp4: no video stream")
    assert rows(corpus)["episode_000"]["status"] == "ok"


def test_missing_task_is_quarantined_and_source_task_overrides(tmp_path):
    root = build_raw(tmp_path / "src", {"episode_000": 10})
    (root / "task_instruction.json").unlink()
    corpus = Corpus(tmp_path / "corpus")
    [result] = ingest(corpus, [spec(root)], IngestOptions())
    assert result.ok == 0
    assert rows(corpus)["episode_000"]["error"].startswith("no task text")
    ingest(
        corpus, [spec(root, task="stack two cups", task_variants={"stack two cups": ["cup on cup"]})], IngestOptions()
    )
    row = rows(corpus)["episode_000"]
    assert (row["status"], row["task"], row["task_variants"]) == ("ok", "stack two cups", ["cup on cup"])


def test_cameras_without_view_names_need_a_mapping(tmp_path):
    root = build_raw(tmp_path / "src", {"episode_000": 5}, cameras=("cam_high", "cam_low", "cam_side"))
    with pytest.raises(
        SourceError, match=r"camera\(s\) \['cam_low', 'cam_side'\] .*--view cam_low=VIEW --view cam_side="
    ):
        ingest_run.raw_video_candidates(SourceSpec(name="cups", format="raw_video", root=root))


def test_the_authors_camera_names_map_onto_views_by_default(tmp_path):
    cameras = ("cam_high", "cam_left_wrist", "cam_right_wrist")
    root = build_raw(tmp_path / "src", {"episode_000": 5}, cameras=cameras)
    [candidate] = ingest_run.raw_video_candidates(SourceSpec(name="cups", format="raw_video", root=root))
    assert [(c.camera, c.view) for c in candidate.cameras] == [
        ("cam_high", "top"), ("cam_left_wrist", "left_wrist"), ("cam_right_wrist", "right_wrist")
    ]  # fmt: skip
    mapped = SourceSpec(name="cups", format="raw_video", root=root, views={"cam_high": "front"})
    [candidate] = ingest_run.raw_video_candidates(mapped)  # --view overrides: only mapped cameras are read
    assert [(c.camera, c.view) for c in candidate.cameras] == [("cam_high", "front")]


def test_names_that_are_not_utf8_quarantine_their_episode_only(tmp_path):
    root = build_raw(tmp_path / "src", {f"episode_00{i}": 6 for i in range(3)})
    raw = os.fsencode(root)
    os.rename(root / "episode_001", os.fsdecode(raw + b"/episode_\xff01"))
    os.rename(root / "episode_002" / "cam_high.mp4", os.fsdecode(raw + b"/episode_002/cam_high\xff.mp4"))
    corpus = Corpus(tmp_path / "corpus")
    [result] = ingest(corpus, [spec(root)], IngestOptions())
    assert (result.state, result.ok, result.quarantined) == ("ingested", 1, 2)
    by_key = rows(corpus)
    assert by_key["episode_000"]["status"] == "ok"
    assert (
        by_key["episode_\\xff01"]["error"] == "episode directory name 'episode_\\xff01' is not valid UTF-8; rename it"
    )
    assert by_key["episode_002"]["error"].startswith(
        "video file name 'cam_high\\xff.mp4' is not valid UTF-8; rename it"
    )


def test_rerun_is_a_no_op_and_bytes_are_reproducible(tmp_path):
    root = build_raw(tmp_path / "src", {"episode_000": 8, "episode_001": 9})
    a, b = Corpus(tmp_path / "a"), Corpus(tmp_path / "b")
    ingest(a, [spec(root)], IngestOptions())
    ingest(b, [spec(root)], IngestOptions(batch_size=1), LocalExecutor(2))
    assert a.path(EPISODES).read_bytes() == b.path(EPISODES).read_bytes()
    before = a.path(EPISODES).stat().st_mtime_ns
    [again] = ingest(a, [spec(root)], IngestOptions())
    assert again.state == "up to date"
    assert a.path(EPISODES).stat().st_mtime_ns == before
    manifest = a.manifest.stages["ingest"]
    assert manifest.outputs["episodes.parquet"] and "cups" in manifest.inputs
    assert manifest.params["sources"]["cups"]["source"]["views"] == VIEWS


def test_changed_source_is_reingested(tmp_path):
    root = build_raw(tmp_path / "src", {"episode_000": 8})
    corpus = Corpus(tmp_path / "corpus")
    ingest(corpus, [spec(root)], IngestOptions())
    build_raw(tmp_path / "more", {"episode_001": 6})
    (tmp_path / "more" / "episode_001").rename(root / "episode_001")
    [result] = ingest(corpus, [spec(root)], IngestOptions())
    assert result.state == "ingested" and set(rows(corpus)) == {"episode_000", "episode_001"}


def test_killed_run_resumes_from_finished_batches(tmp_path, monkeypatch):
    root = build_raw(tmp_path / "src", {f"episode_00{i}": 6 for i in range(4)})
    corpus = Corpus(tmp_path / "corpus")
    calls = []
    real = ingest_run.verify_batch

    def dies_on_third_batch(source, candidates, mode):
        calls.append(candidates[0].key)
        if len(calls) == 3:
            raise KeyboardInterrupt  # the run is killed mid-way
        return real(source, candidates, mode)

    monkeypatch.setattr(ingest_run, "verify_batch", dies_on_third_batch)
    with pytest.raises(KeyboardInterrupt):
        ingest(corpus, [spec(root)], IngestOptions(batch_size=1))
    assert not corpus.has(EPISODES)
    calls.clear()
    [result] = ingest(corpus, [spec(root)], IngestOptions(batch_size=1))
    assert calls == ["episode_002", "episode_003"]  # the two finished batches were not redone
    assert result.ok == 4 and len(pq.read_table(corpus.path(EPISODES))) == 4
    assert not (corpus.root / ".work").exists()  # nothing left behind


def test_header_mode_trusts_headers_but_still_catches_unopenable_files(tmp_path):
    root = build_raw(tmp_path / "src", {"episode_000": 9, "episode_001": 9})
    (root / "episode_000" / "cam_high.mp4").write_bytes(b"")
    corpus = Corpus(tmp_path / "corpus")
    ingest(corpus, [spec(root)], IngestOptions(verify="header"))
    by_key = rows(corpus)
    assert by_key["episode_000"]["status"] == "quarantined"
    assert by_key["episode_001"]["n_frames"] == 9
