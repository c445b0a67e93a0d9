"""Damaged inputs end a command with one error line naming the file and what to do (exit 2), never a traceback.

Every fault is real: files truncated or with flipped bytes, commands run in their own process.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import cv2
import numpy as np
import pyarrow.parquet as pq
import pytest

from grm.frame_store.format import decode_jpeg, encode_jpeg, jpeg_problem
from grm.models.compact import CompactConfig
from grm.splits import SplitFractions
from grm.train.compact import train_compact
from grm.train.loop import TrainArgs
from tests.corpus_builders import labelled_raw_corpus
from tests.test_output_dirs import grm, one_error_line

TINY = ["--image-size", 32, "--width", 32, "--layers", 1, "--batch-size", 8]


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    """A labelled corpus (its frames stored by today's code) and a run trained on it."""
    root = tmp_path_factory.mktemp("faults")
    corpus = labelled_raw_corpus(root, episodes=6, frames=40, splits=SplitFractions(val=0.2, test=0.2))
    args = TrainArgs(max_steps=2, batch_size=8, eval_every=0, checkpoint_every=0, workers=0)
    train_compact(corpus.root, root / "run", CompactConfig(image_size=32, width=32, layers=1, heads=2), args, 1e-3,
                  resume=False)  # fmt: skip
    return corpus, root / "run"


def copy_of(folder: Path, tmp_path: Path) -> Path:
    shutil.copytree(folder, tmp_path / folder.name)
    return tmp_path / folder.name


def flip(path: Path, start: int, count: int = 64) -> None:
    data = bytearray(path.read_bytes())
    for i in range(start, start + count):
        data[i] ^= 0xFF
    path.write_bytes(bytes(data))


def test_a_damaged_annotation_store(built, tmp_path):
    corpus = copy_of(built[0].root, tmp_path)
    (corpus / "annotations.sqlite").write_bytes(b"not a database " * 100)
    for command in (["annotate", "status", "-c", corpus], ["keyframes", "-c", corpus]):
        line = one_error_line(grm(*command))
        assert str(corpus / "annotations.sqlite") in line and "move it away" in line


@pytest.mark.parametrize(
    ("table", "stage"),
    [("states.parquet", "sample"), ("frame_index.parquet", "frames"), ("pairs/part-00000.parquet", "pairs")],
)
def test_summary_of_a_truncated_table(built, tmp_path, table, stage):
    corpus = copy_of(built[0].root, tmp_path)
    with open(corpus / table, "r+b") as f:
        f.truncate(100)
    line = one_error_line(grm("summary", "-c", corpus))
    assert str(corpus / table) in line and f"re-run `grm {stage}`" in line


def test_flipped_bytes_in_a_pairs_shard_during_export(built, tmp_path):
    corpus = copy_of(built[0].root, tmp_path)
    shard = corpus / "pairs" / "part-00000.parquet"
    flip(shard, shard.stat().st_size // 2)
    line = one_error_line(grm("export", "hf", "-c", corpus, "--out", tmp_path / "hf"))
    assert str(shard) in line and "grm pairs" in line
    assert not (tmp_path / "hf").exists()


def test_flipped_bytes_in_one_stored_jpeg(built, tmp_path):
    """The decoder only warns about such damage and shows changed pixels: train and both exports must refuse."""
    corpus = copy_of(built[0].root, tmp_path)
    shard = corpus / "frames" / "part-00000.parquet"
    before = pq.read_table(shard).to_pylist()
    start = shard.read_bytes().find(before[5]["jpeg"][300:364])
    assert start > 0, "the JPEG is not stored as is (compressed?)"
    flip(shard, start)
    # identical pictures share one dictionary entry: every row using it is damaged
    damaged = [r for r, was in zip(pq.read_table(shard).to_pylist(), before, strict=True) if r != was]
    names = [f"{shard}: frame {r['frame']} of {r['episode_id']} ({r['view']}) is damaged" for r in damaged]
    commands = [
        ["train", "compact", "-c", corpus, "--run", tmp_path / "run", "--max-steps", 2, "--workers", 2, *TINY],
        ["export", "hf", "-c", corpus, "--out", tmp_path / "hf"],
        ["export", "authors", "-c", corpus, "--out", tmp_path / "authors"],
    ]
    for command in commands:
        line = one_error_line(grm(*command))
        assert any(name in line for name in names) and "re-run `grm frames`" in line, line


def test_a_truncated_model_in_eval_report(built, tmp_path):
    corpus, run = built
    run = copy_of(run, tmp_path)
    with open(run / "model" / "model.safetensors", "r+b") as f:
        f.truncate(1000)
    line = one_error_line(grm("eval", "report", "-c", corpus.root, "--run", run, "--out", tmp_path / "report",
                              "--split", "train"))  # fmt: skip
    assert str(run / "model") in line and "damaged" in line and not (tmp_path / "report").exists()


def test_adapt_with_an_undecodable_video(built, tmp_path):
    (tmp_path / "demo").mkdir()
    (tmp_path / "demo" / "top.mp4").write_bytes(np.random.default_rng(0).bytes(5000))
    line = one_error_line(grm("adapt", "--run", built[1], "--out", tmp_path / "a", "--video", tmp_path / "demo",
                              "--task", "stack the cups"))  # fmt: skip
    assert str(tmp_path / "demo" / "top.mp4") in line and "decodable" in line


def test_run_and_out_pointing_at_a_file(built, tmp_path):
    corpus, _ = built
    (tmp_path / "file").write_text("mine")
    line = one_error_line(grm("train", "compact", "-c", corpus.root, "--run", tmp_path / "file", *TINY))
    assert str(tmp_path / "file") in line and "--run" in line
    line = one_error_line(grm("export", "hf", "-c", corpus.root, "--out", tmp_path / "file"))
    assert str(tmp_path / "file") in line and "--out" in line
    assert (tmp_path / "file").read_text() == "mine"


def test_stored_jpegs_carry_a_crc_and_older_ones_are_checked_by_structure():
    image = np.random.default_rng(0).integers(0, 255, (48, 64, 3), dtype=np.uint8)
    data = encode_jpeg(image, 90)
    assert jpeg_problem(data) is None and decode_jpeg(data).shape == (48, 64, 3)
    damaged = bytearray(data)
    damaged[len(data) // 2] ^= 0x01  # one bit: the decoder would not notice
    assert "CRC-32" in jpeg_problem(bytes(damaged))
    legacy = cv2.imencode(".jpg", image)[1].tobytes()  # how frames were stored before the CRC
    assert jpeg_problem(legacy) is None
    assert jpeg_problem(legacy[:-10]) is not None and jpeg_problem(legacy + b"junk") is not None
    assert jpeg_problem(b"\x89PNG....") == "no JPEG start marker"


def test_a_recording_that_fails_midway_leaves_the_earlier_file(tmp_path):
    import rerun as rr

    from grm.annotate.review import recording_file

    path = tmp_path / "reviews" / "pairs.rrd"
    with recording_file(path, "grm_test", "one") as rec:
        rec.log("x", rr.Scalars(1.0))
    earlier = path.read_bytes()
    with pytest.raises(KeyboardInterrupt), recording_file(path, "grm_test", "two") as rec:
        rec.log("x", rr.Scalars(2.0))
        raise KeyboardInterrupt
    assert path.read_bytes() == earlier and [p.name for p in path.parent.iterdir()] == ["pairs.rrd"]
