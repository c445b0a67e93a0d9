"""What the annotation commands do, as functions over a corpus and its annotation store."""

from __future__ import annotations

import getpass
import json
import os
from collections import Counter
from pathlib import Path
from typing import Any

import pyarrow.compute as pc

from grm.annotate.propose import DEFAULT_MIN_CONFIDENCE, match_boundaries, propose
from grm.annotate.signals import episode_signals, signal_columns
from grm.annotations import AnnotationError, AnnotationStore, Decision
from grm.atomic import write_json_atomic
from grm.authors_format import MetadataError, keyframe_segments_json, read_keyframes
from grm.console import progress_bar
from grm.contracts import EPISODES
from grm.corpus import Corpus
from grm.executor import LocalExecutor
from grm.segments import KeyframeError, keyframes_from_segments

PROPOSER = "grm-proposer"


def default_author() -> str:
    return os.environ.get("GRM_AUTHOR") or getpass.getuser()


def usable_episodes(corpus: Corpus) -> dict[str, dict[str, Any]]:
    episodes = corpus.read(EPISODES)
    return {e["episode_id"]: e for e in episodes.filter(pc.equal(episodes.column("status"), "ok")).to_pylist()}


def keyframes_to_accept(episode: dict[str, Any], decision: Decision | None) -> tuple[list[int], list[str], str]:
    """What accepting shows: the decision's keyframes, or the dataset's where nothing was decided yet."""
    if decision is None and episode["dataset_keyframes"]:
        keyframes, names = keyframes_from_segments(episode["dataset_keyframes"], episode["n_frames"])
        return keyframes, names, f"import:{episode['keyframes_source']}"
    if decision is None or decision.status == "rejected":
        why = "rejected" if decision else "no keyframes yet"
        raise AnnotationError(f"{episode['episode_id']}: nothing to accept ({why}); set them first")
    return decision.keyframes, decision.names, decision.origin


def propose_episode(episode: dict[str, Any], columns: dict, min_confidence: float, max_segments: int | None) -> dict:
    """Worker task: one episode's proposal (or why there is none)."""
    try:
        proposal = propose(episode_signals(episode, columns), min_confidence, max_segments)
    except Exception as exc:  # a broken video or column costs this episode only
        return {"episode_id": episode["episode_id"], "error": f"{type(exc).__name__}: {exc}"}
    return {"episode_id": episode["episode_id"], "error": None, "proposal": proposal}


def propose_all(
    corpus: Corpus,
    store: AnnotationStore,
    episode_ids: list[str] | None = None,
    min_confidence: float = DEFAULT_MIN_CONFIDENCE,
    max_segments: int | None = None,
    again: bool = False,
    workers: int = 1,
) -> tuple[list[Decision], dict[str, str]]:
    """Propose keyframes for episodes without an accepted decision (and without a proposal, unless `again`)."""

    episodes = usable_episodes(corpus)
    unknown = sorted(set(episode_ids or []) - set(episodes))
    if unknown:
        raise AnnotationError(f"no usable episode(s) {unknown} in {corpus.root}")
    heads = store.heads()
    todo = [
        e for eid, e in episodes.items()
        if (not episode_ids or eid in episode_ids)
        and (eid not in heads or (heads[eid].status == "proposed" and again))
    ]  # fmt: skip
    columns = signal_columns(corpus)
    made, failed = [], {}
    with progress_bar() as progress:
        bar = progress.add_task("propose keyframes", total=len(todo))
        args = [(e, columns.get(e["source"], {}), min_confidence, max_segments) for e in todo]
        for _, result in LocalExecutor(workers).run(propose_episode, args):
            progress.advance(bar)
            if result["error"]:
                failed[result["episode_id"]] = result["error"]
                continue
            p = result["proposal"]
            made.append(
                store.record(
                    result["episode_id"],
                    p.keyframes,
                    p.names,
                    "proposed",
                    PROPOSER,
                    episodes[result["episode_id"]]["n_frames"],
                    origin="proposal:" + "+".join(sorted({s for group in p.signals for s in group}) or ["none"]),
                    detail={"confidence": p.confidence, "signals": p.signals, "min_confidence": min_confidence},
                )  # fmt: skip
            )
    return made, failed


