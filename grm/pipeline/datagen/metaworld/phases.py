"""Ground-truth sub-task phases, progress and outcome of a simulated episode.

Phases come from state events (hand at the object, object lifted, object moved,
...), checked every frame. A phase starts when its event has held for
DEBOUNCE_FRAMES consecutive frames; phases only move forward (a later event
may skip a phase whose event never fired), and a phase shorter than
MIN_PHASE_FRAMES is merged into the next one, so flickering contacts do not
produce one-frame sub-tasks.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

DEBOUNCE_FRAMES = 3
MIN_PHASE_FRAMES = 4
# Outcome thresholds, applied to what the simulator reports (never to how an episode was made):
#   success  the simulator's success flag holds on the final frame
#   partial  otherwise, when the maximum ground-truth progress reached PARTIAL_MIN_PROGRESS
#   failure  otherwise
PARTIAL_MIN_PROGRESS = 0.25


@dataclass(frozen=True)
class SimState:
    """What the events look at, read from one Metaworld observation and info dict."""

    hand: np.ndarray  # end-effector position
    gripper_open: float  # 1 = fully open, lower = closing
    obj: np.ndarray  # first object position
    obj_start: np.ndarray  # first object position at reset
    obj_to_target: float  # the task's own success distance
    success: bool

    @classmethod
    def read(cls, obs: np.ndarray, info: dict, obs_start: np.ndarray) -> SimState:
        return cls(
            hand=obs[0:3],
            gripper_open=float(obs[3]),
            obj=obs[4:7],
            obj_start=obs_start[4:7],
            obj_to_target=float(info.get("obj_to_target", np.nan)),
            success=bool(info.get("success", False)),
        )


@dataclass(frozen=True)
class HandNearObject:
    distance: float

    def __call__(self, s: SimState) -> bool:
        return float(np.linalg.norm(s.hand - s.obj)) < self.distance


@dataclass(frozen=True)
class GraspClosing:
    """The gripper closes with the hand at the object."""

    open_below: float
    distance: float

    def __call__(self, s: SimState) -> bool:
        return s.gripper_open < self.open_below and float(np.linalg.norm(s.hand - s.obj)) < self.distance


@dataclass(frozen=True)
class ObjectLifted:
    height: float

    def __call__(self, s: SimState) -> bool:
        return float(s.obj[2] - s.obj_start[2]) > self.height


@dataclass(frozen=True)
class ObjectMoved:
    distance: float

    def __call__(self, s: SimState) -> bool:
        return float(np.linalg.norm(s.obj - s.obj_start)) > self.distance


@dataclass(frozen=True)
class NearTarget:
    distance: float  # on the task's success distance (obj_to_target)

    def __call__(self, s: SimState) -> bool:
        return s.obj_to_target < self.distance


Event = HandNearObject | GraspClosing | ObjectLifted | ObjectMoved | NearTarget


@dataclass(frozen=True)
class Phase:
    name: str  # the sub-task, as an annotator would name it
    starts_when: Event | None  # None: the first phase, from frame 0


def track_phases(states: list[SimState], phases: tuple[Phase, ...]) -> list[int]:
    """Phase index of every frame: monotone, debounced, short phases merged into the next."""
    current, streak = 0, [0] * len(phases)
    index = []
    for t, state in enumerate(states):
        for j in range(current + 1, len(phases)):
            streak[j] = streak[j] + 1 if phases[j].starts_when(state) else 0
        ready = [j for j in range(current + 1, len(phases)) if streak[j] >= DEBOUNCE_FRAMES]
        if ready:
            current = max(ready)
            start = t - DEBOUNCE_FRAMES + 1
            index[start:] = [current] * (len(index) - start)
        index.append(current)
    return _merge_short_phases(index)


def _merge_short_phases(index: list[int]) -> list[int]:
    out = list(index)
    starts = [t for t in range(len(out)) if t == 0 or out[t] != out[t - 1]]
    for a, b in zip(starts, [*starts[1:], len(out)], strict=True):
        if b - a < MIN_PHASE_FRAMES and b < len(out):  # too short and not the last: give it to the next
            out[a:b] = [out[b]] * (b - a)
    return out


def keyframe_segments(index: list[int], phases: tuple[Phase, ...]) -> list[dict]:
    """Sub-task segments in the authors' convention: each ends where the next starts; the last at the end."""
    starts = [t for t in range(len(index)) if t == 0 or index[t] != index[t - 1]]
    ends = [*starts[1:], len(index) - 1]
    return [
        {"name": phases[index[s]].name, "start_frame": s, "end_frame": e} for s, e in zip(starts, ends, strict=True)
    ]


def _closed_share(distance: float, start: float) -> float:
    return float(np.clip(1.0 - distance / max(start, 1e-6), 0.0, 1.0))


def progress(states: list[SimState], index: list[int], n_phases: int) -> np.ndarray:
    """Ground-truth progress per frame in [0, 1]: (completed phases + share of the current one) / n.

    The share of the first phase is how much of the hand's distance to the object
    was closed; of the final phase, how much of the task's own success distance
    (obj_to_target) was closed since the phase began; other phases count when done.
    Success is 1.
    """
    out = np.zeros(len(states))
    reach_start = float(np.linalg.norm(states[0].hand - states[0].obj)) if states else 0.0
    final_start = None
    for t, (state, k) in enumerate(zip(states, index, strict=True)):
        if state.success:
            out[t] = 1.0
            continue
        share = 0.0
        if k == n_phases - 1 and np.isfinite(state.obj_to_target):
            final_start = state.obj_to_target if final_start is None else final_start
            share = _closed_share(state.obj_to_target, final_start)
        elif k == 0:
            share = _closed_share(float(np.linalg.norm(state.hand - state.obj)), reach_start)
        out[t] = (k + share) / n_phases
    return out


def classify_outcome(final_success: bool, max_progress: float) -> str:
    if final_success:
        return "success"
    return "partial" if max_progress >= PARTIAL_MIN_PROGRESS else "failure"
