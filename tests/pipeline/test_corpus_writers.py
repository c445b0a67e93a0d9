"""Two writers on one corpus never lose data, and a damaged output is detected, not trusted (real processes)."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pyarrow.parquet as pq
import pytest
from typer.testing import CliRunner

from grm.cli import app
from grm.contracts import EPISODES, PAIRS
from grm.corpus import Corpus
from grm.corpus_lock import CorpusLockedError, corpus_lock
from tests.builders import build_raw
from tests.corpus_builders import labelled_raw_corpus

ROOT = Path(__file__).resolve().parents[2]
VIEWS = ["--view", "cam_high=top", "--view", "cam_left_wrist=wrist"]


def grm(*args: str, env: dict | None = None) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "grm", *map(str, args)], cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
        text=True, env=dict(os.environ, PYTHONPATH=str(ROOT), **(env or {})),
    )  # fmt: skip


def test_two_ingests_into_one_corpus_at_once_keep_both_sources(tmp_path):
    sources = {name: build_raw(tmp_path / name, {f"episode_{i}": 8 for i in range(3)}) for name in ("cups", "plates")}
    corpus = tmp_path / "corpus"
    writers = [grm("ingest", "raw", root, "--corpus", corpus, "--workers", 1, *VIEWS) for root in sources.values()]
    outputs = [w.communicate(timeout=300)[0] for w in writers]
    assert [w.returncode for w in writers] == [0, 0], outputs
    episodes = Corpus(corpus).read(EPISODES)
    assert sorted(set(episodes.column("source").to_pylist())) == ["cups", "plates"]
    assert sorted(Corpus(corpus).manifest.stages["ingest"].params["sources"]) == ["cups", "plates"]


def test_a_second_writer_waits_then_fails_naming_the_holder(tmp_path):
    holder = subprocess.Popen(
        [sys.executable, "-c", "import sys, time; from pathlib import Path; from grm.corpus_lock import corpus_lock\n"
         "with corpus_lock(Path(sys.argv[1]), 'grm frames'):\n    print('held', flush=True); time.sleep(60)",
         str(tmp_path)], stdout=subprocess.PIPE, text=True, env=dict(os.environ, PYTHONPATH=str(ROOT)),
    )  # fmt: skip
    assert holder.stdout.readline().strip() == "held"
    try:
        started = time.monotonic()
        with (
            pytest.raises(CorpusLockedError, match=rf"pid {holder.pid} .*'grm frames'"),
            corpus_lock(tmp_path, timeout=1),
        ):
            pass
        assert time.monotonic() - started >= 1
        holder.send_signal(signal.SIGKILL)  # a killed holder leaves no stale lock
        holder.wait()
        with corpus_lock(tmp_path, "next", timeout=5):
            assert "next" in (tmp_path / ".lock").read_text()
    finally:
        holder.kill()


def test_the_lock_is_reentrant_in_one_process(tmp_path):
    with corpus_lock(tmp_path, "outer", timeout=0), corpus_lock(tmp_path, "inner", timeout=0):
        assert "outer" in (tmp_path / ".lock").read_text()


def test_two_runs_of_one_stage_at_once_both_succeed(tmp_path):
    corpus = labelled_raw_corpus(tmp_path, episodes=3, frames=30)
    (corpus.root / "frame_index.parquet").unlink()  # makes `grm frames` rebuild
    runs = [grm("frames", "--corpus", corpus.root, "--size", "48", "--workers", 1) for _ in range(2)]
    outputs = [r.communicate(timeout=300)[0] for r in runs]
    assert [r.returncode for r in runs] == [0, 0], outputs
    assert sum("built" in out for out in outputs) == 1 and sum("up to date" in out for out in outputs) == 1


def test_a_truncated_shard_is_rebuilt_not_trusted(tmp_path):
    corpus = labelled_raw_corpus(tmp_path, episodes=3, frames=30)
    shard = corpus.shard_paths(PAIRS)[0]
    good = shard.read_bytes()
    shard.write_bytes(good[: len(good) // 2])
    runner = CliRunner()
    frames = runner.invoke(app, ["frames", "--corpus", str(corpus.root), "--size", "48"])
    assert frames.exit_code == 2 and "pairs output is damaged" in frames.output and "grm pairs" in frames.output
    pairs = runner.invoke(app, ["pairs", "--corpus", str(corpus.root), "--pairs-per-episode", "40", "--view-dropout",
                                "0.2", "--context-dropout", "0.2"])  # fmt: skip
    assert pairs.exit_code == 0 and "pairs: built" in pairs.output
    assert shard.read_bytes() == good  # the same parameters and seed: the same bytes again
    assert runner.invoke(app, ["verify", "--corpus", str(corpus.root)]).exit_code == 0


def test_verify_names_the_stage_whose_bytes_changed(tmp_path):
    corpus = labelled_raw_corpus(tmp_path, episodes=3, frames=30)
    shard = corpus.shard_paths(PAIRS)[0]
    data = bytearray(shard.read_bytes())
    data[len(data) // 2 : len(data) // 2 + 64] = bytes(64)  # same size: only the hash can tell
    shard.write_bytes(bytes(data))
    result = CliRunner().invoke(app, ["verify", "--corpus", str(corpus.root)])
    assert result.exit_code == 1
    assert "pairs: damaged: re-run `grm pairs`" in result.output and "sha256 differs" in result.output
    assert "frames: ok" in result.output and pq.read_metadata(corpus.path(EPISODES)).num_rows == 3