def import_dataset_keyframes(
    corpus: Corpus, store: AnnotationStore, author: str, episode_ids: list[str] | None = None
) -> tuple[list[Decision], dict[str, str]]:
    """Record the keyframes episodes carry (the authors' annotated_keyframes.json) as accepted decisions."""
    made, skipped = [], {}
    for eid, episode in usable_episodes(corpus).items():
        if episode_ids and eid not in episode_ids:
            continue
        if not episode["dataset_keyframes"]:
            skipped[eid] = "the dataset carries no keyframes"
            continue
        origin = f"import:{episode['keyframes_source']}"
        try:
            found = keyframes_from_segments(episode["dataset_keyframes"], episode["n_frames"])
            made.append(store.record(eid, *found, "accepted", author, episode["n_frames"], origin=origin))
        except (KeyframeError, AnnotationError) as exc:
            skipped[eid] = str(exc)
    return made, skipped


def import_keyframes_file(corpus: Corpus, store: AnnotationStore, episode_id: str, path: Path, author: str) -> Decision:
    """Record one authors'-format annotated_keyframes.json file as the accepted keyframes of an episode."""
    episodes = usable_episodes(corpus)
    if episode_id not in episodes:
        raise AnnotationError(f"no usable episode {episode_id!r} in {corpus.root}")
    n_frames = episodes[episode_id]["n_frames"]
    try:
        found = keyframes_from_segments(read_keyframes(path), n_frames)
    except (MetadataError, KeyframeError) as exc:
        raise AnnotationError(f"{path}: {exc}") from exc
    return store.record(episode_id, *found, "accepted", author, n_frames, origin=f"import:{path}")


def export_accepted(store: AnnotationStore, out: Path) -> int:
    """Accepted decisions as OUT/<source>/<key>/annotated_keyframes.json in the authors' format."""
    accepted = store.accepted()
    for eid, d in accepted.items():
        source, key = eid.split(":", 1)
        write_json_atomic(keyframe_segments_json(d.keyframes, d.names), out / source / key / "annotated_keyframes.json")
    return len(accepted)


def review_queue(corpus: Corpus, store: AnnotationStore) -> list[tuple[str, str]]:
    """Episodes without an accepted decision, most urgent first: needs-review, proposed, rejected, untouched."""
    order = {"needs-review": 0, "proposed": 1, "rejected": 2}
    heads = store.heads()
    waiting = [(eid, heads[eid].status if eid in heads else "none") for eid in usable_episodes(corpus)]
    waiting = [(eid, status) for eid, status in waiting if status != "accepted"]
    return sorted(waiting, key=lambda item: (order.get(item[1], 3), item[0]))


def queue_status(corpus: Corpus, store: AnnotationStore) -> dict[str, Any]:
    heads = store.heads()
    episodes = usable_episodes(corpus)
    by_status = Counter(heads[e].status if e in heads else "none" for e in episodes)
    by_author = Counter((d.author, d.status) for e, d in heads.items() if e in episodes)
    return {
        "episodes": len(episodes),
        "by_status": dict(sorted(by_status.items())),
        "by_author": [{"author": a, "status": s, "episodes": n} for (a, s), n in sorted(by_author.items())],
        "next": [eid for eid, _ in review_queue(corpus, store)[:10]],
    }


def evaluate_proposals(
    corpus: Corpus, store: AnnotationStore, tolerance_s: float, outcomes: tuple[str, ...] = ("success",)
) -> dict[str, dict[str, float]]:
    """Precision and recall of the latest proposals against the keyframes the datasets carry, per source."""
    totals: dict[str, list[int]] = {}
    for eid, episode in usable_episodes(corpus).items():
        proposals = [d for d in store.history(eid) if d.status == "proposed"]
        if not episode["dataset_keyframes"] or not proposals or episode["outcome"] not in outcomes:
            continue
        truth = [s["start_frame"] for s in episode["dataset_keyframes"][1:]]  # interior boundaries
        counts = match_boundaries(proposals[-1].keyframes[1:-1], truth, round(tolerance_s * episode["fps"]))
        total = totals.setdefault(episode["source"], [0, 0, 0, 0])
        for i, value in enumerate((*counts, 1)):
            total[i] += value
    return {
        source: {
            "episodes": t[3], "precision": t[0] / t[1] if t[1] else 0.0, "recall": t[0] / t[2] if t[2] else 0.0,
            "proposed": t[1], "true": t[2], "tolerance_s": tolerance_s,
        }
        for source, t in sorted(totals.items())
    }  # fmt: skip


def describe(decision: Decision) -> dict[str, Any]:
    return {
        "id": decision.id, "status": decision.status, "author": decision.author, "at": decision.created_at,
        "keyframes": decision.keyframes, "names": decision.names, "note": decision.note, "origin": decision.origin,
        "replaces": decision.replaces,
    }  # fmt: skip


def dump(value: Any) -> str:
    return json.dumps(value, indent=2)
