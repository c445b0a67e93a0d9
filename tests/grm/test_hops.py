"""Eq. 1-4: adaptive sampling, hop labels and hop-to-progress, by hand-worked cases and properties."""

import math
from fractions import Fraction

import pytest
from hypothesis import given
from hypothesis import strategies as st

from grm.hops import apply_hop, hop_label, hop_percent, points_per_segment, sample_state_frames


def test_points_per_segment_hand_worked():
    assert points_per_segment(1269, 20, 16) == 3  # floor(floor(63.45) / 16) = floor(3.94) = 3
    assert points_per_segment(1269, 20, 16, rounding="round") == 4  # the authors' round(3.97)
    assert points_per_segment(39, 20, 2) == 0  # too short: no sample points
    with pytest.raises(ValueError, match="rounding must be one of"):
        points_per_segment(10, 2, 1, rounding="ceil")


def test_sampled_states_give_each_segment_an_equal_share():
    frames, segments = sample_state_frames([0, 10, 40], m=2)
    assert frames == [0, 5, 10, 25, 40] and segments == [0, 0, 0, 1, 1]
    # Phi = i / M: each keyframe lands on a multiple of 1/N
    assert [frames.index(k) / (len(frames) - 1) for k in (0, 10, 40)] == [0.0, 0.5, 1.0]


def test_hop_labels_hand_worked():
    assert hop_label(0, 10, 10) == 1.0
    assert hop_label(2, 6, 10) == 0.5  # (0.6 - 0.2) / (1 - 0.2)
    assert hop_label(8, 2, 10) == -0.75  # (0.2 - 0.8) / 0.8
    assert hop_label(5, 0, 10) == -1.0
    assert hop_label(4, 4, 10) == 0.0
    with pytest.raises(ValueError, match="undefined"):
        hop_label(10, 10, 10)
    with pytest.raises(ValueError, match="undefined"):
        hop_label(0, -1, 10)
    assert [hop_percent(h) for h in (0.125, -0.125, 0.004, -0.995, 1.0)] == [13, -13, 0, -100, 100]


pairs = st.integers(2, 200).flatmap(lambda m: st.tuples(st.just(m), st.integers(0, m), st.integers(0, m)))


@given(pairs)
def test_labels_lie_in_minus_one_one_and_match_eq2_exactly(case):
    m, p, q = case
    if (q >= p and p == m) or (q < p and p == 0):
        return
    h = hop_label(p, q, m)
    assert -1.0 <= h <= 1.0
    phi_p, phi_q = Fraction(p, m), Fraction(q, m)
    exact = (phi_q - phi_p) / (1 - phi_p) if q >= p else (phi_q - phi_p) / phi_p
    assert h == pytest.approx(float(exact), abs=1e-15)


@given(pairs)
def test_applying_the_true_hop_reconstructs_progress(case):
    m, p, q = case
    if (q >= p and p == m) or (q < p and p == 0):
        return
    assert apply_hop(p / m, hop_label(p, q, m)) == pytest.approx(q / m, abs=1e-12)


@given(st.integers(1, 500))
def test_chaining_ground_truth_hops_from_the_start_rebuilds_phi(m):
    progress = 0.0
    for i in range(1, m + 1):
        progress = apply_hop(progress, hop_label(i - 1, i, m))
        assert math.isclose(progress, i / m, abs_tol=1e-9)


@given(st.floats(0, 1), st.floats(-1, 1))
def test_progress_stays_bounded(progress, hop):
    assert 0.0 <= apply_hop(progress, hop) <= 1.0 + 1e-12
