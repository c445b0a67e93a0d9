"""Fusion, consistency, shaping, judgment and VOC as the paper defines them, on hops whose answer is known."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from grm.eval.frame_choice import evaluation_frames
from grm.eval.metrics import voc
from grm.eval.semantic_trap import TrapConfig, potential, run_semantic_trap
from grm.fusion import (
    backward_progress,
    consistency_weight,
    consistent_progress,
    consistent_step,
    forward_progress,
    fused_progress,
    fused_step,
    held_curve,
    incremental_progress,
    normalised_discrepancy,
)
from grm.hops import hop_label
from grm.judgment import UNDETERMINED, JudgmentThresholds, judge, judge_episode, last_third_score
from grm.shaping import gold_reward, grm_reward, naive_reward, shaping_term


def exact_hops(states: list[int], m: int):
    """The true hops of a trajectory through states i/m: incremental, forward (from 0), backward (from m)."""
    incremental = np.array([hop_label(a, b, m) if a != b else 0.0 for a, b in zip(states, states[1:], strict=False)])
    backward = [hop_label(m, s, m) if s != m else 0.0 for s in states]  # the goal seen from itself: no hop
    return incremental, np.array([hop_label(0, s, m) for s in states]), np.array(backward)


def test_exact_hops_give_back_the_progress_from_every_perspective():
    m, states = 10, [0, 2, 3, 3, 6, 5, 8, 10]
    truth = np.array(states) / m
    incremental, forward, backward = exact_hops(states, m)
    for curve in (incremental_progress(incremental), forward_progress(forward), backward_progress(backward),
                  fused_progress(incremental, forward, backward)):  # fmt: skip
        np.testing.assert_allclose(curve, truth, atol=1e-12)
    consistent, weights = consistent_progress(incremental, forward, backward, alpha=20)
    np.testing.assert_allclose(weights, 1.0)  # the anchored views agree everywhere
    np.testing.assert_allclose(consistent, truth, atol=1e-12)


def test_disagreeing_anchors_hold_progress_back():
    incremental = np.full(5, 0.3)
    forward = np.array([0.0, 0.2, 0.4, 0.6, 0.8, 0.9])
    backward = np.array([-1.0, -0.2, -0.6, -0.4, -0.2, -0.1])  # at t = 1 backward says 0.8, forward says 0.2
    consistent, weights = consistent_progress(incremental, forward, backward, alpha=20)
    fused = fused_progress(incremental, forward, backward)
    assert weights[1] < 1e-3 and weights[5] > 0.9
    assert consistent[1] - consistent[0] < 1e-3 < fused[1] - fused[0]  # the uncertain step barely moves it
    assert np.all((consistent >= 0) & (consistent <= 1))
    _, gentle = consistent_progress(incremental, forward, backward, alpha=0.1)
    assert np.all(gentle >= weights)  # a smaller alpha trusts disagreeing views more


def test_one_step_on_arrays_is_the_step_on_each_environment():
    rng = np.random.default_rng(3)
    previous, hops = rng.uniform(0, 1, 6), rng.uniform(-1, 1, (6, 3))
    batched, weights = consistent_step(previous, hops[:, 0], hops[:, 1], hops[:, 2], 20.0)
    fused = fused_step(previous, hops[:, 0], hops[:, 1], hops[:, 2])
    for i in range(6):
        one, weight = consistent_step(float(previous[i]), *hops[i], 20.0)
        assert batched[i] == pytest.approx(one) and weights[i] == pytest.approx(weight)
        assert fused[i] == pytest.approx(fused_step(float(previous[i]), *hops[i]))


@settings(max_examples=200, deadline=None)
@given(
    st.lists(st.floats(0, 1, allow_nan=False), min_size=2, max_size=60),
    st.floats(0.5, 0.999),
)
def test_discounted_shaping_terms_telescope(progress, gamma):
    phi = np.array(progress)
    steps = shaping_term(phi[:-1], phi[1:], gamma)
    discounted = float(np.sum(gamma ** np.arange(len(steps)) * steps))
    boundary = gamma ** len(steps) * phi[-1]  # vanishes as the horizon grows
    assert discounted == pytest.approx(boundary - phi[0], abs=1e-9)


def test_gold_reward_and_the_rewards_of_eq_14():
    assert gold_reward([0.94, 0.95, 1.0]).tolist() == [0.0, 1.0, 1.0]
    assert grm_reward(0.5, 0.96, gamma=0.9) == pytest.approx(1 + 0.9 * 0.96 - 0.5)
    assert grm_reward(0.5, 0.6, gamma=0.9, delta=0.5) == pytest.approx(1 + 0.9 * 0.6 - 0.5)
    assert naive_reward(0.5, 0.96) == pytest.approx(0.46)


DEFAULT = JudgmentThresholds()


@pytest.mark.parametrize(
    ("progress", "thresholds", "label"),
    [
        ([0.0, 0.3, 0.6, 0.9, 0.95, 0.96], DEFAULT, "SE"),
        ([0.0, 0.3, 0.9, 0.5, 0.5, 0.85], DEFAULT, "SE"),  # 3/6 (0.5 + 0.5 + 0.85) = 0.925 > 0.6
        ([0.0, 0.3, 0.9, 0.5, 0.5, 0.85], JudgmentThresholds(last_third=0.95), "PSE"),  # ...not > 0.95; mean 0.508
        ([0.5, 0.5, 0.5, 0.4, 0.4, 0.4], DEFAULT, "PSE"),  # mean 0.45 >= xi
        ([0.5, 0.5, 0.5, 0.5, 0.5, 0.5], JudgmentThresholds(partial=0.5), "PSE"),  # mean exactly xi: PSE (>=)
        ([0.0, 0.1, 0.2, 0.9, 0.9, 0.8], DEFAULT, "PSE"),  # P_final exactly 0.8 is not > 0.8; mean 0.483
        ([0.0, 0.1, 0.2, 0.3, 0.3, 0.3], DEFAULT, "FE"),
    ],
)
def test_judgment_follows_eq_58(progress, thresholds, label):
    assert judge(np.array(progress), thresholds) == label


@pytest.mark.parametrize(
    ("progress", "score", "label"),
    [
        # T = 6: t = 4..6 (T/3 + 1 terms), 3/6 (0.3 + 0.35 + 0.81) = 0.73 > 0.6: SE. Averaging p[4:] instead gives
        # (0.35 + 0.81) / 2 = 0.58, not SE, and the mean 0.293 < 0.4 would make it FE.
        ([0.0, 0.1, 0.2, 0.3, 0.35, 0.81], 0.73, "SE"),
        # T = 7: t = ceil(14/3) = 5..7, 3/7 (0.4 + 0.5 + 0.85) = 0.75: SE; the mean of those three is 0.583: FE
        ([0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.85], 0.75, "SE"),
        # T = 8: t = ceil(16/3) = 6..8, 3/8 (0.4 + 0.5 + 0.85) = 0.65625: SE; their mean 0.583: FE
        ([0.0, 0.1, 0.1, 0.2, 0.2, 0.4, 0.5, 0.85], 0.65625, "SE"),
        # T = 8 below the bar: 3/8 (0.3 + 0.35 + 0.85) = 0.5625; mean 0.23125: FE
        ([0.0, 0.0, 0.0, 0.1, 0.25, 0.3, 0.35, 0.85], 0.5625, "FE"),
    ],
)
def test_the_se_window_is_the_papers_t_from_2t_over_3_to_t(progress, score, label):
    assert last_third_score(np.array(progress)) == pytest.approx(score)
    assert judge(np.array(progress)) == label


def test_the_se_window_for_the_shortest_curves_and_its_strict_bar():
    assert last_third_score(np.array([0.5])) == pytest.approx(1.5)  # T = 1: t = 1..1, times 3
    assert last_third_score(np.array([0.2, 0.5])) == pytest.approx(0.75)  # T = 2: t = ceil(4/3) = 2, times 3/2
    assert last_third_score(np.array([0.1, 0.2, 0.5])) == pytest.approx(0.7)  # T = 3: t = 2..3, times 1
    at_the_bar = np.array([0.0, 0.0, 0.0, 0.25, 0.375, 0.875])  # 3/6 (0.25 + 0.375 + 0.875) = 0.75 exactly
    assert last_third_score(at_the_bar) == 0.75
    assert judge(at_the_bar, JudgmentThresholds(last_third=0.75)) == "FE"  # not > 0.75; mean 0.25 < 0.4


def test_an_unparsable_curve_or_episode_gets_no_verdict():
    assert judge(np.array([0.0, np.nan, 0.9, 0.95])) == UNDETERMINED  # NaN comparisons would otherwise say FE
    assert judge(np.array([])) == UNDETERMINED
    curve = np.array([0.0, 0.3, 0.6, 0.9, 0.95, 0.96])
    assert judge_episode(curve, unparsable=1, answers=10) == "SE"  # 10%: at the stated share, still judged
    assert judge_episode(curve, unparsable=2, answers=10) == UNDETERMINED  # 20% > 10%
    assert judge_episode(curve, unparsable=2, answers=10, max_unparsable=0.25) == "SE"
    assert judge_episode(curve, unparsable=0, answers=0) == "SE"
    assert judge_episode(curve, unparsable=1, answers=1) == UNDETERMINED
    assert judge_episode(curve, 0, 10, JudgmentThresholds(final=0.99)) == "PSE"  # the thresholds reach judge


def test_phi_at_s0_is_zero_and_fusion_starts_at_s1():
    # at s_0 forward says 0.3 and backward 1 - 0.4 = 0.6; the paper fixes Phi*(s_0) = 0 all the same
    incremental, forward, backward = np.array([0.5]), np.array([0.3, 0.5]), np.array([-0.4, -0.5])
    np.testing.assert_array_equal(fused_progress(incremental, forward, backward), [0.0, 0.5])  # (0.5+0.5+0.5)/3
    consistent, weights = consistent_progress(incremental, forward, backward, alpha=20)
    np.testing.assert_array_equal(consistent, [0.0, 0.5])  # 0 + 1/2 (0.5 - 0 + 0.5), the anchors agree: w = 1
    np.testing.assert_array_equal(weights, [1.0, 1.0])


def test_negative_forward_and_positive_backward_hops_clip_at_the_anchor():
    # eq. 6-7 read as the hop-to-progress rule from 0 and from 1: max(H, 0) and 1 + min(H, 0)
    np.testing.assert_array_equal(forward_progress(np.array([-0.3, 0.0, 0.25])), [0.0, 0.0, 0.25])
    np.testing.assert_array_equal(backward_progress(np.array([0.4, 0.0, -0.25])), [1.0, 1.0, 0.75])
    assert fused_step(0.2, 0.0, -0.3, 0.4) == pytest.approx((0.2 + 0.0 + 1.0) / 3)


def test_consistency_weight_and_update_by_hand_on_inexact_hops():
    # Phi_F = 0.4, Phi_B = 1 - 0.4 = 0.6: D = 0.2 / (0.5 + 0.001) = 0.399202, w = exp(-2 D^2) = 0.727076
    assert normalised_discrepancy(0.4, 0.6) == pytest.approx(0.399202, abs=1e-6)
    assert consistency_weight(0.4, 0.6, alpha=2.0) == pytest.approx(0.727076, abs=1e-6)
    assert consistency_weight(0.6, 0.4, alpha=2.0) == pytest.approx(0.727076, abs=1e-6)  # |.|: symmetric
    assert consistency_weight(0.4, 0.6, alpha=2.0, eps=0.5) == pytest.approx(0.923116, abs=1e-6)  # D = 0.2 / 1.0
    # from 0.2 with H = 0.25: Delta Phi = 0.8 * 0.25 = 0.2; 0.2 + 0.727076 / 2 (0.5 - 0.2 + 0.2) = 0.381769
    progress, weight = consistent_step(0.2, 0.25, 0.4, -0.4, alpha=2.0)
    assert progress == pytest.approx(0.381769, abs=1e-6) and weight == pytest.approx(0.727076, abs=1e-6)
    assert type(progress) is float and type(fused_step(0.2, 0.0, -0.3, 0.4)) is float
    # eps reaches the weight: eps = 0.5 gives D = 0.2 and w = exp(-0.08) = 0.923116
    assert consistent_step(0.2, 0.25, 0.4, -0.4, alpha=2.0, eps=0.5)[1] == pytest.approx(0.923116, abs=1e-6)
    _, weights = consistent_progress(np.array([0.25]), np.array([0.0, 0.4]), np.array([-1.0, -0.4]), 2.0, eps=0.5)
    np.testing.assert_allclose(weights, [1.0, 0.923116], atol=1e-6)
    # a regressing step: from 0.6 with H = -0.5, Delta Phi = -0.3; anchors 0.3 and 0.3 agree (w = 1)
    progress, weight = consistent_step(0.6, -0.5, 0.3, -0.7, alpha=2.0)
    assert progress == pytest.approx(0.6 + 0.5 * (0.3 - 0.6 - 0.3)) and weight == pytest.approx(1.0)


def test_unparsable_hops_hold_progress_in_every_curve():
    incremental = np.array([0.5, np.nan, 0.5])
    forward, backward = np.array([0.0, 0.5, 0.7, 0.8]), np.array([-1.0, -0.5, -0.3, -0.2])
    np.testing.assert_allclose(incremental_progress(incremental), [0.0, 0.5, 0.5, 0.75])
    np.testing.assert_allclose(fused_progress(incremental, forward, backward), [0.0, 0.5, 0.5, (0.75 + 1.6) / 3])
    consistent, weights = consistent_progress(incremental, forward, backward, alpha=20)
    np.testing.assert_allclose(consistent, [0.0, 0.5, 0.5, 0.5 + 0.5 * (0.8 - 0.5 + 0.25)])  # 0.775
    np.testing.assert_allclose(weights, [1.0, 1.0, 0.0, 1.0])
    np.testing.assert_allclose(held_curve(np.array([np.nan, 0.2, np.nan, 0.4])), [0.0, 0.2, 0.2, 0.4])
    progress, weight = consistent_step(0.3, 0.2, np.nan, -0.1, alpha=20)
    assert progress == 0.3 and weight == 0.0
    for hops in ((np.nan, 0.5, -0.1), (0.2, np.nan, -0.1), (0.2, 0.5, np.nan)):  # any of the three holds the fusion
        assert fused_step(0.3, *hops) == 0.3
    # per environment: one unanswered environment holds only itself
    batched, weights = consistent_step(np.array([0.3, 0.3]), np.array([0.2, np.nan]), np.array([0.5, 0.5]),
                                       np.array([-0.5, -0.5]), alpha=20)  # fmt: skip
    np.testing.assert_allclose(batched, [0.3 + 0.5 * (0.5 - 0.3 + 0.14), 0.3])  # Delta Phi = 0.7 * 0.2
    np.testing.assert_allclose(weights, [1.0, 0.0])
    assert fused_step(np.array([0.3, 0.3]), np.array([0.2, 0.2]), np.array([0.5, np.nan]),
                      np.array([-0.5, -0.5])).tolist() == pytest.approx([(0.44 + 0.5 + 0.5) / 3, 0.3])  # fmt: skip


def test_without_a_goal_the_two_existing_perspectives_are_fused():
    incremental, forward = np.array([0.5, 0.5]), np.array([0.0, 0.5, 0.6])
    unasked = np.full(3, np.nan)  # no backward hop without a goal
    np.testing.assert_allclose(fused_progress(incremental, forward, unasked, goal=False), [0.0, 0.5, 0.675])
    consistent, weights = consistent_progress(incremental, forward, unasked, alpha=20, goal=False)
    np.testing.assert_allclose(consistent, [0.0, 0.5, 0.675])  # 0.5 + 1/2 (0.6 - 0.5 + 0.25), w = 1
    np.testing.assert_allclose(weights, 1.0)


def test_voc_orders_and_counts_undefined_trajectories():
    assert voc(np.array([0.1, 0.2, 0.4, 0.9])) == pytest.approx(1.0)
    assert voc(np.array([0.9, 0.4, 0.2, 0.1])) == pytest.approx(-1.0)
    assert voc(np.array([0.1, 0.3, 0.3, 0.2]), np.array([0, 10, 20, 30])) == pytest.approx(0.316, abs=1e-3)
    assert voc(np.array([0.5, 0.5, 0.5])) is None and voc(np.array([0.3])) is None
    assert voc(np.array([0.1, np.nan, 0.3])) is None
    assert voc(np.array([0.2, 0.5])) == pytest.approx(1.0)  # two frames are enough
    assert voc(np.array([0.1, 0.2, 0.3]), np.array([20, 10, 0])) == pytest.approx(-1.0)  # the times given count
    assert voc(np.array([0.1, 0.2, 0.3]), np.array([5, 5, 5])) is None  # no time order: undefined


def test_evaluation_frames_per_density():
    episode = {"episode_id": "e", "n_frames": 95}
    assert evaluation_frames("dense", episode, [0, 50, 94], None, 20) == [0, 20, 40, 60, 80, 94]
    assert evaluation_frames("sparse", episode, [0, 50, 94], None, 20) == [0, 50, 94]
    assert evaluation_frames("medium", episode, [0, 50, 94], [0, 25, 50, 72, 94], 20) == [0, 25, 50, 72, 94]
    with pytest.raises(ValueError, match="run grm sample"):
        evaluation_frames("medium", episode, [0, 94], None, 20)
    with pytest.raises(ValueError, match="density must be"):
        evaluation_frames("every", episode, [0, 94], None, 20)


def test_the_naive_reward_parks_at_the_peak_and_the_shaped_one_keeps_the_optimal_policy():
    config = TrapConfig(seeds=8, episodes=200)
    results = run_semantic_trap(config)["rewards"]
    assert potential(config)[config.trap] == max(potential(config)[:-1])
    naive, shaped, sparse = results["naive"], results["shaped"], results["sparse"]
    assert not naive["optimal"]["reaches_goal"] and naive["optimal"]["final_state"] == config.trap
    assert naive["learned"]["success"] == 0.0 and naive["learned"]["stalled_at"] == {str(config.trap): 8}
    assert shaped["optimal"]["agrees_with_sparse"] == 1.0 and shaped["learned"]["success"] == 1.0
    assert shaped["learned"]["steps_to_goal"] == config.length  # the shortest path
    solved = {k: next(p["episode"] for p in r["learned"]["curve"] if p["success"] == 1.0)
              for k, r in (("sparse", sparse), ("shaped", shaped))}  # fmt: skip
    assert solved["shaped"] <= solved["sparse"]  # the dense signal only speeds learning up
    with pytest.raises(ValueError, match="gold reward"):
        TrapConfig(trap_progress=0.97)
