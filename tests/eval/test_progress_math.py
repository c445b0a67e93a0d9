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
    consistent_progress,
    consistent_step,
    forward_progress,
    fused_progress,
    fused_step,
    incremental_progress,
)
from grm.hops import hop_label
from grm.judgment import JudgmentThresholds, judge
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


def test_gold_reward_and_the_rewards_of_eq_13():
    assert gold_reward([0.94, 0.95, 1.0]).tolist() == [0.0, 1.0, 1.0]
    assert grm_reward(0.5, 0.96, gamma=0.9) == pytest.approx(1 + 0.9 * 0.96 - 0.5)
    assert grm_reward(0.5, 0.6, gamma=0.9, delta=0.5) == pytest.approx(1 + 0.9 * 0.6 - 0.5)
    assert naive_reward(0.5, 0.96) == pytest.approx(0.46)


DEFAULT = JudgmentThresholds()


@pytest.mark.parametrize(
    ("progress", "thresholds", "label"),
    [
        ([0.0, 0.3, 0.6, 0.9, 0.95, 0.96], DEFAULT, "SE"),
        ([0.0, 0.3, 0.9, 0.5, 0.5, 0.85], DEFAULT, "SE"),  # last third averages 0.675 > 0.6
        ([0.0, 0.3, 0.9, 0.5, 0.5, 0.85], JudgmentThresholds(last_third=0.7), "PSE"),  # ...but not > 0.7
        ([0.5, 0.5, 0.5, 0.4, 0.4, 0.4], DEFAULT, "PSE"),  # mean 0.45 >= xi
        ([0.0, 0.1, 0.2, 0.3, 0.3, 0.3], DEFAULT, "FE"),
    ],
)
def test_judgment_follows_eq_15(progress, thresholds, label):
    assert judge(np.array(progress), thresholds) == label


def test_voc_orders_and_counts_undefined_trajectories():
    assert voc(np.array([0.1, 0.2, 0.4, 0.9])) == pytest.approx(1.0)
    assert voc(np.array([0.9, 0.4, 0.2, 0.1])) == pytest.approx(-1.0)
    assert voc(np.array([0.1, 0.3, 0.3, 0.2]), np.array([0, 10, 20, 30])) == pytest.approx(0.316, abs=1e-3)
    assert voc(np.array([0.5, 0.5, 0.5])) is None and voc(np.array([0.3])) is None
    assert voc(np.array([0.1, np.nan, 0.3])) is None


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
