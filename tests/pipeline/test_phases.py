"""Ground-truth phases, progress and outcome thresholds on hand-built state sequences."""

import numpy as np
import pytest

from grm.pipeline.datagen.metaworld.phases import (
    DEBOUNCE_FRAMES,
    MIN_PHASE_FRAMES,
    PARTIAL_MIN_PROGRESS,
    ObjectLifted,
    ObjectMoved,
    Phase,
    SimState,
    classify_outcome,
    keyframe_segments,
    progress,
    track_phases,
)

PHASES = (Phase("reach", None), Phase("push", ObjectMoved(0.01)), Phase("lift", ObjectLifted(0.05)))


def states(moved, lifted, distance_to_object=None, to_target=None, success=None):
    n = len(moved)
    out = []
    for t in range(n):
        obj = np.array([moved[t], 0.0, lifted[t]])
        hand = obj + np.array([0.0, 0.0, distance_to_object[t] if distance_to_object else 0.0])
        out.append(
            SimState(
                hand=hand,
                gripper_open=1.0,
                obj=obj,
                obj_start=np.zeros(3),
                obj_to_target=to_target[t] if to_target else 1.0,
                success=bool(success[t]) if success else False,
            )
        )
    return out


def test_phases_advance_after_the_debounce_and_only_forward():
    moved = [0] * 10 + [0.02] * 10 + [0.0] * 5  # the object slides back: the phase does not go back
    index = track_phases(states(moved, [0] * 25), PHASES)
    assert index == [0] * 10 + [1] * 15
    segments = keyframe_segments(index, PHASES)
    assert segments == [
        {"name": "reach", "start_frame": 0, "end_frame": 10},
        {"name": "push", "start_frame": 10, "end_frame": 24},
    ]


def test_flicker_shorter_than_the_debounce_is_ignored():
    moved = [0] * 5 + [0.02] * (DEBOUNCE_FRAMES - 1) + [0] * 10
    assert set(track_phases(states(moved, [0] * len(moved)), PHASES)) == {0}


def test_a_phase_shorter_than_the_minimum_is_merged_into_the_next_and_skips_are_allowed():
    n = 30
    moved = [0] * 10 + [0.02] * 20
    lifted = [0] * (10 + MIN_PHASE_FRAMES - 2) + [0.1] * (20 - MIN_PHASE_FRAMES + 2)
    index = track_phases(states(moved, lifted), PHASES)
    assert [s["name"] for s in keyframe_segments(index, PHASES)] == ["reach", "lift"]
    assert index == sorted(index) and len(index) == n
    skipped = track_phases(states([0] * 10 + [0.2] * 10, [0] * 10 + [0.2] * 10), PHASES)
    assert [s["name"] for s in keyframe_segments(skipped, PHASES)] == ["reach", "lift"]


def test_progress_counts_phases_and_closes_distances():
    moved = [0] * 4 + [0.02] * 4
    reach = [0.2, 0.1, 0.05, 0.0, 0, 0, 0, 0]
    to_target = [1, 1, 1, 1, 0.4, 0.2, 0.1, 0.05]
    two = (Phase("reach", None), Phase("push", ObjectMoved(0.01)))
    sims = states(moved, [0] * 8, distance_to_object=reach, to_target=to_target, success=[0] * 7 + [1])
    index = track_phases(sims, two)
    values = progress(sims, index, 2)
    # the push phase is relabelled back to where its event first held (frame 4)
    assert values[:4] == pytest.approx([0.0, 0.25, 0.375, 0.5])
    assert values[4:7] == pytest.approx([0.5, 0.75, 0.875])  # distance 0.4 -> 0.2 -> 0.1 of the push's start
    assert values[7] == 1.0


def test_outcome_thresholds():
    assert classify_outcome(True, 0.1) == "success"
    assert classify_outcome(False, PARTIAL_MIN_PROGRESS) == "partial"
    assert classify_outcome(False, PARTIAL_MIN_PROGRESS - 0.01) == "failure"
