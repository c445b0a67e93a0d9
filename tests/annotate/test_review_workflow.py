"""From a fresh corpus to accepted keyframes with the documented commands; Rerun recordings read back."""

import json

import numpy as np
import pytest
import rerun.chunk as rc
from typer.testing import CliRunner

from grm.annotate.review import progress_curve
from grm.annotate.workflow import export_accepted, import_dataset_keyframes, import_keyframes_file
from grm.annotations import AnnotationError, AnnotationStore
from grm.cli import app
from grm.contracts import KEYFRAMES
from grm.pipeline.frames import FramesConfig, build_frames
from grm.pipeline.keyframes import build_keyframes
from grm.pipeline.pairs.config import PairConfig
from grm.pipeline.pairs.stage import build_pairs
from grm.pipeline.sample import ChunkSizes, SampleConfig, build_states

runner = CliRunner()


def run(*args):
    result = runner.invoke(app, [str(a) for a in args])
    assert result.exit_code == 0, result.output
    return result.output


def chunks(path):
    out = {}
    for chunk in rc.RrdReader(path).store().stream():
        out.setdefault(chunk.entity_path, []).append(chunk)
    return out


def column(chunk_list, name):
    values = []
    for chunk in chunk_list:
        values.extend(chunk.to_record_batch().to_pydict()[name])
    return values


def test_import_export_round_trip_and_the_keyframes_stage_uses_accepted_decisions(corpus, tmp_path):
    store = AnnotationStore.of_corpus(corpus.root)
    made, skipped = import_dataset_keyframes(corpus, store, "alice")
    assert len(made) == 2 and not skipped and made[0].keyframes == [0, 20, 39] and made[0].names == ["reach", "place"]
    assert export_accepted(store, tmp_path / "export") == 2
    written = json.loads((tmp_path / "export" / "cups" / "episode_000" / "annotated_keyframes.json").read_text())
    assert written == [{"anotation": "reach", "start_frame_id": 0, "end_frame_id": 20},
                       {"anotation": "place", "start_frame_id": 20, "end_frame_id": 39}]  # fmt: skip
    again = import_keyframes_file(
        corpus, store, "cups:episode_000", tmp_path / "export/cups/episode_000/annotated_keyframes.json", "bob"
    )
    assert (again.keyframes, again.names, again.replaces) == (made[0].keyframes, made[0].names, made[0].id)

    table, _ = build_keyframes(corpus)
    assert {r["provenance"] for r in table.to_pylist()} == {"annotation"}
    store.record("cups:episode_001", [0, 10, 30, 59], ["reach", "lift", "place"], "accepted", "carol", 60)
    table, rebuilt = build_keyframes(corpus)
    assert rebuilt
    row = next(r for r in table.to_pylist() if r["episode_id"] == "cups:episode_001")
    assert row["keyframes"] == [0, 10, 30, 59] and row["detail"].endswith("by carol")
    assert not build_keyframes(corpus)[1]
    with pytest.raises(AnnotationError, match="no usable episode 'cups:nope'"):
        import_keyframes_file(corpus, store, "cups:nope", tmp_path / "x.json", "bob")


def test_review_recording_shows_views_keyframe_lanes_and_progress(corpus):
    run("annotate", "propose", "-c", corpus.root, "--workers", 1)
    run("annotate", "set", "-c", corpus.root, "cups:episode_001", "--keyframes", "0,25,59", "--names", "grab,put",
        "--author", "alice")  # fmt: skip
    out = run("annotate", "review", "-c", corpus.root, "cups:episode_001")
    path = corpus.root / "reviews" / "cups" / "episode_001.rrd"
    assert str(path) in out
    entities = chunks(path)
    assert {"/views/top", "/views/wrist", "/keyframes/accepted", "/keyframes/proposed", "/keyframes/dataset",
            "/progress/accepted", "/signals/visual_change", "/log"} <= set(entities)  # fmt: skip
    assert len(column(entities["/views/top"], "frame")) == 60
    lane = entities["/keyframes/accepted"]
    assert column(lane, "frame") == [0, 25, 59] and column(lane, "StateChange:state") == [["grab"], ["put"], []]
    phi = dict(zip(column(entities["/progress/accepted"], "frame"),
                   [v[0] for v in column(entities["/progress/accepted"], "Scalars:scalars")], strict=True))  # fmt: skip
    assert (phi[0], phi[25], phi[59]) == (0.0, 0.5, 1.0) and phi[12] == pytest.approx(0.24)
    assert set(chunks(path)["/views/top"][0].timeline_names) >= {"frame", "time"}
    assert list(progress_curve([10, 20], 30)[[0, 10, 15, 20, 29]]) == [0.0, 0.0, 0.5, 1.0, 1.0]


def test_an_annotator_goes_from_nothing_to_every_episode_accepted(corpus):
    root = corpus.root
    assert "none 2" in run("annotate", "status", "-c", root)
    run("annotate", "propose", "-c", root, "--workers", 1)
    assert "proposed 2" in run("annotate", "status", "-c", root)
    out = run("annotate", "review", "-c", root, "--next")
    assert "episode_000.rrd" in out
    run("annotate", "accept", "-c", root, "cups:episode_000", "--author", "alice")
    run(
        "annotate", "reject", "-c", root, "cups:episode_001", "--note", "boundary in the wrong place", "--author", "bob"
    )
    refused = runner.invoke(app, ["annotate", "accept", "-c", str(root), "cups:episode_001"])
    assert refused.exit_code == 2 and "nothing to accept (rejected); set them first" in refused.output
    bad = runner.invoke(app, ["annotate", "set", "-c", str(root), "cups:episode_001", "--keyframes", "0,70",
                              "--names", "all"])  # fmt: skip
    assert bad.exit_code == 2 and "must lie in the episode's frames 0..59" in bad.output
    run("annotate", "set", "-c", root, "cups:episode_001", "--keyframes", "0,30,59", "--names", "reach,place",
        "--author", "bob")  # fmt: skip
    status = run("annotate", "status", "-c", root)
    assert "accepted 2" in status and "alice" in status and "bob" in status
    history = run("annotate", "history", "-c", root, "cups:episode_001")
    assert "proposed" in history and "rejected" in history and "accepted" in history
    assert "every usable episode has accepted keyframes" in run("annotate", "review", "-c", root, "--next")
    run("keyframes", "-c", root)
    rows = {r["episode_id"]: r for r in corpus.read(KEYFRAMES).to_pylist()}
    assert (
        rows["cups:episode_001"]["keyframes"] == [0, 30, 59] and rows["cups:episode_001"]["provenance"] == "annotation"
    )


def test_pairs_recording_shows_every_picture_and_label(corpus):
    build_keyframes(corpus)
    build_states(corpus, SampleConfig(ChunkSizes(4)))
    build_pairs(corpus, PairConfig(pairs_per_episode=12, view_dropout=0.5))
    build_frames(corpus, FramesConfig(size="32"))
    out = run("annotate", "pairs", "-c", corpus.root, "--sample", "7")
    assert "7 pairs" in out
    entities = chunks(corpus.root / "reviews" / "pairs.rrd")
    assert {"/pair/before/top", "/pair/after/wrist", "/pair/init/top", "/pair/label", "/pair/hop"} <= set(entities)
    steps = column(entities["/pair/label"], "pair")
    assert steps == list(range(7))
    texts = [t[0] for t in column(entities["/pair/label"], "TextDocument:text")]
    assert all("hop: **" in t and "hidden views" in t for t in texts)
    assert np.all(np.abs([v[0] for v in column(entities["/pair/hop"], "Scalars:scalars")]) <= 1)
