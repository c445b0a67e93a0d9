"""`grm train compact`: the compact GRM's run (its parameter groups, identity and loop)."""

from __future__ import annotations

from dataclasses import asdict
from pathlib import Path

from accelerate.utils import set_seed

from grm.corpus import open_corpus
from grm.models.compact import CompactConfig, CompactGRM
from grm.train.data import corpus_fingerprint
from grm.train.loop import TrainArgs, start_run, train


def train_compact(
    corpus_location: Path | str, run: Path, config: CompactConfig, args: TrainArgs, lr: float, resume: bool
) -> dict:
    corpus = open_corpus(corpus_location)
    identity = {
        "kind": "compact", "corpus": str(corpus.root), "corpus_fingerprint": corpus_fingerprint(corpus),
        "model": asdict(config), "train": args.identity(), "lr": lr, "parent": None,
    }  # fmt: skip
    run, accelerator = start_run(run, identity, resume, args)
    set_seed(args.seed)  # the initial weights belong to the run too
    model = CompactGRM(config)
    groups = [{"params": model.parameters(), "lr": lr}]
    return train(model, groups, corpus.root, run, args, config.image_size, resume, accelerator)
