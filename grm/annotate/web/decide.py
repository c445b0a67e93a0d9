"""One key press on the review page becomes one decision in the annotation store."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from grm.annotate.web.edits import EDITS
from grm.annotate.web.state import working_keyframes
from grm.annotate.workflow import describe, keyframes_to_accept
from grm.annotations import AnnotationError, AnnotationStore, Decision

ACTIONS = (*EDITS, "accept", "reject")
_DONE = {"insert": "inserted", "delete": "deleted"}
EDIT_STATUS = "needs-review"  # a correction waits for `accept`; `grm keyframes` uses accepted decisions only


@dataclass(frozen=True)
class Action:
    action: str
    author: str
    base: int | None = None  # the decision the page showed when the key was pressed
    frame: int | None = None
    delta: int = 1
    name: str = ""
    note: str = ""


def _base(store: AnnotationStore, episode_id: str, base: int | None) -> Decision | None:
    if base is None:
        return None
    found = next((d for d in store.history(episode_id) if d.id == base), None)
    if found is None:
        raise AnnotationError(f"decision {base} is not about {episode_id}")
    return found


def _edit(episode: dict[str, Any], base: Decision | None, act: Action) -> tuple[list[int], list[str], str, str]:
    n = episode["n_frames"]
    if act.frame is None or not 0 <= act.frame < n:
        raise AnnotationError(f"{act.action} needs a frame in 0..{n - 1}, got {act.frame}")
    keyframes, names, _ = working_keyframes(episode, base)
    if act.action == "move":
        if act.delta not in (-1, 1):
            raise AnnotationError(f"a keyframe moves by one frame (-1 or 1), got {act.delta}")
        keyframes, names = EDITS["move"](keyframes, names, act.frame, act.delta)
        what = f"moved a keyframe by {act.delta:+d} near frame {act.frame}"
    elif act.action == "rename":
        keyframes, names = EDITS["rename"](keyframes, names, act.frame, act.name)
        what = f"renamed the segment at frame {act.frame}"
    else:
        keyframes, names = EDITS[act.action](keyframes, names, act.frame)
        what = f"{_DONE[act.action]} a keyframe at frame {act.frame}"
    return keyframes, names, EDIT_STATUS, f"web: {what}"


def decide(episode: dict[str, Any], store: AnnotationStore, act: Action) -> tuple[Decision, dict[str, Any] | None]:
    """Record the action's decision; the second value describes a decision of someone else it replaced unseen."""
    if act.action not in ACTIONS:
        raise AnnotationError(f"unknown action {act.action!r}; one of {', '.join(ACTIONS)}")
    eid = episode["episode_id"]
    base = _base(store, eid, act.base)
    note = act.note.strip()
    if act.action == "accept":
        keyframes, names, origin = keyframes_to_accept(episode, base)
        status = "accepted"
    elif act.action == "reject":
        if not note:
            raise AnnotationError("a rejection needs a reason")
        keyframes, names, origin = working_keyframes(episode, base)
        status = "rejected"
    else:
        keyframes, names, status, what = _edit(episode, base, act)
        origin, note = "manual", note or what
    decision = store.record(eid, keyframes, names, status, act.author, episode["n_frames"], note=note, origin=origin)
    if decision.replaces == act.base:
        return decision, None
    replaced = next(d for d in store.history(eid) if d.id == decision.replaces)
    return decision, describe(replaced)
