"""LeRobot datasets whose cameras are `image` features, and datasets converted by lerobot's own tools."""

import shutil

import av
import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from av.video.reformatter import Interpolation
from typer.testing import CliRunner

from grm.cli import app
from grm.contracts import EPISODES, FRAMES
from grm.corpus import Corpus
from grm.frame_store import decode_jpeg
from grm.pipeline.ingest.lerobot import lerobot_candidates
from grm.pipeline.ingest.run import IngestOptions, ingest
from grm.pipeline.ingest.source import SourceError, SourceSpec
from grm.video import FrameReader, FrameReadError, probe_video
from tests.builders import assert_shows, build_lerobot, pattern

CAMERAS = ["observation.images.top", "observation.images.wrist"]
LENGTHS = [30, 24, 36]
DATA_FILE = "data/chunk-000/file-000.parquet"


@pytest.fixture(scope="module")
def images(tmp_path_factory):
    """3 episodes x 2 cameras stored as PNGs in the data parquet (lerobot's `use_videos=False`)."""
    episodes = [{"length": n, "task": f"task {e}"} for e, n in enumerate(LENGTHS)]
    return build_lerobot(tmp_path_factory.mktemp("images") / "ds", CAMERAS, episodes, use_videos=False)


def spec(root, name="imgs", **kwargs):
    return SourceSpec(name=name, format="lerobot", root=root, **kwargs)


def rows(corpus):
    return {r["source_key"]: r for r in corpus.read(EPISODES).to_pylist()}


def test_image_cameras_are_ingested_as_views(images, tmp_path):
    corpus = Corpus(tmp_path / "corpus")
    [result] = ingest(corpus, [spec(images)], IngestOptions())
    assert (result.state, result.ok, result.quarantined) == ("ingested", 3, 0)
    by_key = rows(corpus)
    assert [r["n_frames"] for r in by_key.values()] == LENGTHS
    assert [r["task"] for r in by_key.values()] == ["task 0", "task 1", "task 2"]
    second = by_key["episode_000001"]
    assert second["views"] == ["top", "wrist"]
    # the pictures live in the data parquet: the episode's rows [30, 54) at 10 fps
    assert {v["path"] for v in second["videos"]} == {str(images / DATA_FILE)}
    assert [v["camera"] for v in second["videos"]] == CAMERAS
    assert (second["videos"][0]["from_timestamp"], second["videos"][0]["to_timestamp"]) == (3.0, 5.4)


def test_reader_returns_the_source_pixels_resized_like_video(images, tmp_path):
    corpus = Corpus(tmp_path / "corpus")
    ingest(corpus, [spec(images)], IngestOptions(verify="header"))
    episode = rows(corpus)["episode_000002"]
    reader = FrameReader(episode)
    assert reader.frame_size("wrist") == (48, 64)
    wanted = [35, 0, 7, 7, 20]
    full = reader.read(wanted)
    for c, view in enumerate(["top", "wrist"]):
        for image, frame in zip(full[view], wanted, strict=True):
            np.testing.assert_array_equal(image, pattern(frame, 2 * 2 + c))  # PNG is lossless
    small = reader.read([7], size=(24, 30), views=["top"])["top"][0]
    resized = av.VideoFrame.from_ndarray(pattern(7, 4), format="rgb24").to_ndarray(
        format="rgb24", height=24, width=30, interpolation=Interpolation.AREA
    )
    np.testing.assert_array_equal(small, resized)  # the same swscale path as decoded video
    assert probe_video(episode["videos"][0]["path"]).width == 64  # what eval's picture size reads
    with pytest.raises(FrameReadError, match=r"frame\(s\) \[36\] outside the episode"):
        reader.read([36])


def test_rows_are_found_across_row_groups(images, tmp_path):
    root = shutil.copytree(images, tmp_path / "ds")
    pq.write_table(pq.read_table(root / DATA_FILE), root / DATA_FILE, row_group_size=7)
    corpus = Corpus(tmp_path / "corpus")
    ingest(corpus, [spec(root)], IngestOptions(verify="header"))
    episode = rows(corpus)["episode_000001"]  # rows 30..53: row groups 4 to 7
    frames = FrameReader(episode).read([23, 0, 6, 7, 13], views=["top"])["top"]
    for image, frame in zip(frames, [23, 0, 6, 7, 13], strict=True):
        np.testing.assert_array_equal(image, pattern(frame, 2))


def test_keyframe_proposals_and_eval_read_image_episodes_unchanged(images, tmp_path):
    from grm.annotate.signals import VISUAL_SIZE, episode_signals
    from grm.eval.perspectives import load_episode_frames

    corpus = Corpus(tmp_path / "corpus")
    ingest(corpus, [spec(images)], IngestOptions(verify="header"))
    episode = rows(corpus)["episode_000001"]
    signals = episode_signals(episode, {"gripper_key": "action[0]"})
    assert signals.visual.shape == (24, 2 * VISUAL_SIZE * VISUAL_SIZE) and signals.gripper.tolist() == [1.0] * 24
    loaded = load_episode_frames(episode, [3, 12], None)  # its picture size probes the first view
    assert loaded.pictures["wrist"].shape == (2, 48, 64, 3)
    assert_shows(loaded.pictures["wrist"][1], 12, 3)


