"""`grm keyframes`: each usable episode's sub-task boundaries -> `keyframes.parquet`.

Priority: accepted decisions of the annotation store > keyframes the dataset
carries (the authors' annotated_keyframes.json, a generated dataset's ground
truth) > one segment spanning the whole episode, flagged as a stand-in. Broken
keyframes are an error for that episode, never silently repaired.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import pyarrow as pa
import pyarrow.compute as pc

from grm.annotations import STORE_FILE, AnnotationError, AnnotationStore, Decision, check_keyframes
from grm.contracts import EPISODES, KEYFRAMES
from grm.corpus import Corpus
from grm.fingerprint import fingerprint_json
from grm.pipeline.stage import Stage, StageTask
from grm.segments import KeyframeError, keyframes_from_segments

EPISODES_PER_TASK = 5_000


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


@dataclass(frozen=True)
class KeyframesTask(StageTask):
    counted = "episodes"
    episodes: list[dict[str, Any]]  # usable episodes rows
    accepted: dict[str, Decision]  # their accepted annotations, by episode id


class KeyframesStage(Stage):
    """No parameters: the episodes and the accepted annotations decide the output."""

    name = "keyframes"
    outputs = ("keyframes",)

    def __init__(self, corpus: Corpus):
        super().__init__(corpus)
        self.accepted = accepted_annotations(corpus)

    def params(self) -> dict[str, Any]:
        return {}

    def extra_inputs(self) -> dict[str, str]:
        return {"annotations": fingerprint_json({e: [d.keyframes, d.names] for e, d in self.accepted.items()})}

    def plan(self) -> list[KeyframesTask]:
        episodes = self.corpus.read(EPISODES)
        usable = episodes.filter(pc.equal(episodes.column("status"), "ok")).to_pylist()
        step = EPISODES_PER_TASK
        return [
            KeyframesTask(f"batch-{i // step:06d}", batch, {e["episode_id"]: self.accepted[e["episode_id"]]
                                                             for e in batch if e["episode_id"] in self.accepted})
            for i in range(0, len(usable), step)
            if (batch := usable[i : i + step])
        ]  # fmt: skip

    @staticmethod
    def run_task(task: KeyframesTask) -> dict[str, pa.Table]:
        rows = [episode_keyframes(e, task.accepted.get(e["episode_id"])) for e in task.episodes]
        return {"keyframes": pa.Table.from_pylist(rows, schema=KEYFRAMES.schema)}

    def publish(self, tasks, parts, work_dir) -> dict[str, str]:
        tables = [part["keyframes"] for part in parts]
        table = pa.concat_tables(tables) if tables else KEYFRAMES.schema.empty_table()
        return {KEYFRAMES.filename: self.corpus.write(KEYFRAMES, table)}


def build_keyframes(corpus: Corpus) -> tuple[pa.Table, bool]:
    """(keyframes table, whether it was rebuilt); a no-op when neither episodes nor accepted annotations changed."""
    rebuilt = KeyframesStage(corpus).run()
    return corpus.read(KEYFRAMES), rebuilt
