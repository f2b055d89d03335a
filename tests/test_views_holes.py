import numpy as np
import pytest

from mvlab.views import ProjectionSettings, object_views, viewpoint_setup
from mvlab.views.holes import fill_rgb_holes


def _striped_square(k: int = 16) -> tuple[np.ndarray, np.ndarray]:
    """One view: a 8 x 8 red square with every other row missing, on an empty background."""
    filled = np.zeros((1, k, k), dtype=bool)
    filled[0, 4:12:2, 4:12] = True
    filled[0, 11, 4:12] = True
    rgb = np.zeros((1, k, k, 3), dtype=np.uint8)
    rgb[filled] = (200, 10, 10)
    return rgb, filled


def test_gaps_inside_the_silhouette_are_filled_and_nothing_outside():
    rgb, filled = _striped_square()
    out = fill_rgb_holes(rgb, filled, radius=1)
    square = np.zeros_like(filled)
    square[0, 4:12, 4:12] = True
    assert (out[square] == (200, 10, 10)).all()
    assert (out[~square] == 0).all()
    assert np.array_equal(out[filled], rgb[filled])


def test_radius_zero_returns_the_views_and_bad_radius_is_named():
    rgb, filled = _striped_square()
    assert fill_rgb_holes(rgb, filled, 0) is rgb
    with pytest.raises(ValueError, match="hole filling radius"):
        fill_rgb_holes(rgb, filled, -1)


def test_recognition_rgb_is_filled_and_depth_is_not():
    rng = np.random.default_rng(0)
    u, v = rng.uniform(-1, 1, (2, 3000))
    points = np.stack([0.1 * u, 0.05 * v, 0.02 * u * v], axis=1)
    colors = np.tile(np.array([[30, 200, 40]], dtype=np.uint8), (3000, 1))
    setup = viewpoint_setup("orthographic")
    raw = object_views(points, colors, setup, ProjectionSettings(hole_radius=0)).recognition
    filled = object_views(points, colors, setup, ProjectionSettings(hole_radius=2)).recognition
    assert np.array_equal(raw.depth, filled.depth)
    assert (filled.rgb.any(-1)).sum() > (raw.rgb.any(-1)).sum()
    with pytest.raises(ValueError, match="hole_radius"):
        ProjectionSettings(hole_radius=-1)
