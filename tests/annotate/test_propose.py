"""Keyframe proposals on hand-made signals and on Metaworld episodes with ground-truth keyframes."""

import numpy as np
import pytest

from grm.annotate.propose import (
    Boundary,
    gripper_transitions,
    match_boundaries,
    merge_boundaries,
    propose,
    speed_minima,
    visual_changes,
)
from grm.annotate.signals import EpisodeSignals, episode_signals, signal_columns
from grm.annotate.workflow import evaluate_proposals, propose_all
from grm.annotations import AnnotationStore
from grm.contracts import EPISODES
from grm.corpus import Corpus
from grm.pipeline.datagen.metaworld.config import MetaworldConfig
from grm.pipeline.datagen.metaworld.generate import generate
from grm.pipeline.ingest.catalog import load_catalog
from grm.pipeline.ingest.run import IngestOptions, ingest


def test_gripper_closing_and_opening_are_found_where_they_cross_half_way():
    g = np.concatenate([np.ones(100), np.linspace(1, 0, 20), np.zeros(100), np.linspace(0, 1, 10), np.ones(70)])
    found = gripper_transitions(g, fps=30)
    assert [b.frame for b in found] == pytest.approx([110, 225], abs=2) and all(
        b.signals == ("gripper",) for b in found
    )
    assert gripper_transitions(np.ones(100), fps=30) == []


def test_pauses_of_the_end_effector_are_found():
    t = np.arange(300) / 30
    x = np.where(t < 4, t, 4) + np.where(t > 5, t - 5, 0)  # moves, rests between 4 s and 5 s, moves again
    position = np.stack([x, np.zeros_like(x), np.zeros_like(x)], axis=1)
    [pause] = speed_minima(position, fps=30)
    assert 120 <= pause.frame <= 150 and pause.confidence > 0.5


def test_a_scene_change_is_found_in_the_pictures():
    noise = np.random.default_rng(0).normal(0, 0.01, (300, 64))
    features = np.concatenate([np.zeros((150, 64)), np.ones((150, 64))]) + noise
    found = visual_changes(features.astype(np.float32), fps=30)
    confident = [b for b in found if b.confidence > 0.3]  # sensor noise makes only faint candidates
    assert [b.frame for b in confident] == pytest.approx([150], abs=2) and confident[0].confidence == pytest.approx(0.7)


def test_merging_combines_evidence_and_proposals_keep_the_confident_ones():
    merged = merge_boundaries([Boundary(100, 0.6, ("gripper",)), Boundary(104, 0.5, ("visual",)),
                               Boundary(200, 0.2, ("speed",))], tolerance=8)  # fmt: skip
    assert [(b.frame, b.signals) for b in merged] == [(102, ("gripper", "visual")), (200, ("speed",))]
    assert merged[0].confidence == pytest.approx(0.8)
    features = np.concatenate([np.zeros((150, 64)), np.ones((150, 64))]).astype(np.float32)
    signals = EpisodeSignals("s:e", 300, 30.0, features, gripper=np.r_[np.ones(220), np.zeros(80)])
    proposal = propose(signals)
    assert proposal.keyframes[0] == 0 and proposal.keyframes[-1] == 299
    assert proposal.keyframes[1:-1] == pytest.approx([150, 220], abs=3) and len(proposal.names) == 3
    assert proposal.signals == [["visual"], ["gripper"]]
    assert propose(signals, max_segments=2).keyframes[1:-1] == [proposal.keyframes[1 + np.argmax(proposal.confidence)]]


def test_matching_counts_each_true_boundary_once():
    assert match_boundaries([10, 12, 50], [11, 80], tolerance=3) == (1, 3, 2)


@pytest.fixture(scope="module")
def metaworld_corpus(tmp_path_factory):
    base = tmp_path_factory.mktemp("mw")
    catalog = base / "sim.yaml"
    catalog.write_text(
        "sources:\n  - name: sim\n    format: lerobot\n    root: data\n    domain: sim\n"
        "    gripper_key: observation.state[3]\n    ee_position_key: observation.state[0:3]\n"
    )
    generate(MetaworldConfig(tasks=("pick-place-v3",), episodes_per_task=3, cameras=("corner",), size=32,
                             modes=("expert",), seed=3), base / "data")  # fmt: skip
    corpus = Corpus(base / "corpus")
    ingest(corpus, load_catalog(catalog).sources, IngestOptions())
    return corpus


def test_gripper_signal_marks_the_grasp_of_metaworld_pick_place(metaworld_corpus):
    columns = signal_columns(metaworld_corpus)["sim"]
    assert columns == {"gripper_key": "observation.state[3]", "ee_position_key": "observation.state[0:3]"}
    for episode in metaworld_corpus.read(EPISODES).to_pylist():
        signals = episode_signals(episode, columns)
        assert signals.gripper.shape == (episode["n_frames"],) and signals.ee_position.shape == (episode["n_frames"], 3)
        grasp = next(k["start_frame"] for k in episode["dataset_keyframes"] if k["name"] == "grasp the puck")
        closing = [b.frame for b in gripper_transitions(signals.gripper, episode["fps"])]
        assert any(abs(frame - grasp) <= 8 for frame in closing)  # the gripper closes as the grasp phase starts


def test_proposals_are_stored_and_scored_against_the_ground_truth(metaworld_corpus):
    store = AnnotationStore.of_corpus(metaworld_corpus.root)
    made, failed = propose_all(metaworld_corpus, store)
    assert len(made) == 3 and not failed
    for d in made:
        assert d.status == "proposed" and d.author == "grm-proposer" and d.origin.startswith("proposal:")
        assert len(d.detail["confidence"]) == len(d.keyframes) - 2
    again, _ = propose_all(metaworld_corpus, store)
    assert again == []  # already proposed: left alone unless asked
    scores = evaluate_proposals(metaworld_corpus, store, tolerance_s=0.25)["sim"]
    assert scores["episodes"] == 3 and scores["true"] == 6 and 0 <= scores["precision"] <= 1
    assert scores["recall"] >= 0.5  # the grasps at least
