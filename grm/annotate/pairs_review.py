"""A Rerun recording of sampled training pairs, for checking labels by eye: one pair per step of a `pair` timeline."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from grm.annotate.review import recording_file
from grm.contracts import PAIRS
from grm.corpus import Corpus
from grm.frame_store import FrameStore
from grm.frame_store.pair_images import PairImages
from grm.stages import upstream_fingerprints
from grm.vocabulary import ROLES


def _blueprint(views: list[str]) -> rrb.Blueprint:
    rows = [rrb.Horizontal(*[rrb.Spatial2DView(origin=f"pair/{role}/{v}", name=f"{role} {v}") for v in views])
            for role in ROLES]  # fmt: skip
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(*rows),
            rrb.Vertical(rrb.TextDocumentView(origin="pair/label"), rrb.TimeSeriesView(origin="pair/hop")),
            column_shares=[3, 1],
        ),
        collapse_panels=True,
    )


def write_pairs_review(corpus: Corpus, path: Path, sample: int = 50, seed: int = 0) -> tuple[Path, int]:
    """Write a recording of `sample` random pairs (all their pictures, label and masks); returns (path, pairs)."""
    upstream_fingerprints(corpus, "export")  # needs current pairs and frames
    pairs = corpus.read_shards(PAIRS).to_pylist()
    rng = np.random.default_rng(seed)
    chosen = sorted(rng.choice(len(pairs), min(sample, len(pairs)), replace=False).tolist())
    images = PairImages(FrameStore(corpus))
    with recording_file(path, "grm_pairs", f"pairs-{seed}") as rec:
        _log_pairs(rec, [pairs[i] for i in chosen], images)
    return path, len(chosen)


def _log_pairs(rec: rr.RecordingStream, chosen: list[dict], images: PairImages) -> None:
    rec.send_blueprint(_blueprint(sorted({v for pair in chosen for v in pair["views"]})))
    for step, pair in enumerate(chosen):
        rec.set_time("pair", sequence=step)
        rec.log("pair", rr.Clear(recursive=True))
        for role in ROLES:
            shown = pair[f"{role}_visible"] if role in ("init", "goal") else True
            for view, keep, jpeg in zip(pair["views"], pair["view_mask"], images.role_images(pair, role), strict=True):
                if shown and keep:
                    rec.log(f"pair/{role}/{view}", rr.EncodedImage(contents=jpeg, media_type="image/jpeg"))
        hidden = [v for v, keep in zip(pair["views"], pair["view_mask"], strict=True) if not keep]
        context = [r for r in ("init", "goal") if not pair[f"{r}_visible"]]
        label = "\n".join([
            f"### {pair['pair_id']}",
            f"- task: {pair['task_text']}",
            f"- hop: **{pair['hop_percent']:+d}%** ({'zero-hop anchor' if pair['is_zero_hop'] else 'stratified'})",
            f"- BEFORE frame {pair['before_frame']} (Phi {pair['before_phi']:.3f}), "
            f"AFTER frame {pair['after_frame']} (Phi {pair['after_phi']:.3f}), gap {pair['gap']} states",
            f"- references from {pair['reference_episode_id']}: init frame {pair['init_frame']}, "
            f"goal frame {pair['goal_frame']}",
            f"- hidden views: {', '.join(hidden) or 'none'}; hidden references: {', '.join(context) or 'none'}",
        ])  # fmt: skip
        rec.log("pair/label", rr.TextDocument(label, media_type=rr.MediaType.MARKDOWN))
        rec.log("pair/hop", rr.Scalars(pair["hop"]))
