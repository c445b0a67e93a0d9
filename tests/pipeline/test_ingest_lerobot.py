"""LeRobot v3.0 datasets written with lerobot's own writer."""

import json

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from grm.contracts import EPISODES
from grm.corpus import Corpus
from grm.pipeline.ingest.lerobot import lerobot_candidates
from grm.pipeline.ingest.run import IngestOptions, ingest
from grm.pipeline.ingest.source import SourceError, SourceSpec
from grm.video import FrameReader, FrameReadError
from tests.builders import assert_shows, build_lerobot, reencode_shorter

CAMERAS = ["observation.images.top", "observation.images.wrist", "observation.images.cam_side"]
SUCCESS = {"next.success": {"dtype": "bool", "shape": (1,), "names": None}}


def success_at_end(length):
    return {"next.success": lambda i: np.array([i == length - 1])}


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    """3 episodes x 3 cameras; episodes 0 and 2 reach success, episode 1 never does."""
    episodes = [
        {"length": 12, "task": "open the drawer", "columns": success_at_end(12)},
        {"length": 17, "task": "close the drawer", "columns": {"next.success": lambda i: np.array([False])}},
        {"length": 9, "task": "open the drawer", "columns": success_at_end(9)},
    ]
    return build_lerobot(tmp_path_factory.mktemp("lerobot") / "ds", CAMERAS, episodes, extra_features=SUCCESS)


def spec(root, **kwargs):
    views = {
        "observation.images.top": "top",
        "observation.images.wrist": "wrist",
        "observation.images.cam_side": "side_left",
    }
    return SourceSpec(name="drawers", format="lerobot", root=root, views=kwargs.pop("views", views), **kwargs)


def by_key(corpus):
    return {r["source_key"]: r for r in corpus.read(EPISODES).to_pylist()}


def test_ingests_episodes_views_tasks_outcomes(dataset, tmp_path):
    corpus = Corpus(tmp_path / "corpus")
    [result] = ingest(corpus, [spec(dataset, embodiment="so100", domain="sim")], IngestOptions())
    assert (result.ok, result.quarantined) == (3, 0)
    rows = by_key(corpus)
    assert list(rows) == ["episode_000000", "episode_000001", "episode_000002"]
    assert [r["n_frames"] for r in rows.values()] == [12, 17, 9]
    assert [r["task"] for r in rows.values()] == ["open the drawer", "close the drawer", "open the drawer"]
    assert [r["outcome"] for r in rows.values()] == ["success", "failure", "success"]
    first = rows["episode_000000"]
    assert first["views"] == ["top", "wrist", "side_left"]
    assert first["fps"] == 10.0 and first["uri"] == str(dataset)
    assert (first["domain"], first["embodiment"], first["format"]) == ("sim", "so100", "lerobot")
    assert first["dataset_keyframes"] is None and first["keyframes_source"] is None
    # v3 stores episodes back to back in one file: the second episode starts where the first ends
    second = rows["episode_000001"]["videos"][0]
    assert second["path"].endswith("videos/observation.images.top/chunk-000/file-000.mp4")
    assert second["from_timestamp"] == pytest.approx(1.2) and second["to_timestamp"] == pytest.approx(2.9)


def test_frames_of_later_episodes_come_from_their_own_window(dataset, tmp_path):
    corpus = Corpus(tmp_path / "corpus")
    ingest(corpus, [spec(dataset)], IngestOptions())
    rows = by_key(corpus)
    for e, key in enumerate(rows):
        reader = FrameReader(rows[key])
        last = rows[key]["n_frames"] - 1
        wanted = [last, 0, 5, 5, 1]
        frames = reader.read(wanted)
        for c, view in enumerate(["top", "wrist", "side_left"]):
            for image, index in zip(frames[view], wanted, strict=True):
                assert_shows(image, index, tag=e * 3 + c)
    with pytest.raises(FrameReadError, match=r"frame\(s\) \[9\] outside the episode \(0..8\)"):
        FrameReader(rows["episode_000002"]).read([3, 9])
    with pytest.raises(FrameReadError, match="no view"):
        FrameReader(rows["episode_000002"]).read([3], views=["front"])


def test_camera_shorter_than_the_parquet_is_quarantined(dataset, tmp_path):
    import shutil

    root = tmp_path / "ds"
    shutil.copytree(dataset, root)
    reencode_shorter(root / "videos/observation.images.wrist/chunk-000/file-000.mp4", drop_last=4)
    corpus = Corpus(tmp_path / "corpus")
    [result] = ingest(corpus, [spec(root)], IngestOptions())
    assert (result.ok, result.quarantined) == (2, 1)
    bad = by_key(corpus)["episode_000002"]  # the last episode sits at the end of the file
    assert bad["status"] == "quarantined"
    assert "cameras disagree on length" in bad["error"] and "view wrist (observation.images.wrist) 5" in bad["error"]


def test_inferred_views_and_mapping_errors(dataset, tmp_path):
    with pytest.raises(SourceError, match=r"observation.images.cam_side.*--view observation.images.cam_side=VIEW"):
        lerobot_candidates(SourceSpec(name="d", format="lerobot", root=dataset))
    with pytest.raises(SourceError, match=r"no camera 'observation.images.head'"):
        lerobot_candidates(spec(dataset, views={"observation.images.head": "top"}))
    only_top = lerobot_candidates(spec(dataset, views={"observation.images.top": "front"}))
    assert [[c.view for c in cand.cameras] for cand in only_top] == [["front"]] * 3


def test_success_key_and_task_keys_must_exist(dataset):
    with pytest.raises(SourceError, match="success key 'done'"):
        lerobot_candidates(spec(dataset, success_key="done"))
    with pytest.raises(SourceError, match="task key 'language_instruction'"):
        lerobot_candidates(spec(dataset, task_keys=("language_instruction",)))


def test_episode_level_outcome_column_wins(dataset, tmp_path):
    import shutil

    root = tmp_path / "ds"
    shutil.copytree(dataset, root)
    path = root / "meta/episodes/chunk-000/file-000.parquet"
    table = pq.read_table(path)
    pq.write_table(table.append_column("outcome", pa.array(["partial", "failure", "bogus"])), path)
    corpus = Corpus(tmp_path / "corpus")
    ingest(corpus, [spec(root)], IngestOptions(verify="header"))
    rows = by_key(corpus)
    assert [r["outcome"] for r in rows.values()][:2] == ["partial", "failure"]
    assert rows["episode_000002"]["status"] == "quarantined"
    assert "'bogus' is not one of success, partial, failure, unknown" in rows["episode_000002"]["error"]


def test_not_a_dataset_and_old_versions_are_clear_errors(tmp_path):
    with pytest.raises(SourceError, match="not a LeRobot dataset"):
        lerobot_candidates(spec(tmp_path))
    (tmp_path / "meta").mkdir()
    (tmp_path / "meta/info.json").write_text(json.dumps({"codebase_version": "v2.1"}))
    with pytest.raises(SourceError, match="version v2.1; only v3.x is read. Convert it"):
        lerobot_candidates(spec(tmp_path))


def test_failed_source_does_not_stop_the_others(dataset, tmp_path):
    corpus = Corpus(tmp_path / "corpus")
    broken = SourceSpec(name="broken", format="lerobot", root=tmp_path)
    results = ingest(corpus, [broken, spec(dataset)], IngestOptions())
    assert [(r.name, r.state) for r in results] == [("broken", "failed"), ("drawers", "ingested")]
    assert "not a LeRobot dataset" in results[0].error
    assert set(corpus.manifest.stages["ingest"].inputs) == {"drawers"}
