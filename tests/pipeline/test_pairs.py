"""`grm pairs`: stratified hop/gap sampling, zero-hop anchors, augmentations, mixing, shards."""

import os
import subprocess
import sys
from collections import Counter
from math import factorial

import numpy as np
import pyarrow.parquet as pq
import pytest

import grm.pipeline.pairs.stage as pairs_stage
from grm.contracts import PAIR_EPISODES, PAIRS
from grm.executor import LocalExecutor
from grm.hops import apply_hop, hop_label
from grm.pipeline.keyframes import build_keyframes
from grm.pipeline.pairs.config import PairConfig
from grm.pipeline.pairs.stage import apportion, build_pairs
from grm.pipeline.sample import ChunkSizes, SampleConfig, build_states
from grm.stages import StaleInputError
from tests.corpus_builders import episode_row, segments, synthetic_corpus


def sampled_corpus(tmp_path, rows, chunk_size=20):
    corpus = synthetic_corpus(tmp_path, rows)
    build_keyframes(corpus)
    build_states(corpus, SampleConfig(ChunkSizes(chunk_size)))
    return corpus


def long_episode(key="long", source="a", **overrides):
    # 4001 frames, 4 segments of 1000: m = floor(floor(4000 / 20) / 4) = 50 -> M = 200
    return episode_row(source, key, 4001, segments(0, 1000, 2000, 3000, 4000), **overrides)


def test_hop_histogram_and_gaps_are_uniform_when_candidates_allow(tmp_path):
    corpus = sampled_corpus(tmp_path, [long_episode()])
    build_pairs(corpus, PairConfig(pairs_per_episode=210, zero_frac=0.05))
    pairs = corpus.read_shards(PAIRS).to_pylist()
    hops = [p for p in pairs if not p["is_zero_hop"]]
    assert len(hops) == 200 and len(pairs) - len(hops) == 10  # alpha = 5% of the budget
    per_bin = Counter(p["hop_bin"] for p in hops)
    assert sorted(per_bin) == list(range(25)) and set(per_bin.values()) == {8}  # 200 / 25 exactly
    for b in range(25):
        gaps = Counter(p["gap_bin"] for p in hops if p["hop_bin"] == b)
        assert max(gaps.values()) - min(gaps.values()) <= 1  # equal shares over the gap bins this hop allows
    for p in hops:  # labels are eq. 2 on the sampled states, and eq. 4-5 lands on AFTER
        assert p["hop"] == hop_label(p["before_state"], p["after_state"], 200)
        assert apply_hop(p["before_phi"], p["hop"]) == pytest.approx(p["after_phi"])
        assert abs(p["hop_percent"] - 100 * p["hop"]) <= 0.5
    [report] = corpus.read(PAIR_EPISODES).to_pylist()
    assert report["hop_taken"] == 200 and sum(report["cell_shortfall"]) == 0 and report["candidates"] == 201 * 200


def test_zero_hop_anchors_are_near_identical_frames(tmp_path):
    corpus = sampled_corpus(tmp_path, [long_episode()])
    build_pairs(corpus, PairConfig(pairs_per_episode=400, zero_frac=0.25, zero_epsilon=0.01))
    anchors = [p for p in corpus.read_shards(PAIRS).to_pylist() if p["is_zero_hop"]]
    assert len(anchors) == 100
    for a in anchors:
        assert a["hop"] == 0.0 and a["hop_percent"] == 0 and a["after_state"] is None and a["gap"] == 0
        assert 0 < abs(a["after_frame"] - a["before_frame"]) <= 4  # +-10% of the 40-frame window around the state
        assert abs(a["after_phi"] - a["before_phi"]) <= 0.01


def test_short_episodes_record_their_shortfall_instead_of_refilling(tmp_path):
    short = episode_row("a", "short", 201, segments(0, 100, 200))  # M = 10: 110 candidates
    corpus = sampled_corpus(tmp_path, [short])
    build_pairs(corpus, PairConfig(pairs_per_episode=500))
    [report] = corpus.read(PAIR_EPISODES).to_pylist()
    assert report["candidates"] == 110 and report["hop_taken"] <= 110
    assert sum(report["cell_shortfall"]) == report["hop_quota"] - report["hop_taken"] > 0
    hops = Counter(p["hop_bin"] for p in corpus.read_shards(PAIRS).to_pylist() if not p["is_zero_hop"])
    quota = report["hop_quota"] // 25 + 1
    assert max(hops.values()) <= quota  # no stratum got another's shortfall


