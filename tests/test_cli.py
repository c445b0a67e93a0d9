"""The `grm` command line: help, subcommands, summaries and exit codes."""

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from grm.cli import app
from grm.contracts import EPISODES
from grm.corpus import Corpus
from tests.builders import build_lerobot, build_raw

runner = CliRunner()


def run(*args):
    return runner.invoke(app, [str(a) for a in args])


@pytest.mark.parametrize(
    ("command", "expected"),
    [
        ([], "ingest"),
        (["ingest"], "--catalog"),
        (["ingest", "lerobot"], "--task-key"),
        (["ingest", "raw"], "--episode-glob"),
        (["datagen", "metaworld"], "--episodes-per-task"),
        (["summary"], "--json"),
    ],
)
def test_every_command_explains_itself(command, expected):
    result = run(*command, "--help")
    assert result.exit_code == 0 and expected in result.output


def test_ingest_lerobot_then_raw_into_one_corpus_and_summarize(tmp_path):
    success = {"next.success": {"dtype": "bool", "shape": (1,), "names": None}}
    episodes = [{"length": 6, "task": "push the block", "columns": {"next.success": lambda i: np.array([i == 5])}}]
    dataset = build_lerobot(tmp_path / "pusht", ["observation.images.front"], episodes, extra_features=success)
    raw = build_raw(tmp_path / "cups", {"episode_a": 5, "episode_b": 7})
    corpus = tmp_path / "corpus"

    first = run("ingest", "lerobot", dataset, "--corpus", corpus, "--embodiment", "so100", "--workers", 1)
    assert first.exit_code == 0, first.output
    assert "pusht" in first.output and "ingested" in first.output
    second = run(
        "ingest", "raw", raw, "-c", corpus, "--view", "cam_high=top", "--view", "cam_left_wrist=left_wrist",
        "--name", "cups", "--domain", "human",
    )  # fmt: skip
    assert second.exit_code == 0, second.output

    summary = json.loads(run("summary", "--corpus", corpus, "--json").stdout)
    assert (summary["episodes"], summary["ok"], summary["frames"]) == (3, 3, 18)
    assert [(s["source"], s["domain"], s["ok"]) for s in summary["sources"]] == [
        ("cups", "human", 2),
        ("pusht", "real", 1),
    ]
    assert summary["outcomes"]["success"] == 1 and summary["outcomes"]["unknown"] == 2
    assert {t["task"] for t in summary["tasks"]} == {"push the block", "stack the cups"}

    again = run("ingest", "lerobot", dataset, "--corpus", corpus, "--embodiment", "so100")
    assert again.exit_code == 0 and "up to date" in again.output


def test_nothing_usable_exits_non_zero(tmp_path):
    raw = build_raw(tmp_path / "cups", {"episode_a": 5})
    (raw / "episode_a" / "cam_high.mp4").write_bytes(b"")
    result = run("ingest", "raw", raw, "-c", tmp_path / "c", "--view", "cam_high=top")
    assert result.exit_code == 1 and "nothing usable was ingested" in result.output
    [row] = Corpus(tmp_path / "c").read(EPISODES).to_pylist()
    assert row["status"] == "quarantined" and "cannot open video" in row["error"]


def test_bad_arguments_are_explained(tmp_path):
    raw = build_raw(tmp_path / "cups", {"episode_a": 5})
    result = run("ingest", "raw", raw, "-c", tmp_path / "c", "--view", "cam_high")
    assert result.exit_code == 2 and "KEY=VALUE" in result.output
    result = run("ingest", "raw", raw, "-c", tmp_path / "c", "--view", "cam_high=overhead")
    assert result.exit_code == 2 and "'overhead' is not a valid canonical view" in result.output
    result = run("ingest", "--catalog", tmp_path / "missing.yaml", "-c", tmp_path / "c")
    assert result.exit_code == 2 and "cannot read catalog" in result.output
    result = run("ingest", "-c", tmp_path / "c", "raw", raw)
    assert result.exit_code == 2 and "put options after `raw`" in result.output
    result = run("summary", "-c", tmp_path / "empty")
    assert result.exit_code == 2 and "has no episodes.parquet" in result.output


def test_catalog_with_a_generated_source_generates_then_ingests(tmp_path):
    catalog = tmp_path / "sim.yaml"
    catalog.write_text(
        "sources:\n  - name: tiny-sim\n    format: lerobot\n    root: data/tiny-sim\n    domain: sim\n"
        "    generate:\n      metaworld: {tasks: [reach-v3], episodes_per_task: 2, cameras: [topview], size: 32}\n"
    )
    result = run("ingest", "--catalog", catalog, "--corpus", tmp_path / "corpus", "--workers", 1)
    assert result.exit_code == 0, result.output
    rows = Corpus(tmp_path / "corpus").read(EPISODES).to_pylist()
    assert [(r["views"], r["domain"], r["outcome"]) for r in rows][0] == (["top"], "sim", "success")
    assert "dataset generated" in result.output
    again = run("ingest", "--catalog", catalog, "--corpus", tmp_path / "corpus")
    assert "dataset up to date" in again.output and "up to date" in again.output


def test_datagen_rejects_unknown_names(tmp_path):
    result = run("datagen", "metaworld", "--out", tmp_path / "x", "--tasks", "reach-v3,fly-v3")
    assert result.exit_code == 2 and "unknown Metaworld task(s) ['fly-v3']" in result.output
    assert not (tmp_path / "x").exists()


def test_two_catalogs_must_not_reuse_source_names(tmp_path):
    raw = build_raw(tmp_path / "cups", {"episode_a": 5})
    text = f"sources:\n  - name: cups\n    format: raw_video\n    root: {raw}\n    views: {{cam_high: top}}\n"
    (tmp_path / "a.yaml").write_text(text)
    (tmp_path / "b.yaml").write_text(text)
    result = run("ingest", "--catalog", tmp_path / "a.yaml", "--catalog", tmp_path / "b.yaml", "-c", tmp_path / "c")
    assert result.exit_code == 2 and "already defined by another catalog" in result.output
    result = run("ingest", "--catalog", tmp_path / "a.yaml", "--root", "nope=/tmp", "-c", tmp_path / "c")
    assert result.exit_code == 2 and "--root given for source(s) ['nope'] that no catalog defines" in result.output
