"""The respiration bench's points column follows the DTC scorer: rate +1 within ±3 BPM, -1 wrong, 0 left out;
respiratory distress +4 right, -4 wrong, 0 left out; with nothing breathing in view any answer is wrong."""

from __future__ import annotations

import pytest

from bench.respiration_points import clip_points, distress_points, mean_points, rate_points


@pytest.mark.parametrize("rr, truth, points", [(18.0, 15.0, 1.0), (18.1, 15.0, -1.0), (12.0, 15.0, 1.0),
                                               (None, 15.0, 0.0), (15.0, None, -1.0), (None, None, 0.0)])
def test_a_rate_scores_one_point_within_3_bpm_and_loses_one_outside(rr, truth, points) -> None:
    assert rate_points(rr, truth) == points


def test_a_distress_scores_four_points_either_way_and_nothing_when_left_out() -> None:
    assert distress_points(1, 1) == 4.0 and distress_points(0, 1) == -4.0
    assert distress_points(None, 1) == 0.0 and distress_points(0, None) == -4.0


def test_a_clip_adds_both_fields_and_the_table_prints_their_mean() -> None:
    rows = [clip_points(16.0, 15.0, 0, 0), clip_points(30.0, 15.0, 1, 0), clip_points(None, 15.0, None, 0)]
    assert rows == [5.0, -5.0, 0.0]
    assert mean_points(rows) == "+0.00" and mean_points([5.0, 0.0]) == "+2.50" and mean_points([]) == "-"
