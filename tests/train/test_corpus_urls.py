"""Training from a corpus at an fsspec URL: the samples of its folder, a run, a clear missing-package error."""

import json
import os
import socket
import subprocess
import sys

import fsspec
import pytest
from typer.testing import CliRunner

from grm.cli import app
from grm.contracts import PAIRS
from grm.corpus import MissingFilesystemError, open_corpus
from grm.frame_store import FrameStore
from grm.pipeline.pairs import stage as pairs_stage
from grm.splits import SplitFractions
from grm.train.data import PairStream, corpus_fingerprint
from grm.train.run_dir import read_metrics
from grm.vocabulary import ROLES
from tests.corpus_builders import labelled_raw_corpus

MEMORY_ROOT = "/grm-url-corpus"


@pytest.fixture(scope="module")
def corpus(tmp_path_factory):
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(pairs_stage, "SHARD_ROWS", 60)  # several pair shards, so processes read different ones
        return labelled_raw_corpus(tmp_path_factory.mktemp("urls"), 4, 40, SplitFractions(val=0.4, test=0.0))


@pytest.fixture(scope="module")
def memory_url(corpus):
    memory = fsspec.filesystem("memory")
    memory.put(str(corpus.root), MEMORY_ROOT, recursive=True)
    yield f"memory://{MEMORY_ROOT}"
    memory.rm(MEMORY_ROOT, recursive=True)


@pytest.fixture(params=["memory", "file"])
def url(request, corpus, memory_url):
    return memory_url if request.param == "memory" else corpus.root.as_uri()


def seen(stream: PairStream, n: int | None = None) -> list[tuple]:
    """(pair id, hop, decoded pixels of every picture) of the first n samples (all when n is None)."""
    out = []
    for sample in stream:
        pixels = tuple(image.tobytes() for role in ROLES for image in sample.images[role])
        out.append((sample.pair_id, sample.hop, pixels))
        if len(out) == n:
            break
    return out


def test_a_url_corpus_streams_exactly_the_samples_of_its_folder(corpus, url):
    shards = len(corpus.shard_paths(PAIRS))
    assert shards > 2 and len(open_corpus(url).shard_paths(PAIRS)) == shards
    shuffled = seen(PairStream(url, "train", 32, seed=1), 60)
    assert shuffled == seen(PairStream(corpus.root, "train", 32, seed=1), 60)
    val = seen(PairStream(url, "val", 32, shuffle_buffer=0, epochs=1))
    assert val and val == seen(PairStream(corpus.root, "val", 32, shuffle_buffer=0, epochs=1))
    per_process = [seen(PairStream(url, "train", None, shuffle_buffer=0, epochs=1, process=(r, 2))) for r in (0, 1)]
    local = [seen(PairStream(corpus.root, "train", None, shuffle_buffer=0, epochs=1, process=(r, 2))) for r in (0, 1)]
    assert per_process == local and all(per_process)
    ids = [{pair_id for pair_id, _, _ in rows} for rows in per_process]
    assert not ids[0] & ids[1]  # each process reads its own shards

    store, remote_store = FrameStore(corpus), FrameStore(open_corpus(url))
    for episode in set(corpus.read_shards(PAIRS, ["episode_id"]).column("episode_id").to_pylist()):
        assert remote_store.episode(episode) == store.episode(episode)  # the stored JPEG bytes
    assert corpus_fingerprint(open_corpus(url)) == corpus_fingerprint(corpus)


def test_a_compact_run_trains_from_a_url_corpus(corpus, memory_url, tmp_path):
    run = tmp_path / "run"
    result = CliRunner().invoke(app, ["train", "compact", "-c", memory_url, "--run", str(run), "--max-steps", "4",
                                      "--batch-size", "8", "--image-size", "32", "--width", "32", "--layers", "1",
                                      "--eval-every", "4", "--workers", "2"])  # fmt: skip
    assert result.exit_code == 0, result.output
    assert "step 4" in result.output and (run / "model" / "model.safetensors").exists()
    assert float(read_metrics(run)[-1]["val_mse"]) >= 0  # validated on the URL's val split too
    identity = json.loads((run / "run.json").read_text())["identity"]
    assert identity["corpus"] == memory_url and identity["corpus_fingerprint"] == corpus_fingerprint(corpus)


def test_a_url_without_its_filesystem_package_says_what_to_install(monkeypatch, tmp_path):
    monkeypatch.setitem(sys.modules, "s3fs", None)  # as if s3fs were not installed
    with pytest.raises(MissingFilesystemError, match=r"reading s3://bucket/corpus needs the s3fs package"):
        open_corpus("s3://bucket/corpus")
    result = CliRunner().invoke(app, ["train", "compact", "-c", "s3://bucket/corpus", "--run", str(tmp_path / "r")])
    assert result.exit_code == 2 and "s3://bucket/corpus" in result.output and "pip install s3fs" in result.output


def test_two_processes_train_one_run_from_a_url(corpus, tmp_path):
    """Two CPU processes given the environment `accelerate launch` / torchrun gives each: one run, one log."""
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    run = tmp_path / "run"
    command = [sys.executable, "-m", "grm", "train", "compact", "-c", corpus.root.as_uri(), "--run", str(run),
               "--max-steps", "4", "--batch-size", "4", "--image-size", "32", "--width", "32", "--layers", "1",
               "--eval-every", "2", "--checkpoint-every", "2", "--workers", "0"]  # fmt: skip
    world = {"WORLD_SIZE": "2", "MASTER_ADDR": "127.0.0.1", "MASTER_PORT": str(port), "ACCELERATE_USE_CPU": "1",
             "OMP_NUM_THREADS": "1"}  # fmt: skip
    processes = [
        subprocess.Popen(
            command,
            env=os.environ | world | {"RANK": str(r), "LOCAL_RANK": str(r)},
            text=True,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
        )  # fmt: skip
        for r in (0, 1)
    ]
    try:
        outputs = [p.communicate(timeout=240)[0] for p in processes]
    finally:
        for p in processes:  # a hung rendezvous or collective must fail the test, not hang the suite
            p.kill()
    assert [p.returncode for p in processes] == [0, 0], "\n".join(o[-2000:] for o in outputs)
    assert [row["step"] for row in read_metrics(run)] == ["2", "4"]  # logged once, by the main process
    assert (run / "model" / "model.safetensors").exists()
    position = json.loads(sorted((run / "checkpoints").glob("step-*"))[-1].joinpath("position.json").read_text())
    assert position == {"step": 4, "workers": 0, "batch_size": 4, "processes": 2}
