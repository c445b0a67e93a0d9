"""A small labelled corpus and a compact GRM trained on it, shared by the evaluation and reward tests."""

import pytest

from grm.models.compact import CompactConfig
from grm.models.hop_model import load_hop_model
from grm.splits import SplitFractions
from grm.train.compact import train_compact
from grm.train.loop import TrainArgs
from tests.corpus_builders import labelled_raw_corpus


@pytest.fixture(scope="session")
def trained(tmp_path_factory):
    """(corpus, run directory, model): 8 episodes whose brightness grows with progress, 2 held out as test."""
    root = tmp_path_factory.mktemp("eval")
    corpus = labelled_raw_corpus(root, splits=SplitFractions(val=0.0, test=0.25))
    args = TrainArgs(max_steps=200, batch_size=16, eval_every=0, checkpoint_every=0, workers=0)
    train_compact(corpus.root, root / "run", CompactConfig(image_size=32, width=32, layers=1, heads=2), args, 3e-3,
                  resume=False)  # fmt: skip
    return corpus, root / "run", load_hop_model(root / "run")
