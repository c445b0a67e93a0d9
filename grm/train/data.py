"""Streaming pairs + frames into PairSamples: seeded shard order and shuffle buffer, JPEG decoded in workers.

Nothing loads the corpus into memory: each worker reads its share of the pair
shards one at a time, keeps a shuffle buffer of rows, and fetches an episode's
frames with one row-group read (kept for the next pairs of the same episode).
The corpus is a local folder or an fsspec URL (`s3://bucket/corpus`), read in place.
The order depends on the seed, the epoch and the number of workers only, so a
resumed run skips exactly what it had consumed.
"""

from __future__ import annotations

import hashlib
from collections.abc import Callable, Iterator
from pathlib import Path

import cv2
import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
import torch
from torch.utils.data import DataLoader, IterableDataset, get_worker_info

from grm.contracts import PAIRS
from grm.corpus import Corpus, open_corpus
from grm.frame_store import FrameStore, decode_jpeg
from grm.frame_store.pair_images import PairImages
from grm.models.samples import PairSample
from grm.stages import upstream_fingerprints
from grm.train.threads import one_thread_worker
from grm.vocabulary import ROLES

PAIR_COLUMNS = [
    "pair_id", "episode_id", "split", "task_text", "hop", "views", "view_mask", "init_visible", "goal_visible",
    "reference_episode_id", "init_frame", "goal_frame", "before_frame", "after_frame",
]  # fmt: skip


def _rng(*parts: int | str) -> np.random.Generator:
    text = ":".join(map(str, parts))
    return np.random.default_rng(int.from_bytes(hashlib.sha256(text.encode()).digest()[:8], "big"))


def corpus_fingerprint(corpus: Corpus) -> dict[str, str]:
    """What a run trained on: the fingerprints of the current pairs and frames (refuses stale ones)."""
    return upstream_fingerprints(corpus, "export")


def sample_from_row(row: dict, images: PairImages, image_size: int | None) -> PairSample:
    pictures = {}
    for role in ROLES:
        decoded = [decode_jpeg(j) for j in images.role_images(row, role)]
        if image_size is not None:
            decoded = [cv2.resize(im, (image_size, image_size), interpolation=cv2.INTER_AREA) for im in decoded]
        pictures[role] = decoded
    return PairSample(
        task=row["task_text"], views=row["views"], view_mask=row["view_mask"], init_visible=row["init_visible"],
        goal_visible=row["goal_visible"], images=pictures, hop=row["hop"], pair_id=row["pair_id"],
    )  # fmt: skip


class PairStream(IterableDataset):
    """Samples of one split; `epochs=None` streams forever (training), `shuffle_buffer=0` keeps shard order."""

    def __init__(
        self,
        root: Path | str,
        split: str,
        image_size: int | None,
        seed: int = 0,
        shuffle_buffer: int = 512,
        epochs: int | None = None,
        skip: Callable[[int, int], int] = lambda worker, workers: 0,
        process: tuple[int, int] = (0, 1),
    ):
        self.root, self.split, self.image_size = root, split, image_size  # root: a local path or an fsspec URL
        self.seed, self.shuffle_buffer, self.epochs, self.skip = seed, shuffle_buffer, epochs, skip
        self.process = process  # (index, count) of the training processes: each reads its own shards

    def _rows(self, corpus: Corpus, worker: int, workers: int, stored: pa.Array | None = None) -> Iterator[dict]:
        shards = corpus.shard_paths(PAIRS)
        epoch = 0
        while self.epochs is None or epoch < self.epochs:
            order = _rng(self.seed, epoch).permutation(len(shards)) if self.shuffle_buffer else range(len(shards))
            shuffle = _rng(self.seed, epoch, worker)
            buffer: list[dict] = []
            seen = 0
            for index in list(order)[worker::workers]:
                table = corpus.read_parquet(shards[index], PAIR_COLUMNS)
                table = table.filter(pc.equal(table.column("split"), self.split))
                if stored is not None:  # pairs of an episode `grm frames` quarantined have no pictures
                    table = table.filter(pc.and_(pc.is_in(table.column("episode_id"), stored),
                                                 pc.is_in(table.column("reference_episode_id"), stored)))  # fmt: skip
                seen += len(table)
                for row in table.to_pylist():
                    if not self.shuffle_buffer:
                        yield row
                        continue
                    buffer.append(row)
                    if len(buffer) >= self.shuffle_buffer:
                        yield buffer.pop(int(shuffle.integers(len(buffer))))
            while buffer:
                yield buffer.pop(int(shuffle.integers(len(buffer))))
            if not seen:  # this worker's shards hold nothing of the split: looping would never yield
                return
            epoch += 1

    def __iter__(self) -> Iterator[PairSample]:
        info = get_worker_info()
        worker, workers = (info.id, info.num_workers) if info else (0, 1)
        corpus = open_corpus(self.root)  # in each worker: fsspec clients do not survive a fork
        store = FrameStore(corpus)
        images = PairImages(store)
        rank, ranks = self.process
        rows = self._rows(corpus, rank * workers + worker, ranks * workers, pa.array(store.episodes, pa.string()))
        for _ in range(self.skip(worker, workers)):  # resuming: rows are cheap, pictures are not
            next(rows, None)
        for row in rows:
            yield sample_from_row(row, images, self.image_size)


def make_loader(
    root: Path | str,
    split: str,
    batch_size: int,
    collate: Callable,
    image_size: int | None,
    seed: int = 0,
    workers: int = 0,
    train: bool = True,
    skip_batches: int = 0,
    process: tuple[int, int] = (0, 1),
) -> DataLoader:
    """Training loaders stream forever, shuffled; evaluation loaders read the split once, in order.

    `skip_batches` resumes a training stream after that many batches: with W
    workers, worker w made batches w, w + W, ... of them.
    """

    def skip(worker: int, n_workers: int) -> int:
        return ((skip_batches - worker + n_workers - 1) // n_workers) * batch_size if skip_batches > worker else 0

    stream = PairStream(root, split, image_size, seed, shuffle_buffer=512 if train else 0,
                        epochs=None if train else 1, skip=skip, process=process)  # fmt: skip
    return DataLoader(
        stream, batch_size=batch_size, collate_fn=collate, num_workers=workers,
        persistent_workers=workers > 0 and train, generator=torch.Generator().manual_seed(seed),
        worker_init_fn=one_thread_worker,
    )  # fmt: skip
