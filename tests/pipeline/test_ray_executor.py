"""The stages on a real local Ray instance: the local executor's bytes, killed workers and drivers survived."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest
import ray
from typer.testing import CliRunner

import grm.pipeline.frames as frame_store
import grm.pipeline.pairs.stage as pairs_stage
import grm.pipeline.sample as sample
from grm.cli import app
from grm.contracts import EPISODES, PAIR_EPISODES, PAIRS
from grm.corpus import Corpus
from grm.executor import LocalExecutor
from grm.pipeline.frames import FramesConfig, build_frames
from grm.pipeline.ingest.run import IngestOptions, ingest
from grm.pipeline.ingest.source import SourceSpec
from grm.pipeline.keyframes import build_keyframes
from grm.pipeline.pairs.config import PairConfig
from grm.pipeline.pairs.stage import build_pairs
from grm.pipeline.sample import ChunkSizes, SampleConfig, build_states
from grm.ray_executor import RayExecutor
from tests.builders import build_raw, corrupt_middle

PAIR_CONFIG = PairConfig(pairs_per_episode=30, view_dropout=0.3, context_dropout=0.2, view_permutations=2, seed=3)
PUBLISHED = ("episodes.parquet", "keyframes.parquet", "states.parquet", "pairs", "pair_episodes.parquet", "frames",
             "frame_index.parquet")  # fmt: skip


@pytest.fixture(scope="module")
def ray_instance():
    ray.init(num_cpus=2, include_dashboard=False, configure_logging=False)
    # the worker-killing wrapper below lives in this test module: ship it by value, not by import
    ray.cloudpickle.register_pickle_by_value(sys.modules[__name__])
    yield ray.get_runtime_context().gcs_address
    ray.shutdown()


@pytest.fixture(scope="module")
def raw_source(tmp_path_factory) -> Path:
    root = build_raw(tmp_path_factory.mktemp("raw"), {f"episode_{i:03d}": 30 + 4 * i for i in range(6)})
    corrupt_middle(root / "episode_004" / "cam_high.mp4")  # quarantined the same way on either executor
    return root


@pytest.fixture(autouse=True)
def small_tasks(monkeypatch):
    """Several tasks per stage, so scheduling order could show if it leaked into the bytes."""
    monkeypatch.setattr(pairs_stage, "SHARD_ROWS", 100)
    monkeypatch.setattr(frame_store, "FRAMES_PER_SHARD", 15)
    monkeypatch.setattr(sample, "EPISODES_PER_TASK", 2)


def labelled(root: Path, raw: Path, executor) -> Corpus:
    corpus = Corpus(root)
    spec = SourceSpec(name="cups", format="raw_video", root=raw, views={"cam_high": "top", "cam_left_wrist": "wrist"})
    ingest(corpus, [spec], IngestOptions(batch_size=2), executor)
    build_keyframes(corpus)
    build_states(corpus, SampleConfig(ChunkSizes(3)), executor)
    build_pairs(corpus, PAIR_CONFIG, executor)
    build_frames(corpus, FramesConfig(size="32"), executor)
    return corpus


def paired_upstream(root: Path, source: Corpus) -> Corpus:
    """A corpus holding `source`'s outputs up to the sample stage: ready for `grm pairs`."""
    root.mkdir()
    for name in ("episodes.parquet", "keyframes.parquet", "states.parquet", "manifest.json"):
        (root / name).write_bytes((source.root / name).read_bytes())
    return Corpus(root)


def published_bytes(corpus: Corpus) -> dict[str, bytes]:
    files = {}
    for name in PUBLISHED:
        path = corpus.root / name
        for file in sorted(path.glob("*.parquet")) if path.is_dir() else [path]:
            files[str(file.relative_to(corpus.root))] = file.read_bytes()
    return files


def recorded_outputs(corpus: Corpus) -> dict[str, dict[str, str]]:
    return {name: record.outputs for name, record in corpus.manifest.stages.items()}


def test_every_stage_on_ray_writes_the_local_executors_bytes(tmp_path, ray_instance, raw_source):
    local = labelled(tmp_path / "local", raw_source, LocalExecutor(2))
    on_ray = labelled(tmp_path / "ray", raw_source, RayExecutor())
    assert len(local.shard_paths(PAIRS)) > 2 and len(list((local.root / "frames").glob("*.parquet"))) > 2
    assert published_bytes(on_ray) == published_bytes(local)
    assert recorded_outputs(on_ray) == recorded_outputs(local)
    episodes = on_ray.read(EPISODES)
    quarantined = [e["episode_id"] for e in episodes.to_pylist() if e["status"] != "ok"]
    assert quarantined == ["cups:episode_004"]


class KillFirstAttempt:
    """Runs a task, except that each task's first attempt kills its own worker process (as an OOM kill would)."""

    def __init__(self, fn, attempts: Path):
        self.fn, self.attempts = fn, attempts

    def __call__(self, *args):
        task = next(iter(args[2].values())).name  # write_task_outputs(fn, args, paths, ...): the first part file
        log = self.attempts / task
        first = not log.exists()
        with log.open("a") as f:
            f.write(f"{os.getpid()}\n")
        if first:
            os.kill(os.getpid(), signal.SIGKILL)
        return self.fn(*args)


