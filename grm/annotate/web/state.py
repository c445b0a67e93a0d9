"""What the review pages show: the episode list with its filters and counts, and one episode's keyframe sets."""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass
from typing import Any

from grm.annotate.workflow import describe
from grm.annotations import DECISION_STATUSES, AnnotationStore, Decision
from grm.segments import keyframes_from_segments

UNDECIDED = "none"
STATUSES = (*DECISION_STATUSES, UNDECIDED)


@dataclass(frozen=True)
class Filters:
    source: str = ""
    task: str = ""
    status: str = ""
    author: str = ""

    def keep(self, row: dict[str, Any]) -> bool:
        wanted = {"source": self.source, "task": self.task, "status": self.status, "author": self.author}
        return all(not value or row[key] == value for key, value in wanted.items())


def episode_list(episodes: dict[str, dict], store: AnnotationStore, filters: Filters) -> dict[str, Any]:
    """Rows of the list page (the filtered episodes), the choices of each filter and the progress counts."""
    heads = store.heads()
    rows = []
    for eid, e in episodes.items():
        head = heads.get(eid)
        rows.append({
            "episode_id": eid, "source": e["source"], "task": e["task"], "n_frames": e["n_frames"],
            "status": head.status if head else UNDECIDED, "author": head.author if head else "",
            "at": head.created_at[:19].replace("T", " ") if head else "", "decision": head.id if head else None,
        })  # fmt: skip
    counts = Counter(r["status"] for r in rows)
    shown = [r for r in rows if filters.keep(r)]
    return {
        "rows": shown,
        "choices": {key: sorted({r[key] for r in rows if r[key]}) for key in ("source", "task", "author")},
        "statuses": STATUSES,
        "counts": {s: counts.get(s, 0) for s in STATUSES},
        "total": len(rows),
        "shown": len(shown),
    }


def dataset_keyframes(episode: dict[str, Any]) -> dict[str, Any] | None:
    if not episode["dataset_keyframes"]:
        return None
    try:
        keyframes, names = keyframes_from_segments(episode["dataset_keyframes"], episode["n_frames"])
    except ValueError:
        return None
    return {"keyframes": keyframes, "names": names, "origin": f"import:{episode['keyframes_source']}"}


def working_keyframes(episode: dict[str, Any], base: Decision | None) -> tuple[list[int], list[str], str]:
    """The keyframes the keys edit: the base decision's, else the dataset's, else one segment over the episode."""
    if base is not None:
        return list(base.keyframes), list(base.names), base.origin
    found = dataset_keyframes(episode)
    if found:
        return found["keyframes"], found["names"], found["origin"]
    return [0, episode["n_frames"] - 1], ["segment 1"], "manual"


def episode_state(episode: dict[str, Any], store: AnnotationStore, queue: list[str]) -> dict[str, Any]:
    """Everything the episode page draws, as JSON: the current decision, the other keyframe sets, the history."""
    eid = episode["episode_id"]
    history = store.history(eid)
    head = history[-1] if history else None
    keyframes, names, origin = working_keyframes(episode, head)
    latest = {s: next((d for d in reversed(history) if d.status == s), None) for s in ("proposed", "accepted")}
    later = [e for e in queue if e != eid]
    return {
        "episode": {key: episode[key] for key in ("episode_id", "source", "task", "n_frames", "fps", "views")},
        "head": describe(head) if head else None,
        "current": {
            "keyframes": keyframes,
            "names": names,
            "origin": origin,
            "status": head.status if head else UNDECIDED,
        },
        "proposed": describe(latest["proposed"]) if latest["proposed"] else None,
        "accepted": describe(latest["accepted"]) if latest["accepted"] else None,
        "dataset": dataset_keyframes(episode),
        "history": [describe(d) for d in reversed(history)],
        "next": later[0] if later else None,
    }
