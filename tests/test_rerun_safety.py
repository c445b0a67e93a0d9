"""Every command of `make demo` is safe to run again: a finished stage or run says it is up to date."""

from __future__ import annotations

import polars as pl
import pytest
from typer.testing import CliRunner

from grm.cli import app
from grm.contracts import PAIR_EPISODES
from grm.pipeline.pairs.shortfall import shortfall_warning
from grm.splits import SplitFractions
from tests.corpus_builders import labelled_raw_corpus

TINY = ["--image-size", 32, "--width", 32, "--layers", 1, "--batch-size", 8, "--workers", 0]


def invoke(*args):
    result = CliRunner().invoke(app, [str(a) for a in args])
    return result.exit_code, result.output


@pytest.fixture(scope="module")
def corpus(tmp_path_factory):
    root = tmp_path_factory.mktemp("rerun")
    return labelled_raw_corpus(root, episodes=8, frames=40, splits=SplitFractions(val=0.25, test=0.25))


@pytest.fixture(scope="module")
def run(corpus):
    run = corpus.root.parent / "run"
    code, output = invoke("train", "compact", "-c", corpus.root, "--run", run, "--max-steps", 4, "--eval-every", 2,
                          *TINY)  # fmt: skip
    assert code == 0 and "step 4" in output, output
    return run


def test_a_finished_run_asked_again_is_up_to_date(corpus, run):
    weights = run / "model" / "model.safetensors"
    written = weights.stat().st_mtime_ns
    for resume in ([], ["--resume"]):
        code, output = invoke("train", "compact", "-c", corpus.root, "--run", run, "--max-steps", 4,
                              "--eval-every", 2, *TINY, *resume)  # fmt: skip
        assert code == 0 and "up to date (finished at step 4)" in output and "step 4, train loss" in output, output
    assert weights.stat().st_mtime_ns == written
    code, output = invoke("train", "compact", "-c", corpus.root, "--run", run, "--max-steps", 6, "--eval-every", 2,
                          *TINY)  # fmt: skip
    assert code == 2 and "pass --resume to train it on to 6" in output, output


def test_a_run_finished_by_an_older_grm_resumes_to_its_result(corpus, tmp_path):
    """Before result.json, resuming a finished run crashed with KeyError: 'step'."""
    args = ["train", "compact", "-c", corpus.root, "--run", tmp_path / "run", "--max-steps", 3, "--eval-every", 3,
            *TINY]  # fmt: skip
    assert invoke(*args)[0] == 0
    (tmp_path / "run" / "result.json").unlink()
    code, output = invoke(*args, "--resume")
    assert code == 0 and "step 3, train loss" in output, output
    assert (tmp_path / "run" / "result.json").exists()


def test_adapt_again_is_up_to_date_and_its_errors_name_its_options(corpus, run, tmp_path):
    video = corpus.root.parent / "raw" / "episode_000"
    args = ["adapt", "--run", run, "--out", tmp_path / "a", "--video", video, "--task", "stack the cups",
            "--steps", 2, "--chunk-size", 4]  # fmt: skip
    code, output = invoke(*args)
    assert code == 2 and "cameras: cam_high, cam_left_wrist" in output and "--view cam_high=VIEW" in output, output
    views = ["--view", "cam_high=top", "--view", "cam_left_wrist=wrist"]
    code, output = invoke(*args, *views)
    assert code == 0 and "adapt loss" in output, output
    code, output = invoke(*args, *views)
    assert code == 0 and "up to date" in output, output
    code, output = invoke(*args[:-4], "--steps", 3, "--chunk-size", 4, *views)
    assert code == 2 and "pick another --out" in output and "--resume" not in output, output


def test_the_demo_commands_are_safe_to_run_again(corpus, run, tmp_path):
    c = corpus.root
    commands = [
        ["stats", "-c", c],
        ["annotate", "propose", "-c", c],
        ["annotate", "pairs", "-c", c, "--sample", 5],
        ["export", "hf", "-c", c, "--out", c / "export" / "hf"],
        ["summary", "-c", c],
        ["eval", "trap", "--out", c / "reports" / "semantic-trap", "--seeds", 1, "--episodes", 5],
        ["eval", "report", "-c", c, "--run", run, "--out", c / "reports" / "eval", "--strides", "10"],
    ]
    for _ in range(2):
        outputs = []
        for command in commands:
            code, output = invoke(*command)
            assert code == 0, (command, output)
            outputs.append(output)
    assert "proposed keyframes for 0 episode(s)" in outputs[1]
    assert "is up to date" in outputs[0] and "is up to date" in outputs[3]


def test_pairs_warns_of_episodes_far_short_of_their_quota(corpus):
    code, output = invoke("pairs", "-c", corpus.root, "--pairs-per-episode", 40)
    assert code == 0 and "warning" not in output, output
    table = corpus.read(PAIR_EPISODES)
    short = pl.from_arrow(table).with_columns(hop_taken=pl.when(pl.col("episode_id") == "cups:episode_002")
                                              .then(3).otherwise(pl.col("hop_taken")))  # fmt: skip
    warning = shortfall_warning(short.to_arrow())
    assert "1 of 8 paired episodes got less than half their pair quota" in warning
    assert "cups:episode_002" in warning and "--chunk-size cups=C" in warning
    code, output = invoke("pairs", "-c", corpus.root, "--pairs-per-episode", 400)
    assert code == 0 and "got less than half their pair quota" in output and "--chunk-size" in output, output
    assert invoke("pairs", "-c", corpus.root, "--pairs-per-episode", 40)[0] == 0


def test_an_empty_split_is_named_with_what_to_do(tmp_path):
    corpus = labelled_raw_corpus(tmp_path, episodes=3, frames=40, splits=SplitFractions(val=0.0, test=0.0))
    code, output = invoke("train", "compact", "-c", corpus.root, "--run", tmp_path / "run", "--max-steps", 2,
                          "--eval-every", 1, *TINY)  # fmt: skip
    assert code == 0 and "the val split has no pairs" in output and "--val-frac" in output, output
    code, output = invoke("eval", "report", "-c", corpus.root, "--run", tmp_path / "run", "--out", tmp_path / "r")
    assert code == 2 and "no usable test episode" in output and "pass --split train" in output, output
    assert "train 3, val 0, test 0" in output and "--test-frac 0.0" in output