def test_command_line_ingest_to_frames_stores_the_source_pictures(images, tmp_path):
    corpus = tmp_path / "corpus"
    runner = CliRunner()
    commands = [
        ["ingest", "lerobot", images, "-c", corpus, "--outcome", "success"],
        ["keyframes", "-c", corpus],
        ["sample", "-c", corpus, "--chunk-size", "5"],
        ["pairs", "-c", corpus, "--pairs-per-episode", "20", "--workers", "1"],
        ["frames", "-c", corpus, "--size", "64", "--workers", "1"],
    ]
    for command in commands:
        result = runner.invoke(app, [str(c) for c in command])
        assert result.exit_code == 0, (command, result.output)
    stored = Corpus(corpus).read_shards(FRAMES).to_pylist()
    assert {r["view"] for r in stored} == {"top", "wrist"} and len(stored) > 20
    for row in stored:
        e = int(row["episode_id"].rsplit("_", 1)[1])
        tag = 2 * e + {"top": 0, "wrist": 1}[row["view"]]
        image = decode_jpeg(row["jpeg"])
        assert image.shape == (48, 64, 3)
        assert np.abs(image.astype(int) - pattern(row["frame"], tag).astype(int)).mean() < 3  # JPEG at quality 90
        assert_shows(image, row["frame"], tag)


def _corrupt_picture(root, row: int, column: str) -> None:
    path = root / DATA_FILE
    table = pq.read_table(path)
    pictures = table.column(column).to_pylist()
    pictures[row] = {"bytes": b"\x89PNG not really", "path": pictures[row]["path"]}
    at = table.schema.get_field_index(column)
    pq.write_table(table.set_column(at, table.schema.field(at), pa.array(pictures, table.schema.field(at).type)), path)


def test_corrupt_picture_quarantines_only_its_episode(images, tmp_path):
    root = shutil.copytree(images, tmp_path / "ds")
    _corrupt_picture(root, 40, "observation.images.wrist")  # episode 1, frame 10
    corpus = Corpus(tmp_path / "corpus")
    [result] = ingest(corpus, [spec(root)], IngestOptions(verify="full"))  # the default leaves decoding to frames
    assert (result.ok, result.quarantined) == (2, 1)
    bad = rows(corpus)["episode_000001"]
    assert bad["error"].startswith("view wrist (observation.images.wrist): ")
    assert "row 40 column 'observation.images.wrist': not a decodable PNG/JPEG image" in bad["error"]
    with pytest.raises(FrameReadError, match=r"imgs:episode_000001 view wrist: .*row 40"):
        FrameReader(bad | {"status": "ok"}).read([10])


def test_camera_mapping_errors_name_the_cameras(images, tmp_path):
    renamed = shutil.copytree(images, tmp_path / "ds")
    info = (renamed / "meta/info.json").read_text().replace("observation.images.wrist", "observation.images.cam_a")
    (renamed / "meta/info.json").write_text(info)
    with pytest.raises(SourceError, match=r"camera\(s\) \['observation.images.cam_a'\] have no canonical view; map "
                                          r"them \(--view observation.images.cam_a=VIEW\)"):  # fmt: skip
        lerobot_candidates(spec(renamed))
    with pytest.raises(SourceError, match=r"no camera 'observation.images.side' \(cameras: \['observation.images"):
        lerobot_candidates(spec(images, views={"observation.images.side": "top"}))
    (renamed / "meta/info.json").write_text(info.replace('"dtype": "image"', '"dtype": "float32"'))
    with pytest.raises(SourceError, match=r"ds: the dataset has no camera \(no video or image feature in meta/info"):
        lerobot_candidates(spec(renamed))


def test_dataset_converted_by_lerobot_has_no_tasks_column_and_reads_tasks_from_task_index(images, tmp_path):
    from lerobot.datasets.dataset_tools import convert_image_to_video_dataset
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    source = LeRobotDataset(repo_id="test/dataset", root=images)
    converted = tmp_path / "converted"
    convert_image_to_video_dataset(source, output_dir=converted, repo_id="test/converted", num_workers=1)
    assert "tasks" not in pq.read_table(converted / "meta/episodes/chunk-000/file-000.parquet").column_names
    corpus = Corpus(tmp_path / "corpus")
    [result] = ingest(corpus, [spec(converted)], IngestOptions())
    assert (result.state, result.ok) == ("ingested", 3)
    by_key = rows(corpus)
    assert [r["task"] for r in by_key.values()] == ["task 0", "task 1", "task 2"]
    assert by_key["episode_000001"]["videos"][0]["path"].endswith(".mp4")
    assert_shows(FrameReader(by_key["episode_000001"]).read([5])["wrist"][0], 5, 3)


def test_unknown_task_index_is_quarantined_and_a_reader_failure_fails_only_its_source(images, tmp_path):
    root = shutil.copytree(images, tmp_path / "ds")
    tasks = pq.read_table(root / "meta/tasks.parquet")
    pq.write_table(tasks.slice(0, 2), root / "meta/tasks.parquet")  # task 2 forgotten
    corpus = Corpus(tmp_path / "corpus")
    [result] = ingest(corpus, [spec(root)], IngestOptions(verify="header"))
    assert (result.ok, result.quarantined) == (2, 1)
    assert rows(corpus)["episode_000002"]["error"] == "task_index [2] not in meta/tasks (it has 2 task(s))"

    broken = shutil.copytree(images, tmp_path / "broken")
    episodes = broken / "meta/episodes/chunk-000/file-000.parquet"
    pq.write_table(pq.read_table(episodes).drop_columns(["length"]), episodes)
    results = ingest(Corpus(tmp_path / "c2"), [spec(broken, name="broken"), spec(images)], IngestOptions())
    assert [(r.name, r.state) for r in results] == [("broken", "failed"), ("imgs", "ingested")]
    assert results[0].error == f"{broken}: cannot read the source (KeyError: 'length')"
