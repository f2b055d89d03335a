"""The gravity breakdown of recorded grasp candidates, on hand-made attempt events."""

import numpy as np
from scipy.spatial.transform import Rotation

from analysis.grasp_gravity import APPROACH_BINS, CLOSING_BINS, by_range, grasp_axes_z


def _event(rotation: np.ndarray, quality: float, outcome: str) -> dict:
    quat = Rotation.from_matrix(rotation).as_quat()
    return {"pose": {"position": [0, 0, 1], "orientation": list(quat)}, "quality": quality,
            "outcome": outcome}


def test_candidates_fall_in_the_range_of_their_closing_axis_and_approach() -> None:
    down = np.diag([1.0, -1.0, -1.0])  # approach straight down, closing along world x
    tilted = Rotation.from_rotvec([0.0, np.radians(70), 0.0]).as_matrix() @ down  # closing z .94
    events = [_event(down, 0.8, "success"), _event(down, 0.5, "failure"),
              _event(down, 0.9, "not_executed"), _event(tilted, 0.2, "failure"),
              _event(tilted, 0.4, "success"), {"pose": None, "quality": 0, "outcome": "failure"}]
    grasps = grasp_axes_z(events)
    assert len(grasps) == 5  # the attempt without a pose is left out
    np.testing.assert_allclose(grasps.closing_z, [0, 0, 0] + [np.sin(np.radians(70))] * 2,
                               atol=1e-9)
    np.testing.assert_allclose(grasps.approach_z, [-1, -1, -1] + [-np.cos(np.radians(70))] * 2,
                               atol=1e-9)
    closing = by_range(grasps, "closing_z", CLOSING_BINS, 0.3).set_index("closing_z")
    assert closing.loc["0 to 0.2", "candidates"] == 3 and closing.loc["0 to 0.2", "executed"] == 2
    assert closing.loc["0 to 0.2", "success_rate"] == 0.5
    assert closing.loc["0.8 to 1", "score_ok"] == 0.5  # 0.4 >= 0.3, 0.2 not
    assert closing.loc["0.8 to 1", "ci_low"] < 0.5 < closing.loc["0.8 to 1", "ci_high"]
    assert np.isnan(closing.loc["0.2 to 0.4", "success_rate"])
    approach = by_range(grasps, "approach_z", APPROACH_BINS, 0.3).set_index("approach_z")
    assert approach.loc["-1 to -0.8", "candidates"] == 3  # -1 itself falls in the first range
    assert approach.loc["-0.5 to -0.2", "candidates"] == 2
    assert approach["candidates"].sum() == closing["candidates"].sum() == 5