class KillingRayExecutor(RayExecutor):
    def __init__(self, attempts: Path):
        super().__init__()
        self.attempts = attempts

    def run(self, fn, arg_tuples):
        return super().run(KillFirstAttempt(fn, self.attempts), arg_tuples)


def test_a_killed_worker_is_retried_and_nothing_is_lost_or_duplicated(tmp_path, ray_instance, raw_source):
    local = labelled(tmp_path / "local", raw_source, LocalExecutor())
    corpus = paired_upstream(tmp_path / "ray", local)
    attempts = tmp_path / "attempts"
    attempts.mkdir()
    assert build_pairs(corpus, PAIR_CONFIG, KillingRayExecutor(attempts))
    logs = {log.name: log.read_text().split() for log in attempts.iterdir()}
    assert len(logs) == len(local.shard_paths(PAIRS)) > 2
    assert all(len(pids) == 2 and pids[0] != pids[1] for pids in logs.values())  # killed once, retried elsewhere
    pair_ids = corpus.read_shards(PAIRS, ["pair_id"]).column("pair_id").to_pylist()
    assert len(pair_ids) == len(set(pair_ids))
    assert [p.read_bytes() for p in corpus.shard_paths(PAIRS)] == [p.read_bytes() for p in local.shard_paths(PAIRS)]


DRIVER_DIES_AFTER_TWO_TASKS = """
import os, signal, sys
import grm.pipeline.pairs.stage as stage
from grm.corpus import Corpus
from grm.ray_executor import RayExecutor
from grm.pipeline.pairs.config import PairConfig

class DiesAfterTwoTasks(RayExecutor):
    def run(self, fn, arg_tuples):
        for n, done in enumerate(super().run(fn, arg_tuples)):
            if n == 2:
                os.kill(os.getpid(), signal.SIGKILL)
            yield done

stage.SHARD_ROWS = 100
config = PairConfig(**{config})
stage.build_pairs(Corpus(sys.argv[1]), config, DiesAfterTwoTasks(address=sys.argv[2]))
"""


def test_a_killed_driver_resumes_from_its_part_files(tmp_path, ray_instance, raw_source):
    local = labelled(tmp_path / "local", raw_source, LocalExecutor())
    corpus = paired_upstream(tmp_path / "ray", local)
    params = PAIR_CONFIG.params() | {"outcomes": PAIR_CONFIG.outcomes}
    script = DRIVER_DIES_AFTER_TWO_TASKS.replace("{config}", repr(params))
    died = subprocess.run([sys.executable, "-c", script, str(corpus.root), ray_instance], capture_output=True)
    assert died.returncode == -signal.SIGKILL, died.stderr.decode()[-2000:]
    [work] = (corpus.root / ".work" / "pairs").iterdir()
    finished = [p for p in work.glob("*.pairs.parquet") if p.with_name(p.name.replace(".pairs.", ".report.")).exists()]
    survivors = {p.name: p.stat().st_ino for p in finished}  # a task killed between its two writes is not done
    assert len(survivors) >= 2 and not (corpus.root / "pairs").exists()

    assert build_pairs(corpus, PAIR_CONFIG, RayExecutor())
    published = {p.stat().st_ino for p in corpus.shard_paths(PAIRS)}
    assert set(survivors.values()) <= published  # the dead driver's finished tasks were not run again
    assert [p.read_bytes() for p in corpus.shard_paths(PAIRS)] == [p.read_bytes() for p in local.shard_paths(PAIRS)]
    assert corpus.read(PAIR_EPISODES).equals(local.read(PAIR_EPISODES))


def test_a_task_that_raises_raises_its_own_error_on_the_driver(ray_instance):
    with pytest.raises(ValueError, match="invalid literal"):
        list(RayExecutor().run(int, [("7",), ("seven",)]))


def test_the_command_line_runs_a_stage_on_ray_and_checks_its_options(tmp_path, ray_instance, raw_source):
    local = labelled(tmp_path / "local", raw_source, LocalExecutor())
    runner = CliRunner()
    corpus = paired_upstream(tmp_path / "cli", local).root
    common = ["pairs", "--corpus", str(corpus), "--pairs-per-episode", "30", "--view-dropout", "0.3",
              "--context-dropout", "0.2", "--view-permutations", "2", "--seed", "3"]  # fmt: skip
    result = runner.invoke(app, [*common, "--executor", "ray", "--cpus-per-task", "0.5"])
    assert result.exit_code == 0, result.output
    assert [p.read_bytes() for p in Corpus(corpus).shard_paths(PAIRS)] == [
        p.read_bytes() for p in local.shard_paths(PAIRS)
    ]
    wrong = runner.invoke(app, [*common, "--ray-address", "auto"])
    assert wrong.exit_code == 2 and "--ray-address needs --executor ray" in wrong.output
    unknown = runner.invoke(app, [*common, "--executor", "slurm"])
    assert unknown.exit_code == 2 and "--executor must be one of" in unknown.output
