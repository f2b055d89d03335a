"""The gripper-fit screen of library instances, on real generated meshes."""

import pytest

from mvlab.sim.library.fit import Fit, gripper_fit, instance_extent, instance_fit


def test_plates_are_too_wide_combs_too_thin_lemons_fine() -> None:
    assert instance_fit("plate", 6, 0, stroke_m=0.14) == Fit.TOO_WIDE
    assert instance_fit("comb", 6, 0, stroke_m=0.14) == Fit.TOO_THIN
    width, height = instance_extent("lemon", 6, 0)
    assert instance_fit("lemon", 6, 0, stroke_m=0.14) == Fit.OK
    assert 0.03 < width < 0.1 and height > 0.03


def test_the_verdict_follows_the_stroke_less_its_margin() -> None:
    assert gripper_fit(0.129, 0.05, stroke_m=0.14) == Fit.OK
    assert gripper_fit(0.131, 0.05, stroke_m=0.14) == Fit.TOO_WIDE
    assert gripper_fit(0.131, 0.05, stroke_m=0.2) == Fit.OK
    assert gripper_fit(0.05, 0.011, stroke_m=0.14) == Fit.TOO_THIN
    with pytest.raises(ValueError, match="stroke_m"):
        gripper_fit(0.05, 0.05, stroke_m=0.005)
