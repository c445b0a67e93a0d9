"""Eq. 1, 2, 4-5 (the paper's numbers): adaptive sampling, hop labels and hop-to-progress, by hand and properties."""

import math
from fractions import Fraction

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from grm.hops import (
    apply_hop,
    hop_fraction,
    hop_label,
    hop_percent,
    points_per_segment,
    progress_gain,
    sample_state_frames,
    state_hop_percent,
)


def test_points_per_segment_hand_worked():
    assert points_per_segment(1269, 20, 16) == 3  # floor(floor(63.45) / 16) = floor(3.94) = 3
    assert type(points_per_segment(1269, 20, 16)) is int  # a count of points, never a float
    assert points_per_segment(1269, 20, 16, rounding="round") == 4  # the authors' round(3.97)
    assert points_per_segment(39, 20, 2) == 0  # too short: no sample points
    with pytest.raises(ValueError, match="rounding must be one of"):
        points_per_segment(10, 2, 1, rounding="ceil")


def test_sampled_states_give_each_segment_an_equal_share():
    frames, segments = sample_state_frames([0, 10, 40], m=2)
    assert frames == [0, 5, 10, 25, 40] and segments == [0, 0, 0, 1, 1]
    assert all(type(f) is int for f in frames)  # frame numbers index videos
    # Phi = i / M: each keyframe lands on a multiple of 1/N
    assert [frames.index(k) / (len(frames) - 1) for k in (0, 10, 40)] == [0.0, 0.5, 1.0]


def test_hop_labels_hand_worked():
    assert hop_label(0, 10, 10) == 1.0
    assert hop_label(2, 6, 10) == 0.5  # (0.6 - 0.2) / (1 - 0.2)
    assert hop_label(8, 2, 10) == -0.75  # (0.2 - 0.8) / 0.8
    assert hop_label(5, 0, 10) == -1.0
    assert hop_label(4, 4, 10) == 0.0 and type(hop_label(2, 6, 10)) is float
    on_arrays = hop_label(np.array([0, 2, 8]), np.array([10, 6, 2]), 10)
    assert isinstance(on_arrays, np.ndarray) and on_arrays.tolist() == [1.0, 0.5, -0.75]
    with pytest.raises(ValueError, match="^H is undefined from the goal going forward and from the start going back$"):
        hop_label(10, 10, 10)
    with pytest.raises(ValueError, match="^H is undefined from the goal"):
        hop_label(0, -1, 10)
    with pytest.raises(ValueError, match="^H is undefined from the goal"):
        hop_fraction(10, 10, 10)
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


def test_exact_half_percents_by_hand():
    # 23/40 = 57.5% and 29/200 = 14.5%: their doubles lie just below the half, a float rounding gives 57 and 14
    assert state_hop_percent(0, 23, 40) == hop_percent(hop_label(0, 23, 40)) == 58
    assert state_hop_percent(0, 29, 200) == hop_percent(hop_label(0, 29, 200)) == 15
    assert state_hop_percent(40, 17, 40) == hop_percent(hop_label(40, 17, 40)) == -58  # -23/40: away from zero
    assert state_hop_percent(1, 2, 9) == 13  # 1/8 = 12.5%
    assert state_hop_percent(3, 1, 3) == -67  # -2/3 = -66.67%: not a half, plain rounding
    assert hop_fraction(8, 2, 10) == Fraction(-3, 4) and hop_fraction(2, 6, 10) == Fraction(1, 2)
    assert hop_fraction(0, 0, 10) == 0 and state_hop_percent(0, 0, 10) == 0  # staying at s_0 is a forward 0


def exact_half_cases(max_states: int):
    """Every defined (p, q, M) whose 100 H is an odd multiple of 1/2, with its percent by integer arithmetic.

    100 H = 100 (q - p) / d (d = M - p forward, p backward) is k + 1/2 exactly when 200 (q - p) / d is an odd
    integer n; half away from zero then gives sign(n) (|n| + 1) / 2.
    """
    for m in range(1, max_states + 1):
        for p in range(m + 1):
            for q in range(m + 1):
                if (q >= p and p == m) or (q < p and p == 0):
                    continue
                d = m - p if q >= p else p
                if (200 * (q - p)) % d == 0 and ((200 * (q - p)) // d) % 2:
                    n = (200 * (q - p)) // d
                    yield p, q, m, (abs(n) + 1) // 2 * (1 if n > 0 else -1)


def test_every_exact_half_label_up_to_200_states_rounds_away_from_zero():
    cases = list(exact_half_cases(200))
    assert len(cases) == 32520  # the count of exact-half labels for M <= 200
    wrong = [(p, q, m) for p, q, m, expected in cases
             if state_hop_percent(p, q, m) != expected or hop_percent(hop_label(p, q, m)) != expected]  # fmt: skip
    assert wrong == []


def test_progress_gain_is_eq_4_on_both_signs():
    assert progress_gain(0.2, 0.25) == pytest.approx(0.2)  # [1 - 0.2] * 0.25
    assert progress_gain(0.6, -0.5) == pytest.approx(-0.3)  # 0.6 * -0.5
    assert progress_gain(0.6, 0.0) == 0.0
    assert apply_hop(0.6, -0.5) == pytest.approx(0.3) and apply_hop(0.2, 0.25) == pytest.approx(0.4)  # eq. 5
    assert type(progress_gain(0.2, 0.25)) is float and type(apply_hop(0.2, 0.25)) is float
