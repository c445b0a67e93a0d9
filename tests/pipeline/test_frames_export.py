"""Frame store, stats report and exports on the real fixture and on small written videos."""

import json

import datasets
import numpy as np
import pyarrow.parquet as pq
import pytest
from typer.testing import CliRunner

from grm.cli import app
from grm.contracts import EPISODES, FRAME_INDEX, FRAMES, PAIRS
from grm.corpus import Corpus
from grm.executor import LocalExecutor
from grm.frame_store import FrameStore, decode_jpeg, target_size
from grm.pipeline.export.authors import export_authors
from grm.pipeline.export.hf import export_hf
from grm.pipeline.frames import FramesConfig, build_frames
from grm.pipeline.ingest.catalog import load_catalog
from grm.pipeline.ingest.run import IngestOptions, ingest
from grm.pipeline.ingest.source import SourceSpec
from grm.pipeline.keyframes import build_keyframes
from grm.pipeline.pairs.config import PairConfig
from grm.pipeline.pairs.stage import build_pairs
from grm.pipeline.sample import ChunkSizes, SampleConfig, build_states
from grm.pipeline.stats.report import write_stats
from grm.score_text import parse_score, parse_score_tenths
from grm.video import FrameReader
from tests.authors_reference import reference_module
from tests.builders import CATALOGS, assert_shows, build_raw, requires_fixture


def label(corpus, config, chunk_size=20, size="128"):
    build_keyframes(corpus)
    build_states(corpus, SampleConfig(ChunkSizes(chunk_size)))
    build_pairs(corpus, config)
    build_frames(corpus, FramesConfig(size=size))
    return corpus


@pytest.fixture(scope="module")
def fixture_corpus(tmp_path_factory):
    corpus = Corpus(tmp_path_factory.mktemp("fixture") / "corpus")
    ingest(corpus, load_catalog(CATALOGS / "robo-dopamine-example.yaml").sources, IngestOptions(), LocalExecutor(2))
    config = PairConfig(pairs_per_episode=40, view_dropout=0.3, context_dropout=0.3, view_permutations=2)
    return label(corpus, config)


@requires_fixture
def test_stored_frames_are_the_frames_the_pairs_name(fixture_corpus):
    episodes = {e["episode_id"]: e for e in fixture_corpus.read(EPISODES).to_pylist()}
    store = FrameStore(fixture_corpus)
    pairs = fixture_corpus.read_shards(PAIRS).to_pylist()
    assert len(pairs) == 2 * 40 * 2
    for pair in pairs[::17]:
        stored = store.episode(pair["episode_id"])
        for view in pair["views"]:
            image = decode_jpeg(stored[(view, pair["after_frame"])])
            assert image.shape == (96, 128, 3)  # 640x480 at a longer side of 128
            [expected] = FrameReader(episodes[pair["episode_id"]]).read([pair["after_frame"]], (96, 128), [view])[view]
            assert np.abs(image.astype(int) - expected.astype(int)).mean() < 3  # JPEG at quality 90
        reference = store.episode(pair["reference_episode_id"])
        assert all((v, pair["init_frame"]) in reference and (v, pair["goal_frame"]) in reference for v in pair["views"])


@requires_fixture
def test_each_episode_is_one_row_group(fixture_corpus):
    index = {r["episode_id"]: r for r in fixture_corpus.read(FRAME_INDEX).to_pylist()}
    assert set(index) == {"robo-dopamine-example:episode_001", "robo-dopamine-example:episode_002"}
    for row in index.values():
        table = pq.ParquetFile(fixture_corpus.root / row["shard"]).read_row_group(row["row_group"])
        assert set(table.column("episode_id").to_pylist()) == {row["episode_id"]}
        assert len(table) == 3 * row["frames"]  # every view of every referenced frame, once
    stored = fixture_corpus.read_shards(FRAMES)
    assert len(stored) == len({(r["episode_id"], r["view"], r["frame"]) for r in stored.to_pylist()})


