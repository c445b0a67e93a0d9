"""Self-contained rows with embedded images, loadable with `datasets.load_dataset("parquet", ...)`.

One Parquet file per pairs shard and split (`<split>-NNNNN.parquet`); images are
`datasets` Image features, one list per role (init, goal, before, after) in the
row's view order. Masks are exported as fields, like in the corpus.
"""

from __future__ import annotations

from pathlib import Path

from grm.atomic import write_atomic
from grm.contracts import PAIRS
from grm.corpus import Corpus
from grm.frame_store import FrameStore
from grm.frame_store.pair_images import PairImages
from grm.manifest import code_versions
from grm.output_dir import replace_output, up_to_date
from grm.stages import upstream_fingerprints
from grm.vocabulary import ROLES

SPLIT_FILES = {"train": "train", "val": "validation", "test": "test"}  # names datasets recognises
FIELDS = ["pair_id", "episode_id", "source", "task", "task_text", "hop", "hop_percent", "is_zero_hop",
          "views", "view_mask", "init_visible", "goal_visible"]  # fmt: skip


def _features():
    import datasets

    return datasets.Features(
        {
            "pair_id": datasets.Value("string"), "episode_id": datasets.Value("string"),
            "source": datasets.Value("string"), "task": datasets.Value("string"),
            "task_text": datasets.Value("string"), "hop": datasets.Value("float64"),
            "hop_percent": datasets.Value("int32"), "is_zero_hop": datasets.Value("bool"),
            "views": datasets.Sequence(datasets.Value("string")),
            "view_mask": datasets.Sequence(datasets.Value("bool")),
            "init_visible": datasets.Value("bool"), "goal_visible": datasets.Value("bool"),
            **{role: datasets.Sequence(datasets.Image()) for role in ROLES},
        }
    )  # fmt: skip


def export_hf(corpus: Corpus, out: Path) -> dict[str, int]:
    """Write the export (replacing an earlier one in `out`); returns rows per split."""
    inputs = upstream_fingerprints(corpus, "export") | code_versions("pyarrow")
    if (done := up_to_date(out, "export hf", inputs)) is not None:
        return done["result"]
    return replace_output(out, "export hf", lambda folder: _write_hf(corpus, folder), inputs)


def _write_hf(corpus: Corpus, out: Path) -> dict[str, int]:
    import datasets

    datasets.disable_progress_bars()
    images = PairImages(FrameStore(corpus))
    features = _features()
    written: dict[str, int] = {}
    for i, table in enumerate(corpus.iter_shards(PAIRS)):
        for split, name in SPLIT_FILES.items():
            rows = [r for r in table.to_pylist() if r["split"] == split]
            if not rows:
                continue
            columns = {f: [r[f] for r in rows] for f in FIELDS}
            for role in ROLES:
                columns[role] = [[{"bytes": b, "path": None} for b in images.role_images(r, role)] for r in rows]
            rows_dataset = datasets.Dataset.from_dict(columns, features=features)
            write_atomic(out / f"{name}-{i:05d}.parquet", lambda tmp, d=rows_dataset: d.to_parquet(str(tmp)))
            written[name] = written.get(name, 0) + len(rows)
    return written