def test_splits_never_mix_and_references_stay_in_task_and_split(tmp_path):
    rows = [long_episode(f"e{i:02d}") for i in range(40)]
    corpus = sampled_corpus(tmp_path, rows)
    build_pairs(corpus, PairConfig(pairs_per_episode=20, replace_reference=1.0))
    split_of = {r["episode_id"]: r["split"] for r in rows}
    assert len(set(split_of.values())) > 1
    pairs = corpus.read_shards(PAIRS).to_pylist()
    for p in pairs:
        assert p["split"] == split_of[p["episode_id"]] == split_of[p["reference_episode_id"]]
    replaced = [p for p in pairs if p["reference_episode_id"] != p["episode_id"]]
    assert len(replaced) > 0.9 * len(pairs)  # only episodes alone in their split keep their own
    assert all((p["init_frame"], p["goal_frame"]) == (0, 4000) for p in pairs)


def test_augmentations_are_recorded_not_baked_in(tmp_path):
    three_views = long_episode(views=["front", "top", "wrist"])
    three_views["videos"] = [dict(three_views["videos"][0], view=v, camera=v) for v in ("front", "top", "wrist")]
    corpus = sampled_corpus(tmp_path, [three_views])
    config = PairConfig(pairs_per_episode=210, view_dropout=0.5, context_dropout=0.4, view_permutations=10)
    build_pairs(corpus, config)
    rows = corpus.read_shards(PAIRS).to_pylist()
    assert len(rows) == 210 * factorial(3)  # 10 permutations asked, 3! exist
    by_pair = Counter(p["pair_id"].rsplit(":", 1)[0] for p in rows)
    assert set(by_pair.values()) == {6}
    orders = {tuple(p["views"]) for p in rows}
    assert len(orders) == 6 and all(sorted(o) == ["front", "top", "wrist"] for o in orders)
    dropped = [p for p in rows if not all(p["view_mask"])]
    assert all(any(p["view_mask"]) for p in rows)
    assert 0.4 < len(dropped) / len(rows) < 0.6
    hidden = [p for p in rows if not (p["init_visible"] and p["goal_visible"])]
    assert 0.3 < len(hidden) / len(rows) < 0.5 and all(p["init_visible"] or p["goal_visible"] for p in rows)
    texts = Counter(p["task_text"] for p in rows)
    assert set(texts) == {"a task", "the a task"}


def test_source_weights_and_task_caps_set_budgets(tmp_path):
    rows = [long_episode("w1", weight=1.0), long_episode("w2", source="b", weight=2.0)]
    rows += [long_episode(f"c{i}", source="c", task="crowded task") for i in range(5)]
    corpus = sampled_corpus(tmp_path, rows)
    build_pairs(corpus, PairConfig(pairs_per_episode=100, max_pairs_per_task=250))
    budget = {r["episode_id"]: r["budget"] for r in corpus.read(PAIR_EPISODES).to_pylist()}
    assert budget["a:w1"] == 100 and budget["b:w2"] == 200
    assert sum(budget[f"c:c{i}"] for i in range(5)) == 250 and {budget[f"c:c{i}"] for i in range(5)} == {50}
    assert apportion({"x": 3, "y": 3, "z": 3}, 4) == {"x": 2, "y": 1, "z": 1}


def test_shards_are_byte_identical_across_runs_workers_and_hash_seeds(tmp_path, monkeypatch):
    rows = [long_episode(f"e{i}") for i in range(6)]
    monkeypatch.setattr(pairs_stage, "SHARD_ROWS", 250)  # several shards
    results = []
    for name, workers in (("one", 1), ("two", 2)):
        corpus = sampled_corpus(tmp_path / name, rows)
        build_pairs(corpus, PairConfig(pairs_per_episode=100, view_dropout=0.3, seed=7), LocalExecutor(workers))
        results.append([p.read_bytes() for p in corpus.shard_paths(PAIRS)])
    assert len(results[0]) == 3 and results[0] == results[1]
    script = (
        "import sys; from grm.corpus import Corpus; from grm.pipeline.pairs.config import PairConfig; "
        "import grm.pipeline.pairs.stage as s; s.SHARD_ROWS = 250; "
        "s.build_pairs(Corpus(sys.argv[1]), PairConfig(pairs_per_episode=100, view_dropout=0.3, seed=7))"
    )
    for seed in ("1", "2"):
        corpus = sampled_corpus(tmp_path / f"hash{seed}", rows)
        env = dict(os.environ, PYTHONHASHSEED=seed)
        subprocess.run([sys.executable, "-c", script, str(corpus.root)], check=True, env=env, capture_output=True)
        assert [p.read_bytes() for p in corpus.shard_paths(PAIRS)] == results[0]


