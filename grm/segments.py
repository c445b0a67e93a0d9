"""Sub-task segments ([{name, start_frame, end_frame}], as datasets carry them) to keyframes K_0..K_N."""

from __future__ import annotations


class KeyframeError(ValueError):
    """The dataset's keyframes cannot be used as they are."""


def keyframes_from_segments(segments: list[dict], n_frames: int) -> tuple[list[int], list[str]]:
    """Boundaries K_0..K_N and names from [{name, start_frame, end_frame}] segments.

    Segment j+1 must start where segment j ends (or on the next frame, for
    inclusive ends); K_N is the last segment's end.
    """
    if not segments:
        raise KeyframeError("the keyframe list is empty")
    for j, s in enumerate(segments):
        if s["start_frame"] >= s["end_frame"]:
            raise KeyframeError(f"segment {j} ({s['name']!r}) runs from {s['start_frame']} to {s['end_frame']}")
        if s["start_frame"] < 0 or s["end_frame"] > n_frames - 1:
            raise KeyframeError(
                f"segment {j} ({s['name']!r}) [{s['start_frame']}, {s['end_frame']}] is outside the episode's "
                f"frames 0..{n_frames - 1}"
            )
    for j in range(1, len(segments)):
        end, start = segments[j - 1]["end_frame"], segments[j]["start_frame"]
        if start < end:
            kind = "unsorted" if start < segments[j - 1]["start_frame"] else "overlapping"
            raise KeyframeError(f"{kind} segments: segment {j} starts at {start}, before segment {j - 1} ends at {end}")
        if start > end + 1:
            raise KeyframeError(f"gap: segment {j} starts at {start}, segment {j - 1} ended at {end}")
    keyframes = [segments[0]["start_frame"], *(s["start_frame"] for s in segments[1:]), segments[-1]["end_frame"]]
    if len(set(keyframes)) != len(keyframes):
        raise KeyframeError(f"duplicate keyframes {keyframes}")
    return keyframes, [s["name"] for s in segments]
