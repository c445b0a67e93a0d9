"""`grm keyframes`: each usable episode's sub-task boundaries -> `keyframes.parquet`.

Priority: accepted decisions of the annotation store > keyframes the dataset
carries (the authors' annotated_keyframes.json, a generated dataset's ground
truth) > one segment spanning the whole episode, flagged as a stand-in. Broken
keyframes are an error for that episode, never silently repaired.
"""

from __future__ import annotations

from typing import Any

import pyarrow as pa
import pyarrow.compute as pc

from grm.annotations import STORE_FILE, AnnotationError, AnnotationStore, Decision, check_keyframes
from grm.contracts import EPISODES, KEYFRAMES
from grm.corpus import Corpus
from grm.fingerprint import fingerprint_json
from grm.segments import KeyframeError, keyframes_from_segments
from grm.stages import StageRun

STAGE = "keyframes"


def episode_keyframes(episode: dict[str, Any], accepted: Decision | None = None) -> dict[str, Any]:
    """The keyframes row of one usable episode; `accepted` is its accepted annotation, if any."""
    row = {"episode_id": episode["episode_id"], "status": "ok", "error": None, "flagged": False}
    if accepted is not None:
        row |= {"provenance": "annotation", "detail": f"decision {accepted.id} by {accepted.author}"}
        try:
            check_keyframes(episode["episode_id"], accepted.keyframes, accepted.names, episode["n_frames"])
        except AnnotationError as exc:
            return row | {"status": "skipped", "error": f"accepted annotation: {exc}", "keyframes": [], "names": []}
        return row | {"keyframes": accepted.keyframes, "names": accepted.names}
    if episode["dataset_keyframes"] is None:
        last = episode["n_frames"] - 1
        row |= {"provenance": "whole_episode", "detail": "no keyframes in the dataset", "flagged": True}
        if last < 1:
            return row | {
                "status": "skipped",
                "error": "a one-frame episode has no segment",
                "keyframes": [],
                "names": [],
            }
        return row | {"keyframes": [0, last], "names": [episode["task"]]}
    row |= {"provenance": "dataset", "detail": episode["keyframes_source"]}
    try:
        keyframes, names = keyframes_from_segments(episode["dataset_keyframes"], episode["n_frames"])
    except KeyframeError as exc:
        return row | {"status": "skipped", "error": f"dataset keyframes: {exc}", "keyframes": [], "names": []}
    return row | {"keyframes": keyframes, "names": names}


def accepted_annotations(corpus: Corpus) -> dict[str, Decision]:
    if not (corpus.root / STORE_FILE).exists():
        return {}
    store = AnnotationStore.of_corpus(corpus.root)
    try:
        return store.accepted()
    finally:
        store.close()


def build_keyframes(corpus: Corpus) -> tuple[pa.Table, bool]:
    """(keyframes table, whether it was rebuilt); a no-op when neither episodes nor accepted annotations changed."""
    accepted = accepted_annotations(corpus)
    annotations = fingerprint_json({e: [d.keyframes, d.names] for e, d in accepted.items()})
    run = StageRun.plan(corpus, STAGE, {}, "pyarrow", extra_inputs={"annotations": annotations})
    if run.is_done(corpus):
        return corpus.read(KEYFRAMES), False
    episodes = corpus.read(EPISODES)
    usable = episodes.filter(pc.equal(episodes.column("status"), "ok"))
    rows = [episode_keyframes(e, accepted.get(e["episode_id"])) for e in usable.to_pylist()]
    table = pa.Table.from_pylist(rows, schema=KEYFRAMES.schema)
    run.record(corpus, {KEYFRAMES.filename: corpus.write(KEYFRAMES, table)})
    return table, True