def test_a_killed_run_resumes_and_a_finished_one_is_a_no_op(tmp_path, monkeypatch):
    corpus = sampled_corpus(tmp_path, [long_episode(f"e{i}") for i in range(4)])
    monkeypatch.setattr(pairs_stage, "SHARD_ROWS", 100)
    calls = []
    real = pairs_stage.PairsStage.run_task

    def killed_on_third(task):
        calls.append(task.episodes[0].episode_id)
        if len(calls) == 3:
            raise KeyboardInterrupt
        return real(task)

    monkeypatch.setattr(pairs_stage.PairsStage, "run_task", staticmethod(killed_on_third))
    with pytest.raises(KeyboardInterrupt):
        build_pairs(corpus, PairConfig(pairs_per_episode=100))
    calls.clear()
    monkeypatch.setattr(pairs_stage.PairsStage, "run_task", staticmethod(lambda task: calls.append(1) or real(task)))
    assert build_pairs(corpus, PairConfig(pairs_per_episode=100))
    assert len(calls) == 2 and len(corpus.shard_paths(PAIRS)) == 4
    assert not build_pairs(corpus, PairConfig(pairs_per_episode=100)) and len(calls) == 2
    assert build_pairs(corpus, PairConfig(pairs_per_episode=50))  # new parameters: rebuilt, two per shard
    assert [len(pq.read_table(p)) for p in corpus.shard_paths(PAIRS)] == [100, 100]


def test_episodes_that_cannot_be_paired_are_reported(tmp_path):
    rows = [long_episode(), episode_row("a", "tiny", 31, segments(0, 15, 30))]
    corpus = sampled_corpus(tmp_path, rows)
    build_pairs(corpus, PairConfig(pairs_per_episode=10))
    reports = {r["episode_id"]: r for r in corpus.read(PAIR_EPISODES).to_pylist()}
    assert reports["a:tiny"]["status"] == "skipped" and reports["a:tiny"]["error"].startswith("not sampled: too short")
    assert reports["a:long"]["status"] == "ok"


def test_changed_sampling_makes_pairs_stale(tmp_path):
    corpus = sampled_corpus(tmp_path, [long_episode()])
    build_pairs(corpus, PairConfig(pairs_per_episode=10))
    build_states(corpus, SampleConfig(ChunkSizes(40)))
    from grm.pipeline.frames import build_frames

    with pytest.raises(StaleInputError, match="the pairs output is out of date"):
        build_frames(corpus)
    assert build_pairs(corpus, PairConfig(pairs_per_episode=10))
    assert np.unique([p["before_state"] for p in corpus.read_shards(PAIRS).to_pylist()]).max() <= 100


def test_only_episodes_that_end_done_are_paired_unless_asked(tmp_path):
    rows = [long_episode("won"), long_episode("lost", outcome="failure"), long_episode("half", outcome="partial")]
    corpus = sampled_corpus(tmp_path, rows)
    build_pairs(corpus, PairConfig(pairs_per_episode=10))
    reports = {r["episode_id"]: r for r in corpus.read(PAIR_EPISODES).to_pylist()}
    assert reports["a:won"]["status"] == "ok"
    assert reports["a:lost"]["error"].startswith("outcome failure: pairs come from episodes that end with the task")
    assert {p["episode_id"] for p in corpus.read_shards(PAIRS).to_pylist()} == {"a:won"}
    build_pairs(corpus, PairConfig(pairs_per_episode=10, outcomes=("success", "partial")))
    assert {p["episode_id"] for p in corpus.read_shards(PAIRS).to_pylist()} == {"a:won", "a:half"}
    with pytest.raises(ValueError, match="invalid pair parameter"):
        PairConfig(outcomes=("won",))
