"""The VLM answer format: written for every label, parsed strictly (a malformed answer is never 0)."""

import pytest

from grm.score_text import ScoreFormatError, format_score, parse_score


def test_round_trip_over_every_percent():
    for percent in range(-100, 101):
        assert parse_score(format_score(percent)) == percent
    assert [format_score(p) for p in (15, -4, 0)] == ["<score>+15%</score>", "<score>-4%</score>", "<score>0%</score>"]


@pytest.mark.parametrize("answer", ["", "15%", "<score>+15</score>", "<score>abc%</score>", "<score>+150%</score>"])
def test_malformed_answers_raise(answer):
    with pytest.raises(ScoreFormatError):
        parse_score(answer)


def test_the_first_score_in_a_chatty_answer_counts():
    assert parse_score("Looking at the wrist view... <score> -12 % </score> then <score>+3%</score>") == -12
    with pytest.raises(ValueError, match="lies in"):
        format_score(101)
