"""The real fixture: two bimanual episodes in the authors' layout (../shared/data/robo-dopamine-example)."""

import av
import numpy as np
import pytest
from typer.testing import CliRunner

from grm.cli import app
from grm.contracts import EPISODES
from grm.corpus import Corpus
from grm.video import FrameReader
from tests.builders import CATALOGS, FIXTURE, copy_tree, corrupt_middle, requires_fixture

pytestmark = requires_fixture

CATALOG = CATALOGS / "robo-dopamine-example.yaml"
VIEWS = ["top", "left_wrist", "right_wrist"]


def ingest_fixture(corpus, *extra):
    result = CliRunner().invoke(app, ["ingest", "--catalog", str(CATALOG), "--corpus", str(corpus), *extra])
    return result, {r["source_key"]: r for r in Corpus(corpus).read(EPISODES).to_pylist()}


@pytest.fixture(scope="module")
def fixture_rows(tmp_path_factory):
    result, rows = ingest_fixture(tmp_path_factory.mktemp("fixture") / "corpus")
    assert result.exit_code == 0, result.output
    return rows


def test_two_episodes_three_views_counts_task_keyframes(fixture_rows):
    assert list(fixture_rows) == ["episode_001", "episode_002"]
    assert [r["n_frames"] for r in fixture_rows.values()] == [1277, 1715]
    for key, row in fixture_rows.items():
        assert row["episode_id"] == f"robo-dopamine-example:{key}"
        assert row["status"] == "ok" and row["views"] == VIEWS and row["fps"] == 30.0
        assert [v["camera"] for v in row["videos"]] == ["cam_high", "cam_left_wrist", "cam_right_wrist"]
        assert row["task"] == "clean the table"
        assert row["task_variants"] == [
            "organize the table",
            "arrange the items on the table",
            "give the table a quick cleanup",
            "fix the mess on the table",
        ]
        assert (row["domain"], row["embodiment"], row["outcome"]) == ("real", "aloha-bimanual", "success")
        assert row["keyframes_source"] == str(FIXTURE / key / "annotated_keyframes.json")
        segments = row["dataset_keyframes"]
        assert len(segments) == 16 and [s["name"] for s in segments][:2] == ["subtask1", "subtask2"]
    first = fixture_rows["episode_001"]["dataset_keyframes"]
    assert (first[0]["start_frame"], first[0]["end_frame"], first[1]["start_frame"]) == (8, 147, 147)


def test_reader_returns_the_frames_pyav_decodes(fixture_rows):
    row = fixture_rows["episode_002"]
    wanted = [900, 4, 1714, 4]
    frames = FrameReader(row).read(wanted, size=(120, 160), views=["left_wrist"])["left_wrist"]
    assert frames.shape == (4, 120, 160, 3)
    with av.open(str(FIXTURE / "episode_002" / "cam_left_wrist.mp4")) as container:
        expected = {}
        for i, frame in enumerate(container.decode(video=0)):
            if i in wanted:
                expected[i] = frame.to_ndarray(format="rgb24", width=160, height=120, interpolation="AREA")
    for image, index in zip(frames, wanted, strict=True):
        np.testing.assert_array_equal(image, expected[index])
    assert not np.array_equal(frames[0], frames[1])


def test_corrupted_copy_quarantines_exactly_that_episode(tmp_path):
    root = copy_tree(FIXTURE, tmp_path / "fixture")
    corrupt_middle(root / "episode_002" / "cam_left_wrist.mp4")
    corpus = tmp_path / "corpus"
    result, rows = ingest_fixture(corpus, "--root", f"robo-dopamine-example={root}", "--verify", "full")
    assert result.exit_code == 0, result.output  # one usable episode is enough
    assert rows["episode_001"]["status"] == "ok"
    bad = rows["episode_002"]
    assert bad["status"] == "quarantined"
    assert bad["error"].startswith("view left_wrist (cam_left_wrist): ")
    assert "cam_left_wrist.mp4: decoding failed after frame" in bad["error"]
    assert "Quarantined" in result.output and "episode_002" in result.output
    strict, _ = ingest_fixture(corpus, "--root", f"robo-dopamine-example={root}", "--verify", "full", "--strict")
    assert strict.exit_code == 1 and "up to date" in strict.output


def test_corrupted_copy_passes_the_packet_check_and_frames_quarantines_it(tmp_path):
    """The default check reads packets only; `grm frames` decodes, finds the damage and quarantines the episode."""
    root = copy_tree(FIXTURE, tmp_path / "fixture")
    corrupt_middle(root / "episode_002" / "cam_left_wrist.mp4")
    corpus = tmp_path / "corpus"
    result, rows = ingest_fixture(corpus, "--root", f"robo-dopamine-example={root}")
    assert result.exit_code == 0 and rows["episode_002"]["status"] == "ok", result.output
    for stage in (["keyframes"], ["sample"], ["pairs", "--pairs-per-episode", "20"], ["frames", "--size", "32"]):
        done = CliRunner().invoke(app, [*stage, "--corpus", str(corpus)])
        assert done.exit_code == 0, done.output
    rows = {r["source_key"]: r for r in Corpus(corpus).read(EPISODES).to_pylist()}
    assert rows["episode_001"]["status"] == "ok"
    assert rows["episode_002"]["status"] == "quarantined"
    assert rows["episode_002"]["error"].startswith("frames: robo-dopamine-example:episode_002 view left_wrist: ")
    assert "cam_left_wrist.mp4: decoding failed after frame" in rows["episode_002"]["error"]
