"""`grm keyframes` and `grm sample` on corpora built from episode rows."""

import pytest

from grm.contracts import KEYFRAMES, STATES
from grm.pipeline.keyframes import KeyframeError, build_keyframes, keyframes_from_segments
from grm.pipeline.sample import ChunkSizes, SampleConfig, build_states
from grm.stages import StaleInputError
from tests.corpus_builders import episode_row, segments, synthetic_corpus


def by_id(table):
    return {r["episode_id"]: r for r in table.to_pylist()}


def test_dataset_keyframes_win_and_episodes_without_them_get_one_flagged_segment(tmp_path):
    rows = [
        episode_row("a", "e0", 300, segments(8, 147, 211, 299)),
        episode_row("a", "e1", 120),
        episode_row("a", "e2", 100, status="quarantined", error="view top: cannot open video", task=None),
    ]
    table, rebuilt = build_keyframes(synthetic_corpus(tmp_path, rows))
    assert rebuilt and set(by_id(table)) == {"a:e0", "a:e1"}  # quarantined episodes are not labelled
    e0, e1 = by_id(table)["a:e0"], by_id(table)["a:e1"]
    assert (e0["provenance"], e0["keyframes"], e0["names"], e0["flagged"]) == (
        "dataset",
        [8, 147, 211, 299],
        ["step0", "step1", "step2"],
        False,
    )
    assert e0["detail"].endswith("annotated_keyframes.json")
    whole = ("whole_episode", [0, 119], ["a task"], True)
    assert (e1["provenance"], e1["keyframes"], e1["names"], e1["flagged"]) == whole


@pytest.mark.parametrize(
    ("bounds", "message"),
    [
        ([(0, 50), (40, 90)], "overlapping segments: segment 1 starts at 40, before segment 0 ends at 50"),
        ([(50, 90), (0, 50)], "unsorted segments"),
        ([(0, 50), (60, 90)], "gap: segment 1 starts at 60, segment 0 ended at 50"),
        ([(0, 50), (50, 50)], "segment 1 ('s1') runs from 50 to 50"),
        ([(0, 50), (50, 120)], "[50, 120] is outside the episode's frames 0..99"),
    ],
)
def test_broken_keyframes_are_errors_for_that_episode(tmp_path, bounds, message):
    broken = [{"name": f"s{i}", "start_frame": a, "end_frame": b} for i, (a, b) in enumerate(bounds)]
    with pytest.raises(KeyframeError) as err:
        keyframes_from_segments(broken, 100)
    assert message in str(err.value)
    rows = [episode_row("a", "bad", 100, broken), episode_row("a", "good", 100, segments(0, 50, 99))]
    table, _ = build_keyframes(synthetic_corpus(tmp_path, rows))
    assert by_id(table)["a:bad"]["status"] == "skipped" and message in by_id(table)["a:bad"]["error"]
    assert by_id(table)["a:good"]["status"] == "ok"


def test_inclusive_segment_ends_are_accepted():
    inclusive = [{"name": "a", "start_frame": 0, "end_frame": 49}, {"name": "b", "start_frame": 50, "end_frame": 99}]
    assert keyframes_from_segments(inclusive, 100) == ([0, 50, 99], ["a", "b"])


def test_sampling_follows_eq1_and_reports_what_it_cannot_sample(tmp_path):
    rows = [
        episode_row("a", "long", 401, segments(0, 100, 400)),  # L = 400: floor(floor(400/20)/2) = 10 per segment
        episode_row("a", "short", 400, segments(0, 20, 30)),  # L = 30: floor(1 / 2) = 0
        episode_row("a", "thin", 400, segments(0, 5, 399)),  # m = 9 but segment 0 spans 5 frames
        episode_row("b", "other", 400, segments(0, 200, 399)),
    ]
    corpus = synthetic_corpus(tmp_path, rows)
    build_keyframes(corpus)
    table, _ = build_states(corpus, SampleConfig(ChunkSizes(20, (("b", 100),))))
    states = by_id(table)
    long = states["a:long"]
    assert long["points_per_segment"] == 10 and len(long["frames"]) == 21
    assert long["frames"][:3] == [0, 10, 20] and long["frames"][10] == 100 and long["frames"][-1] == 400
    assert long["segments"] == [0] * 11 + [1] * 10
    assert states["a:short"]["status"] == "skipped" and "too short to sample: 30 frames" in states["a:short"]["error"]
    assert "segment 0 ('step0') spans 5 frames, too few for the 9 intervals" in states["a:thin"]["error"]
    assert states["b:other"]["points_per_segment"] == 1  # C = 100 for source b: floor(floor(399/100)/2) = 1
    rounded, _ = build_states(corpus, SampleConfig(ChunkSizes(20), rounding="round"))
    assert by_id(rounded)["a:short"]["points_per_segment"] == 1  # the authors' round(30 / 20 / 2) = 1 (banker's: 0.75)


def test_stages_are_no_ops_when_current_and_refuse_stale_inputs(tmp_path):
    rows = [episode_row("a", "e0", 401, segments(0, 100, 400))]
    corpus = synthetic_corpus(tmp_path, rows)
    with pytest.raises(StaleInputError, match="no keyframes output yet: run `grm keyframes` first"):
        build_states(corpus)
    build_keyframes(corpus)
    assert build_states(corpus)[1] and not build_states(corpus)[1]
    before = corpus.path(STATES).stat().st_mtime_ns
    assert not build_keyframes(corpus)[1]
    synthetic_corpus(tmp_path, [*rows, episode_row("a", "e1", 401, segments(0, 200, 400))])  # re-ingested
    with pytest.raises(StaleInputError, match="the keyframes output is out of date"):
        build_states(corpus)
    build_keyframes(corpus)
    assert build_states(corpus)[1] and corpus.path(STATES).stat().st_mtime_ns != before
    assert len(corpus.read(KEYFRAMES)) == 2


def test_chunk_size_arguments():
    assert ChunkSizes.parse([]) == ChunkSizes(20, ())
    assert ChunkSizes.parse(["10", "sim=4"]) == ChunkSizes(10, (("sim", 4),))
    with pytest.raises(ValueError, match="SOURCE=C"):
        ChunkSizes.parse(["sim=0"])
