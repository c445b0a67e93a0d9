"""Every Python block of the README and docs/ runs, against a small corpus and model laid out as `make demo` does."""

import os
import re
from pathlib import Path

import gymnasium as gym
import numpy as np
import pyarrow.parquet as pq
import pytest

from grm import stages
from grm.contracts import EPISODES
from grm.models.configs import CompactConfig
from grm.models.hop_model import load_hop_model
from grm.models.vlm.tiny import write_tiny_checkpoint
from grm.splits import SplitFractions
from grm.train.args import TrainArgs
from grm.train.compact import train_compact
from grm.video import FrameReader
from tests.corpus_builders import labelled_raw_corpus

ROOT = Path(__file__).resolve().parents[1]
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
BLOCK = re.compile(r"^```python\n(.*?)^```", re.S | re.M)


def python_blocks() -> list[tuple[str, str]]:
    return [
        (f"{path.relative_to(ROOT)}:{path.read_text()[: m.start()].count(chr(10)) + 1}", m.group(1))
        for path in DOCS
        for m in BLOCK.finditer(path.read_text())
    ]


class PictureEnv(gym.Env):
    """A stand-in environment whose observation is a picture per view (what a reward's `pictures` reads)."""

    observation_space = gym.spaces.Box(0, 255, (32, 32, 3), np.uint8)
    action_space = gym.spaces.Discrete(2)

    def __init__(self, frames: np.ndarray):
        self.frames, self.t = frames, 0

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.t = 0
        return self.frames[0], {}

    def step(self, action):
        self.t = min(self.t + 1, len(self.frames) - 1)
        return self.frames[self.t], 0.0, self.t == len(self.frames) - 1, False, {}


@pytest.fixture(scope="module")
def demo(tmp_path_factory):
    """A folder holding corpora/demo and runs/demo-compact, and the names the snippets take as given."""
    root = tmp_path_factory.mktemp("docs")
    corpus = labelled_raw_corpus(root / "build", episodes=4, frames=30, splits=SplitFractions(val=0.0, test=0.25))
    (root / "corpora").mkdir()
    (root / "corpora" / "demo").symlink_to(corpus.root)
    args = TrainArgs(max_steps=5, batch_size=8, eval_every=0, checkpoint_every=0, workers=0)
    train_compact(corpus.root, root / "runs" / "demo-compact", CompactConfig(image_size=32, width=32, layers=1),
                  args, 1e-3, resume=False)  # fmt: skip
    episode = corpus.read(EPISODES).to_pylist()[0]
    frames = FrameReader(episode).read(list(range(episode["n_frames"])), (32, 32))
    at = [{v: frames[v][t] for v in episode["views"]} for t in range(episode["n_frames"])]
    given = {
        "model": load_hop_model(root / "runs" / "demo-compact"),
        "env": PictureEnv(frames["top"]),
        "render_views": lambda env, observation: {v: frames[v][env.unwrapped.t] for v in episode["views"]},
        "first_pictures": at[0],
        "next_pictures": at[1],
        "goal_pictures": at[-1],
    }
    write_tiny_checkpoint(root / "models" / "Robo-Dopamine-GRM-3B")  # a released checkpoint's layout, tiny
    return root, given


@pytest.mark.parametrize(("where", "code"), python_blocks(), ids=[w for w, _ in python_blocks()])
def test_the_block_runs(where, code, demo, monkeypatch):
    root, given = demo
    monkeypatch.chdir(root)
    namespace = {"__name__": f"doc_{os.path.basename(where)}", **given}
    code = code.replace('"/models/', f'"{root}/models/')  # the docs' download folder is the test's
    exec(compile(code, where, "exec"), namespace)  # noqa: S102 - the docs' own code
    if "LengthsStage" in namespace:  # docs/architecture.md's new stage: it must also run as a stage
        monkeypatch.setitem(stages.STAGE_DEPENDENCIES, "lengths", ("ingest",))
        corpus = namespace["Corpus"](Path("corpora/demo"))
        assert namespace["LengthsStage"](corpus, namespace["LengthsConfig"]()).run()
        assert pq.read_table(corpus.root / "lengths.parquet").num_rows == 4
        assert not namespace["LengthsStage"](corpus, namespace["LengthsConfig"]()).run()  # current: a no-op


def test_every_doc_with_python_is_covered():
    assert len(python_blocks()) >= 4
