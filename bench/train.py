"""Compact GRM throughput: the loader next to the model, and inference hops/s at batch 1 and 64.

    make bench        (or: .venv/bin/python -m bench.train [--steps N])

The loader must keep up with training: its samples/s (decoding JPEG in 2
workers, no model) is printed next to the training samples/s, as a ratio.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import torch
from rich.console import Console
from rich.table import Table

from grm.models.compact import CompactConfig, CompactGRM
from grm.models.samples import PairSample
from grm.train.compact import train_compact
from grm.train.data import make_loader
from grm.train.loop import TrainArgs
from grm.train.run_dir import read_metrics
from grm.vocabulary import ROLES
from tests.corpus_builders import labelled_raw_corpus

CONFIG = CompactConfig()  # the command's defaults: 64 px, width 128, 3 layers


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--steps", type=int, default=100)
    parser.add_argument("--batch-size", type=int, default=32)
    args = parser.parse_args()
    console = Console(width=None if sys.stdout.isatty() else 120)
    with tempfile.TemporaryDirectory() as tmp:
        corpus = labelled_raw_corpus(Path(tmp), episodes=12, frames=80)
        model = CompactGRM(CONFIG)
        loader = make_loader(corpus.root, "train", args.batch_size, model.collate, CONFIG.image_size, workers=2)
        batches = iter(loader)
        next(batches)  # workers started
        start = time.perf_counter()
        for _ in range(args.steps):
            next(batches)
        loader_rate = args.steps * args.batch_size / (time.perf_counter() - start)
        train_args = TrainArgs(max_steps=args.steps, batch_size=args.batch_size, eval_every=0, checkpoint_every=0,
                               log_every=args.steps, workers=2)  # fmt: skip
        train_compact(corpus.root, Path(tmp) / "run", CONFIG, train_args, 1e-3, resume=False)
        train_rate = float(read_metrics(Path(tmp) / "run")[-1]["samples_per_s"])

    table = Table(
        "measure", "samples/s", "ratio", title=f"Compact GRM ({CONFIG.image_size} px, batch {args.batch_size})"
    )
    table.add_row("loader alone (2 workers)", f"{loader_rate:,.0f}", f"{loader_rate / train_rate:.2f} x training")
    table.add_row("training (loader + model, 2 workers)", f"{train_rate:,.0f}", "1.00")
    console.print(table)

    rng = np.random.default_rng(0)
    model.eval()

    def sample() -> PairSample:  # pictures of its own: nothing shared for the collate to encode once
        pictures = {r: [rng.integers(0, 255, (64, 64, 3), dtype=np.uint8) for _ in range(2)] for r in ROLES}
        return PairSample("stack the cups", ["top", "wrist"], [True, True], True, True, pictures)

    rates = {}
    for batch in (1, 64):
        inputs = model.collate([sample() for _ in range(batch)])
        model.predict_batch(inputs)
        repeats = 200 if batch == 1 else 10
        start = time.perf_counter()
        for _ in range(repeats):
            model.predict_batch(inputs)
        rates[batch] = repeats * batch / (time.perf_counter() - start)
    table = Table("batch", "hops/s", "ratio", title=f"Compact GRM inference (torch threads: {torch.get_num_threads()})")
    for batch, rate in rates.items():
        table.add_row(str(batch), f"{rate:,.0f}", f"{rate / rates[1]:.1f}")
    console.print(table)


if __name__ == "__main__":
    main()
