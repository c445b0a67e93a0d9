"""Every table the labelling stages write is byte-identical across worker counts and Python hash seeds.

Only public entry points: the `grm` CLI, each run in a fresh process with its own PYTHONHASHSEED, then the
sha256 of every file compared. pairs shards had this proof already; states, keyframes, frames and
pair_episodes.parquet get it here.
"""

import hashlib
import json
import os
import subprocess
import sys

from tests.builders import build_raw

RUN_STAGES = """
import json, sys
from typer.testing import CliRunner
from grm.cli import app
raw, corpus, workers = sys.argv[1], sys.argv[2], sys.argv[3]
commands = [
    ["ingest", "raw", raw, "-c", corpus, "--view", "cam_high=top", "--view", "cam_left_wrist=wrist"],
    ["keyframes", "-c", corpus],
    ["sample", "-c", corpus, "--chunk-size", "5", "--workers", workers],
    ["pairs", "-c", corpus, "--pairs-per-episode", "40", "--view-dropout", "0.3", "--context-dropout", "0.2",
     "--workers", workers],
    ["frames", "-c", corpus, "--size", "32", "--workers", workers],
]
for command in commands:
    result = CliRunner().invoke(app, command)
    assert result.exit_code == 0, (command, result.output)
"""
TABLES = ("episodes.parquet", "keyframes.parquet", "states.parquet", "pair_episodes.parquet", "pairs", "frames")


def digests(corpus) -> dict[str, str]:
    """sha256 of every file of the tables above, by path inside the corpus."""
    out = {}
    for name in TABLES:
        path = corpus / name
        for file in sorted(path.rglob("*.parquet")) if path.is_dir() else [path]:
            out[str(file.relative_to(corpus))] = hashlib.sha256(file.read_bytes()).hexdigest()
    return out


def test_stage_outputs_are_byte_identical_across_workers_and_hash_seeds(tmp_path):
    raw = build_raw(tmp_path / "raw", {"episode_000": 60, "episode_001": 50, "episode_002": 70, "episode_003": 45})
    runs = {}
    for workers, seed in (("1", "1"), ("2", "2"), ("2", "77")):
        corpus = tmp_path / f"corpus-w{workers}-h{seed}"
        env = {**os.environ, "PYTHONHASHSEED": seed}
        done = subprocess.run([sys.executable, "-c", RUN_STAGES, str(raw), str(corpus), workers], env=env,
                              capture_output=True, text=True)  # fmt: skip
        assert done.returncode == 0, done.stderr[-3000:]
        runs[(workers, seed)] = digests(corpus)
    first = runs[("1", "1")]
    names = {n.split("/")[0] for n in first}
    assert names == set(TABLES), json.dumps(sorted(first))
    assert sum(n.startswith("frames/") for n in first) >= 1 and sum(n.startswith("pairs/") for n in first) >= 1
    for key, digest in runs.items():
        assert digest == first, key
