"""The review page's keys as pure edits of K_0..K_N and the segment names."""

import pytest

from grm.annotate.web.edits import NEW_SEGMENT, delete, insert, move, nearest, rename, segment_at
from grm.annotations import AnnotationError

K, NAMES = [0, 20, 40], ["reach", "place"]


def test_insert_splits_a_segment_or_extends_the_range():
    assert insert(K, NAMES, 10) == ([0, 10, 20, 40], ["reach", NEW_SEGMENT, "place"])
    assert insert([5, 20], ["reach"], 2) == ([2, 5, 20], [NEW_SEGMENT, "reach"])
    assert insert(K, NAMES, 45) == ([0, 20, 40, 45], ["reach", "place", NEW_SEGMENT])
    with pytest.raises(AnnotationError, match="frame 20 is already keyframe K_1"):
        insert(K, NAMES, 20)


def test_move_and_delete_act_on_the_nearest_keyframe():
    assert nearest(K, 10) == 0 and nearest(K, 11) == 1 and nearest(K, 39) == 2
    assert move(K, NAMES, 18, 1) == ([0, 21, 40], NAMES)
    assert move(K, NAMES, 2, -1)[0] == [-1, 20, 40]  # the store refuses it: the range check is the store's
    with pytest.raises(AnnotationError, match="reach its neighbour"):
        move([0, 1, 40], ["a", "b"], 1, -1)
    assert delete(K, NAMES, 22) == ([0, 40], ["reach"])
    assert delete(K, NAMES, 1) == ([20, 40], ["place"])
    assert delete(K, NAMES, 39) == ([0, 20], ["reach"])
    with pytest.raises(AnnotationError, match="at least two keyframes"):
        delete([0, 40], ["reach"], 3)


def test_rename_names_the_segment_under_the_frame():
    assert [segment_at(K, f) for f in (0, 19, 20, 40, 99)] == [0, 0, 1, 1, 1]
    assert rename(K, NAMES, 25, " lift ") == (K, ["reach", "lift"])
    with pytest.raises(AnnotationError, match="must not be empty"):
        rename(K, NAMES, 25, "  ")
