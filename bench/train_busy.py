"""Compact GRM training on a busy machine: samples/s next to one other PyTorch process, as a share of idle.

    .venv/bin/python -m bench.train_busy [--steps N]

The competitor is a matrix-multiply loop with torch's default threads (one per
core), started before and stopped after each measured run. Each row trains the same
corpus with the same options, once alone and once beside the competitor (the share
is busy / idle, both from the same run); "threads = every core" is how training ran
before `--threads` (torch's default), "--threads 0" chooses from the affinity mask
(grm/train/threads.py). On 2 cores fair sharing would give about 0.5.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from rich.console import Console
from rich.table import Table

from grm.models.compact import CompactConfig
from grm.train.compact import train_compact
from grm.train.loop import TrainArgs
from grm.train.run_dir import read_metrics
from grm.train.threads import available_cores, training_threads
from tests.corpus_builders import labelled_raw_corpus

COMPETITOR = "import torch\na = torch.randn(1024, 1024)\nwhile True:\n    a = (a @ a).clamp_(-1, 1)\n"


def samples_per_s(corpus: Path, run: Path, steps: int, threads: int) -> float:
    args = TrainArgs(max_steps=steps, batch_size=32, eval_every=0, checkpoint_every=0, log_every=steps // 2,
                     workers=2, threads=threads)  # fmt: skip
    train_compact(corpus, run, CompactConfig(), args, 1e-3, resume=False)
    return float(read_metrics(run)[-1]["samples_per_s"])  # the second half of the run: workers warm


def measure(corpus: Path, tmp: Path, steps: int, threads: int, busy: bool) -> float:
    competitor = subprocess.Popen([sys.executable, "-c", COMPETITOR]) if busy else None
    try:
        if competitor:
            time.sleep(2)  # its threads are up and spinning
        return samples_per_s(corpus, tmp / f"run-{threads}-{busy}-{time.monotonic_ns()}", steps, threads)
    finally:
        if competitor:
            competitor.kill()
            competitor.wait()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--steps", type=int, default=80)
    args = parser.parse_args()
    console = Console(width=None if sys.stdout.isatty() else 120)
    load = " / ".join(f"{x:.1f}" for x in os.getloadavg())
    with tempfile.TemporaryDirectory() as tmp:
        corpus = labelled_raw_corpus(Path(tmp), episodes=12, frames=80).root
        rows = []
        for label, threads in (("threads = every core (torch's default)", os.cpu_count() or 1),
                               ("--threads 0 (affinity - workers)", 0)):  # fmt: skip
            idle = measure(corpus, Path(tmp), args.steps, threads, busy=False)
            busy = measure(corpus, Path(tmp), args.steps, threads, busy=True)
            rows.append((label, training_threads(threads, 2), idle, busy))
    table = Table("training", "torch threads", "idle samples/s", "busy samples/s", "busy / idle",
                  title=f"Compact GRM, 2 loader workers, beside one matmul process ({available_cores()} cores, "
                        f"load before {load})")  # fmt: skip
    for label, threads, idle, busy in rows:
        table.add_row(label, str(threads), f"{idle:,.0f}", f"{busy:,.0f}", f"{busy / idle:.2f}")
    console.print(table)


if __name__ == "__main__":
    main()
