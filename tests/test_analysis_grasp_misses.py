"""analysis.grasp_misses: a top grasp that hits, one at the right place with the wrong angle,
one elsewhere, and none, on hand-drawn maps."""

import numpy as np
import pytest

from analysis.grasp_misses import miss_breakdown, summary
from mvlab.grasp.maps import GraspMaps, draw_grasp_maps
from mvlab.grasp.representation import Grasp2D
from mvlab.grasp.samples import GraspSample

SHAPE, MAX_WIDTH = (32, 32), 24.0


def _maps_of(grasp: Grasp2D | None) -> GraspMaps:
    return draw_grasp_maps([] if grasp is None else [grasp], SHAPE, MAX_WIDTH)


def test_each_kind_of_top_grasp_is_named() -> None:
    truth = [Grasp2D(16.0, 16.0, 0.0, 12.0, 1.0), Grasp2D(17.0, 16.0, 0.1, 12.0, 1.0)]
    sample = GraspSample(np.zeros(SHAPE, np.float32), tuple(truth))
    predicted = [_maps_of(Grasp2D(16.0, 16.0, 0.05, 12.0)),          # matches
                 _maps_of(Grasp2D(16.0, 16.0, np.pi / 2, 12.0)),     # right place, across
                 _maps_of(Grasp2D(4.0, 4.0, 0.0, 12.0)),             # nowhere near
                 _maps_of(None)]                                     # nothing decoded
    views = miss_breakdown(predicted, [sample] * 4, MAX_WIDTH)
    assert list(views.kind) == ["hit", "angle", "place", "none"]
    assert list(views.hit_angle_ignored) == [True, True, False, False]
    assert list(views.on_positive) == [True, True, False, False]
    # both positives mark the centre pixel, 0.1 rad (5.7 degrees) apart
    assert views.positive_spread_deg[0] == pytest.approx(np.degrees(0.1))
    assert views.angle_length[0] == pytest.approx(1.0)  # drawn maps hold unit angle vectors
    kinds, ranges = summary(views)
    assert dict(zip(kinds.kind, kinds.share, strict=True)) == {
        "angle": 0.25, "hit": 0.25, "none": 0.25, "place": 0.25}
    two = ranges[ranges.positives == "1-2"].iloc[0]
    assert (two.views, two.hit, two.hit_angle_ignored) == (4, 0.25, 0.5)
