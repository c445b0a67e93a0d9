"""lerobot's video writer, as the Metaworld datagen calls it, prints no FFmpeg info lines; errors still show."""

from __future__ import annotations

import logging
from contextlib import nullcontext

import av
import numpy as np

from grm.pipeline.lerobot_import import quiet_lerobot_import, quiet_libav
from tests.builders import video_feature


def write_episodes(root, quiet: bool, episodes: int = 3) -> None:
    quiet_lerobot_import()
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    av.logging.set_level(av.logging.ERROR)
    features = {"observation.images.top": video_feature(), "action": {"dtype": "float32", "shape": (2,), "names": None}}
    dataset = LeRobotDataset.create(repo_id="t/quiet", fps=10, features=features, root=root, use_videos=True)
    for _ in range(episodes):
        for i in range(5):
            image = np.full((48, 64, 3), 30 * i, np.uint8)
            dataset.add_frame({"observation.images.top": image, "action": np.zeros(2, np.float32), "task": "a"})
        with quiet_libav() if quiet else nullcontext():
            dataset.save_episode(parallel_encoding=False)
    with quiet_libav() if quiet else nullcontext():
        dataset.finalize()


def test_episodes_written_one_after_another_print_no_libav_lines(tmp_path, capfd, monkeypatch):
    monkeypatch.setenv("SVT_LOG", "1")  # as the datagen writer sets it: the AV1 encoder's own banner
    write_episodes(tmp_path / "loud", quiet=False)
    assert "moving the moov atom" in capfd.readouterr().err  # what lerobot's writer does on its own
    write_episodes(tmp_path / "quiet", quiet=True)
    assert "moov atom" not in capfd.readouterr().err
    with av.open(str(next((tmp_path / "quiet" / "videos").rglob("*.mp4")))) as container:
        assert sum(1 for _ in container.decode(video=0)) == 15


def test_errors_still_reach_the_log(tmp_path, caplog):
    (tmp_path / "bad.mp4").write_bytes(b"\x00\x00\x00\x18ftypmp42" + b"\xff" * 500)
    with caplog.at_level(logging.ERROR, logger="libav"), quiet_libav():
        try:
            with av.open(str(tmp_path / "bad.mp4")) as container:
                list(container.decode(video=0))
        except av.error.FFmpegError:
            pass
    assert any(r.levelno >= logging.ERROR for r in caplog.records)