@requires_fixture
def test_exports_load_and_match_the_pairs(fixture_corpus, tmp_path):
    counts = export_hf(fixture_corpus, tmp_path / "hf")
    loaded = datasets.load_dataset("parquet", data_files={s: str(tmp_path / "hf" / f"{s}-*.parquet") for s in counts})
    assert {s: len(loaded[s]) for s in counts} == counts and sum(counts.values()) == 160
    row = loaded[next(iter(counts))][0]
    pair = next(p for p in fixture_corpus.read_shards(PAIRS).to_pylist() if p["pair_id"] == row["pair_id"])
    assert row["hop_percent"] == pair["hop_percent"] and row["views"] == pair["views"]
    assert [im.size for im in row["before"]] == [(128, 96)] * 3

    counts = export_authors(fixture_corpus, tmp_path / "theirs")  # their exact format: loaded from their files
    prompt = reference_module("dataset/utils/1_generate_data.py").USER_PROMPT
    pairs = {p["pair_id"]: p for p in fixture_corpus.read_shards(PAIRS).to_pylist()}
    for item in (i for split in counts for i in json.loads((tmp_path / "theirs" / f"{split}.json").read_text())):
        pair = pairs[item["id"]]
        assert item["conversations"][0] == {"from": "human", "value": prompt.format(task_description=item["task"])}
        assert parse_score_tenths(item["conversations"][1]["value"]) == pytest.approx(100 * pair["hop"], abs=0.0501)
        assert len(item["image"]) == 8 and all((tmp_path / "theirs" / path).exists() for path in item["image"])
        assert [int(p[-10:-4]) for p in item["image"]] == [pair[f"{r}_frame"] for r in ["init"] + ["goal"]
                                                            + ["before"] * 3 + ["after"] * 3]  # fmt: skip

    counts = export_authors(fixture_corpus, tmp_path / "authors", format="grm")
    items = [i for split in counts for i in json.loads((tmp_path / "authors" / f"{split}.json").read_text())]
    assert len(items) == 160
    for item in items:
        question, answer = item["conversations"][0]["value"], item["conversations"][1]["value"]
        assert question.count("<image>") == len(item["image"]) and item["task"] in question
        assert all((tmp_path / "authors" / path).exists() for path in item["image"])
        assert -100 <= parse_score(answer) <= 100
    with pytest.raises(ValueError, match="not empty and holds no grm output"):
        export_hf(fixture_corpus, tmp_path / "authors" / "images")


@requires_fixture
def test_stats_report(fixture_corpus, tmp_path):
    folder = write_stats(fixture_corpus, tmp_path / "stats")
    stats = json.loads((folder / "stats.json").read_text())
    assert stats["pairs"] == 80 and stats["rows"] == 160 and stats["zero_hop"] == 4
    assert sum(stats["hop_histogram"]) == 76 and stats["pairs_by"]["source"][0]["pairs"] == 80
    for png in ("hop_histogram.png", "gap_histogram.png", "hop_gap_heatmap.png", "shortfall_heatmap.png"):
        assert (folder / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    text = (folder / "stats.md").read_text()
    assert "80 pairs (160 rows with view permutations)" in text and "![hop labels" in text


def test_frame_shards_are_reproducible_and_sizes_follow_the_option(tmp_path):
    raw = build_raw(tmp_path / "raw", {"episode_000": 60, "episode_001": 50})
    spec = SourceSpec(name="cups", format="raw_video", root=raw, views={"cam_high": "top", "cam_left_wrist": "wrist"})
    shards = []
    for name in ("a", "b"):
        corpus = Corpus(tmp_path / name)
        ingest(corpus, [spec], IngestOptions())
        label(corpus, PairConfig(pairs_per_episode=20), chunk_size=5, size="32x40")
        shards.append([p.read_bytes() for p in corpus.shard_paths(FRAMES)])
        for row in corpus.read_shards(FRAMES).to_pylist()[:5]:
            image = decode_jpeg(row["jpeg"])
            assert image.shape == (32, 40, 3) and (row["height"], row["width"]) == (32, 40)
            assert_shows(image, row["frame"], {"top": 0, "wrist": 1}[row["view"]], tolerance=12)
    assert shards[0] == shards[1]
    assert target_size(480, 640, "256") == (192, 256) and target_size(96, 96, "256") == (96, 96)


def test_every_stage_runs_from_the_command_line(tmp_path):
    raw = build_raw(tmp_path / "raw", {"episode_000": 60, "episode_001": 50, "episode_002": 70})
    corpus = tmp_path / "corpus"
    runner = CliRunner()
    commands = [
        ["ingest", "raw", raw, "-c", corpus, "--view", "cam_high=top", "--view", "cam_left_wrist=wrist"],
        ["keyframes", "-c", corpus],
        ["sample", "-c", corpus, "--chunk-size", "5"],
        ["pairs", "-c", corpus, "--pairs-per-episode", "30", "--view-dropout", "0.2", "--workers", "1"],
        ["frames", "-c", corpus, "--size", "48", "--workers", "1"],
        ["stats", "-c", corpus],
        ["export", "hf", "-c", corpus, "--out", tmp_path / "hf"],
        ["export", "authors", "-c", corpus, "--out", tmp_path / "authors"],
    ]
    for command in commands:
        result = runner.invoke(app, [str(c) for c in command])
        assert result.exit_code == 0, (command, result.output)
    assert "pairs: up to date" in runner.invoke(app, ["pairs", "-c", str(corpus), "--pairs-per-episode", "30",
                                                      "--view-dropout", "0.2"]).output  # fmt: skip
    stale = runner.invoke(app, ["frames", "-c", str(corpus)])  # pairs unchanged: frames with new size rebuild
    assert stale.exit_code == 0 and "frames: built" in stale.output
    runner.invoke(app, ["sample", "-c", str(corpus), "--chunk-size", "4"])
    refused = runner.invoke(app, ["stats", "-c", str(corpus)])
    assert refused.exit_code == 2 and "re-run `grm pairs`" in refused.output
