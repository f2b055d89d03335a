"""Rectangle metric: IoU on hand-computed cases, the 30-degree angle rule, wrap-around at pi."""

import numpy as np
import pytest

from mvlab.grasp.metrics import angle_difference, grasp_matches, rectangle_iou, success_rate
from mvlab.grasp.representation import Grasp2D


def test_identical_rectangles_have_iou_one() -> None:
    g = Grasp2D(20.0, 20.0, 0.3, 12.0)
    assert rectangle_iou(g, g) == pytest.approx(1.0)


def test_shifted_rectangles_iou_by_hand() -> None:
    # 12 x 6 rectangles (jaw = w / 2) shifted by 6 px along their length: overlap 6 x 6 = 36,
    # union 72 + 72 - 36 = 108.
    a = Grasp2D(20.0, 20.0, 0.0, 12.0)
    b = Grasp2D(26.0, 20.0, 0.0, 12.0)
    assert rectangle_iou(a, b) == pytest.approx(36.0 / 108.0)


def test_fixed_jaw_iou_by_hand() -> None:
    # 10 x 4 rectangles crossing at right angles: overlap 4 x 4 = 16, union 40 + 40 - 16 = 64.
    a = Grasp2D(10.0, 10.0, 0.0, 10.0)
    b = Grasp2D(10.0, 10.0, np.pi / 2, 10.0)
    assert rectangle_iou(a, b, jaw_px=4.0) == pytest.approx(16.0 / 64.0)


def test_disjoint_rectangles_have_iou_zero() -> None:
    assert rectangle_iou(Grasp2D(0, 0, 0, 4), Grasp2D(50, 50, 0, 4)) == 0.0


def test_angle_difference_wraps_at_pi() -> None:
    assert angle_difference(np.deg2rad(89), np.deg2rad(-89)) == pytest.approx(np.deg2rad(2))
    assert angle_difference(0.0, np.pi) == pytest.approx(0.0)
    assert angle_difference(0.0, np.deg2rad(100)) == pytest.approx(np.deg2rad(80))


def test_match_needs_both_iou_and_angle() -> None:
    truth = Grasp2D(30.0, 30.0, 0.0, 20.0)
    assert grasp_matches(Grasp2D(31.0, 30.0, np.deg2rad(20), 20.0), [truth])
    # Same centre and width, 40 degrees off: IoU is large but the angle rule fails.
    assert not grasp_matches(Grasp2D(30.0, 30.0, np.deg2rad(40), 20.0), [truth])
    # Right angle but shifted far: IoU fails.
    assert not grasp_matches(Grasp2D(45.0, 30.0, 0.0, 20.0), [truth])


def test_match_across_the_pi_wrap() -> None:
    truth = Grasp2D(30.0, 30.0, np.deg2rad(88), 20.0)
    assert grasp_matches(Grasp2D(30.0, 30.0, np.deg2rad(-85), 20.0), [truth])
    assert grasp_matches(Grasp2D(30.0, 30.0, np.deg2rad(88) - np.pi, 20.0), [truth])


def test_success_rate_counts_missing_predictions_as_failures() -> None:
    truth = [Grasp2D(30.0, 30.0, 0.0, 20.0)]
    rate = success_rate([Grasp2D(30.0, 30.0, 0.0, 20.0), None], [truth, truth])
    assert rate == pytest.approx(0.5)
    with pytest.raises(ValueError, match="one per view"):
        success_rate([None], [truth, truth])


def test_jaw_is_half_the_width_and_a_2px_offset_passes_where_the_strict_jaw_fails() -> None:
    # jaw = w / 2 = 10 px for w = 20; shifted 2 px across: overlap 20 x 8, union 2*200 - 160.
    truth = Grasp2D(30.0, 30.0, 0.0, 20.0)
    shifted = Grasp2D(30.0, 32.0, 0.0, 20.0)
    assert rectangle_iou(truth, shifted) == pytest.approx(160.0 / 240.0)
    # A fixed 3 px jaw leaves 3 x 20 rectangles overlapping 1 x 20: IoU 20 / 100 < 25 %.
    assert rectangle_iou(truth, shifted, jaw_px=3.0) == pytest.approx(20.0 / 100.0)
    assert grasp_matches(shifted, [truth]) and not grasp_matches(shifted, [truth], jaw_px=3.0)


def test_any_of_several_truths_matches() -> None:
    truths = [Grasp2D(10.0, 10.0, 0.0, 12.0), Grasp2D(40.0, 40.0, np.pi / 2, 16.0)]
    hit_second = Grasp2D(40.0, 41.0, np.deg2rad(80), 16.0)
    assert grasp_matches(hit_second, truths) and not grasp_matches(hit_second, truths[:1])
    miss = Grasp2D(25.0, 25.0, 0.0, 12.0)  # between the two: overlaps neither
    assert success_rate([hit_second, miss], [truths, truths]) == pytest.approx(0.5)
