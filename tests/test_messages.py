"""What commands say: stale stages named with their fix, skipped episodes with their reason, impossible options."""

import json

import pytest
from typer.testing import CliRunner

from grm.cli import app
from tests.corpus_builders import labelled_raw_corpus

runner = CliRunner()


@pytest.fixture(scope="module")
def corpus(tmp_path_factory):
    return labelled_raw_corpus(tmp_path_factory.mktemp("messages"), episodes=3, frames=30)


def invoke(*args):
    return runner.invoke(app, [str(a) for a in args])


def test_summary_names_the_stages_left_stale_and_what_to_run(corpus):
    fresh = json.loads(invoke("summary", "-c", corpus.root, "--json").output)
    assert {line["stage"]: line["state"] for line in fresh["stages"]} == dict.fromkeys(
        ["keyframes", "sample", "pairs", "frames"], "current"
    )
    assert invoke("sample", "-c", corpus.root, "--chunk-size", 3).exit_code == 0
    stale = {
        line["stage"]: line["state"]
        for line in json.loads(invoke("summary", "-c", corpus.root, "--json").output)["stages"]
    }
    assert stale["sample"] == "current" and stale["keyframes"] == "current"
    assert stale["pairs"].startswith("stale") and "`grm pairs`" in stale["pairs"]
    assert "`grm pairs`" in stale["frames"]


def test_a_stage_names_its_skipped_episodes_and_why(corpus):
    result = invoke("sample", "-c", corpus.root, "--chunk-size", 500)
    assert result.exit_code == 0 and "0 episodes sampled, 3 skipped" in result.output
    assert "skipped cups:episode_000: too short to sample" in result.output and "see `grm stats`" not in result.output


def test_spawn_without_a_display_says_what_to_use_instead(corpus, monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    result = invoke("annotate", "review", "-c", corpus.root, "--next", "--spawn")
    assert result.exit_code == 2 and "needs a display" in result.output and "grm annotate serve" in result.output


def test_an_unknown_split_lists_the_splits(corpus):
    result = invoke("eval", "voc", "-c", corpus.root, "--run", corpus.root, "--split", "nosuchsplit")
    assert result.exit_code == 2 and "valid: train, val, test" in result.output
