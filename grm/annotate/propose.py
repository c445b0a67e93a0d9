"""Keyframe proposals: sub-task boundaries where the gripper opens or closes, the arm pauses, or the scene changes.

Each signal proposes boundaries with a confidence; boundaries of several
signals within a tolerance merge (their confidences combine as independent
evidence), and the confident ones become the proposed keyframes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from grm.annotate.signals import EpisodeSignals

GRIPPER, SPEED, VISUAL = "gripper", "speed", "visual"


@dataclass(frozen=True)
class Boundary:
    frame: int
    confidence: float
    signals: tuple[str, ...]


def _smooth(x: np.ndarray, width: int) -> np.ndarray:
    width = max(1, width)
    kernel = np.ones(width) / width
    padded = np.pad(x, (width // 2, width - 1 - width // 2), mode="edge")
    return np.convolve(padded, kernel, mode="valid")


def _local_extrema(x: np.ndarray, radius: int, maximum: bool) -> np.ndarray:
    """Frames where x is the strict extreme of the window of +-radius frames around it."""
    y = x if maximum else -x
    out = []
    for t in range(radius, len(y) - radius):
        window = y[t - radius : t + radius + 1]
        if y[t] == window.max() and np.argmax(window) == radius:
            out.append(t)
    return np.asarray(out, dtype=np.int64)


def gripper_transitions(gripper: np.ndarray, fps: float) -> list[Boundary]:
    """Where the gripper goes from open to closed or back (hysteresis between 40% and 60% of its range)."""
    g = _smooth(np.asarray(gripper, float), round(0.1 * fps))
    low, high = np.percentile(g, 2), np.percentile(g, 98)
    if high - low < 1e-6:
        return []
    level = (g - low) / (high - low)
    state, out = level[0] > 0.5, []
    for t in range(1, len(level)):
        if (state and level[t] < 0.4) or (not state and level[t] > 0.6):
            state = not state
            crossing = t
            while crossing > 0 and (level[crossing - 1] < 0.5) != state:
                crossing -= 1
            out.append(Boundary(int(crossing), 0.9, (GRIPPER,)))
    return out


def _window(fps: float, n_frames: int, seconds: float, share: float) -> int:
    """A window of `seconds`, but at most `share` of a short episode (simulated episodes last a second)."""
    return max(2, min(round(seconds * fps), int(share * n_frames)))


def speed_minima(position: np.ndarray, fps: float) -> list[Boundary]:
    """Where the end effector comes almost to rest between two movements."""
    speed = np.linalg.norm(np.diff(np.asarray(position, float), axis=0), axis=1) * fps
    radius = _window(fps, len(position), 0.25, 0.08)
    speed = _smooth(np.concatenate([speed[:1], speed]), radius)
    moving = np.median(speed[speed > 0]) if np.any(speed > 0) else 0.0
    if moving <= 0:
        return []
    edge = radius
    out = []
    for t in _local_extrema(speed, radius, maximum=False):
        if edge <= t < len(speed) - edge and speed[t] < 0.3 * moving:
            out.append(Boundary(int(t), float(0.3 + 0.5 * (1 - speed[t] / (0.3 * moving))), (SPEED,)))
    return out


def visual_energy(features: np.ndarray, fps: float) -> tuple[np.ndarray, int]:
    """(per frame, how much the mean view of the window after it differs from the window before; the window)."""
    n = len(features)
    w = _window(fps, n, 0.5, 0.1)
    energy = np.zeros(n)
    if n < 4 * w:
        return energy, w
    cumulative = np.concatenate([np.zeros((1, features.shape[1])), np.cumsum(features, axis=0)])
    for t in range(w, n - w):
        before = (cumulative[t] - cumulative[t - w]) / w
        after = (cumulative[t + w] - cumulative[t]) / w
        energy[t] = np.linalg.norm(after - before) / np.sqrt(features.shape[1])
    return energy, w


def visual_changes(features: np.ndarray, fps: float) -> list[Boundary]:
    """Where the views before and after a frame differ most, well above the episode's usual change."""
    energy, w = visual_energy(features, fps)
    inner = energy[w : len(energy) - w]
    if not inner.any():
        return []
    median = np.median(inner)
    spread = np.median(np.abs(inner - median)) * 1.4826 + 1e-9
    top = inner.max()
    out = []
    for t in _local_extrema(energy, w, maximum=True):
        if energy[t] > median + spread:
            out.append(Boundary(int(t), float(0.7 * (energy[t] - median) / (top - median + 1e-9)), (VISUAL,)))
    return out


def merge_boundaries(boundaries: list[Boundary], tolerance: int) -> list[Boundary]:
    """Boundaries closer than `tolerance` frames become one, at their confidence-weighted mean frame."""
    merged: list[list[Boundary]] = []
    for b in sorted(boundaries, key=lambda b: b.frame):
        if merged and b.frame - merged[-1][-1].frame <= tolerance:
            merged[-1].append(b)
        else:
            merged.append([b])
    out = []
    for group in merged:
        weights = np.array([b.confidence for b in group])
        frame = int(round(np.average([b.frame for b in group], weights=weights)))
        confidence = float(1 - np.prod(1 - weights))  # independent evidence
        out.append(Boundary(frame, confidence, tuple(sorted({s for b in group for s in b.signals}))))
    return out


@dataclass(frozen=True)
class Proposal:
    keyframes: list[int]  # K_0 = 0 .. K_N = last frame
    names: list[str]
    confidence: list[float]  # of each interior boundary
    signals: list[list[str]]


DEFAULT_MIN_CONFIDENCE = 0.3  # see docs/annotation.md for precision and recall at other settings


def propose(
    signals: EpisodeSignals, min_confidence: float = DEFAULT_MIN_CONFIDENCE, max_segments: int | None = None
) -> Proposal:
    fps = signals.fps
    found = visual_changes(signals.visual, fps)
    if signals.gripper is not None:
        found += gripper_transitions(signals.gripper, fps)
    if signals.ee_position is not None:
        found += speed_minima(signals.ee_position, fps)
    last = signals.n_frames - 1
    near = _window(fps, signals.n_frames, 0.25, 0.04)  # closer than this is one boundary, or too near an end
    inner = [b for b in merge_boundaries(found, near) if near <= b.frame <= last - near]
    inner = [b for b in inner if b.confidence >= min_confidence]
    if max_segments is not None:
        inner = sorted(sorted(inner, key=lambda b: -b.confidence)[: max_segments - 1], key=lambda b: b.frame)
    keyframes = [0, *(b.frame for b in inner), last]
    return Proposal(
        keyframes=keyframes,
        names=[f"segment {i + 1}" for i in range(len(keyframes) - 1)],
        confidence=[round(b.confidence, 3) for b in inner],
        signals=[list(b.signals) for b in inner],
    )


def match_boundaries(proposed: list[int], truth: list[int], tolerance: int) -> tuple[int, int, int]:
    """(true positives, proposed, true): each true boundary matches at most one proposal within tolerance."""
    unmatched = sorted(truth)
    hits = 0
    for frame in sorted(proposed):
        close = [t for t in unmatched if abs(t - frame) <= tolerance]
        if close:
            unmatched.remove(min(close, key=lambda t: abs(t - frame)))
            hits += 1
    return hits, len(proposed), len(truth)
