"""What the review page's keys do to a set of keyframes K_0..K_N and its N segment names (pure functions)."""

from __future__ import annotations

from bisect import bisect_left, bisect_right

from grm.annotations import AnnotationError

NEW_SEGMENT = "new segment"


def nearest(keyframes: list[int], frame: int) -> int:
    """Index of the keyframe closest to `frame` (the earlier one on a tie)."""
    return min(range(len(keyframes)), key=lambda j: (abs(keyframes[j] - frame), j))


def insert(keyframes: list[int], names: list[str], frame: int) -> tuple[list[int], list[str]]:
    """A keyframe at `frame`: it splits the segment it falls in, or extends the first or last one outwards."""
    if frame in keyframes:
        raise AnnotationError(f"frame {frame} is already keyframe K_{keyframes.index(frame)}")
    j = bisect_left(keyframes, frame)
    at = min(j, len(names))  # the split segment's left part keeps its name; outside, the new one is the outer one
    return [*keyframes[:j], frame, *keyframes[j:]], [*names[:at], NEW_SEGMENT, *names[at:]]


def move(keyframes: list[int], names: list[str], frame: int, delta: int) -> tuple[list[int], list[str]]:
    """The keyframe nearest to `frame` moved by `delta` frames (it may not reach its neighbours)."""
    j = nearest(keyframes, frame)
    moved = keyframes[j] + delta
    if (j > 0 and moved <= keyframes[j - 1]) or (j < len(keyframes) - 1 and moved >= keyframes[j + 1]):
        raise AnnotationError(f"K_{j} cannot move to frame {moved}: it would reach its neighbour")
    return [*keyframes[:j], moved, *keyframes[j + 1 :]], list(names)


def delete(keyframes: list[int], names: list[str], frame: int) -> tuple[list[int], list[str]]:
    """The keyframe nearest to `frame` removed; an inner one merges its two segments under the earlier name."""
    if len(keyframes) <= 2:
        raise AnnotationError("an episode keeps at least two keyframes (its start and its end)")
    j = nearest(keyframes, frame)
    dropped = 0 if j == 0 else j if j < len(keyframes) - 1 else len(names) - 1
    return [*keyframes[:j], *keyframes[j + 1 :]], [*names[:dropped], *names[dropped + 1 :]]


def segment_at(keyframes: list[int], frame: int) -> int:
    """Index of the segment that `frame` lies in (the first or last one outside the keyframes)."""
    return min(max(bisect_right(keyframes, frame) - 1, 0), len(keyframes) - 2)


def rename(keyframes: list[int], names: list[str], frame: int, name: str) -> tuple[list[int], list[str]]:
    """The segment that `frame` lies in renamed."""
    if not name.strip():
        raise AnnotationError("a segment's name must not be empty")
    j = segment_at(keyframes, frame)
    return list(keyframes), [*names[:j], name.strip(), *names[j + 1 :]]


EDITS = {"insert": insert, "move": move, "delete": delete, "rename": rename}
