"""The episodes table contract, enforced on write and on read."""

import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from grm.contracts import EPISODES, ContractError
from grm.corpus import Corpus


def episode(**overrides):
    row = {
        "episode_id": "src:episode_0",
        "source": "src",
        "source_key": "episode_0",
        "format": "raw_video",
        "uri": "/data/src/episode_0",
        "task": "wipe the table",
        "task_variants": ["clean the table"],
        "views": ["top", "wrist"],
        "videos": [
            {"view": v, "camera": f"cam_{v}", "path": f"/data/{v}.mp4", "from_timestamp": None, "to_timestamp": None}
            for v in ("top", "wrist")
        ],
        "n_frames": 30,
        "fps": 30.0,
        "outcome": "success",
        "domain": "real",
        "embodiment": "aloha",
        "weight": 1.0,
        "status": "ok",
        "error": None,
        "keyframes_source": None,
        "dataset_keyframes": None,
        "split": "train",
    }
    return row | overrides


def table(*rows):
    return pa.Table.from_pylist(list(rows), schema=EPISODES.schema)


def test_round_trip_through_a_corpus(tmp_path):
    corpus = Corpus(tmp_path)
    sha = corpus.write(EPISODES, table(episode(), episode(episode_id="src:episode_1", split="val")))
    assert len(sha) == 64
    back = corpus.read(EPISODES)
    assert back.column("episode_id").to_pylist() == ["src:episode_0", "src:episode_1"]
    assert back.column("videos").to_pylist()[0][1]["camera"] == "cam_wrist"


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        ({"outcome": "won"}, "column 'outcome' has invalid value(s) ['won']"),
        ({"views": ["top", "fisheye"]}, "column 'views' has invalid value(s) ['fisheye']"),
        ({"split": "holdout"}, "column 'split' has invalid value(s) ['holdout']"),
        ({"status": "quarantined"}, "src:episode_0: quarantined without an error"),
        ({"error": "bad"}, "src:episode_0: status ok but error 'bad'"),
        ({"task": None}, "src:episode_0: usable episode without a task"),
        ({"n_frames": 0}, "n_frames=0 fps=30.0 must be positive"),
        ({"views": ["wrist", "top"]}, "videos do not match views"),
        ({"source": None}, "column 'source' has 1 null value(s)"),
    ],
)
def test_broken_rows_are_refused_on_write(tmp_path, overrides, message):
    with pytest.raises(ContractError) as err:
        Corpus(tmp_path).write(EPISODES, table(episode(**overrides)))
    assert message in str(err.value) and str(tmp_path / "episodes.parquet") in str(err.value)
    assert not (tmp_path / "episodes.parquet").exists()


def test_quarantined_rows_need_only_a_reason(tmp_path):
    row = episode(status="quarantined", error="view top: cannot open video", task=None, n_frames=0, fps=0.0)
    Corpus(tmp_path).write(EPISODES, table(row))
    assert Corpus(tmp_path).read(EPISODES).column("error").to_pylist() == ["view top: cannot open video"]


def test_duplicates_missing_columns_and_foreign_files_are_refused(tmp_path):
    corpus = Corpus(tmp_path)
    with pytest.raises(ContractError, match=r"duplicate episode_id values: \['src:episode_0'\]"):
        corpus.write(EPISODES, table(episode(), episode(split="val")))
    with pytest.raises(ContractError, match=r"columns missing \['split'\]"):
        corpus.write(EPISODES, table(episode()).drop_columns(["split"]))
    pq.write_table(pa.table({"episode_id": ["x"]}), tmp_path / "episodes.parquet")
    with pytest.raises(ContractError, match="schema differs from the episodes.parquet contract"):
        corpus.read(EPISODES)
    (tmp_path / "episodes.parquet").write_bytes(b"PAR1 garbage")
    with pytest.raises(ContractError, match="unreadable Parquet"):
        corpus.read(EPISODES)


def test_missing_table_says_which_stage_to_run(tmp_path):
    with pytest.raises(FileNotFoundError, match="has no episodes.parquet: run the stage that builds it first"):
        Corpus(tmp_path).read(EPISODES)


def test_stage_tables_require_a_reason_for_every_skipped_episode(tmp_path):
    from grm.contracts import KEYFRAMES

    row = {"episode_id": "a:e", "status": "skipped", "error": None, "provenance": "dataset", "detail": None,
           "keyframes": [], "names": [], "flagged": False}  # fmt: skip
    with pytest.raises(ContractError, match="a:e: status skipped with error None"):
        Corpus(tmp_path).write(KEYFRAMES, pa.Table.from_pylist([row], schema=KEYFRAMES.schema))
    ok = row | {"status": "ok", "keyframes": [0, 9, 5], "names": ["a", "b"]}
    with pytest.raises(ContractError, match=r"keyframes \[0, 9, 5\] are not strictly increasing"):
        Corpus(tmp_path).write(KEYFRAMES, pa.Table.from_pylist([ok], schema=KEYFRAMES.schema))
