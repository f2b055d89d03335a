"""Grasp maps drawn from rectangles decode back to the same grasps; decoding is NaN-safe."""

import numpy as np
import pytest

from mvlab.grasp.decode import DecodeSettings, decode_grasps, grasps_to_world
from mvlab.grasp.maps import GraspMaps, angle_bin, draw_binned_maps, draw_grasp_maps
from mvlab.grasp.metrics import angle_difference
from mvlab.grasp.representation import Grasp2D

MAX_WIDTH = 40.0


def test_maps_mark_the_centre_third_of_each_rectangle() -> None:
    grasp = Grasp2D(32.0, 32.0, 0.0, 30.0)  # centre third: 10 px along u, jaw 15 px along v
    maps = draw_grasp_maps([grasp], (64, 64), MAX_WIDTH)
    rows, cols = np.nonzero(maps.quality)
    assert cols.min() == 27 and cols.max() == 37
    assert rows.min() == 25 and rows.max() == 39
    assert np.all(maps.cos2[rows, cols] == pytest.approx(1.0))
    assert np.all(maps.width[rows, cols] == pytest.approx(30.0 / MAX_WIDTH))
    assert maps.quality.sum() == np.count_nonzero(maps.width)


def test_a_spot_marks_only_the_square_around_each_centre() -> None:
    grasp = Grasp2D(16.0, 16.0, 0.0, 12.0)
    spot = draw_grasp_maps([grasp], (32, 32), 24.0, spot_px=2.0)
    rectangle = draw_grasp_maps([grasp], (32, 32), 24.0)
    assert np.argwhere(spot.quality > 0).tolist() == [
        [v, u] for v in (15, 16, 17) for u in (15, 16, 17)]
    assert (rectangle.quality > 0).sum() > 9
    assert spot.width[16, 16] == pytest.approx(0.5) and spot.cos2[16, 16] == pytest.approx(1.0)
    with pytest.raises(ValueError, match="spot_px"):
        draw_grasp_maps([grasp], (32, 32), 24.0, spot_px=0.0)


def test_a_quality_floor_ranks_positives_by_their_score() -> None:
    low, high = Grasp2D(20.0, 32.0, 0.0, 12.0, quality=0.2), Grasp2D(44.0, 32.0, 0.0, 12.0,
                                                                     quality=0.8)
    maps = draw_grasp_maps([high, low], (64, 64), MAX_WIDTH, quality_floor=0.5)
    assert maps.quality[32, 20] == pytest.approx(0.6) and maps.quality[32, 44] == pytest.approx(0.9)
    assert draw_grasp_maps([low], (64, 64), MAX_WIDTH).quality[32, 20] == 1.0  # no floor: binary
    decoded = decode_grasps(maps, MAX_WIDTH, DecodeSettings(top_k=2))
    assert [round(g.u) for g in decoded] == [44, 20]
    with pytest.raises(ValueError, match="quality_floor"):
        draw_grasp_maps([low], (64, 64), MAX_WIDTH, quality_floor=1.0)


@pytest.mark.parametrize(
    "grasps",
    [
        [Grasp2D(20.0, 40.0, np.deg2rad(35), 18.0)],
        [Grasp2D(15.0, 15.0, np.deg2rad(-80), 24.0), Grasp2D(48.0, 44.0, np.deg2rad(89), 12.0)],
    ],
)
def test_drawn_maps_decode_back(grasps: list[Grasp2D]) -> None:
    maps = draw_grasp_maps(grasps, (64, 64), MAX_WIDTH)
    decoded = decode_grasps(maps, MAX_WIDTH, DecodeSettings(min_distance_px=4, top_k=5))
    assert len(decoded) == len(grasps)
    for truth in grasps:
        best = min(decoded, key=lambda g: np.hypot(g.u - truth.u, g.v - truth.v))
        assert np.hypot(best.u - truth.u, best.v - truth.v) <= 1.0
        assert np.rad2deg(angle_difference(best.angle, truth.angle)) <= 1.0
        assert abs(best.width - truth.width) <= 1.0
        assert 0.0 < best.quality <= 1.0


def test_decoding_ranks_by_quality_and_ignores_nan() -> None:
    maps = draw_grasp_maps([Grasp2D(16.0, 16.0, 0.0, 12.0)], (32, 32), MAX_WIDTH)
    quality = maps.quality * 0.5
    quality[24:27, 24:27] = 0.9
    quality[0:4, 28:32] = np.nan
    noisy = GraspMaps(quality, maps.cos2, np.where(quality > 0.8, np.nan, maps.sin2), maps.width)
    decoded = decode_grasps(noisy, MAX_WIDTH, DecodeSettings(top_k=3, min_distance_px=3))
    assert [(g.u, g.v) for g in decoded[:2]] == [(25.0, 25.0), (16.0, 16.0)]
    assert decoded[0].quality > decoded[1].quality
    assert all(np.isfinite([g.u, g.v, g.angle, g.width, g.quality]).all() for g in decoded)


def test_empty_or_all_nan_maps_give_no_grasp() -> None:
    nan = np.full((16, 16), np.nan)
    assert decode_grasps(GraspMaps(nan, nan, nan, nan), MAX_WIDTH) == []
    zero = np.zeros((16, 16))
    assert decode_grasps(GraspMaps(zero, zero, zero, zero), MAX_WIDTH) == []


def test_decoded_grasps_lift_to_world_in_order() -> None:
    grasps = [Grasp2D(20.0, 20.0, 0.0, 10.0, 0.9), Grasp2D(2.0, 2.0, 0.0, 10.0, 0.5)]
    depth = np.full((32, 32), np.nan)
    depth[16:24, 16:24] = 0.6
    world = grasps_to_world(grasps, depth, np.eye(4), 0.004)
    assert world[0].is_valid and world[0].position[2] == pytest.approx(0.6)
    assert not world[1].is_valid  # nearest surface 8 cm away, beyond Delta = 2.5 cm


def test_angles_fall_in_the_nearest_bin_modulo_a_half_turn() -> None:
    # 8 bins centred on -90, -67.5, ..., 67.5 degrees
    assert angle_bin(-np.pi / 2, 8) == 0 and angle_bin(0.0, 8) == 4
    assert angle_bin(np.pi / 2 - 0.01, 8) == 0  # nearer -90 than 67.5 degrees, modulo pi
    assert angle_bin(np.deg2rad(-60.0), 8) == 1 and angle_bin(np.deg2rad(-50.0), 8) == 2
    assert angle_bin(np.pi, 8) == 4


def test_binned_maps_keep_two_angles_at_one_pixel() -> None:
    # both sides of a square: the cos / sin maps keep one angle, the bins keep both
    across = [Grasp2D(16.0, 16.0, 0.0, 10.0, quality=0.9), Grasp2D(16.0, 16.0, -np.pi / 2, 14.0,
                                                                   quality=0.8)]
    stacked = draw_binned_maps(across, (32, 32), 20.0, bins=4)
    assert stacked.shape == (8, 32, 32)
    quality, width = stacked[:4], stacked[4:]
    assert quality[2, 16, 16] == 1.0 and quality[0, 16, 16] == 1.0
    assert quality[1].max() == 0 and quality[3].max() == 0
    assert width[2, 16, 16] == pytest.approx(0.5) and width[0, 16, 16] == pytest.approx(0.7)
    plain = draw_grasp_maps(across, (32, 32), 20.0)
    assert plain.cos2[16, 16] == pytest.approx(1.0)  # the better one only
    with pytest.raises(ValueError, match="bins"):
        draw_binned_maps(across, (32, 32), 20.0, bins=0)
