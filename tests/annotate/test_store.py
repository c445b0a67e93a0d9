"""The annotation store: append-only history, heads, validation, concurrent writers."""

import multiprocessing

import pytest

from grm.annotations import AnnotationError, AnnotationStore


def test_history_is_append_only_and_the_head_is_the_latest(tmp_path):
    store = AnnotationStore(tmp_path / "a.sqlite")
    first = store.record("s:e", [0, 40, 99], ["reach", "place"], "proposed", "proposer", 100, origin="proposal:gripper",
                         detail={"confidence": [0.9]})  # fmt: skip
    second = store.record("s:e", [0, 45, 99], ["reach", "place"], "accepted", "alice", 100, note="moved the grasp")
    store.record("s:other", [0, 9], ["all"], "needs-review", "bob", 10)
    assert (first.replaces, second.replaces) == (None, first.id)
    assert [d.id for d in store.history("s:e")] == [first.id, second.id]
    assert store.head("s:e") == second and store.history("s:e")[0].detail == {"confidence": [0.9]}
    assert set(store.accepted()) == {"s:e"} and store.heads()["s:other"].status == "needs-review"
    store.close()
    reopened = AnnotationStore(tmp_path / "a.sqlite")
    assert reopened.history("s:e")[1].note == "moved the grasp" and reopened.head("s:nothing") is None


@pytest.mark.parametrize(
    ("keyframes", "names", "message"),
    [
        ([0, 50, 40], ["a", "b"], "must be strictly increasing"),
        ([0, 50, 50], ["a", "b"], "must be strictly increasing"),
        ([0, 50, 120], ["a", "b"], "must lie in the episode's frames 0..99"),
        ([-1, 50], ["a"], "must lie in the episode's frames"),
        ([0, 50, 99], ["a"], "3 keyframes make 2 segments, got 1 names"),
        ([0], [], "need at least 2 keyframes"),
        ([0, 99], [" "], "names must not be empty"),
    ],
)
def test_invalid_keyframes_are_refused_with_a_clear_message(tmp_path, keyframes, names, message):
    store = AnnotationStore(tmp_path / "a.sqlite")
    with pytest.raises(AnnotationError, match=message):
        store.record("s:e", keyframes, names, "accepted", "alice", 100)
    with pytest.raises(AnnotationError, match="status 'done' is not one of"):
        store.record("s:e", [0, 99], ["a"], "done", "alice", 100)
    assert store.history("s:e") == []


def _annotator(path, name: str, rounds: int) -> None:
    store = AnnotationStore(path)
    for i in range(rounds):
        store.record("s:shared", [0, 10 + i, 99], ["a", "b"], "accepted", name, 100, note=f"{name} {i}")
        store.record(f"s:{name}", [0, 10 + i, 99], ["a", "b"], "proposed", name, 100)
    store.close()


def test_concurrent_annotators_lose_nothing_and_never_fork_a_history(tmp_path):
    path = tmp_path / "a.sqlite"
    AnnotationStore(path).close()
    context = multiprocessing.get_context("spawn")
    workers = [context.Process(target=_annotator, args=(path, f"annotator{k}", 25)) for k in range(4)]
    for w in workers:
        w.start()
    for w in workers:
        w.join(timeout=120)
        assert w.exitcode == 0
    store = AnnotationStore(path)
    shared = store.history("s:shared")
    assert len(shared) == 100 and {d.note for d in shared} == {f"annotator{k} {i}" for k in range(4) for i in range(25)}
    assert [d.replaces for d in shared] == [None] + [d.id for d in shared[:-1]]  # one chain, no fork
    for k in range(4):
        assert len(store.history(f"s:annotator{k}")) == 25
